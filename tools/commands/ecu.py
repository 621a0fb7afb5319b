"""``cvtbench ecu``: the TCU alone, in real time, on any python-can bus."""

from __future__ import annotations

import argparse
import sys

import can

from cvtbase.bounds import duration, number_in
from tools.rt.bus import add_bus_arguments
from tools.rt.realtime import (
    NodeLoop,
    add_node_arguments,
    loop_stats,
    node_exit_code,
    run_node,
)
from tools.sim.scenario import (
    add_secoc_argument,
    load_checked_vehicle,
    load_secoc,
    load_tcu_calibration,
    probability,
)
from tools.version import project_version

HELP = "TCU alone in real time on a CAN bus"
first_timeout = number_in(0.0, 3600.0, "seconds 0..3600")


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "ecu",
        help=HELP,
        description=HELP + ": a non-drifting 10 ms schedule (overruns and deadline misses "
        "counted and sent in TCU_Status), stops on Ctrl-C/SIGTERM or after --duration. SIGUSR1 "
        "ends the run like --duration (--stats-json \"interrupted\": false; Ctrl-C/SIGTERM: true).",
    )
    add_bus_arguments(parser)
    parser.add_argument("--calibration", metavar="YAML", help="calibration (default: shipped)")
    parser.add_argument("--vehicle", metavar="NAME|YAML",
                        help="the vehicle the TCU drives: its ratio limits come from it "
                             "(table1, overdrive or a vehicle YAML; default table1)")
    parser.add_argument("--mode", choices=("auto", "sporty", "economy"), default="auto")
    parser.add_argument("--probability", type=probability, metavar="P", help="fix p (0..1)")
    parser.add_argument(
        "--bench", action="store_true", help="bench mode: obey the TESTER_Bench frame"
    )
    parser.add_argument("--duration", type=duration, metavar="S", help="seconds to run")
    parser.add_argument("--dtc-file", metavar="JSON",
                        help="the DTC memory: read at start (a new operation cycle), written "
                             "atomically while it changes and at the end (default: none kept)")
    parser.add_argument(
        "--first-timeout", type=first_timeout, default=1.0, metavar="S",
        help="a plant message never received is lost (its DTC failing) only after S "
             "seconds from the start (default 1; hil gives its --start-timeout)")
    add_secoc_argument(parser)
    add_node_arguments(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    # start-up: what the command runs on is imported when it runs, not for
    # --help or a usage error
    from dbc.codec import default_codec
    from ecu.dtc import DtcMemory  # start-up: the TCU's step not for --help
    from ecu.node import MODE_CODES, EcuNode  # start-up: the TCU's step not for --help
    from ecu.uds import Identity, vehicle_id  # start-up: the TCU's step not for --help
    from plant_emulator.params import resolve_vehicle  # start-up: not for --help
    from tools.report.outputs import check_output_file  # start-up: not for --help
    from tools.rt.degraded import DegradedOnsets  # start-up: the TCU's step not for --help

    if args.dtc_file is not None:
        check_output_file(args.dtc_file, "--dtc-file", "JSON file")
    vehicle = load_checked_vehicle(args.vehicle)
    calibration = load_tcu_calibration(vehicle, args.calibration)
    dtc_memory = DtcMemory.load(args.dtc_file)
    codec = default_codec()
    node = EcuNode(
        codec,
        calibration,
        bench_mode=args.bench,
        force_mode=MODE_CODES[args.mode],
        probability_raw=-1 if args.probability is None else round(args.probability * 1000),
        secoc=load_secoc(args, codec, real_time=True),
        dtc_memory=dtc_memory,
        first_timeout_s=args.first_timeout,
        identity=Identity(software_version=project_version(),
                          vin=vehicle_id(resolve_vehicle(args.vehicle).name)),
    )
    running: list[NodeLoop] = []
    onsets = DegradedOnsets(node)

    def tick(now_s: float, cycle: int) -> list[can.Message]:
        loop = running[0]
        rk = loop.ratekeeper  # the TCU reports its own loop timing in TCU_Status
        node.overruns = rk.overruns
        node.deadline_misses = rk.deadline_misses
        frames = node.tick(now_s)
        onsets.after_tick(now_s, loop.clock() - loop.origin_s - now_s)
        return frames

    def on_frame(msg: can.Message, now_s: float) -> None:
        onsets.on_frame(msg)
        node.on_frame(msg, now_s)

    def stats(loop: NodeLoop, interrupted: bool) -> dict[str, object]:
        data = loop_stats(loop, "tcu", interrupted)
        data["rx"] = node.rx.counts.as_dict()
        data["state_ticks"] = dict(zip(("INIT", "RUN", "DEGRADED", "LIMP_HOME"),
                                       node.state_ticks, strict=True))
        data["implausible"] = dict(node.plausibility_counts)
        # the diagnostic server: frames on its request IDs, requests, negative responses
        data["diag"] = {"frames": node.diag_frames, "requests": node.uds.requests,
                        "negative": node.uds.negative}
        # what the TCU saw at each RUN -> DEGRADED (tools/rt/degraded.py)
        data["degraded_onsets"] = onsets.as_json()
        return data

    try:
        loop = run_node(args, "ecu", tick, on_frame, args.duration, stats,
                        before_run=running.append)
    finally:
        node.close()
    print(f"ecu: {node.rx.counts.rejected} frames rejected", file=sys.stderr)
    return node_exit_code(loop)

