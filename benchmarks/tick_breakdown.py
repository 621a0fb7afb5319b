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
from typing import Any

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
        if bus == "lockstep":
            compiled_split(args.duration)
            secoc_split(args.duration)
    return 0


def secoc_split(duration_s: float, rounds: int = 3) -> None:
    """The lock-step lane with SecOC (no profiler; the best of ``rounds``): the whole
    tick, and of it the authenticators signed and verified after each call
    (``LockstepTicks._sign``: the ``cryptography`` package's AES-CMAC and ``SecOc``'s
    Python), the rest being the compiled call and its glue."""
    from tools.sim import lockstep_kernel

    plain_sign = lockstep_kernel.LockstepTicks._sign
    spent = [0.0]

    def timed_sign(self: Any, n: int) -> bool:
        start = time.perf_counter()
        ok = plain_sign(self, n)
        spent[0] += time.perf_counter() - start
        return ok

    params = load_vehicle_params()
    best: tuple[float, float] | None = None
    lockstep_kernel.LockstepTicks._sign = timed_sign  # type: ignore[method-assign]
    try:
        for _ in range(rounds):
            spent[0] = 0.0
            driver = CycleFollower.from_csv(builtin_cycles()["manhattan_bus"], params)
            start = time.perf_counter()
            result = run_sil(params, driver, load_calibration(),
                             SilConfig(duration_s=duration_s, bus="lockstep",
                                       secoc_key=bytes(range(16))))
            wall = time.perf_counter() - start
            if best is None or wall < best[0]:
                best = (wall, spent[0])
    finally:
        lockstep_kernel.LockstepTicks._sign = plain_sign  # type: ignore[method-assign]
    assert best is not None
    ticks = len(result.columns["time_s"])
    wall, signing = best
    print(f"--bus lockstep with SecOC: manhattan_bus {duration_s:g} s simulated, {ticks} ticks "
          f"({result.compiled_ticks} compiled), the best of {rounds}, "
          f"{duration_s / wall:.0f}x real time")
    print(f"{'part':62s} {'us/tick':>8s}")
    print(f"{'the authenticators signed and verified after each call':62s} "
          f"{signing / ticks * 1e6:8.2f}")
    print(f"{'the rest (the compiled call, its glue, the loop)':62s} "
          f"{(wall - signing) / ticks * 1e6:8.2f}")
    print(f"{'the tick':62s} {wall / ticks * 1e6:8.2f}\n")


def compiled_split(duration_s: float, rounds: int = 3) -> None:
    """The lock-step lane's tick, most of it one compiled call (tools/sim/lockstep_kernel),
    which cProfile sees as one: split by running the loop with the bus log and the sample
    rows each switched off (CPU time, best of ``rounds``), by timing the plant's 10 steps
    and the TCU's step in compiled loops of their own on a run's state, and by timing
    the DTC monitor periods' ends (Python, after each call)."""
    import numba  # only here: the harness loops

    from ecu import node as ecu_node
    from ecu.node import step_pack
    from plant_emulator.drivers import D_N_FULL, drive_advance

    params = load_vehicle_params()
    cal = load_calibration()
    ticks = round(duration_s / 0.01)
    log = Path("/tmp") / "cvtbench-tick-split.log"

    def driver() -> CycleFollower:
        return CycleFollower.from_csv(builtin_cycles()["manhattan_bus"], params)

    monitor_s = [0.0]
    plain_monitor = ecu_node.EcuNode.monitor_period

    def timed_monitor(self: Any, *args: Any) -> None:
        t0 = time.process_time()
        plain_monitor(self, *args)
        monitor_s[0] += time.process_time() - t0

    def loop(with_log: bool, with_rows: bool) -> float:
        best = float("inf")
        for _ in range(rounds):
            config = SilConfig(duration_s=duration_s, bus="lockstep", record_signals=with_rows)
            t0 = time.process_time()
            result = run_sil(params, driver(), cal, config, log_path=log if with_log else None)
            best = min(best, time.process_time() - t0)
            assert result.compiled_ticks >= ticks - 30, result.compiled_ticks
        return best / ticks * 1e6

    run_sil(params, driver(), cal, SilConfig(duration_s=10.0, bus="lockstep"), log_path=log)
    full = loop(True, True)
    no_log = loop(False, True)
    bare = loop(False, False)
    ecu_node.EcuNode.monitor_period = timed_monitor  # type: ignore[method-assign,assignment]
    try:
        loop(False, False)
    finally:
        ecu_node.EcuNode.monitor_period = plain_monitor  # type: ignore[method-assign]
    monitors = monitor_s[0] / rounds / ticks * 1e6
    log.unlink(missing_ok=True)
    # the plant's 10 steps and the TCU's step alone, compiled loops on a run's state
    result = run_sil(params, driver(), cal, SilConfig(duration_s=60.0, bus="lockstep"))
    plant, tcu = result.plant, result.tcu
    assert tcu is not None
    d = driver()
    d.reserve(1000)

    @numba.njit
    def plant_loop(n: int, s: Any, k: Any, kind: int, c: Any, dd: Any, ts: Any, ys: Any,
                   zs: Any, full: Any) -> None:
        for i in range(n):
            dd[D_N_FULL] = 0.0  # (room kept for its full-pedal times)
            drive_advance(s, k, kind, c, dd, ts, ys, zs, full, 60.0 + 0.01 * (i % 100), 10)

    @numba.njit
    def tcu_loop(n: int, mem: Any, calv: Any, tx_i: Any, tx_f: Any, out: Any) -> None:
        for i in range(n):
            step_pack(mem, calv, tx_i, tx_f, out, 6000 + i)

    def per_tick(fn: Any, *args: Any) -> float:
        fn(10, *args)  # compiled
        best = float("inf")
        for _ in range(rounds):
            t0 = time.process_time()
            fn(ticks, *args)
            best = min(best, time.process_time() - t0)
        return best / ticks * 1e6

    state = plant.state.copy()
    plant_us = per_tick(plant_loop, state, plant.data, d.kind, d.consts, d.state.copy(), d.ts,
                        d.ys, d.zs, d.full_times)
    core = tcu.core
    tcu_us = per_tick(tcu_loop, core.mem.copy(), core.calv, tcu._tx_i, tcu._tx_f,
                      tcu._frames.copy())
    rest = bare - plant_us - tcu_us - monitors
    print(f"--bus lockstep, the compiled tick: manhattan_bus {duration_s:g} s simulated, "
          f"{full:.2f} us CPU per tick with the bus log and sample rows ({1e4 / full:.0f}x "
          "real time); split by switching parts off and timing parts alone:")
    print(f"{'part':62s} {'us/tick':>8s}")
    for name, us in (
            ("the plant: driver and 10 physics steps (drive_advance alone)", plant_us),
            ("the TCU step and its 3 frames packed (step_pack alone)", tcu_us),
            ("frames packed and received, supervision, the nodes' glue (rest)", rest),
            ("the DTC monitor periods' ends (Python, after each call)", monitors),
            ("the sample rows (with them - without)", no_log - bare),
            ("the bus log's lines (with it - without)", full - no_log)):
        print(f"{name:62s} {us:8.2f}")
    print(f"{'the tick':62s} {full:8.2f}\n")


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
