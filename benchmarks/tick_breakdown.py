"""Where a SIL tick's time goes: the loop on Manhattan under cProfile, each function's
own time (``tottime``) put in the part of the tick its module belongs to, in us per
10 ms tick, beside the loop's real-time factor without the profiler.

Parts (by the file a function is defined in):

- ``plant``: ``plant_emulator/`` (the driver, the physics kernels' Python callers,
  the plant node's frames and inputs);
- ``TCU step + node``: ``ecu/`` (the compiled step's call, inputs, frames, DTC
  monitors, UDS/XCP questions);
- ``DBC pack/receive``: ``dbc/`` (packing, E2E, the receivers' checks);
- ``python-can bus``: ``can/`` (the virtual bus, ``can.Message``) with the standard
  library's ``queue``, ``copy`` (a deepcopy per frame) and ``threading`` it runs on;
- ``logging``: ``tools/logio/recorder`` and ``logs`` (the recorder's log lines);
- ``SIL loop``: ``tools/sim/`` (the loop itself, its frame class, the fault filter,
  the sample rows: a compiled kernel's call per tick);
- ``other``: the rest of the standard library and builtins.

cProfile adds a fixed cost per Python call, so Python-heavy parts look larger
than they are; the compiled kernels (one call each per tick) look as small as
they are.  The split shows what to take out of Python next.  Usage::

    python benchmarks/tick_breakdown.py [--duration 120] [--bus virtual|lockstep|both]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ecu.calibration import load_calibration  # noqa: E402
from plant_emulator.drivers import CycleFollower  # noqa: E402
from plant_emulator.params import load_vehicle_params  # noqa: E402
from tools.sim.scenario import builtin_cycles  # noqa: E402
from tools.sim.sil import SilConfig, run_sil  # noqa: E402

PARTS = (
    ("plant", ("/plant_emulator/",)),
    ("TCU step + node", ("/ecu/",)),
    ("DBC pack/receive", ("/dbc/",)),
    # python-can's virtual bus: its own code and the queue, deepcopy and locks it uses
    # for every frame
    ("python-can bus (+ its queue, deepcopy, locks)", ("/can/", "/copy.py", "/queue.py",
                                                       "/threading.py", "_thread.lock")),
    ("logging (bus log)", ("/tools/logio/recorder", "/tools/logio/logs")),
    ("SIL loop, faults", ("/tools/sim/",)),
)


def part_of(filename: str, function: str) -> str:
    where = f"{filename}:{function}"
    for name, needles in PARTS:
        if any(n in where for n in needles):
            return name
    return "other (stdlib, builtins)"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=120.0, help="simulated s")
    parser.add_argument("--bus", choices=("virtual", "lockstep", "both"), default="both",
                        help="the SIL's lane (default: both, one after the other)")
    args = parser.parse_args()
    for bus in (("virtual", "lockstep") if args.bus == "both" else (args.bus,)):
        breakdown(args.duration, bus)
    return 0


def breakdown(duration_s: float, bus: str) -> None:
    params = load_vehicle_params()
    cal = load_calibration()

    def driver() -> CycleFollower:
        return CycleFollower.from_csv(builtin_cycles()["manhattan_bus"], params)

    log = Path("/tmp") / "cvtbench-tick-breakdown.log"
    config = SilConfig(duration_s=duration_s, bus=bus)
    # the kernels loaded, and the lane's own path (bus, frames, log) run once before
    run_sil(params, driver(), cal, SilConfig(duration_s=10.0, bus=bus), log_path=log)
    t0 = time.process_time()
    run_sil(params, driver(), cal, config, log_path=log)
    plain_s = time.process_time() - t0
    profile = cProfile.Profile()
    profile.enable()
    run_sil(params, driver(), cal, config, log_path=log)
    profile.disable()
    log.unlink(missing_ok=True)
    ticks = round(duration_s / 0.01)
    totals: dict[str, float] = defaultdict(float)
    stats = pstats.Stats(profile)
    for (filename, _, function), row in stats.stats.items():  # type: ignore[attr-defined]
        totals[part_of(filename, function)] += row[2]  # tottime
    profiled_s = sum(totals.values())
    print(f"--bus {bus}: manhattan_bus {duration_s:g} s simulated, {ticks} ticks, writing bus.log and "
          f"the sample rows: {plain_s / ticks * 1e6:.1f} us CPU per tick without the profiler "
          f"({duration_s / plain_s:.0f}x real time), {profiled_s / ticks * 1e6:.1f} us "
          "with it")
    print(f"{'part':44s} {'us/tick':>8s} {'share':>6s}  (cProfile's own time, scaled to "
          "the plain run)")
    scale = plain_s / profiled_s
    for name, seconds in sorted(totals.items(), key=lambda kv: -kv[1]):
        print(f"{name:44s} {seconds / ticks * 1e6 * scale:8.1f} {100 * seconds / profiled_s:5.1f}%")
    print("the compiled kernels: plant_emulator's and ecu's numba calls are inside their "
          "parts (one call per tick each, a few us)\n")


if __name__ == "__main__":
    raise SystemExit(main())
