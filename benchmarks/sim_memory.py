"""Peak memory of ``cvtbench sim`` against its simulated length, and the loop's speed.

Runs ``cvtbench sim --no-plots --quiet --duration S`` on manhattan_bus (the cycle is
1089 s long; a longer run goes on past its end at its last speed, 0 km/h: the bus
stands with the engine idling, every signal and frame still sampled and logged)
in a fresh process per run, for each ``--durations`` value, and reads the child's
peak resident set size from ``os.wait4`` (``ru_maxrss``).  Prints per run the
peak RSS, the wall time and the summary's ``real_time_factor`` (the SIL loop's
own simulated s / wall s), then the ratio of the longest run's peak to the
shortest's (the target: within 1.5x).

With ``--old DIR`` (another checkout, e.g. ``git worktree add /tmp/old COMMIT``)
the same runs of that checkout alternate with this one's, ``--rounds`` times,
each with ``PYTHONPATH`` and the working folder set to its checkout, and the
loop's RTF is compared (best of the rounds per checkout, of the ``--rtf-duration``
run).  Usage::

    python benchmarks/sim_memory.py [--durations 120,3600] [--old /tmp/old --rounds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_sim(tree: Path, duration_s: float, out: Path) -> tuple[float, float, float]:
    """(peak RSS MB, wall s, loop RTF) of one ``cvtbench sim`` run of ``tree``'s code."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    command = [sys.executable, "-m", "tools.cli", "sim", "--out", str(out), "--no-plots",
               "--quiet", "--duration", f"{duration_s:g}"]
    start = time.perf_counter()
    proc = subprocess.Popen(command, cwd=tree, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode() if proc.stderr is not None else ""
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: cvtbench sim --duration {duration_s:g} failed: {err.strip()}")
    summary = json.loads((out / "summary.json").read_text())
    return usage.ru_maxrss / 1024.0, wall, float(summary["real_time_factor"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--durations", default="120,3600",
                        help="simulated seconds of the runs, comma-separated (120,3600)")
    parser.add_argument("--old", type=Path, help="another checkout to alternate with")
    parser.add_argument("--rounds", type=int, default=1, help="alternations (1)")
    parser.add_argument("--rtf-duration", type=float, default=300.0,
                        help="the run whose loop RTF is compared with --old (300 s)")
    args = parser.parse_args()
    durations = [float(d) for d in args.durations.split(",")]
    trees = [("new", ROOT)] + ([("old", args.old.resolve())] if args.old else [])
    # the kernels compiled (numba's cache) before anything is measured
    with tempfile.TemporaryDirectory() as scratch:
        for _, tree in trees:
            run_sim(tree, 1.0, Path(scratch) / "warm")
    peaks: dict[tuple[str, float], float] = {}
    rtfs: dict[str, list[float]] = {name: [] for name, _ in trees}
    print(f"{'code':>4} {'simulated s':>11} {'peak RSS MB':>11} {'wall s':>7} {'loop RTF':>8}")
    for _ in range(max(1, args.rounds)):
        for name, tree in trees:
            with tempfile.TemporaryDirectory() as scratch:
                for d in durations:
                    peak, wall, rtf = run_sim(tree, d, Path(scratch) / f"d{d:g}")
                    peaks[(name, d)] = max(peaks.get((name, d), 0.0), peak)
                    print(f"{name:>4} {d:>11.0f} {peak:>11.1f} {wall:>7.1f} {rtf:>8.1f}",
                          flush=True)
                if args.old:
                    _, _, rtf = run_sim(tree, args.rtf_duration, Path(scratch) / "rtf")
                    rtfs[name].append(rtf)
                    print(f"{name:>4} {args.rtf_duration:>11.0f} {'':>11} {'':>7} {rtf:>8.1f}"
                          "  (loop speed run)", flush=True)
    lo, hi = min(durations), max(durations)
    for name, _ in trees:
        print(f"{name}: peak RSS {hi:g} s / {lo:g} s = {peaks[(name, hi)]:.0f} / "
              f"{peaks[(name, lo)]:.0f} MB = {peaks[(name, hi)] / peaks[(name, lo)]:.2f}x")
    if args.old:
        new, old = max(rtfs["new"]), max(rtfs["old"])
        print(f"loop RTF, best of {len(rtfs['new'])} ({args.rtf_duration:g} s runs, alternated): "
              f"new {new:.1f}, old {old:.1f}, new / old {new / old:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
