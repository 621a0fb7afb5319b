"""``cvtbench hil``: plant and TCU as two OS processes on a real bus, in real time.

A third process (``python -m can.logger``) records the bus into
``DIR/bus.log`` (candump -L); ``signals.csv`` and ``summary.json`` are then
decoded from that log, with a timing report per message.  Default bus:
SocketCAN ``vcan0`` where the kernel has it, else a python-can-remote server
on 127.0.0.1 that this command starts and stops itself.

A child that dies is reported and the others are stopped; Ctrl-C or SIGTERM
stops everything (TCU first, then plant, recorder, server), leaving a
complete, closed log and the summary of what was recorded.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cvtbase.bounds import duration
from cvtbase.errors import InputError
from tools.report.outputs import OutputDir, output_path
from tools.rt.bus import add_bus_arguments
from tools.rt.hil import HilSetup, run_hil
from tools.sim.scenario import (
    DEFAULT_CYCLE,
    add_driver_arguments,
    add_vehicle_arguments,
    input_files,
    load_driver,
    load_vehicle,
    probability,
)

HELP = "plant and TCU as two processes on a real bus in real time, recorded"


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser("hil", help=HELP, description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, type=output_path, metavar="DIR", help="output folder")
    add_driver_arguments(parser)
    add_vehicle_arguments(parser)
    parser.add_argument("--duration", type=duration, metavar="S", help="wall seconds to run")
    parser.add_argument("--calibration", metavar="YAML", help="TCU calibration")
    parser.add_argument("--mode", choices=("auto", "sporty", "economy"), default="auto")
    parser.add_argument("--probability", type=probability, metavar="P")
    parser.add_argument(
        "--rt-priority", type=int, default=10, metavar="N",
        help="SCHED_FIFO priority for every child process (default 10; 0 = normal "
        "scheduling). Needs root or CAP_SYS_NICE; without it a warning and normal scheduling.",
    )
    add_bus_arguments(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    OutputDir(args.out, input_files(args)).check_inputs()
    params = load_vehicle(args)  # validate inputs before starting anything
    driver, _ = load_driver(args, params)
    duration_s = args.duration if args.duration is not None else driver.duration_s
    from tools.sim.scenario import load_tcu_calibration

    load_tcu_calibration(params, args.calibration)
    if (args.interface is None) != (args.channel is None):
        raise InputError("give both --interface and --channel, or neither")
    if args.interface is not None:  # a bus that cannot be opened: one line, nothing started
        from tools.rt.bus import open_bus

        open_bus(args).shutdown()
    scenario = ["--pedal", args.pedal] if args.pedal else ["--cycle", args.cycle or DEFAULT_CYCLE]
    if args.vehicle:
        scenario += ["--vehicle", args.vehicle]
    outcome = run_hil(HilSetup(
        out=Path(args.out), duration_s=duration_s, scenario=scenario, mode=args.mode,
        probability=args.probability, calibration=args.calibration, vehicle=args.vehicle,
        rt_priority=args.rt_priority, interface=args.interface, channel=args.channel,
    ))
    if outcome.problem:
        print(f"hil: {outcome.problem}; stopped the others. Log and summary in {args.out}",
              file=sys.stderr)
        return 1
    if outcome.interrupted:
        return 130
    print(f"hil: done, log and summary in {args.out}")
    return 0
