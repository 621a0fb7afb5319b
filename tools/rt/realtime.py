"""Real time: a non-drifting rate timer and the loop that runs a node on a bus.

:class:`Ratekeeper` schedules on absolute deadlines ``start + k * period``
(never ``now + period``, so errors do not accumulate).  After each cycle's
work, if the clock is already past the next deadline the cycle *overran*;
if it is past one or more whole further deadlines those cycles are skipped
and counted as *deadline misses* (the schedule stays on the same grid).
The clock and sleep are injected, so the same code is tested in simulated
time.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can

from cvtbase.timing import CONTROL_PERIOD_S
from tools.report.outputs import check_output_file, write_atomic
from tools.rt.bus import open_bus_kwargs, resolved_bus_config

#: young-generation garbage collection every this many cycles in NodeLoop
GC_EVERY_CYCLES = 100
#: a node behind its schedule says so on stderr at most this often (seconds)
BEHIND_REPORT_S = 5.0
#: frames read before a tick at most (what queued while the node was late; the rest
#: in the next cycles): the tick is never held back for long
DRAIN_MAX_FRAMES = 200
#: a node that missed more than this share of its cycles (and more than
#: BEHIND_MIN_MISSES) could not keep up: it ran degraded and exits 1, not 0
BEHIND_FRACTION = 0.01
BEHIND_MIN_MISSES = 10
#: the exit code of a node that fell behind its schedule
BEHIND_EXIT_CODE = 1


class TimeHistogram:
    """Durations counted in fixed bins (no allocation per sample): a node's work per
    cycle, read back as percentiles (each the upper edge of its bin, so never
    below the true value) and the exact maximum."""

    def __init__(self, bin_us: int = 5, bins: int = 4000) -> None:
        self.bin_us = bin_us
        #: the last bin holds everything from ``bin_us * bins`` on
        self.counts = [0] * (bins + 1)
        self.count = 0
        self.max_us = 0.0

    def add(self, seconds: float) -> None:
        us = seconds * 1e6
        i = int(us) // self.bin_us
        last = len(self.counts) - 1
        self.counts[i if i < last else last] += 1
        self.count += 1
        if us > self.max_us:
            self.max_us = us

    def percentile_us(self, q: float) -> float | None:
        """The ``q`` (0..100) percentile in us, None before the first sample; in the
        last bin (beyond the bins' range) the maximum."""
        if self.count == 0:
            return None
        need = q / 100.0 * self.count
        seen = 0
        last = len(self.counts) - 1
        for i, n in enumerate(self.counts):
            seen += n
            if seen >= need and n:
                return self.max_us if i == last else min(float((i + 1) * self.bin_us),
                                                          self.max_us)
        return self.max_us

    def as_dict(self) -> dict[str, float | int | None]:
        """count, p50, p99, p99.9 and max in us (rounded to 0.1 us)."""
        def r(v: float | None) -> float | None:
            return None if v is None else round(v, 1)
        return {"count": self.count, "p50_us": r(self.percentile_us(50)),
                "p99_us": r(self.percentile_us(99)), "p999_us": r(self.percentile_us(99.9)),
                "max_us": r(self.max_us if self.count else None)}


class Ratekeeper:
    def __init__(
        self,
        period_s: float,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        start_s: float | None = None,
    ) -> None:
        if period_s <= 0:
            raise ValueError("period must be positive")
        self.period_s = period_s
        self.clock = clock
        self.sleep = sleep
        self.start_s = clock() if start_s is None else start_s
        self.cycle = 0
        self.overruns = 0
        self.deadline_misses = 0
        self.max_lateness_s = 0.0
        #: (cycle, seconds late) of the first overruns, for diagnosis
        self.late_cycles: list[tuple[int, float]] = []

    @property
    def deadline_s(self) -> float:
        """The start time of the current cycle on the grid."""
        return self.start_s + self.cycle * self.period_s

    def wait(self) -> float:
        """End the current cycle; sleep until the next deadline and return it."""
        self.cycle += 1
        next_deadline = self.deadline_s
        now = self.clock()
        if now > next_deadline:
            self.overruns += 1
            if len(self.late_cycles) < 50:
                self.late_cycles.append((self.cycle, now - next_deadline))
            late_cycles = int((now - next_deadline) // self.period_s)
            if late_cycles:
                self.deadline_misses += late_cycles
                self.cycle += late_cycles
                next_deadline = self.deadline_s
            self.max_lateness_s = max(self.max_lateness_s, now - next_deadline)
        remaining = next_deadline - now
        if remaining > 0:
            self.sleep(remaining)
        return next_deadline


class NodeLoop:
    """Runs one bus node in real time on a 10 ms (or other) Ratekeeper.

    Each cycle: ``on_tick(now_s, cycle)`` returns frames to send; they are
    sent; then, until the next deadline, received frames are handed to
    ``on_frame(msg, now_s)`` (the wait *is* the receive loop, so input
    latency is not tied to the cycle).  ``now_s`` counts from the start.
    """

    def __init__(
        self,
        bus: can.BusABC,
        period_s: float,
        on_tick: Callable[[float, int], list[can.Message]],
        on_frame: Callable[[can.Message, float], None],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.bus = bus
        self.on_tick = on_tick
        self.on_frame = on_frame
        self.clock = clock
        self.origin_s = clock()
        self.ratekeeper = Ratekeeper(period_s, clock=clock, sleep=self._receive_for,
                                     start_s=self.origin_s)
        self.frames_sent = 0
        self.frames_received = 0
        #: per cycle: the node's tick (``on_tick``: its step, packing, diagnostics)
        #: and the tick with its frames sent, wall time (``time.perf_counter``)
        self.tick_time = TimeHistogram()
        self.work_time = TimeHistogram()
        self.send_errors = 0
        self.receive_errors = 0
        self.sleep_on_error: Callable[[float], None] = time.sleep
        self.stopped = False
        #: ``report(text)`` for the node's lines while behind schedule (None: silent)
        self.report: Callable[[str], None] | None = None
        self._reported_misses = 0
        self._next_report_s = 0.0

    def _receive_for(self, seconds: float) -> None:
        end = self.clock() + seconds
        while True:
            remaining = end - self.clock()
            if remaining <= 0:
                return
            try:
                msg = self.bus.recv(timeout=remaining)
            except can.CanError:
                # e.g. ENETDOWN when the interface goes down: counted, the loop goes on
                # (the receiver's timeouts then take the node to its no-input state)
                self.receive_errors += 1
                self.sleep_on_error(min(remaining, 0.001))
                continue
            if msg is not None:
                self._hand_over(msg)

    def _hand_over(self, msg: can.Message) -> None:
        self.frames_received += 1
        self.on_frame(msg, self.clock() - self.origin_s)

    def _drain(self) -> None:
        """The frames queued already, handed over before the tick (at most
        ``DRAIN_MAX_FRAMES``). On schedule the wait before has read them all and this
        is one empty poll; behind schedule there is no wait (the deadline has passed),
        and without this the node would read no frame in such a cycle: its inputs
        would go stale while they sit in the queue, and the queue, once full, would drop
        frames in the kernel (in the emulated vcan guest the TCU, always late, read 5154
        of the plant's 12108 frames and never a tester's request among the rest)."""
        bus = self.bus
        for _ in range(DRAIN_MAX_FRAMES):
            try:
                msg = bus.recv(timeout=0.0)
            except can.CanError:
                self.receive_errors += 1
                return
            if msg is None:
                return
            self._hand_over(msg)

    def _report_behind(self, rk: Ratekeeper) -> None:
        """One line every BEHIND_REPORT_S at most while cycles are being missed."""
        now = rk.deadline_s - self.origin_s
        if now < self._next_report_s or self.report is None:
            return
        missed = rk.deadline_misses - self._reported_misses
        self._reported_misses = rk.deadline_misses
        self._next_report_s = now + BEHIND_REPORT_S
        self.report(f"behind schedule at {now:.1f} s: {missed} cycles missed since the last "
                    f"report ({rk.deadline_misses} of {rk.cycle} in all, {rk.overruns} "
                    "overruns); sending at the best rate it can")

    @property
    def fell_behind(self) -> bool:
        """True when the node missed so many cycles that it did not do its job."""
        rk = self.ratekeeper
        return (rk.deadline_misses > BEHIND_MIN_MISSES
                and rk.deadline_misses > BEHIND_FRACTION * rk.cycle)

    def run(self, duration_s: float | None = None) -> None:
        """Run until ``duration_s`` (from the start) or until stopped.

        The cyclic garbage collector is paused while the loop runs (its full
        collections take milliseconds: jitter); young generations are
        collected right after a cycle's frames are out, once a second.
        """
        rk = self.ratekeeper
        gc_was_enabled = gc.isenabled()
        gc.collect()
        gc.disable()
        # the schedule starts now, after the set-up above
        self.origin_s = self.clock()
        rk.start_s = self.origin_s
        try:
            while not self.stopped:
                now_s = rk.deadline_s - self.origin_s
                if duration_s is not None and now_s >= duration_s:
                    return
                if rk.overruns:  # late at least once: frames may be waiting
                    self._drain()
                t0 = time.perf_counter()
                frames = self.on_tick(now_s, rk.cycle)
                t1 = time.perf_counter()
                for msg in frames:
                    try:
                        self.bus.send(msg)
                        self.frames_sent += 1
                    except can.CanError:
                        self.send_errors += 1
                self.tick_time.add(t1 - t0)
                self.work_time.add(time.perf_counter() - t0)
                if rk.cycle % GC_EVERY_CYCLES == 0:
                    gc.collect(1)
                rk.wait()
                if rk.deadline_misses != self._reported_misses and self.report is not None:
                    self._report_behind(rk)
        finally:
            if gc_was_enabled:
                gc.enable()


def set_realtime_priority(priority: int, pid: int = 0, reset_on_fork: bool = False) -> str | None:
    """Put a process on the SCHED_FIFO real-time class (Linux, root or CAP_SYS_NICE).

    A bench PC runs its HIL nodes this way so that other load does not add
    jitter.  ``reset_on_fork``: processes it starts begin on normal scheduling
    (SCHED_RESET_ON_FORK).  Returns None on success, else a one-line reason (the
    run goes on with normal scheduling).
    """
    if priority <= 0:
        return None
    if not hasattr(os, "sched_setscheduler"):
        return "real-time scheduling is not available on this system"
    policy = os.SCHED_FIFO | (getattr(os, "SCHED_RESET_ON_FORK", 0) if reset_on_fork else 0)
    try:
        os.sched_setscheduler(pid, policy, os.sched_param(priority))
        # the call sets one thread; another process's threads running already (a bus
        # server's handler per client connected, a client's reader) are raised too
        # (threads started later inherit their starter's class)
        for tid in _threads(pid) if pid else ():
            if tid != pid:
                try:
                    os.sched_setscheduler(tid, policy, os.sched_param(priority))
                except ProcessLookupError:
                    pass  # a thread that ended meanwhile
    except PermissionError:
        return "no permission for real-time scheduling (needs root or CAP_SYS_NICE)"
    except OSError as exc:
        return f"real-time scheduling refused ({exc.strerror})"
    return None


def _threads(pid: int) -> list[int]:
    """The thread IDs of process ``pid`` (Linux: /proc; elsewhere none)."""
    try:
        return [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    except (OSError, ValueError):
        return []


class OwnPriority:
    """This process on SCHED_FIFO at ``priority`` until :meth:`restore` (Linux, root or
    CAP_SYS_NICE), with SCHED_RESET_ON_FORK: processes it starts begin on normal
    scheduling (a child importing its modules at real-time priority would starve the
    running ones).

    ``cvtbench hil`` holds one priority above its children's this way while they
    run.  On normal scheduling beside busy real-time children it gets only the
    kernel's non-real-time share of a CPU (5 %); at their priority it waits until
    the running one blocks, and a node that is always late never does (its rate
    timer has nothing left to sleep).  On the one-CPU emulated vcan guest hil's
    50 ms sleep so lasted 15-45 s and the run went past its duration.
    ``problem``: why it could not (None: it did, or nothing was asked).
    """

    def __init__(self, priority: int) -> None:
        self._old: tuple[int, object] | None = None
        old = ((os.sched_getscheduler(0), os.sched_getparam(0))
               if priority > 0 and hasattr(os, "sched_getscheduler") else None)
        self.problem: str | None = set_realtime_priority(priority, reset_on_fork=True)
        if self.problem is None:
            self._old = old

    def restore(self) -> None:
        """Back to the scheduling this process had (once; nothing if none was changed)."""
        if self._old is not None:
            policy, param = self._old
            self._old = None
            try:
                os.sched_setscheduler(0, policy, param)  # type: ignore[arg-type]
            except OSError:
                pass


def add_node_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags every real-time node command has (after the bus flags)."""
    parser.add_argument("--rt-priority", type=int, default=0, metavar="N",
                        help="run on the SCHED_FIFO real-time class at priority N (root)")
    parser.add_argument("--stats-json", metavar="FILE", help="write timing and frame counts at exit")


#: the request to end a node's run as its duration would (``cvtbench hil`` ends its
#: nodes so): not an interruption, ``"interrupted": false`` in ``--stats-json``
END_OF_RUN_SIGNAL: int | None = getattr(signal, "SIGUSR1", None)


def run_node(
    args: argparse.Namespace,
    name: str,
    on_tick: Callable[[float, int], list[can.Message]],
    on_frame: Callable[[can.Message, float], None],
    duration_s: float | None,
    stats: Callable[[NodeLoop, bool], dict[str, object]],
    before_run: Callable[[NodeLoop], None] | None = None,
) -> NodeLoop:
    """The whole life of a real-time node command: priority, bus, 10 ms loop until
    ``duration_s``, the end-of-run request (:data:`END_OF_RUN_SIGNAL`), Ctrl-C or
    SIGTERM, bus closed, ``--stats-json`` written.  ``interrupted`` (in the stats
    and the last line) is true only for Ctrl-C / SIGTERM: the duration or the
    end-of-run request end the loop after its current cycle, a normal end."""

    if args.stats_json is not None:
        check_output_file(args.stats_json, "--stats-json", "JSON file")
    problem = set_realtime_priority(args.rt_priority)
    if problem:
        print(f"{name}: warning: {problem}", file=sys.stderr)
    config = resolved_bus_config(args)
    bus = open_bus_kwargs(**dict(config))
    loop = NodeLoop(bus, CONTROL_PERIOD_S, on_tick, on_frame)
    loop.report = lambda text: print(f"{name}: {text}", file=sys.stderr, flush=True)
    previous = _on_end_of_run(loop)  # before the ready line: hil may end the run after it
    interrupted = False
    try:  # from the ready line on, a Ctrl-C is the run's interruption (stats written)
        print(f"{name}: running on {config['interface']} {config['channel']}", flush=True)
        if before_run is not None:
            before_run(loop)
        loop.run(duration_s)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if previous is not None:
            signal.signal(END_OF_RUN_SIGNAL, previous)  # type: ignore[arg-type]
        bus.shutdown()
        data = stats(loop, interrupted)
        if args.stats_json:
            write_atomic(Path(args.stats_json), json.dumps(data, indent=2) + "\n",
                         what="JSON file")
        rk = loop.ratekeeper
        print(f"{name}: {rk.cycle} cycles, {loop.frames_sent} frames sent, {rk.overruns} "
              f"overruns, {rk.deadline_misses} deadline misses"
              + (" (interrupted)" if interrupted else ""), file=sys.stderr)
        if loop.fell_behind:
            print(f"{name}: fell behind its schedule: {rk.deadline_misses} of {rk.cycle} "
                  "cycles missed (the machine is too loaded for it); exit "
                  f"{BEHIND_EXIT_CODE}", file=sys.stderr)
    return loop


def node_exit_code(loop: NodeLoop) -> int:
    """0, or BEHIND_EXIT_CODE for a node that fell behind (not a success)."""
    return BEHIND_EXIT_CODE if loop.fell_behind else 0


def _on_end_of_run(loop: NodeLoop) -> Any:
    """:data:`END_OF_RUN_SIGNAL` stops ``loop`` after its current cycle; returns the
    handler it replaced (None: not installed, off the main thread or no such signal)."""
    if END_OF_RUN_SIGNAL is None or threading.current_thread() is not threading.main_thread():
        return None

    def end(signum: int, frame: object) -> None:
        loop.stopped = True

    return signal.signal(END_OF_RUN_SIGNAL, end)


def loop_stats(loop: NodeLoop, node_name: str, interrupted: bool) -> dict[str, object]:
    """Timing and frame counts of a finished :class:`NodeLoop` (for --stats-json)."""
    rk = loop.ratekeeper
    return {
        "node": node_name,
        "cycles": rk.cycle,
        "overruns": rk.overruns,
        "deadline_misses": rk.deadline_misses,
        "max_lateness_s": rk.max_lateness_s,
        "late_cycles": [[c, round(late, 6)] for c, late in rk.late_cycles],
        "frames_sent": loop.frames_sent,
        "send_errors": loop.send_errors,
        "receive_errors": loop.receive_errors,
        "frames_received": loop.frames_received,
        "interrupted": interrupted,
        "fell_behind": loop.fell_behind,
        # wall time per cycle: the tick (step, packing, diagnostics), and with its sends
        "tick_time": loop.tick_time.as_dict(),
        "work_time": loop.work_time.as_dict(),
    }
