"""Hardware-in-the-loop orchestration (``cvtbench hil``): plant and TCU as two OS
processes on a real bus, a third recording it, then the log analysed.

:func:`run_hil` starts (in order) a python-can-remote server when there is no
bus given and no SocketCAN ``vcan0``, the recorder (``python -m can.logger``
into ``bus.log``), the TCU and the plant (each ``python -m tools.cli ...``),
raises each to real-time priority once it is ready, watches them for the
run's duration, and stops them TCU first (so the log ends with it in RUN),
then plant, recorder, server.  A child that dies is reported and the others
are stopped; Ctrl-C or SIGTERM stops everything.  While it runs, SIGINT and
SIGTERM are only noted (:class:`StopSignals`), never raised into the middle
of a step: the run loop and the start-up waits look at them every 50 ms, and
signals during the stop and the summary are counted and otherwise ignored, so
every child is stopped and reaped, the log is closed and ``summary.json``
(``"interrupted": true``) is written whatever arrives when.  Children run in
process groups of their own (:mod:`tools.rt.procs`).  The folder then gets ``signals.csv``
and ``summary.json`` decoded from the log (:mod:`tools.analysis.analyze`)
with the children's loop statistics.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cvtbase.errors import InputError
from tools.report.outputs import OutputDir, write_json
from tools.rt.procs import Child, Interrupted, python_module, start, stop, wait_for_output
from tools.rt.realtime import set_realtime_priority

START_TIMEOUT_S = 20.0
#: the order children are stopped in
STOP_ORDER = {"tcu": 0, "plant": 1, "recorder": 2, "bus-server": 3}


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


@dataclass
class HilSetup:
    """One HIL run: where, how long, and the arguments for the children."""

    out: Path
    duration_s: float
    #: the plant's driver and vehicle arguments (``--cycle NAME``, ``--vehicle YAML``)
    scenario: list[str]
    mode: str = "auto"
    probability: float | None = None
    calibration: str | None = None
    #: the vehicle (name or YAML) the TCU's ratio limits come from, as the plant's
    vehicle: str | None = None
    rt_priority: int = 10
    #: both or neither: None starts on vcan0, else on a bus server of its own
    interface: str | None = None
    channel: str | None = None


@dataclass
class HilOutcome:
    summary: dict[str, Any] = field(default_factory=dict)
    #: why the run stopped early (a child died, did not start), else None
    problem: str | None = None
    interrupted: bool = False


def _cli(*args: str) -> list[str]:
    return python_module("tools.cli", *args)


def _read_json(path: Path) -> dict[str, Any]:
    try:
        return dict(json.loads(path.read_text()))
    except (OSError, ValueError):
        return {}


class StopSignals:
    """While installed (main thread only), SIGINT and SIGTERM are counted, never raised."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.count = 0
        self._old: dict[int, Any] = {}

    def _note(self, signum: int, frame: object) -> None:
        self.count += 1
        if self.count == 1:
            os.write(2, b"hil: stopping (TCU, plant, recorder, server), then the summary\n")

    def requested(self) -> bool:
        return self.count > 0

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._old[sig] = signal.signal(sig, self._note)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


def run_hil(setup: HilSetup) -> HilOutcome:
    """Run, record and summarise; progress and warnings go to stderr.

    Catches no signal itself (see :class:`StopSignals`): SIGINT/SIGTERM end
    the run as "interrupted"; nothing is left running when it returns.
    """
    with StopSignals() as signals:
        outcome = _run_hil(setup, signals)
        outcome.interrupted = outcome.interrupted or signals.requested()
        return outcome


def _run_hil(setup: HilSetup, signals: StopSignals) -> HilOutcome:
    """Run, record and summarise; progress and warnings go to stderr."""
    children: list[Child] = []
    warned: list[str] = []
    outcome = HilOutcome()

    def launch(name: str, argv: list[str], ready: str) -> str:
        """Start a child, wait for its ready line, then raise its priority.

        The priority comes after start-up on purpose: a child importing its
        modules at real-time priority would starve the running ones.
        """
        if signals.requested():
            raise Interrupted
        child = start(name, argv, work, capture_stdout=True)
        children.append(child)
        line = wait_for_output(child, ready, START_TIMEOUT_S, signals.requested)
        problem_rt = set_realtime_priority(setup.rt_priority, child.pid)
        if problem_rt and not warned:
            warned.append(problem_rt)
            print(f"hil: warning: {problem_rt}", file=sys.stderr)
        return line

    interface: str | None = None
    channel: str | None = None
    with OutputDir(setup.out) as out:
        work = out.path("")
        try:
            if setup.interface:
                interface, channel = setup.interface, setup.channel
            elif socketcan_available():
                interface, channel = "socketcan", "vcan0"
            else:
                line = launch("bus-server", _cli("bus-server", "--port", "0"), "serving")
                channel = line.split(" on ", 1)[1].split()[0]
                interface = "remote"
            bus = ["--interface", str(interface), "--channel", str(channel)]
            launch(
                "recorder",
                python_module("can.logger", "-i", str(interface), "-c", str(channel),
                              "-f", str(out.path("bus.log"))),
                "Connected",
            )
            tcu_args = ["ecu", *bus, "--stats-json", str(out.path("tcu_stats.json")),
                        "--mode", setup.mode]
            if setup.probability is not None:
                tcu_args += ["--probability", str(setup.probability)]
            if setup.calibration:
                tcu_args += ["--calibration", setup.calibration]
            if setup.vehicle:
                tcu_args += ["--vehicle", setup.vehicle]
            launch("tcu", _cli(*tcu_args), "running")
            launch(
                "plant",
                _cli("plant", *bus, *setup.scenario, "--duration", str(setup.duration_s + 30.0),
                     "--stats-json", str(out.path("plant_stats.json"))),
                "running",
            )
            print(f"hil: running {setup.duration_s:.0f} s on {interface} {channel}",
                  file=sys.stderr)
            end = time.monotonic() + setup.duration_s
            while time.monotonic() < end and outcome.problem is None:
                if signals.requested():
                    raise Interrupted
                time.sleep(0.05)
                for child in children:
                    if not child.alive():
                        outcome.problem = f"{child.name} process died ({child.exit_description()})"
                        tail = child.stderr_tail()
                        if tail:
                            outcome.problem += f": {tail}"
                        break
        except (Interrupted, KeyboardInterrupt):
            outcome.interrupted = True
        except RuntimeError as exc:
            outcome.problem = str(exc)
        finally:
            # signals are only counted from here on: each child is stopped and reaped
            for child in sorted(children, key=lambda c: STOP_ORDER.get(c.name, 9)):
                stop(child)
            for child in children:
                child.stderr_path.unlink(missing_ok=True)
        log_path = out.path("bus.log")
        summary: dict[str, Any] = {}
        if log_path.exists() and log_path.stat().st_size > 0:
            try:
                summary = summarise_log(out, log_path)
            except InputError as exc:  # the recorded log stays, with the reason
                summary = {"analysis_error": str(exc)}
        summary["hil_interface"] = interface
        summary["hil_channel"] = channel
        summary["hil_duration_s"] = setup.duration_s
        outcome.interrupted = outcome.interrupted or signals.requested()
        summary["hil_interrupted"] = outcome.interrupted
        summary["interrupted"] = outcome.interrupted
        summary["hil_problem"] = outcome.problem
        for name in ("tcu", "plant"):
            stats = _read_json(out.path(f"{name}_stats.json"))
            for key in ("overruns", "deadline_misses", "cycles", "max_lateness_s"):
                if key in stats:
                    summary[f"{name}_{key}"] = stats[key]
        if "tcu_deadline_misses" in summary:
            summary["deadline_misses"] = summary["tcu_deadline_misses"]
        write_json(out.path("summary.json"), summary)
        outcome.summary = summary
    return outcome


def summarise_log(out: OutputDir, log_path: Path) -> dict[str, Any]:
    """signals.csv and summary keys decoded from the recorded log."""
    from tools.analysis.analyze import analyze_log, write_columns_csv

    columns, summary = analyze_log(log_path)
    write_columns_csv(out.path("signals.csv"), columns)
    return summary
