"""This checkout's speed against another commit's, measured in the same run.

Runs each benchmark script of both checkouts (``benchmarks/sil_rtf.py``,
``plant_rtf.py``, ``tcu_step.py``, ``analyze_throughput.py``), alternating
old and new ``--rounds`` times so drift in the machine's speed hits both
alike, parses the figures each script prints and reports the best of each,
with the ratio new / old (above 1: faster for rates, below 1: faster for
times; the last column says which way is better).  Each script runs in its
own checkout with ``PYTHONPATH`` set to it, so each measures its own code.

Make the old checkout with ``git worktree add /tmp/old COMMIT``.  Usage::

    python benchmarks/against.py --old /tmp/old [--rounds 3] [--only REGEX]

``--only`` keeps the figures whose name matches (``--only SIL``: the SIL loop and
the whole ``cvtbench sim`` command).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: (figure, script and arguments, regex with one group, "higher" or "lower" is better)
FIGURES: list[tuple[str, list[str], str, str]] = [
    ("SIL loop, Manhattan (RTF)", ["sil_rtf.py", "--skip-baseline", "--repeat", "3"],
     r"cvtbench sim \(run_sil only\)\s+[\d.]+\s+([\d.]+)x", "higher"),
    ("cvtbench sim whole command (s)", ["sil_rtf.py", "--skip-baseline", "--repeat", "3"],
     r"cvtbench sim \(whole command\)\s+([\d.]+)", "lower"),
    ("plant alone, CVT whole run (RTF)", ["plant_rtf.py"],
     r"cvt: .*whole run\s+[\d.]+ s \(\s*([\d,]+)x\)", "higher"),
    ("plant alone, AT whole run (RTF)", ["plant_rtf.py"],
     r"at: .*whole run\s+[\d.]+ s \(\s*([\d,]+)x\)", "higher"),
    ("TCU step, compiled (median us)", ["tcu_step.py", "--calls", "30000"],
     r"compiled step\s+calls\s+\d+\s+median\s+([\d.]+) us", "lower"),
    ("analyze decode path, 10 min log (s)", ["analyze_throughput.py", "--minutes", "10"],
     r"cvtbench analyze decode path[^\n]*?\s([\d.]+)\s+[\d,]+\n", "lower"),
    ("analyze whole command, 10 min log (s)", ["analyze_throughput.py", "--minutes", "10"],
     r"cvtbench analyze --no-plots \(whole command\)\s+([\d.]+)", "lower"),
]


def run_script(checkout: Path, script: list[str]) -> str:
    env = dict(os.environ, PYTHONPATH=str(checkout))
    proc = subprocess.run([sys.executable, str(checkout / "benchmarks" / script[0]), *script[1:]],
                          cwd=checkout, env=env, capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        raise SystemExit(f"{checkout}: {' '.join(script)} exited {proc.returncode}:\n"
                         f"{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return proc.stdout


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--old", type=Path, required=True, help="the other commit's checkout")
    parser.add_argument("--rounds", type=int, default=3, help="old/new alternations (3)")
    parser.add_argument("--only", metavar="REGEX", help="only the figures whose name matches")
    args = parser.parse_args()
    figures = [f for f in FIGURES if args.only is None or re.search(args.only, f[0])]
    checkouts = {"old": args.old.resolve(), "new": ROOT}
    if not figures:
        parser.error(f"--only {args.only}: no such figure (known: "
                     f"{', '.join(f[0] for f in FIGURES)})")
    scripts = {tuple(f[1]) for f in figures}
    best: dict[tuple[str, str], float] = {}
    for r in range(args.rounds):
        for script in sorted(scripts):
            for label, checkout in checkouts.items():
                out = run_script(checkout, list(script))
                for name, s, pattern, better in figures:
                    if tuple(s) != script:
                        continue
                    m = re.search(pattern, out)
                    if m is None:
                        raise SystemExit(f"{label}: no figure {name!r} in the output of "
                                         f"{' '.join(script)}:\n{out}")
                    value = float(m.group(1).replace(",", ""))
                    key = (name, label)
                    pick = max if better == "higher" else min
                    best[key] = pick(best.get(key, value), value)
            print(f"round {r + 1}/{args.rounds}: {' '.join(script)} done", file=sys.stderr)
    print(f"{'figure':<40} {'old':>10} {'new':>10} {'new/old':>8}  better")
    for name, _, _, better in figures:
        old, new = best[(name, "old")], best[(name, "new")]
        print(f"{name:<40} {old:>10.2f} {new:>10.2f} {new / old:>8.3f}  {better}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
