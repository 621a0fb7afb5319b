"""``cvtbench plant``: the plant emulator alone, in real time, on any python-can bus."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tools.bus import add_bus_arguments, open_bus
from tools.scenario import (
    add_driver_arguments,
    add_vehicle_arguments,
    load_driver,
    load_vehicle,
    positive_float,
)

HELP = "plant emulator alone in real time on a CAN bus"


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "plant",
        help=HELP,
        description=HELP + ": steps the vehicle model, sends PLANT frames at their DBC cycle "
        "times on a non-drifting schedule, follows TCU_Command while it is fresh (else its own "
        "shift map). Stops at the end of the input, after --duration, or on Ctrl-C/SIGTERM.",
    )
    add_bus_arguments(parser)
    add_driver_arguments(parser)
    add_vehicle_arguments(parser)
    parser.add_argument("--transmission", choices=("cvt", "at"), default="cvt")
    parser.add_argument("--no-tcu", action="store_true", help="ignore TCU_Command frames")
    parser.add_argument("--duration", type=positive_float, metavar="S", help="seconds to run")
    parser.add_argument("--rt-priority", type=int, default=0, metavar="N",
                        help="run on the SCHED_FIFO real-time class at priority N (root)")
    parser.add_argument("--stats-json", metavar="FILE", help="write timing and frame counts at exit")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from dbc.codec import default_codec
    from plant_emulator.node import PlantNode
    from plant_emulator.plant import Plant
    from tools.realtime import NodeLoop, loop_stats
    from tools.sil import holds_over_ticks

    params = load_vehicle(args)
    driver, _ = load_driver(args, params)
    duration_s = args.duration if args.duration is not None else driver.duration_s
    plant = Plant(params, args.transmission)
    plant.reset()
    node = PlantNode(plant, default_codec(), use_tcu=not args.no_tcu)
    dt_s = params.sim.dt_s
    substeps = max(1, round(0.010 / dt_s))

    held = holds_over_ticks(driver)  # a cycle follower decides every 10 ms

    def on_tick(now_s: float, cycle: int) -> list:  # type: ignore[type-arg]
        frames = node.frames_due(cycle * 10, now_s)
        node.apply_inputs(now_s)
        if held:  # one compiled call for the tick's 1 ms steps
            plant.pedal_pct, plant.brake_pct = driver.command(plant.time_s,
                                                              plant.vehicle_speed_kmh)
            plant.advance(substeps, dt_s)
            return frames
        for _ in range(substeps):
            pedal, brake = driver.command(plant.time_s, plant.vehicle_speed_kmh)
            plant.pedal_pct = pedal
            plant.brake_pct = brake
            plant.advance(1, dt_s)
        return frames

    from tools.realtime import set_realtime_priority

    problem = set_realtime_priority(args.rt_priority)
    if problem:
        print(f"plant: warning: {problem}", file=sys.stderr)
    plant.advance(0, dt_s)  # load (or compile) the plant kernel before the clock starts
    bus = open_bus(args)
    print(f"plant: running on {args.interface} {args.channel}", flush=True)
    loop = NodeLoop(bus, 0.010, on_tick, node.on_frame)
    interrupted = False
    try:
        loop.run(duration_s)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bus.shutdown()
        rk = loop.ratekeeper
        stats = loop_stats(loop, "plant", interrupted)
        stats["rx"] = node.rx.counts.as_dict()
        stats["simulated_s"] = plant.time_s
        if args.stats_json:
            Path(args.stats_json).write_text(json.dumps(stats, indent=2) + "\n")
        print(
            f"plant: {plant.time_s:.1f} s, {loop.frames_sent} frames sent, "
            f"{rk.overruns} overruns, {rk.deadline_misses} deadline misses"
            + (" (interrupted)" if interrupted else ""),
            file=sys.stderr,
        )
    return 0
