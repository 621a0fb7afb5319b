"""The python-can lane's loop against another commit's, CPU and wall time, in one run.

Each round runs, for this checkout and the other one alternately, a new process (its
own code first on ``PYTHONPATH``) that loads the kernels on a 20 s run, then times
``run_sil`` on Manhattan with the TCU, writing bus.log and the sample rows, ``--runs``
times (the best of them, CPU time and wall time). Prints each round's figures, the best
and the median over the rounds of each checkout, and the ratio old / new (above 1: this
checkout is faster). ``benchmarks/against.py`` reports the best of every run by wall
time; this reports medians too, and CPU time, which a busy host moves less. Usage::

    git worktree add /tmp/old COMMIT
    python benchmarks/loop_ab.py --old /tmp/old [--rounds 4] [--runs 2] [--duration S]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: run in each checkout: prints "wall_us cpu_us" per tick, the best of the runs
CHILD = r'''
import sys, time
from pathlib import Path
from ecu.calibration import load_calibration
from plant_emulator.drivers import CycleFollower
from plant_emulator.params import load_vehicle_params
try:
    from tools.sim.scenario import builtin_cycles
    from tools.sim.sil import SilConfig, run_sil
except ImportError:  # (before tools/ was put in layers)
    from tools.scenario import builtin_cycles
    from tools.sil import SilConfig, run_sil
duration, runs, log = float(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3])
params, cal = load_vehicle_params(), load_calibration()
def driver():
    return CycleFollower.from_csv(builtin_cycles()["manhattan_bus"], params)
run_sil(params, driver(), cal, SilConfig(duration_s=20.0), log_path=log)
cpu = wall = float("inf")
for _ in range(runs):
    t, w = time.process_time(), time.perf_counter()
    run_sil(params, driver(), cal, SilConfig(duration_s=duration), log_path=log)
    cpu, wall = min(cpu, time.process_time() - t), min(wall, time.perf_counter() - w)
ticks = round(duration / 0.01)
print(wall / ticks * 1e6, cpu / ticks * 1e6)
'''


def measure(checkout: Path, duration_s: float, runs: int) -> tuple[float, float]:
    """(wall us, CPU us) per tick, the best of ``runs``, in a new process."""
    log = Path("/tmp") / f"cvtbench-loop-ab-{os.getpid()}.log"
    env = dict(os.environ, PYTHONPATH=str(checkout))
    proc = subprocess.run([sys.executable, "-c", CHILD, str(duration_s), str(runs), str(log)],
                          cwd=checkout, env=env, capture_output=True, text=True, timeout=3600)
    log.unlink(missing_ok=True)
    if proc.returncode != 0:
        raise SystemExit(f"{checkout}: exit {proc.returncode}: {proc.stderr[-1500:]}")
    wall, cpu = map(float, proc.stdout.split()[-2:])
    return wall, cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--old", type=Path, required=True, help="the other checkout")
    parser.add_argument("--rounds", type=int, default=4, help="alternating rounds (default 4)")
    parser.add_argument("--runs", type=int, default=2, help="timed runs per process (default 2)")
    parser.add_argument("--duration", type=float, default=1089.0,
                        help="simulated s (default: the whole cycle, 1089 s)")
    args = parser.parse_args()
    checkouts = {"old": args.old.resolve(), "new": ROOT}
    got: dict[str, list[tuple[float, float]]] = {"old": [], "new": []}
    for round_ in range(args.rounds):
        order = ("old", "new") if round_ % 2 == 0 else ("new", "old")
        for name in order:
            got[name].append(measure(checkouts[name], args.duration, args.runs))
        print(f"round {round_ + 1}: " + ", ".join(
            f"{n} {got[n][-1][1]:.2f} us CPU ({got[n][-1][0]:.2f} wall)" for n in ("old", "new")),
            flush=True)
    print(f"\nrun_sil on manhattan_bus, {args.duration:g} s simulated, us per tick "
          f"({args.rounds} alternating rounds; old {checkouts['old']}):")
    print(f"{'':10s} {'old best':>9s} {'new best':>9s} {'ratio':>6s}   "
          f"{'old median':>10s} {'new median':>10s} {'ratio':>6s}")
    for k, label in ((1, "CPU"), (0, "wall")):
        old = [r[k] for r in got["old"]]
        new = [r[k] for r in got["new"]]
        print(f"{label:10s} {min(old):9.2f} {min(new):9.2f} {min(old) / min(new):6.3f}   "
              f"{statistics.median(old):10.2f} {statistics.median(new):10.2f} "
              f"{statistics.median(old) / statistics.median(new):6.3f}")
    print("ratio: old / new time per tick (above 1: this checkout is faster)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
