"""Plant alone on manhattan_bus at 1 ms: compiled kernel vs the pure-Python plant.

For CVT (own shift map) and AT, times :func:`plant_emulator.run.simulate`
(cycle follower every 10 ms, samples every 10 ms) with ``kernel=True`` and
with ``kernel=False`` (the reference, ``Plant.step`` every 1 ms), checks the
two traces are bit-identical, and prints the real-time factors and their
ratio.  Also prints the kernel's own ceiling: ``Plant.advance`` in 10 s
chunks with a fixed pedal (no driver, no sampling).  Usage::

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
from plant_emulator.run import simulate  # noqa: E402
from tools.scenario import resolve_csv  # noqa: E402


def main() -> int:
    params = load_vehicle_params()
    cycle = resolve_csv("manhattan_bus")
    start = time.perf_counter()
    Plant(params).advance(1)
    print(f"kernel load/compile (first call in this process): {time.perf_counter() - start:.2f} s")
    ok = True
    for transmission in ("cvt", "at"):
        walls = {}
        traces = {}
        for kernel in (False, True):
            driver = CycleFollower.from_csv(cycle, params)
            start = time.perf_counter()
            traces[kernel] = simulate(params, driver, transmission, kernel=kernel)
            walls[kernel] = time.perf_counter() - start
        duration = traces[True].time_s[-1]
        same = all(np.array_equal(traces[False].columns[n], traces[True].columns[n])
                   for n in traces[False].columns)
        ok = ok and same
        print(f"{transmission}: {duration:.0f} s simulated  python {walls[False]:6.2f} s "
              f"({duration / walls[False]:6.0f}x)  kernel {walls[True]:6.3f} s "
              f"({duration / walls[True]:6.0f}x)  ratio {walls[False] / walls[True]:5.1f}  "
              f"bit-identical {same}")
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
