"""What the idle XCP slave costs the SIL: the lock-step loop on this tree against the
same loop on another revision's tree (default ``main``), alternating.

The other revision is exported with ``git archive`` into a temporary directory; each
SIL run is a child process (``run_sil`` on manhattan_bus, ``--duration`` s, writing
bus.log) in one tree or the other, alternating other, this, other, this, ...
(``--rounds``) so drift in the machine's speed hits both alike; each tree's compiled
kernels are loaded (numba's cache) by a first short run that is not timed.  Prints the
real-time factor (simulated s / wall s of ``run_sil`` alone, and simulated s / CPU s
of the process over the same call: on a shared machine the CPU time moves far less
with the others' load) of every run, the best and median of each tree and this /
other.  Also checks that both trees wrote the same
bus.log (no XCP frame when no master talks).  Then the TCU node alone, both trees
alternating: CPU us per tick for receiving the two plant frames and ticking (the
node's own path, where the idle slave costs what it costs).  Usage::

    python benchmarks/xcp_cost.py [--rev main] [--duration S] [--rounds N]
"""

from __future__ import annotations

import argparse
import filecmp
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import sys, time
from pathlib import Path
from ecu.calibration import load_calibration
from plant_emulator.drivers import CycleFollower
from plant_emulator.params import load_vehicle_params
from tools.sim.scenario import resolve_csv
from tools.sim.sil import SilConfig, run_sil
duration, log = float(sys.argv[1]), sys.argv[2]
params, calibration = load_vehicle_params(), load_calibration()
driver = CycleFollower.from_csv(resolve_csv("manhattan_bus"), params)
t0, c0 = time.perf_counter(), time.process_time()
run_sil(params, driver, calibration, SilConfig(duration_s=duration),
        log_path=Path(log) if log else None)
print(duration / (time.perf_counter() - t0), duration / (time.process_time() - c0))
"""

#: the TCU node alone: its receive path for the two plant frames and its tick, per
#: tick (CPU time), the frames packed beforehand with moving alive counters
NODE = """
import sys, time
from dbc.codec import default_codec
from ecu.calibration import load_calibration
from ecu.node import EcuNode
n = int(sys.argv[1])
codec = default_codec()
node = EcuNode(codec, load_calibration())
specs = [codec.message(name) for name in ("PLANT_Driver", "PLANT_Powertrain")]
frames = [[(s.frame_id, codec.pack_raw(s, [0] * len(s.signals), k)) for s in specs]
          for k in range(16)]
# the node's receive path as the SIL calls it (before the slave: the receiver's own)
receive = node.receive if hasattr(node, "receive") else node.rx.receive
best = float("inf")
for _ in range(5):
    c0 = time.process_time()
    for k in range(n):
        now = k * 0.01
        for frame_id, data in frames[k % 16]:
            receive(frame_id, data, now)
        node.tick(now)
    best = min(best, (time.process_time() - c0) / n * 1e6)
print(best)
"""


def export(rev: str, into: Path) -> Path:
    """``rev``'s tree, from ``git archive``, under ``into``."""
    archive = into / "tree.tar"
    with archive.open("wb") as out:
        subprocess.run(["git", "-C", str(ROOT), "archive", rev], stdout=out, check=True)
    tree = into / "tree"
    tree.mkdir()
    with tarfile.open(archive) as tar:
        tar.extractall(tree, filter="data")
    return tree


def sil(tree: Path, duration_s: float, log: Path | None) -> tuple[float, float]:
    """Real-time factors of one run: against wall time and against the process's CPU
    time (less moved by other work on a shared machine)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run([sys.executable, "-c", CHILD, str(duration_s), str(log or "")],
                          cwd=tree, env=env, capture_output=True, text=True, check=True)
    wall, cpu = done.stdout.split()[-2:]
    return float(wall), float(cpu)


def node_us(tree: Path, ticks: int) -> float:
    """The TCU node's receive + tick, us per tick (best of 5 x ``ticks``)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run([sys.executable, "-c", NODE, str(ticks)], cwd=tree, env=env,
                          capture_output=True, text=True, check=True)
    return float(done.stdout.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rev", default="main", help="the revision to compare against")
    parser.add_argument("--duration", type=float, default=300.0, help="simulated s per run")
    parser.add_argument("--rounds", type=int, default=5, help="runs each way, alternating")
    args = parser.parse_args()
    load = os.getloadavg()
    print(f"load average at start: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
          f"({os.cpu_count()} CPUs)")
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                          capture_output=True, text=True, check=True).stdout.strip()
    other = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.rev],
                           capture_output=True, text=True, check=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        trees = {args.rev: export(args.rev, Path(tmp)), "this": ROOT}
        for tree in trees.values():  # load or compile the kernels, untimed
            sil(tree, 1.0, None)
        rtf: dict[str, list[float]] = {name: [] for name in trees}
        cpu: dict[str, list[float]] = {name: [] for name in trees}
        for k in range(args.rounds):
            for name, tree in trees.items():
                wall_x, cpu_x = sil(tree, args.duration, Path(tmp) / f"bus_{name}.log")
                rtf[name].append(wall_x)
                cpu[name].append(cpu_x)
                print(f"  round {k + 1}: {name:6s} {wall_x:6.1f}x wall, {cpu_x:6.1f}x CPU",
                      flush=True)
        node: dict[str, list[float]] = {name: [] for name in trees}
        for _ in range(args.rounds):
            for name, tree in trees.items():
                node[name].append(node_us(tree, 20000))
        same = filecmp.cmp(Path(tmp) / f"bus_{args.rev}.log", Path(tmp) / "bus_this.log",
                           shallow=False)
    print(f"SIL real-time factor, manhattan_bus {args.duration:g} s, writing bus.log, "
          f"{args.rounds} rounds alternating ({args.rev} = {other}, this = {head}):")
    for clock, table in (("wall", rtf), ("CPU", cpu)):
        for name, values in table.items():
            print(f"  {clock:4s} {name:6s} best {max(values):6.1f}x  median "
                  f"{statistics.median(values):6.1f}x  ({', '.join(f'{v:.1f}' for v in values)})")
        print(f"  {clock:4s} this / {args.rev}: best {max(table['this']) / max(table[args.rev]):.3f},"
              f" median {statistics.median(table['this']) / statistics.median(table[args.rev]):.3f}")
    print(f"  bus.log identical: {same}")
    print(f"TCU node alone (2 plant frames received + tick), us per tick, best of 5 x 20,000 "
          f"ticks, CPU time, {args.rounds} rounds alternating:")
    for name, values in node.items():
        print(f"  {name:6s} best {min(values):6.2f} us  median {statistics.median(values):6.2f} us"
              f"  ({', '.join(f'{v:.2f}' for v in values)})")
    print(f"  this - {args.rev}: best {min(node['this']) - min(node[args.rev]):+.2f} us, median "
          f"{statistics.median(node['this']) - statistics.median(node[args.rev]):+.2f} us")
    load = os.getloadavg()
    print(f"load average at end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")


if __name__ == "__main__":
    main()
