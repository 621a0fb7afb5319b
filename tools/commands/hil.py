"""``cvtbench hil``: plant and TCU as two OS processes on a real bus, in real time.

A third process records the bus into ``DIR/bus.log`` (candump -L; or
``bus.asc`` / ``bus.blf`` / ``bus.mf4`` with ``--log-format``, python-can's
writers); ``signals.csv`` and ``summary.json`` are then decoded from that
log, with a timing report per message, and with matplotlib the plots ``sim``
draws (``overview.png``, ``tracking.png``, ``engine_map.png``; ``--no-plots``:
none) from those decoded signals.  Default bus: SocketCAN ``vcan0``
where the kernel has it, else a python-can-remote server on 127.0.0.1 that
this command starts and stops itself.  Any other bus: python-can's flags
(``-i remote -c ws://127.0.0.1:PORT/``, ``-i socketcan -c can0 -b 500000``,
``--bus-kwargs``, ``--can-config FILE``), given to every process; not
``-i virtual``, which joins only the buses of one process.  An empty
recording (no frame reached the recorder) is a failure: exit 1.

A child that dies is reported and the others are stopped; Ctrl-C or SIGTERM
stops everything (TCU first, then plant, recorder, server), leaving a
complete, closed log and the summary of what was recorded.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from cvtbase.bounds import duration, number_in
from cvtbase.errors import InputError
from tools.logio.formats import LOG_FORMATS, check_log_format
from tools.report.outputs import OutputDir, output_path, result_line
from tools.rt.bus import (
    BUS_DESTS,
    add_bus_arguments,
    bus_argv,
    open_bus_kwargs,
    resolved_bus_config,
)
from tools.rt.procs import START_TIMEOUT_S
from tools.sim.scenario import (
    DEFAULT_CYCLE,
    add_driver_arguments,
    add_fault_arguments,
    add_secoc_argument,
    add_vehicle_arguments,
    check_faults,
    input_files,
    load_driver,
    load_secoc,
    load_tcu_calibration,
    load_vehicle,
    probability,
)

HELP = "plant and TCU as two processes on a real bus in real time, recorded"
start_timeout = number_in(0.1, 3600.0, "seconds 0.1..3600")


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser("hil", help=HELP, description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, type=output_path, metavar="DIR", help="output folder")
    add_driver_arguments(parser)
    add_vehicle_arguments(parser)
    parser.add_argument("--duration", type=duration, metavar="S", help="wall seconds to run, from the plant's first frame on the bus")
    parser.add_argument("--calibration", metavar="YAML", help="TCU calibration")
    parser.add_argument("--mode", choices=("auto", "sporty", "economy"), default="auto")
    parser.add_argument("--probability", type=probability, metavar="P")
    parser.add_argument(
        "--rt-priority", type=int, default=10, metavar="N",
        help="SCHED_FIFO priority for every child process, hil itself one above while "
        "they run (default 10; 0 = normal scheduling). Needs root or CAP_SYS_NICE; "
        "without it a warning and normal scheduling. Each child is raised once it has "
        "started (on a one-CPU machine all of them after the last).",
    )
    parser.add_argument(
        "--log-format", choices=LOG_FORMATS, default="log",
        help="recording format: log (candump -L, default), asc, blf or mf4 (needs asammdf: "
        "pip install 'cvtbench[mf4]'); written as DIR/bus.FORMAT",
    )
    add_fault_arguments(parser, "into the plant's frames, applied by the plant process as it "
                        "sends them (times from the run's start: the plant's first frame)")
    add_secoc_argument(parser)
    parser.add_argument("--dtc-file", metavar="JSON",
                        help="the TCU's DTC memory, kept across runs (default: DIR/dtc.json, "
                             "new each run)")
    add_bus_arguments(parser)
    parser.add_argument(
        "--start-timeout", type=start_timeout, default=START_TIMEOUT_S, metavar="S",
        help=f"seconds each process has to be ready, and the plant's first frame to be "
        f"recorded (default {START_TIMEOUT_S:g}; more for a first run, which compiles the "
        "kernels, or an emulated machine)")
    parser.add_argument("--no-plots", action="store_true", help="do not draw PNG plots")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)


def _child_entries(args: argparse.Namespace) -> dict[str, Any]:
    """What hil's children run when forked from it (tools.rt.procs.start_forked): the CLI's
    own ``main`` (given by tools.cli) and the recorder's."""
    cli_main = getattr(args, "cli_main", None)
    if cli_main is None:
        return {}
    from tools.rt.record import main as record_main  # start-up: when hil runs

    return {"tools.cli": cli_main, "tools.rt.record": record_main}


def run(args: argparse.Namespace) -> int:
    # start-up: what the command runs on is imported when it runs, not for
    # --help or a usage error
    from dbc.codec import default_codec
    from tools.report.progress import terminal_progress
    from tools.rt.hil import HilSetup, run_hil

    start = time.perf_counter()
    OutputDir(args.out, input_files(args)).check_inputs()
    params = load_vehicle(args)  # validate inputs before starting anything
    driver, _ = load_driver(args, params)
    duration_s = args.duration if args.duration is not None else driver.duration_s

    calibration = load_tcu_calibration(params, args.calibration)
    check_log_format(args.log_format)
    check_faults(args.fault)
    if args.secoc_key is not None:  # checked here, before any child starts
        load_secoc(args, default_codec(), real_time=True)
    interface = channel = None
    bus_args: list[str] = []
    if any(getattr(args, key) not in (None, False) for key in BUS_DESTS):
        config = resolved_bus_config(args)
        interface, channel = str(config["interface"]), str(config["channel"])
        if interface == "virtual":
            raise InputError("-i virtual connects only the buses of one process; hil runs the "
                             "plant, the TCU and the recorder as three: leave the bus flags out "
                             "(vcan0 or a bus server of its own), or give -i socketcan -c vcan0 "
                             "or -i remote -c ws://127.0.0.1:PORT/ (cvtbench bus-server)")
        # a bus that cannot be opened: one line, nothing started
        open_bus_kwargs(**dict(config)).shutdown()
        bus_args = bus_argv(args)
    scenario = ["--pedal", args.pedal] if args.pedal else ["--cycle", args.cycle or DEFAULT_CYCLE]
    if args.driver is not None:
        scenario += ["--driver", args.driver]
    for text in args.fault:  # applied by the plant process in real time
        scenario += ["--fault", text]
    if args.fault:
        scenario += ["--seed", str(args.seed)]
    # start-up: tools.sim.choices only when hil runs, not for `cvtbench --help`
    from tools.sim.choices import (
        calibration_yaml,
        driver_record,
        resolve_calibration,
        resolve_drive,
        run_keys,
        vehicle_choice,
    )

    # what the run is, for summary.json's run_* keys and calibration.yaml: the vehicle
    # loaded once here; the plant and the TCU, processes of their own, get the same
    # argument (setup.vehicle) and each load it once (run_hil)
    params, vehicle_record, _ = vehicle_choice(args.vehicle)
    drive = resolve_drive(args.cycle, args.pedal, params, DEFAULT_CYCLE, args.driver)
    _, cal_record, _ = resolve_calibration(args.calibration, params)
    cal_text = calibration_yaml(cal_record["values"])
    command = getattr(args, "command_line", None)
    keys = run_keys(shlex.join(command) if command else "cvtbench hil", drive.record,
                    vehicle_record, cal_record, cal_text, "cvt", True, args.mode,
                    args.probability, list(args.fault), args.seed if args.fault else None,
                    duration_s, params.sim.dt_s,
                    driver_record(drive))

    progress = None if args.quiet else terminal_progress("hil", total=duration_s, unit="s",
                                                         auto_close=False)
    outcome = run_hil(HilSetup(
        out=Path(args.out), duration_s=duration_s, scenario=scenario, mode=args.mode,
        probability=args.probability, calibration=args.calibration, vehicle=args.vehicle,
        rt_priority=args.rt_priority, interface=interface, channel=channel, bus_args=bus_args,
        log_format=args.log_format,
        secoc_key=str(Path(args.secoc_key).resolve()) if args.secoc_key else None,
        dtc_file=str(Path(args.dtc_file).resolve()) if args.dtc_file else None,
        progress=progress, run_keys=keys, calibration_text=cal_text,
        plots=not args.no_plots, engine_map=(params.engine, calibration),
        start_timeout_s=args.start_timeout, faults=list(args.fault),
        entries=_child_entries(args),
    ))
    if outcome.problem:
        print(f"hil: {outcome.problem}; stopped the others. Log and summary in {args.out}",
              file=sys.stderr)
        return 1
    if outcome.interrupted:
        return 130
    names = [p.name for p in sorted(Path(args.out).iterdir()) if p.is_file()
             and not p.name.startswith(".")]
    print(result_line("hil", args.out, names, time.perf_counter() - start,
                      f"{duration_s:.0f} s on the bus"))
    return 0
