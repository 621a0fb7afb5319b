"""HIL timing: ``cvtbench hil`` for 60 s on the remote bus, idle and with the other core busy.

Runs ``cvtbench hil --out DIR --duration S`` twice (it starts its own
python-can-remote server on 127.0.0.1 where there is no vcan0): once on an
idle machine, once with a CPU-burning process pinned to the last core
(started and stopped here, and ending by itself after S + 60 s at the
latest).  From each recorded DIR/bus.log prints, per DBC message, the count,
the median period and the p99 period error (|interval - GenMsgCycleTime|,
:func:`tools.analysis.timing.message_timing`), and from DIR/summary.json the TCU's
overruns and deadline misses, and what the host did meanwhile (its pauses of a CPU and
the CPU time it stole, ``host_*``).  Usage::

    /tmp/venv/bin/python benchmarks/hil_timing.py [--duration 60] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import can
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dbc.codec import default_codec  # noqa: E402
from tools.analysis.timing import message_timing  # noqa: E402

BURN = "import time\nend = time.monotonic() + {limit}\nwhile time.monotonic() < end:\n    pass\n"


def start_burner(limit_s: float) -> subprocess.Popen[bytes]:
    """A busy loop pinned to the last core, bounded to ``limit_s``."""
    cores = sorted(os.sched_getaffinity(0))
    burner = subprocess.Popen([sys.executable, "-c", BURN.format(limit=limit_s)])
    if len(cores) > 1:
        os.sched_setaffinity(burner.pid, {cores[-1]})
    return burner


def run_hil(out: Path, duration_s: float) -> dict[str, object]:
    command = [sys.executable, "-m", "tools.cli", "hil", "--out", str(out),
               "--duration", str(duration_s)]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True,
                          timeout=duration_s + 120)
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() \
        else {}
    if done.returncode != 0:
        print(f"  cvtbench hil exit code {done.returncode}: {done.stderr.strip()[-500:]}")
    return summary


def report(label: str, out: Path, summary: dict[str, object]) -> None:
    print(f"{label}: tcu_overruns {summary.get('tcu_overruns')}, "
          f"tcu_deadline_misses {summary.get('tcu_deadline_misses')}, "
          f"plant_overruns {summary.get('plant_overruns')}, problem {summary.get('hil_problem')}")
    # what the host did meanwhile (tools/rt/hostwatch.py: a watcher per CPU above the nodes)
    print(f"  host: {summary.get('host_pauses')} pauses of a CPU for 20 ms or more (the "
          f"longest {summary.get('host_pause_max_ms')} ms; "
          f"{summary.get('host_pauses_without_steal')} more not the host's), "
          f"{summary.get('host_steal_ms')} ms "
          f"of CPU time stolen ({summary.get('host_watch')})")
    log = out / "bus.log"
    if not log.exists():
        print("  no bus.log")
        return
    times, ids = [], []
    with can.LogReader(str(log)) as reader:
        for msg in reader:
            times.append(msg.timestamp)
            ids.append(msg.arbitration_id)
    timing = message_timing(np.array(times), np.array(ids), default_codec())
    print(f"  {'message':<18} {'count':>6} {'cycle ms':>9} {'median ms':>10} {'p99 err ms':>11} "
          f"{'max gap ms':>11}")
    def fmt(value: object) -> str:
        return "-" if value is None else f"{value:.3f}"

    for name, entry in timing.items():
        print(f"  {name:<18} {entry['count']:>6} {str(entry['cycle_time_ms']):>9} "
              f"{fmt(entry['median_period_ms']):>10} {fmt(entry['p99_jitter_ms']):>11} "
              f"{fmt(entry['max_gap_ms']):>11}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--duration", type=float, default=60.0, help="wall s per run (60)")
    parser.add_argument("--keep", type=Path, help="keep the run folders here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = args.keep or Path(tmp)
        idle = base / "idle"
        summary = run_hil(idle, args.duration)
        report("idle", idle, summary)
        busy = base / "busy"
        burner = start_burner(args.duration + 60.0)
        try:
            summary = run_hil(busy, args.duration)
        finally:
            burner.terminate()
            burner.wait(timeout=10)
        report("other core busy", busy, summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
