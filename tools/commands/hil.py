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
import json
import socket
import sys
import time
from pathlib import Path
from typing import Any

from cvtbase.errors import InputError
from tools.report.outputs import OutputDir, write_json
from tools.rt.bus import add_bus_arguments
from tools.rt.procs import Child, python_module, start, stop, wait_for_output
from tools.rt.realtime import set_realtime_priority
from tools.sim.scenario import (
    DEFAULT_CYCLE,
    add_driver_arguments,
    add_vehicle_arguments,
    load_driver,
    load_vehicle,
    positive_float,
    probability,
)

HELP = "plant and TCU as two processes on a real bus in real time, recorded"
START_TIMEOUT_S = 20.0


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser("hil", help=HELP, description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
    add_driver_arguments(parser)
    add_vehicle_arguments(parser)
    parser.add_argument("--duration", type=positive_float, metavar="S", help="wall seconds to run")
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


def socketcan_available(channel: str = "vcan0") -> bool:
    """True where the kernel has AF_CAN and ``channel`` exists."""
    if not hasattr(socket, "AF_CAN"):
        return False
    try:
        sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError:
        return False
    try:
        sock.bind((channel,))
    except OSError:
        return False
    finally:
        sock.close()
    return True


def _cli(*args: str) -> list[str]:
    return python_module("tools.cli", *args)


def _read_json(path: Path) -> dict[str, Any]:
    try:
        return dict(json.loads(path.read_text()))
    except (OSError, ValueError):
        return {}


def run(args: argparse.Namespace) -> int:
    params = load_vehicle(args)  # validate inputs before starting anything
    driver, _ = load_driver(args, params)
    duration_s = args.duration if args.duration is not None else driver.duration_s
    if args.calibration:
        from ecu.calibration import load_calibration

        load_calibration(args.calibration)
    if (args.interface is None) != (args.channel is None):
        raise InputError("give both --interface and --channel, or neither")
    scenario = ["--pedal", args.pedal] if args.pedal else ["--cycle", args.cycle or DEFAULT_CYCLE]
    if args.vehicle:
        scenario += ["--vehicle", args.vehicle]

    children: list[Child] = []
    warned: list[str] = []

    def launch(name: str, argv: list[str], ready: str) -> str:
        """Start a child, wait for its ready line, then raise its priority.

        The priority comes after start-up on purpose: a child importing its
        modules at real-time priority would starve the running ones.
        """
        child = start(name, argv, work, capture_stdout=True)
        children.append(child)
        line = wait_for_output(child, ready, START_TIMEOUT_S)
        problem_rt = set_realtime_priority(args.rt_priority, child.pid)
        if problem_rt and not warned:
            warned.append(problem_rt)
            print(f"hil: warning: {problem_rt}", file=sys.stderr)
        return line

    problem: str | None = None
    interrupted = False
    interface: str | None = None
    channel: str | None = None
    with OutputDir(args.out) as out:
        work = out.path("")
        try:
            if args.interface:
                interface, channel = args.interface, args.channel
            elif socketcan_available():
                interface, channel = "socketcan", "vcan0"
            else:
                line = launch("bus-server", _cli("bus-server", "--port", "0"), "serving")
                channel = line.split(" on ", 1)[1].split()[0]
                interface = "remote"
            bus = ["--interface", interface, "--channel", channel]
            launch(
                "recorder",
                python_module("can.logger", "-i", interface, "-c", channel,
                              "-f", str(out.path("bus.log"))),
                "Connected",
            )
            tcu_args = ["ecu", *bus, "--stats-json", str(out.path("tcu_stats.json")),
                        "--mode", args.mode]
            if args.probability is not None:
                tcu_args += ["--probability", str(args.probability)]
            if args.calibration:
                tcu_args += ["--calibration", args.calibration]
            launch("tcu", _cli(*tcu_args), "running")
            launch(
                "plant",
                _cli("plant", *bus, *scenario, "--duration", str(duration_s + 30.0),
                     "--stats-json", str(out.path("plant_stats.json"))),
                "running",
            )
            print(f"hil: running {duration_s:.0f} s on {interface} {channel}", file=sys.stderr)
            end = time.monotonic() + duration_s
            while time.monotonic() < end and problem is None:
                time.sleep(0.05)
                for child in children:
                    if not child.alive():
                        code = child.proc.returncode
                        how = f"signal {-code}" if code < 0 else f"exit code {code}"
                        problem = f"{child.name} process died ({how})"
                        tail = child.stderr_tail()
                        if tail:
                            problem += f": {tail}"
                        break
        except KeyboardInterrupt:
            interrupted = True
        except RuntimeError as exc:
            problem = str(exc)
        finally:
            # TCU first (so the log ends with it in RUN), then plant, recorder, server
            order = {"tcu": 0, "plant": 1, "recorder": 2, "bus-server": 3}
            for child in sorted(children, key=lambda c: order.get(c.name, 9)):
                stop(child)
        log_path = out.path("bus.log")
        if log_path.exists() and log_path.stat().st_size > 0:
            summary = _summarise(out, log_path)
        else:
            summary = {}
        summary["hil_interface"] = interface
        summary["hil_channel"] = channel
        summary["hil_duration_s"] = duration_s
        summary["hil_interrupted"] = interrupted
        summary["hil_problem"] = problem
        for name in ("tcu", "plant"):
            stats = _read_json(out.path(f"{name}_stats.json"))
            for key in ("overruns", "deadline_misses", "cycles", "max_lateness_s"):
                if key in stats:
                    summary[f"{name}_{key}"] = stats[key]
        if "tcu_deadline_misses" in summary:
            summary["deadline_misses"] = summary["tcu_deadline_misses"]
        write_json(out.path("summary.json"), summary)
        for child in children:
            child.stderr_path.unlink(missing_ok=True)
    if problem:
        print(f"hil: {problem}; stopped the others. Log and summary in {args.out}",
              file=sys.stderr)
        return 1
    if interrupted:
        return 130
    print(f"hil: done, log and summary in {args.out}")
    return 0


def _summarise(out: OutputDir, log_path: Path) -> dict[str, Any]:
    """signals.csv and summary keys decoded from the recorded log."""
    from tools.commands.analyze import analyze_log, write_columns_csv

    columns, summary = analyze_log(log_path)
    write_columns_csv(out.path("signals.csv"), columns)
    return summary
