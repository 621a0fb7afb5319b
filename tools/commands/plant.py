"""``cvtbench plant``: the plant emulator alone, in real time, on any python-can bus."""

from __future__ import annotations

import argparse

from cvtbase.bounds import duration
from cvtbase.timing import CONTROL_PERIOD_MS, CONTROL_PERIOD_S
from tools.rt.bus import add_bus_arguments
from tools.rt.realtime import (
    NodeLoop,
    add_node_arguments,
    loop_stats,
    node_exit_code,
    run_node,
)
from tools.sim.scenario import (
    add_driver_arguments,
    add_fault_arguments,
    add_secoc_argument,
    add_vehicle_arguments,
    check_faults,
    load_driver,
    load_secoc,
    load_vehicle,
)

HELP = "plant emulator alone in real time on a CAN bus"


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "plant",
        help=HELP,
        description=HELP + ": steps the vehicle model, sends PLANT frames at their DBC cycle "
        "times on a non-drifting schedule, follows TCU_Command while it is fresh (else its own "
        "shift map). Stops at the end of the input, after --duration, or on Ctrl-C/SIGTERM. SIGUSR1 "
        "ends the run like --duration (--stats-json \"interrupted\": false; Ctrl-C/SIGTERM: true).",
    )
    add_bus_arguments(parser)
    add_driver_arguments(parser)
    add_vehicle_arguments(parser)
    parser.add_argument("--transmission", choices=("cvt", "at"), default="cvt")
    parser.add_argument("--no-tcu", action="store_true", help="ignore TCU_Command frames")
    parser.add_argument("--duration", type=duration, metavar="S", help="seconds to run")
    add_fault_arguments(parser, "into the plant's frames as it sends them (times from its "
                        "start)")
    add_secoc_argument(parser)
    add_node_arguments(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    # start-up: what the command runs on (the plant's node, the SIL's helpers) is
    # imported when it runs, not for --help or a usage error
    from dbc.codec import default_codec
    from plant_emulator.node import PlantNode
    from plant_emulator.plant import Plant
    from tools.sim.faults import parse_faults
    from tools.sim.sil import holds_over_ticks

    check_faults(args.fault)
    injector = parse_faults(args.fault, seed=args.seed, where="--fault")
    if injector is not None:
        injector.prepare()  # its kernels now, not in the first real-time tick

    params = load_vehicle(args)
    driver, _ = load_driver(args, params)
    codec = default_codec()
    secoc = load_secoc(args, codec, real_time=True)
    duration_s = args.duration if args.duration is not None else driver.duration_s
    plant = Plant(params, args.transmission)
    plant.reset()
    node = PlantNode(plant, codec, use_tcu=not args.no_tcu, secoc=secoc)
    dt_s = params.sim.dt_s
    substeps = max(1, round(CONTROL_PERIOD_S / dt_s))

    held = holds_over_ticks(driver)  # a cycle follower decides every 10 ms
    # spoof faults of TCU messages follow the TCU's frames: those received in a cycle
    # are forged at the next tick (the plant sends from its tick only)
    spoofs_tcu = injector is not None and any(f.kind == "spoof" for f in injector.faults)
    tcu_frames: list = []  # type: ignore[type-arg]

    def on_frame(msg, now_s: float) -> None:  # type: ignore[no-untyped-def]
        node.on_frame(msg, now_s)
        if spoofs_tcu:
            tcu_frames.append(msg)

    def on_tick(now_s: float, cycle: int) -> list:  # type: ignore[type-arg]
        frames = node.frames_due(cycle * CONTROL_PERIOD_MS, now_s)
        if injector is not None:
            frames = injector.process(frames, now_s)
            if spoofs_tcu:
                frames = frames + injector.inject(tcu_frames, now_s)
                tcu_frames.clear()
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

    def stats(loop: NodeLoop, interrupted: bool) -> dict[str, object]:
        data = loop_stats(loop, "plant", interrupted)
        data["rx"] = node.rx.counts.as_dict()
        data["simulated_s"] = plant.time_s
        if injector is not None:
            data["faults"] = {kind: n for kind, n in injector.counts.items() if n}
        return data

    plant.advance(0, dt_s)  # load (or compile) the plant kernel before the clock starts
    return node_exit_code(run_node(args, "plant", on_tick, on_frame, duration_s, stats))
