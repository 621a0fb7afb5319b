"""Plant alone on manhattan_bus at 1 ms: the compiled whole run.

For CVT (own shift map) and AT, times :func:`plant_emulator.run.simulate`
(cycle follower every 10 ms, samples every 10 ms: driver, plant and samples
in one compiled loop, ``run.run_driven``), best of 3, and checks the runs
are bit-identical.  Also prints the kernel's own ceiling: ``Plant.advance``
in 10 s chunks with a fixed pedal (no driver, no sampling).  Interpreted
(the same source as plain Python): ``NUMBA_DISABLE_JIT=1``.  Usage::

    python benchmarks/plant_rtf.py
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
    for transmission in ("cvt", "at"):
        best = float("inf")
        traces: list[Trace] = []
        for _ in range(3):
            driver = CycleFollower.from_csv(cycle, params)
            start = time.perf_counter()
            traces.append(simulate(params, driver, transmission))
            best = min(best, time.perf_counter() - start)
        duration = float(traces[0].time_s[-1])
        same = all(_same(traces[0], t) for t in traces[1:])
        ok = ok and same
        print(f"{transmission}: {duration:.0f} s simulated | whole run {best:6.3f} s "
              f"({duration / best:6.0f}x) repeatable {same}")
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
