"""Start-up of the ``cvtbench`` command: a cold process per call, the median of several.

Times ``python -m tools.cli ARGS`` (what the ``cvtbench`` script runs) from start to
exit for ``--version``, ``--help``, an unknown command and a usage error of each
subcommand (``--no-such-flag``), each ``--repeat`` times in a fresh process
(no numba or Python state carried over; the OS's file cache is warm after the
first), and prints the median and the exit code.  The target: ``--version`` and
every usage error under 0.5 s.  Then the bus nodes' start: ``ecu``, ``plant`` and
``bus-server`` on a virtual bus, from the start of the process to its ready line
(``running`` / ``serving``), the time ``hil`` waits for each child.  With ``--old DIR`` (another checkout) the same
calls of that checkout alternate with this one's.  Usage::

    python benchmarks/startup_time.py [--repeat 7] [--old /tmp/old]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

COMMANDS = ("sim", "compare", "plant", "ecu", "calibrate", "sweep", "study", "hil", "replay",
            "analyze", "bus-server", "tester", "paper")
CALLS: list[list[str]] = [["--version"], ["--help"], ["no-such-command"],
                          *([name, "--no-such-flag"] for name in COMMANDS)]


def once(tree: Path, args: list[str]) -> tuple[float, int]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "tools.cli", *args], cwd=tree, env=env,
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    return time.perf_counter() - start, proc.returncode


#: a node's command line and the word of its ready line
NODE_CALLS: list[tuple[list[str], str]] = [
    (["ecu", "-i", "virtual", "-c", "startup", "--duration", "0.2"], "running"),
    (["plant", "-i", "virtual", "-c", "startup", "--duration", "0.2"], "running"),
    (["bus-server", "--port", "0"], "serving"),
]


def until_ready(tree: Path, args: list[str], word: str) -> tuple[float, int]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "tools.cli", *args], cwd=tree, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    assert proc.stdout is not None
    for line in proc.stdout:
        if word in line:
            break
    elapsed = time.perf_counter() - start
    proc.terminate()
    proc.communicate(timeout=30)
    return elapsed, 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7, help="calls per command line (7)")
    parser.add_argument("--old", type=Path, help="another checkout to alternate with")
    args = parser.parse_args()
    trees = [("new", ROOT)] + ([("old", args.old.resolve())] if args.old else [])
    print(f"{'cvtbench ...':<28} " + " ".join(f"{name + ' median s':>14}" for name, _ in trees)
          + "  exit")
    calls = [(call, None) for call in CALLS] + list(NODE_CALLS)
    for call, word in calls:
        if word is not None and call is NODE_CALLS[0][0]:
            print(f"{'to its ready line':<28}", flush=True)
        times: dict[str, list[float]] = {name: [] for name, _ in trees}
        code = 0
        for _ in range(args.repeat):
            for name, tree in trees:
                t, rc = once(tree, call) if word is None else until_ready(tree, call, word)
                times[name].append(t)
                code = rc if name == "new" else code
        print(f"{' '.join(call):<28} "
              + " ".join(f"{statistics.median(times[name]):>14.3f}" for name, _ in trees)
              + f"  {code}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
