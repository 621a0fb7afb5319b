"""Hardware-in-the-loop orchestration (``cvtbench hil``): plant and TCU as two OS
processes on a real bus, a third recording it, then the log analysed.

:func:`run_hil` starts (in order) a python-can-remote server when there is no
bus given and no SocketCAN ``vcan0``, the recorder (``python -m tools.rt.record``
into ``bus.log``, or ``.asc`` / ``.blf`` / ``.mf4``: python-can's writers, as
``can.logger`` uses them), the TCU and the plant (each ``python -m tools.cli ...``),
raises each to real-time priority once it is ready, watches them for the
run's duration, and stops them TCU first (so the log ends with it in RUN),
then plant, recorder, server.  A child that dies is reported and the others
are stopped; Ctrl-C or SIGTERM stops everything.  ``interrupted`` means one
thing in every file of the folder: the run was cut by Ctrl-C or SIGTERM.  At
the run's end (or a child's death) the nodes are ended with their end-of-run
request, not SIGINT, so ``tcu_stats.json`` and ``plant_stats.json`` say
``"interrupted": false`` as ``summary.json`` does.  While it runs, SIGINT and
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
from cvtbase.machine import usable_cpus
from dbc.codec import default_codec
from ecu.calibration import load_calibration
from tools.analysis.analyze import analyze_log, column_labels, write_columns_csv
from tools.logio.logs import EmptyLogError
from tools.logio.recorder import log_name
from tools.report.outputs import OutputDir, write_json
from tools.report.plots_style import RunInfo
from tools.report.run_plots import write_run_plots
from tools.rt.hostwatch import HostWatch
from tools.rt.procs import (
    START_TIMEOUT_S,
    Child,
    Interrupted,
    fork_start_method,
    python_module,
    start_forked,
    stop,
    wait_for_output,
)
from tools.rt.realtime import END_OF_RUN_SIGNAL, OwnPriority, set_realtime_priority

#: the recording may end this much before the run's end (the TCU is stopped first,
#: the recorder writes in blocks); more, and its log stopped early
LOG_END_SLACK_S = 1.0
#: the order children are stopped in
STOP_ORDER = {"tcu": 0, "plant": 1, "recorder": 2, "bus-server": 3}
#: the children that are node commands (:func:`tools.rt.realtime.run_node`)
NODES = ("tcu", "plant")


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
    #: the plant's driver arguments (``--cycle NAME`` or ``--pedal CSV``)
    scenario: list[str]
    mode: str = "auto"
    probability: float | None = None
    calibration: str | None = None
    #: the vehicle (built-in name or YAML; None: the default), given to both the
    #: plant and the TCU (its ratio limits): each, a process of its own, loads it once
    vehicle: str | None = None
    rt_priority: int = 10
    #: both or neither: None starts on vcan0, else on a bus server of its own
    interface: str | None = None
    channel: str | None = None
    #: the bus flags every child gets (:func:`tools.rt.bus.bus_argv`); default
    #: ``--interface INTERFACE --channel CHANNEL``
    bus_args: list[str] = field(default_factory=list)
    #: the recording's format: ``bus.log`` (candump -L), ``bus.asc``, ``bus.blf``, ``bus.mf4``
    log_format: str = "log"
    #: SecOC key file, given to both the TCU and the plant (None: off)
    secoc_key: str | None = None
    #: the TCU's DTC memory file (None: ``dtc.json`` in the output folder)
    dtc_file: str | None = None
    #: what the run is, as summary.json's ``run_*`` keys (:func:`tools.sim.choices.run_keys`)
    run_keys: dict[str, Any] = field(default_factory=dict)
    #: the TCU's complete calibration, written as calibration.yaml (None: not written)
    calibration_text: str | None = None
    #: draw the plots of ``cvtbench sim`` (overview.png, tracking.png, engine_map.png)
    #: from the signals decoded from the recording (``--no-plots``: False)
    plots: bool = True
    #: (engine parameters, TCU calibration) for engine_map.png and the ratio limits
    #: drawn (None: the shipped calibration's limits, no engine map)
    engine_map: tuple[Any, Any] | None = None
    #: ``progress(fraction)`` of the wall time, with ``.note(text)`` for the frames
    #: recorded and the TCU's state (:func:`tools.report.progress.terminal_progress`)
    progress: Any = None
    #: seconds each child has to be ready, and the plant's first frame to be recorded
    start_timeout_s: float = START_TIMEOUT_S
    #: faults asked for (``--fault``): the TCU is then expected DEGRADED at times
    faults: list[str] = field(default_factory=list)
    #: the functions the children's ``python -m MODULE`` lines run, by module, for
    #: children forked from hil (:func:`tools.rt.procs.start_forked`); a child whose
    #: module is not here is started as a new interpreter
    entries: dict[str, Any] = field(default_factory=dict)


class LogTail:
    """Follows the candump log the recorder writes: frames so far and the TCU's
    last state (TCU_Command.TcuState), read from the bytes appended since the
    last :meth:`poll` (the recorder flushes in blocks, so both lag a little)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.offset = 0
        self.frames = 0
        self.state: str | None = None
        self.partial = b""
        codec = default_codec()
        self.spec = codec.message("TCU_Command")
        self.codec = codec
        self.state_index = self.spec.index("TcuState")
        self.tag = f" {self.spec.frame_id:03X}#".encode()
        #: a PLANT_Powertrain frame has been recorded: the plant's loop is on the bus
        self.plant_seen = False
        self.plant_tag = f" {codec.message('PLANT_Powertrain').frame_id:03X}#".encode()

    def poll(self) -> str:
        """``12345 frames, TCU RUN`` (what is known so far)."""
        try:
            with self.path.open("rb") as handle:
                handle.seek(self.offset)
                chunk = handle.read()
        except OSError:
            chunk = b""
        self.offset += len(chunk)
        data = self.partial + chunk
        lines = data.split(b"\n")
        self.partial = lines.pop()
        self.frames += len(lines)
        if not self.plant_seen:
            self.plant_seen = any(self.plant_tag in line for line in lines)
        for line in reversed(lines):
            if self.tag in line:
                self._state_of(line)
                break
        return f"{self.frames} frames, TCU {self.state or '?'}"

    def _state_of(self, line: bytes) -> None:
        try:
            payload = bytes.fromhex(line.rsplit(b"#", 1)[1].split()[0].decode())
            raw = self.codec.unpack_raw(self.spec, payload)[self.state_index]
        except (ValueError, IndexError):
            return
        self.state = TCU_STATE_NAMES.get(raw, str(raw))


#: TCU_Command.TcuState (dbc/cvtbench.dbc)
TCU_STATE_NAMES = {0: "INIT", 1: "RUN", 2: "DEGRADED", 3: "LIMP_HOME"}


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
    the run as "interrupted"; nothing is left running when it returns.  A signal
    that comes after the children were stopped (while the summary and plots are
    written) changes nothing: the run was not cut, and the exit code says what
    summary.json says.
    """
    with StopSignals() as signals:
        return _run_hil(setup, signals)


def _run_hil(setup: HilSetup, signals: StopSignals) -> HilOutcome:
    """Run, record and summarise; progress and warnings go to stderr."""
    children: list[Child] = []
    warned: list[str] = []
    outcome = HilOutcome()

    priority = setup.rt_priority
    # with a CPU to spare each child is raised as soon as it is ready (the TCU then keeps
    # its deadlines while the plant starts); on one CPU all at once, after the last
    raise_each = usable_cpus() >= 2
    raised: list[Child] = []

    def start_child(name: str, argv: list[str]) -> Child:
        """Start a child (on normal scheduling)."""
        if signals.requested():
            raise Interrupted
        child = start_forked(name, argv, work, capture_stdout=True,
                             entries=setup.entries if fork else {})
        children.append(child)
        return child

    def await_ready(child: Child, ready: str) -> str:
        """Wait for a started child's ready line."""
        try:
            line = wait_for_output(child, ready, setup.start_timeout_s, signals.requested)
        except RuntimeError as exc:
            raise RuntimeError(f"{exc}{start_hint(child.alive(), setup.start_timeout_s)}"
                               ) from None
        ready_after[child.name] = round(time.monotonic() - t_start, 3)
        if raise_each:
            raise_child(child)
        return line

    def launch(name: str, argv: list[str], ready: str) -> str:
        """Start a child (on normal scheduling) and wait for its ready line."""
        return await_ready(start_child(name, argv), ready)

    def raise_child(child: Child) -> None:
        raised.append(child)
        problem_rt = set_realtime_priority(priority, child.pid)
        if problem_rt and not warned:
            warned.append(problem_rt)
            print(f"hil: warning: {problem_rt}", file=sys.stderr)

    def raise_priorities() -> OwnPriority:
        """Every child on SCHED_FIFO at ``priority`` (on one CPU only now: there a
        child importing its modules beside a real-time node would wait for it, and a
        node that is always late never blocks: in the one-CPU emulated vcan guest the
        plant took 60-130 s to start beside the real-time TCU), then hil one above
        (at their priority or below its 50 ms sleep lasted 15-45 s there).  Not
        inherited by hil's later children (SCHED_RESET_ON_FORK)."""
        for child in children:
            if child not in raised:
                raise_child(child)
        return OwnPriority(priority + 1 if priority > 0 else 0)

    # on Linux the children are forks of this process, once it has loaded what they run
    # (tools.rt.preload): each starts at once instead of importing it all again. Not
    # where this process runs other threads (hil called from a notebook's kernel, say):
    # a fork takes the calling thread alone, and a lock another thread held stays held
    fork = fork_start_method() and bool(setup.entries) and threading.active_count() == 1
    preload_s: float | None = None
    interface: str | None = None
    channel: str | None = None
    run_wall_end: float | None = None
    run_wall_s = 0.0
    #: seconds from the start of the run to each child's ready line
    ready_after: dict[str, float] = {}
    t_start = time.monotonic()
    wall_begin: float | None = None
    host: HostWatch | None = None
    with OutputDir(setup.out) as out:
        own = OwnPriority(0)  # raised once every child is started (below)
        work = out.path("")
        log_path = out.path(log_name(setup.log_format))
        # made before any child runs: reading the DBC is work hil should not do later
        log_tail = LogTail(log_path) if setup.log_format == "log" else None
        try:
            # a watcher on each CPU above every node: did the host pause a CPU during the
            # run (tools/rt/hostwatch.py)? Not on one CPU (an emulated guest: there its
            # cost would be a node's), nor with --rt-priority 0 (normal scheduling asked).
            # Stopped with the children, whatever ends the run
            if usable_cpus() >= 2 and priority > 0:
                host = HostWatch()
                host.start()
            if fork:
                from tools.rt.preload import preload_nodes  # start-up: when hil starts nodes

                preload_s = round(preload_nodes(), 3)
            if setup.interface:
                interface, channel = setup.interface, setup.channel
            elif socketcan_available():
                interface, channel = "socketcan", "vcan0"
            else:
                line = launch("bus-server", _cli("bus-server", "--port", "0"), "serving")
                channel = line.split(" on ", 1)[1].split()[0]
                interface = "remote"
            bus = setup.bus_args or ["--interface", str(interface), "--channel", str(channel)]
            launch("recorder", python_module("tools.rt.record", "--out", str(log_path), *bus),
                   "recording")
            tcu_args = ["ecu", *bus, "--stats-json", str(out.path("tcu_stats.json")),
                        "--mode", setup.mode]
            if setup.probability is not None:
                tcu_args += ["--probability", str(setup.probability)]
            if setup.calibration:
                tcu_args += ["--calibration", setup.calibration]
            secoc = ["--secoc-key", setup.secoc_key] if setup.secoc_key else []
            tcu_args += secoc
            tcu_args += ["--dtc-file", setup.dtc_file or str(out.path("dtc.json"))]
            # the plant has its start-up time to send: no plant message is lost before
            tcu_args += ["--first-timeout", f"{setup.start_timeout_s:g}"]
            # the vehicle as an argument: parameters cannot cross into the processes,
            # so the plant and the TCU each load it once from the same name or file
            vehicle = ["--vehicle", setup.vehicle] if setup.vehicle else []
            tcu_args += vehicle
            plant_argv = _cli("plant", *bus, *setup.scenario, *vehicle, *secoc,
                              "--duration", str(setup.duration_s + 30.0),
                              "--stats-json", str(out.path("plant_stats.json")))
            if raise_each:
                # the TCU ready (and raised) first: it keeps its deadlines while the
                # plant starts on the other CPU
                launch("tcu", _cli(*tcu_args), "running")
                launch("plant", plant_argv, "running")
            else:
                # one CPU: both start at once. One after the other, the plant started
                # beside a running TCU (ticking in INIT, its frames recorded) and took
                # twice as long: in the emulated vcan guest the TCU was ready after
                # 57 s, the plant 114 s after it
                tcu, plant = start_child("tcu", _cli(*tcu_args)), start_child("plant", plant_argv)
                await_ready(tcu, "running")
                await_ready(plant, "running")
            # the candump log is read as it grows (frames, TCU state); other formats: the
            # time alone. The run's time starts with the plant's first frame on the bus
            # (its loop can start well after its ready line on a loaded machine)
            # the children real-time, hil one above, while they run (not while hil
            # starts them: a fork and its set-up at real-time priority took the TCU's CPU)
            own = raise_priorities()
            if log_tail is not None:
                wait_until = time.monotonic() + setup.start_timeout_s
                while not log_tail.plant_seen:
                    if signals.requested():
                        raise Interrupted
                    died = _died(children)
                    if died is not None:
                        raise RuntimeError(died)
                    if time.monotonic() > wait_until:
                        raise RuntimeError(f"no plant frame reached the recorder within "
                                           f"{setup.start_timeout_s:g} s of the plant's "
                                           f"start{start_hint(True, setup.start_timeout_s)}")
                    time.sleep(0.05)
                    log_tail.poll()
            print(f"hil: running {setup.duration_s:.0f} s on {interface} {channel}",
                  file=sys.stderr)
            ready_after["on the bus"] = round(time.monotonic() - t_start, 3)
            begin = time.monotonic()
            wall_begin = time.time()
            end = begin + setup.duration_s
            if setup.progress is None:
                log_tail = None
            next_poll = begin
            while time.monotonic() < end and outcome.problem is None:
                if signals.requested():
                    raise Interrupted
                time.sleep(0.05)
                now = time.monotonic()
                if setup.progress is not None and now >= next_poll:
                    next_poll = now + 0.5
                    if log_tail is not None:
                        setup.progress.note(log_tail.poll())
                    setup.progress(min((now - begin) / max(setup.duration_s, 1e-9), 0.999))
                outcome.problem = _died(children)
            if outcome.problem is None:
                run_wall_end = time.time()
                run_wall_s = run_wall_end - wall_begin
            if setup.progress is not None and outcome.problem is None:
                if log_tail is not None:
                    setup.progress.note(log_tail.poll())
                setup.progress(1.0)  # the run's time is up: 100 %, the bar still open
        except (Interrupted, KeyboardInterrupt):
            outcome.interrupted = True
        except RuntimeError as exc:
            outcome.problem = str(exc)
        finally:
            try:
                if setup.progress is not None:
                    setup.progress.close()  # its line ends before anything else is said
                # signals are only counted from here on: each child is stopped and reaped.
                # A run not interrupted ends its nodes with their end-of-run request (their
                # stats then say "interrupted": false, as the summary does); an interrupted
                # one, or a node not yet ready (no handler for the request yet), with SIGINT
                for child in sorted(children, key=lambda c: STOP_ORDER.get(c.name, 9)):
                    ends = (child.name in NODES and child.name in ready_after
                            and not outcome.interrupted and not signals.requested())
                    stop(child, end_signal=END_OF_RUN_SIGNAL if ends else None)
                own.restore()  # the summary below at normal priority
                ready_after["stopped"] = round(time.monotonic() - t_start, 3)
                for child in children:
                    child.stderr_path.unlink(missing_ok=True)
            finally:
                if host is not None:
                    host.stop()
        summary, columns, empty = summarise_recording(out, log_path)
        if empty and outcome.problem is None and not outcome.interrupted:
            outcome.problem = (f"nothing was recorded: no frame reached the recorder on "
                               f"{interface} {channel}")
        summary["log_file"] = log_path.name
        summary["hil_interface"] = interface
        summary["hil_channel"] = channel
        summary["hil_duration_s"] = setup.duration_s
        for name in ("bus-server", "recorder", "tcu", "plant"):
            summary[f"hil_{name.replace('-', '_')}_ready_after_s"] = ready_after.get(name)
        summary["hil_on_bus_after_s"] = ready_after.get("on the bus")
        summary["hil_start_method"] = "fork" if fork else "exec"
        summary["hil_preload_s"] = preload_s
        summary["hil_stopped_after_s"] = ready_after.get("stopped")
        outcome.interrupted = outcome.interrupted or signals.requested()
        summary["hil_interrupted"] = outcome.interrupted
        summary["interrupted"] = outcome.interrupted
        summary["hil_problem"] = outcome.problem
        summary["secoc"] = setup.secoc_key is not None
        summary.update(setup.run_keys)
        if setup.calibration_text is not None:
            from tools.sim.choices import CALIBRATION_FILE  # start-up: not for --help

            out.path(CALIBRATION_FILE).write_text(setup.calibration_text, encoding="utf-8")
        for name in ("tcu", "plant"):
            stats = _read_json(out.path(f"{name}_stats.json"))
            for key in ("overruns", "deadline_misses", "cycles", "max_lateness_s",
                        "fell_behind"):
                if key in stats:
                    summary[f"{name}_{key}"] = stats[key]
            # what the nodes' receivers rejected by the checks the log decoder has not
            # (a counter against time, a second sender), the TCU's states and faults
            for reason in ("stale", "early", "own_id"):
                if reason in stats.get("rx", {}):
                    summary[f"{name}_rx_{reason}"] = stats["rx"][reason]
            for what in ("tick_time", "work_time"):
                for key, value in stats.get(what, {}).items():
                    if key != "count":
                        summary[f"{name}_{what}_{key}"] = value
            for state, ticks in stats.get("state_ticks", {}).items():
                summary[f"{name}_ticks_{state}"] = ticks
            for check, n in stats.get("implausible", {}).items():
                summary[f"implausible_{check}"] = n
            for kind, n in stats.get("faults", {}).items():
                summary[f"{name}_fault_{kind}_frames"] = n
        if "tcu_deadline_misses" in summary:
            summary["deadline_misses"] = summary["tcu_deadline_misses"]
        if host is None:
            summary["host_watch"] = ("--rt-priority 0: not watched" if priority <= 0
                                     else "one CPU: not watched")
        else:
            summary.update(host.keys(wall_begin or 0.0, run_wall_end or time.time()))
        if outcome.problem is None and not outcome.interrupted and run_wall_end is not None:
            outcome.problem = run_problem(summary, run_wall_end, run_wall_s, setup.faults)
            if outcome.problem is not None and host is not None:
                outcome.problem = with_host(outcome.problem, summary,
                                            host.summary(wall_begin or 0.0, run_wall_end))
        summary["hil_problem"] = outcome.problem
        write_json(out.path("summary.json"), summary)
        if setup.plots and columns:
            draw_plots(out, columns, summary, setup.engine_map)
        outcome.summary = summary
    return outcome


def start_hint(alive: bool, timeout_s: float) -> str:
    """Why a child may not have been ready within ``timeout_s`` (``--start-timeout``)."""
    if not alive:
        return ""
    return (f"; it was still starting after --start-timeout {timeout_s:g} s: a first run "
            "compiles the TCU's and the plant's kernels (numba's cache cold) and an emulated "
            "machine (qemu without KVM) starts slowly, so give a longer --start-timeout")


def run_problem(summary: dict[str, Any], run_wall_end: float, run_wall_s: float,
                faults: list[str]) -> str | None:
    """Why a run that went to its end did not succeed, from its recording and the
    nodes' stats (None: it did): the recording stopped before the run's end, a node
    fell behind its schedule (it says so in its stats), or the TCU spent time
    DEGRADED (its inputs stale or missing on the bus) with no fault asked."""
    start = summary.get("log_start_time_s")
    span = summary.get("duration_s")
    # the recorder's timestamps are the wall clock (epoch seconds) on every bus hil runs
    # on; a log on another clock is not compared with it
    if isinstance(start, (int, float)) and isinstance(span, (int, float)) and start > 1e9:
        short = run_wall_end - (start + span)
        if short > LOG_END_SLACK_S:
            return (f"the recording stopped {short:.1f} s before the run's end (its last frame "
                    f"{run_wall_s - short:.1f} s into the {run_wall_s:.1f} s run): frames no "
                    "longer reached the recorder")
    for name in NODES:
        if summary.get(f"{name}_fell_behind"):
            return (f"the {name} fell behind its 10 ms schedule "
                    f"({summary.get(f'{name}_deadline_misses', 0)} deadline misses of "
                    f"{summary.get(f'{name}_cycles', 0)} cycles): the machine is too loaded")
    degraded = summary.get("tcu_ticks_DEGRADED", 0)
    if degraded and not faults:
        return (f"the TCU spent {degraded * 10} ms DEGRADED with no fault asked: its inputs "
                "were stale or missing on the bus (frames lost or late)")
    return None


def with_host(problem: str, summary: dict[str, Any], host_line: str) -> str:
    """``problem`` (a run's timing failure), and what the host did meanwhile when it
    paused a CPU during the run (``host_line``: :meth:`HostWatch.summary`)."""
    timing = "fell behind" in problem or "DEGRADED with no fault asked" in problem
    if not summary.get("host_pauses") or not timing:
        return problem
    return f"{problem}; meanwhile {host_line} (a loaded machine or its VM's host, not the nodes)"


def _died(children: list[Child]) -> str | None:
    """The problem line of the first child that is no longer running (None: all run)."""
    for child in children:
        if not child.alive():
            tail = child.stderr_tail()
            return (f"{child.name} process died ({child.exit_description()})"
                    + (f": {tail}" if tail else ""))
    return None


def summarise_recording(out: OutputDir, log_path: Path
                        ) -> tuple[dict[str, Any], dict[str, Any], bool]:
    """:func:`summarise_log` of the recording (summary keys, signals.csv's columns),
    and whether it holds no frame at all (missing, 0 bytes, or a format's header
    alone); a log that cannot be analysed gives ``analysis_error`` and no columns."""
    if not log_path.exists() or log_path.stat().st_size == 0:
        return {}, {}, True
    try:
        summary, columns = summarise_log(out, log_path)
        return summary, columns, False
    except EmptyLogError:
        return {}, {}, True
    except InputError as exc:  # the recorded log stays, with the reason
        return {"analysis_error": str(exc)}, {}, False


def summarise_log(out: OutputDir, log_path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """signals.csv written from the recorded log; its summary keys and columns."""

    columns, summary = analyze_log(log_path)
    write_columns_csv(out.path("signals.csv"), columns, column_labels(default_codec(), columns))
    return summary, columns


def draw_plots(out: OutputDir, columns: dict[str, Any], summary: dict[str, Any],
               engine_map: tuple[Any, Any] | None) -> list[str]:
    """sim's plots (:func:`tools.report.run_plots.write_run_plots`) of the signals
    decoded from the recording, titled from the run's ``run_*`` keys; the ratio
    limits drawn are the TCU calibration's (the shipped one without ``engine_map``)."""
    if engine_map is not None:
        calibration = engine_map[1]
    else:
        calibration = load_calibration()
    limits = (calibration.ratio.min_raw / 1000.0, calibration.ratio.max_raw / 1000.0)
    info = RunInfo.from_summary(summary, "hil")
    return write_run_plots(out, columns, True, info, limits, engine_map, who="hil")
