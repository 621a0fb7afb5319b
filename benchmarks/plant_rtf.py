"""Plant alone on manhattan_bus at 1 ms: compiled whole run vs the pure-Python plant.

For CVT (own shift map) and AT, times :func:`plant_emulator.run.simulate`
(cycle follower every 10 ms, samples every 10 ms) three ways, in this one
process:

* ``python``: ``kernel=False``, the reference (``Plant.step`` every 1 ms,
  the driver's ``command`` every 10 ms);
* ``plant kernel``: ``kernel=True`` with the driver kept in Python (a
  trivial ``CycleFollower`` subclass, which ``simulate`` does not compile):
  ``Plant.advance`` between driver updates and samples;
* ``whole run``: ``kernel=True`` with the ``CycleFollower`` itself: driver,
  plant and samples in one compiled loop (``kernel.run_driven``), the default.

Checks both compiled traces are bit-identical to the reference and prints
the real-time factors and the ratio to the reference (compiled runs: best of
3).  Also prints the kernel's own ceiling: ``Plant.advance`` in 10 s chunks
with a fixed pedal (no driver, no sampling).  Usage::

    /tmp/venv/bin/python benchmarks/plant_rtf.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from plant_emulator.drivers import CycleFollower  # noqa: E402
from plant_emulator.params import load_vehicle_params  # noqa: E402
from plant_emulator.plant import Plant  # noqa: E402
from plant_emulator.run import Trace, simulate  # noqa: E402
from tools.sim.scenario import resolve_csv  # noqa: E402


class PythonCycleFollower(CycleFollower):
    """The same driver; ``simulate`` runs subclasses in Python."""


def _same(a: Trace, b: Trace) -> bool:
    return (all(np.array_equal(a.columns[n], b.columns[n]) for n in a.columns)
            and (a.fuel_g, a.distance_m, a.wheel_energy_pos_j, a.extra)
            == (b.fuel_g, b.distance_m, b.wheel_energy_pos_j, b.extra))


def main() -> int:
    params = load_vehicle_params()
    cycle = resolve_csv("manhattan_bus")
    start = time.perf_counter()
    Plant(params).advance(1)
    simulate(params, CycleFollower.from_csv(cycle, params), duration_s=0.1)
    print(f"kernel load/compile (first calls in this process): {time.perf_counter() - start:.2f} s")
    ok = True
    ways = (("python", CycleFollower, False, 1), ("plant kernel", PythonCycleFollower, True, 3),
            ("whole run", CycleFollower, True, 3))
    for transmission in ("cvt", "at"):
        walls: dict[str, float] = {}
        traces: dict[str, Trace] = {}
        for name, cls, use_kernel, repeats in ways:
            best = float("inf")
            for _ in range(repeats):
                driver = cls.from_csv(cycle, params)
                start = time.perf_counter()
                traces[name] = simulate(params, driver, transmission, kernel=use_kernel)
                best = min(best, time.perf_counter() - start)
            walls[name] = best
        duration = float(traces["python"].time_s[-1])
        line = f"{transmission}: {duration:.0f} s simulated"
        for name, _, _, _ in ways:
            line += f" | {name} {walls[name]:6.3f} s ({duration / walls[name]:6.0f}x)"
            if name != "python":
                same = _same(traces["python"], traces[name])
                ok = ok and same
                line += f" ratio {walls['python'] / walls[name]:5.1f} bit-identical {same}"
        print(line)
        plant = Plant(params, transmission)
        plant.pedal_pct = 35.0
        start = time.perf_counter()
        for _ in range(100):
            plant.advance(10_000)
        wall = time.perf_counter() - start
        print(f"{transmission}: kernel alone, 1000 s in 10 s chunks: {wall:.3f} s "
              f"({1000.0 / wall:,.0f}x, {wall / 1e6 * 1e9:.0f} ns per step)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
