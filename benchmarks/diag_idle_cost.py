"""What the TCU's diagnostics cost the SIL while no tester talks: the same tree with
and without them, alternating, and the parts timed alone.

Two arms, each a child process running ``run_sil`` on manhattan_bus for
``--duration`` simulated seconds (no log, no samples: the loop alone), alternating
``--rounds`` times (off-on, on-off, ...):

- ``on``: the product as it is: the UDS server and the XCP slave idle (each tick
  asks them whether they have work), the DTC monitors every 100 ms (counts,
  debounce, status bits, the snapshot's values);
- ``off``: the same code with the DTC monitors taken out (``EcuNode._monitors`` /
  ``DtcMemory.update`` / ``maybe_save`` as no-ops) and the UDS server's ``idle``
  a constant: what the loop would cost without diagnostics (the XCP slave's two
  questions per tick, an empty list and a flag, stay; they are timed below).

Prints each run's real-time factor (simulated s / CPU s of the child over
``run_sil``: on a shared machine CPU time moves less with the others' load than
wall time), the median of each arm and on / off.  Then the parts alone, in this
process: the node's whole tick, the monitors' period (``_monitors`` + ``update`` +
``maybe_save``, once per 10 ticks) and the servers' questions, in us per tick.
Usage::

    python benchmarks/diag_idle_cost.py [--duration 300] [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CHILD = r'''
import sys, time
sys.path.insert(0, {root!r})
from ecu import dtc as dtcm, node as nodem, uds
if {off!r}:
    nodem.EcuNode._monitors = lambda self, now_s, conflict: None
    dtcm.DtcMemory.update = lambda self, monitors: None
    dtcm.DtcMemory.maybe_save = lambda self, now_s: None
    uds.UdsServer.idle = True
from ecu.calibration import load_calibration
from plant_emulator.params import load_vehicle_params
from tools.sim.scenario import builtin_cycles
from plant_emulator.drivers import CycleFollower
from tools.sim.sil import SilConfig, run_sil
import dataclasses
params = load_vehicle_params()
cal = load_calibration()
def driver():
    return CycleFollower.from_csv(builtin_cycles()["manhattan_bus"], params)
config = SilConfig(duration_s={duration}, record_signals=False)
run_sil(params, driver(), cal, dataclasses.replace(config, duration_s=1.0))
c0 = time.process_time(); w0 = time.perf_counter()
run_sil(params, driver(), cal, config)
print(f"{{{duration} / (time.process_time() - c0):.2f}} {{{duration} / (time.perf_counter() - w0):.2f}}")
'''


def run_arm(off: bool, duration_s: float) -> tuple[float, float]:
    code = CHILD.format(root=str(ROOT), off=off, duration=duration_s)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout.split()
    return float(out[0]), float(out[1])


def parts(ticks: int = 20000) -> dict[str, float]:
    """us per tick of the node's tick, of the monitors (per 10 ticks, divided) and of
    the servers' questions, in this process."""
    from dbc.codec import default_codec
    from ecu import dtc as dtcm
    from ecu.calibration import load_calibration
    from ecu.node import EcuNode

    node = EcuNode(default_codec(), load_calibration())
    now = 0.0
    for _ in range(200):
        node.tick(now)
        now += 0.01
    t0 = time.perf_counter()
    for _ in range(ticks):
        node.tick(now)
        now += 0.01
    tick_us = (time.perf_counter() - t0) / ticks * 1e6
    n = ticks // dtcm.MONITOR_TICKS
    t0 = time.perf_counter()
    for _ in range(n):
        node.dtc.update(node._monitors(now, False))
        node.dtc.maybe_save(now)
    monitors_us = (time.perf_counter() - t0) / n * 1e6
    x, u = node.xcp, node.uds
    t0 = time.perf_counter()
    for _ in range(ticks):
        if x.pending or x.daq_running or not u.idle or not u.idle:
            pass
    questions_us = (time.perf_counter() - t0) / ticks * 1e6
    return {"tick": tick_us, "monitors_per_period": monitors_us,
            "monitors_per_tick": monitors_us / dtcm.MONITOR_TICKS,
            "questions_per_tick": questions_us}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=300.0, help="simulated s per run")
    parser.add_argument("--rounds", type=int, default=5, help="runs of each arm, alternating")
    args = parser.parse_args()
    print(f"load average at start: {' '.join(f'{v:.2f}' for v in __import__('os').getloadavg())}")
    got: dict[str, list[tuple[float, float]]] = {"off": [], "on": []}
    for r in range(args.rounds):
        # ABBA: off, on, then on, off, ... so neither arm is always the one run first
        for arm in (("off", "on") if r % 2 == 0 else ("on", "off")):
            cpu, wall = run_arm(arm == "off", args.duration)
            got[arm].append((cpu, wall))
            print(f"  round {r + 1}: {arm:3s} {cpu:7.1f}x CPU {wall:7.1f}x wall", flush=True)
    med = {arm: statistics.median(c for c, _ in runs) for arm, runs in got.items()}
    best = {arm: max(c for c, _ in runs) for arm, runs in got.items()}
    print(f"CPU-time RTF median: on {med['on']:.1f}x, off {med['off']:.1f}x, on / off "
          f"{med['on'] / med['off']:.3f}; best: on {best['on']:.1f}x, off {best['off']:.1f}x, "
          f"on / off {best['on'] / best['off']:.3f}")
    p = parts()
    sil_tick_us = 10_000 / med["on"]  # us of CPU per 10 ms tick of the loop
    share = (p["monitors_per_tick"] + p["questions_per_tick"]) / sil_tick_us
    print(f"parts: node tick {p['tick']:.2f} us; DTC monitors {p['monitors_per_period']:.2f} us "
          f"per 100 ms period = {p['monitors_per_tick']:.2f} us per tick; the servers' "
          f"questions {p['questions_per_tick']:.3f} us per tick; the SIL loop "
          f"{sil_tick_us:.1f} us per tick: diagnostics idle {100 * share:.1f} % of it")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
