"""``cvtbench sim``: the closed loop in simulated time on a python-can virtual bus."""

from __future__ import annotations

import argparse
import time

from cvtbase.bounds import duration, plant_step
from cvtbase.errors import InputError
from tools.logio.formats import LOG_FORMATS
from tools.report.outputs import OutputDir, output_path, result_line
from tools.sim.lanes import BUS_LANES
from tools.sim.scenario import (
    add_driver_arguments,
    add_fault_arguments,
    add_secoc_argument,
    add_vehicle_arguments,
    input_files,
    probability,
)

HELP = "closed loop (plant + TCU) in simulated time on a virtual bus"


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "sim",
        help=HELP,
        description=HELP + ". Writes DIR/bus.log (candump -L; --log-format for .asc, .blf, "
        ".mf4; timestamps are simulated time from 2000-01-01T00:00:00Z), DIR/signals.csv "
        "(time_s from 0), DIR/summary.json and, with matplotlib, PNG plots.",
    )
    parser.add_argument("--out", required=True, type=output_path, metavar="DIR", help="output folder")
    add_driver_arguments(parser)
    add_vehicle_arguments(parser)
    parser.add_argument(
        "--transmission", choices=("cvt", "at"), default="cvt", help="transmission (default: cvt)"
    )
    parser.add_argument(
        "--no-tcu", action="store_true", help="CVT follows its own interpolated shift map"
    )
    parser.add_argument(
        "--mode",
        choices=("auto", "sporty", "economy"),
        default="auto",
        help="force the classifier's output (default: auto)",
    )
    parser.add_argument("--probability", type=probability, metavar="P", help="fix p (0..1)")
    parser.add_argument(
        "--control", choices=("coordinated", "ratio-only"),
        help="coordinated: the TCU asks the engine for the pedal's power and sets the ratio; "
        "ratio-only (the paper's set-up): the engine follows the pedal, the TCU sets the "
        "ratio only (default: the calibration's engine_request.control_mode, shipped: "
        "coordinated)")
    parser.add_argument("--calibration", metavar="YAML", help="TCU calibration (default: shipped)")
    parser.add_argument("--duration", type=duration, metavar="S", help="simulated seconds")
    parser.add_argument("--dt", type=plant_step, metavar="S",
                        help="plant step dividing 10 ms (default 0.001)")
    add_fault_arguments(parser)
    parser.add_argument(
        "--log-format", choices=LOG_FORMATS, default="log",
        help="bus log format: log (candump -L, default), asc, blf or mf4 (needs asammdf: "
        "pip install 'cvtbench[mf4]'); written as DIR/bus.FORMAT, timestamps from "
        "2000-01-01T00:00:00Z (946684800 s)",
    )
    parser.add_argument("--no-log", action="store_true", help="do not write the bus log")
    parser.add_argument("--no-csv", action="store_true", help="do not write signals.csv")
    add_secoc_argument(parser)
    parser.add_argument("--diag-script", metavar="FILE",
                        help="a UDS tester on the bus: TIME HEX lines, requests at simulated "
                             "times; the exchanges in DIR/diag.csv, the frames in the bus log "
                             "(docs/DIAGNOSTICS.md)")
    parser.add_argument(
        "--bus", choices=BUS_LANES, default="virtual",
        help="the lane that carries the frames: virtual (python-can's virtual bus, default) "
        "or lockstep (frames handed from node to node directly, faster): the same bus log, "
        "signals and summary")
    parser.add_argument("--no-plots", action="store_true", help="do not draw PNG plots")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    # start-up: the runner, the fault parser, the kernels and the progress bar only
    # when sim runs, not for --help or a usage error
    from tools.report.progress import close, terminal_progress
    from tools.sim.faults import check_fault_limits, parse_fault
    from tools.sim.simulate import simulate
    from tools.sim.warm import compile_ahead

    if args.no_log and args.log_format != "log":
        raise InputError("--log-format is for the bus log, which --no-log leaves out")
    start = time.perf_counter()
    OutputDir(args.out, input_files(args)).check_inputs()
    # checked here so that an error names the flag (the babble frames in all: once the
    # run knows its length, unless --duration gives it)
    check_fault_limits([parse_fault(text, where="--fault") for text in args.fault], "--fault",
                       args.duration, frames=args.duration is not None)
    compile_ahead(quiet=args.quiet)
    # the bar counts simulated seconds: simulate sizes it once it knows the drive's length
    progress = None if args.quiet else terminal_progress("sim", total=args.duration or 100.0,
                                                         unit="s simulated")
    try:
        result = simulate(
            cycle=args.cycle, pedal=args.pedal, mode=args.mode, probability=args.probability,
            transmission=args.transmission, tcu=not args.no_tcu, vehicle=args.vehicle,
            calibration=args.calibration, faults=args.fault, seed=args.seed,
            duration=args.duration, dt=args.dt, progress=progress,
            command=getattr(args, "command_line", None), log_format=args.log_format,
            secoc_key=args.secoc_key, control=args.control, driver=args.driver,
            diag_script=args.diag_script, bus=args.bus,
        )
    finally:
        close(progress)  # the bar's own line ends before the result line
    names = result.write(args.out, plots=not args.no_plots, log=not args.no_log,
                         csv=not args.no_csv)
    summary = result.summary
    print(result_line("sim", args.out, names, time.perf_counter() - start,
                      f"{summary['duration_s']:.1f} s simulated, {summary['distance_km']:.2f} km, "
                      f"{summary['fuel_g']:.0f} g fuel"))
    if summary.get("cannot_follow_intervals"):
        print(f"sim: the vehicle could not follow the cycle in {summary['cannot_follow_intervals']}"
              f" intervals ({summary['cannot_follow_s']:.0f} s at full pedal), see "
              "cannot_follow.csv")
    return 0
