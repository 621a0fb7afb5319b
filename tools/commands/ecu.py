"""``cvtbench ecu``: the TCU alone, in real time, on any python-can bus."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tools.bus import add_bus_arguments, open_bus
from tools.scenario import positive_float, probability

HELP = "TCU alone in real time on a CAN bus"


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "ecu",
        help=HELP,
        description=HELP + ": a non-drifting 10 ms schedule (overruns and deadline misses "
        "counted and sent in TCU_Status), stops on Ctrl-C/SIGTERM or after --duration.",
    )
    add_bus_arguments(parser)
    parser.add_argument("--calibration", metavar="YAML", help="calibration (default: shipped)")
    parser.add_argument("--mode", choices=("auto", "sporty", "economy"), default="auto")
    parser.add_argument("--probability", type=probability, metavar="P", help="fix p (0..1)")
    parser.add_argument(
        "--bench", action="store_true", help="bench mode: obey the TESTER_Bench frame"
    )
    parser.add_argument("--duration", type=positive_float, metavar="S", help="seconds to run")
    parser.add_argument("--rt-priority", type=int, default=0, metavar="N",
                        help="run on the SCHED_FIFO real-time class at priority N (root)")
    parser.add_argument("--stats-json", metavar="FILE", help="write timing and frame counts at exit")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from dbc.codec import default_codec
    from ecu.calibration import load_calibration
    from ecu.node import MODE_CODES, EcuNode
    from tools.realtime import NodeLoop, loop_stats

    calibration = load_calibration(args.calibration)
    node = EcuNode(
        default_codec(),
        calibration,
        bench_mode=args.bench,
        force_mode=MODE_CODES[args.mode],
        probability_raw=-1 if args.probability is None else round(args.probability * 1000),
    )
    from tools.realtime import set_realtime_priority

    problem = set_realtime_priority(args.rt_priority)
    if problem:
        print(f"ecu: warning: {problem}", file=sys.stderr)
    bus = open_bus(args)
    print(f"ecu: running on {args.interface} {args.channel}", flush=True)
    loop = NodeLoop(bus, 0.010, lambda now_s, cycle: _tick(node, loop, now_s), node.on_frame)
    interrupted = False
    try:
        loop.run(args.duration)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bus.shutdown()
        rk = loop.ratekeeper
        stats = loop_stats(loop, "tcu", interrupted)
        stats["rx"] = node.rx.counts.as_dict()
        stats["state_ticks"] = dict(zip(("INIT", "RUN", "DEGRADED", "LIMP_HOME"),
                                        node.state_ticks, strict=True))
        if args.stats_json:
            Path(args.stats_json).write_text(json.dumps(stats, indent=2) + "\n")
        print(
            f"ecu: {rk.cycle} cycles, {rk.overruns} overruns, {rk.deadline_misses} deadline "
            f"misses, {node.rx.counts.rejected} frames rejected"
            + (" (interrupted)" if interrupted else ""),
            file=sys.stderr,
        )
    return 0


def _tick(node, loop, now_s: float) -> list:  # type: ignore[no-untyped-def, type-arg]
    node.overruns = loop.ratekeeper.overruns
    node.deadline_misses = loop.ratekeeper.deadline_misses
    return node.tick(now_s)
