"""``cvtbench sim``: the closed loop in simulated time on a python-can virtual bus."""

from __future__ import annotations

import argparse
from pathlib import Path

from cvtbase.bounds import duration, plant_step
from cvtbase.errors import InputError
from tools.report.outputs import OutputDir, output_path
from tools.report.progress import terminal_progress
from tools.sim.closed_loop import run_closed_loop
from tools.sim.scenario import (
    add_driver_arguments,
    add_vehicle_arguments,
    input_files,
    load_driver,
    load_tcu_calibration,
    load_vehicle,
    probability,
)

HELP = "closed loop (plant + TCU) in simulated time on a virtual bus"


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "sim",
        help=HELP,
        description=HELP + ". Writes DIR/bus.log (candump -L), DIR/signals.csv, "
        "DIR/summary.json and, with matplotlib, PNG plots.",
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
    parser.add_argument("--calibration", metavar="YAML", help="TCU calibration (default: shipped)")
    parser.add_argument("--duration", type=duration, metavar="S", help="simulated seconds")
    parser.add_argument("--dt", type=plant_step, metavar="S",
                        help="plant step dividing 10 ms (default 0.001)")
    parser.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KIND@START-END[:ARG]",
        help="inject a fault between plant and bus (repeatable): silence, drop:P, delay:MS, "
        "crc, counter, range, dlc, babble:HZ",
    )
    parser.add_argument("--seed", type=int, default=1, help="seed of random faults (default 1)")
    parser.add_argument("--no-plots", action="store_true", help="do not draw PNG plots")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ecu.node import MODE_CODES
    from tools.sim.faults import parse_faults
    from tools.sim.sil import SilConfig

    use_tcu = args.transmission == "cvt" and not args.no_tcu
    if args.transmission == "at" and (args.mode != "auto" or args.probability is not None):
        raise InputError("--mode and --probability need the TCU (--transmission cvt)")
    if args.no_tcu and (args.mode != "auto" or args.probability is not None):
        raise InputError("--mode and --probability need the TCU (drop --no-tcu)")
    if args.calibration and not use_tcu:
        raise InputError("--calibration is for the TCU, which this run does not have "
                         "(--transmission at or --no-tcu)")
    OutputDir(args.out, input_files(args)).check_inputs()
    params = load_vehicle(args)
    driver, cycle = load_driver(args, params)
    calibration = load_tcu_calibration(params, args.calibration) if use_tcu else None
    faults = parse_faults(args.fault, seed=args.seed)
    config = SilConfig(
        transmission=args.transmission,
        use_tcu=use_tcu,
        force_mode=MODE_CODES[args.mode],
        probability_raw=-1 if args.probability is None else round(args.probability * 1000),
        duration_s=args.duration,
        dt_s=args.dt,
    )
    progress = None if args.quiet else terminal_progress("sim")
    summary = run_closed_loop(params, driver, cycle, calibration, config, Path(args.out),
                              frame_filter=faults, progress=progress, plots=not args.no_plots)
    wall_s = summary["wall_time_s"]
    print(
        f"sim: {summary['duration_s']:.1f} s simulated in {wall_s:.1f} s, "
        f"{summary['distance_km']:.2f} km, {summary['fuel_g']:.0f} g fuel -> {Path(args.out)}"
    )
    if summary.get("cannot_follow_intervals"):
        print(f"sim: the vehicle could not follow the cycle in {summary['cannot_follow_intervals']}"
              f" intervals ({summary['cannot_follow_s']:.0f} s at full pedal), see "
              "cannot_follow.csv")
    return 0
