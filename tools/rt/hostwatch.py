"""A watch on the machine itself: did the host (a VM's hypervisor) stop a CPU for longer
than a node's cycle while real-time nodes ran?

One watcher process per usable CPU, pinned to it, on SCHED_FIFO above every node
(:data:`WATCH_PRIORITY`; the nodes run at 10, hil at 11). It wakes every
:data:`PERIOD_S` and notes each wake-up later than :data:`NOTE_LATE_S`, with the CPU
time /proc/stat counts as stolen from its CPU meanwhile (the ``steal`` column: time a
VM's vCPU was runnable but not run by its host). A late wake-up with that much stolen
(half of the pause or more) is the host's pause: no process of ours, and no kernel
section of the guest, was running on that CPU for that time. A late wake-up without it is noted too, but it is not
called the host's: a kernel section that does not yield, or (where the kernel throttles
real-time tasks, ``sched_rt_runtime_us`` below its period) a node that never blocks
holding its CPU's real-time share, the watcher's with it.

``cvtbench hil`` watches its run so (summary.json's ``host_*`` keys), and the tests of
wall-clock timing run a check again only when it failed while the host paused a CPU
(tests/timed.py). ``python -m tools.rt.hostwatch --seconds S`` watches for S seconds
and prints what it saw.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

#: above every node and hil (10 and 11 by default): nothing of ours preempts it
WATCH_PRIORITY = 90
#: how often each watcher wakes (s)
PERIOD_S = 0.002
#: a wake-up this late is noted (s)
NOTE_LATE_S = 0.005
#: a pause this long (s) costs a 10 ms node two cycles: deadline misses, and its
#: frames bunched after the gap (a counter early against time, an input near its
#: 45 ms timeout)
PAUSE_S = 0.020


#: a pause is the host's when at least half of it, and at least this much (s), of its
#: CPU's time was stolen meanwhile (/proc/stat counts in 10 ms ticks, read 10 ms before
#: the pause at most: a tick either way)
STOLEN_S = 0.010


@dataclass(frozen=True)
class Pause:
    """A wake-up of the watcher on ``cpu`` ``late_s`` late, at wall time ``wall_s``, with
    ``stolen_s`` of that CPU's time stolen by the host since shortly before it."""

    cpu: int
    wall_s: float
    late_s: float
    stolen_s: float

    @property
    def hosts(self) -> bool:
        """The host's pause: half of it or more stolen from its CPU (:data:`STOLEN_S`)."""
        return self.stolen_s >= max(STOLEN_S, self.late_s / 2)


def steal_ticks() -> int | None:
    """The machine's stolen time so far, in USER_HZ ticks (/proc/stat; None elsewhere)."""
    try:
        with open("/proc/stat") as handle:
            fields = handle.readline().split()
        return int(fields[8])
    except (OSError, IndexError, ValueError):
        return None


def cpu_steal_ticks(fd: int, cpu: int) -> int:
    """CPU ``cpu``'s stolen time so far (USER_HZ ticks) from /proc/stat, opened as ``fd``
    (0 where it has no such line or column)."""
    os.lseek(fd, 0, os.SEEK_SET)
    text = os.read(fd, 65536)
    key = f"cpu{cpu} ".encode()
    at = text.find(key)
    if at < 0:
        return 0
    fields = text[at:text.find(b"\n", at)].split()
    return int(fields[8]) if len(fields) > 8 else 0


def watch(cpu: int, path: Path, parent: int) -> None:
    """Wake every PERIOD_S on ``cpu`` and append ``cpu wall late stolen`` for each wake-up
    later than NOTE_LATE_S to ``path``, until SIGTERM or the end of ``parent``."""
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when it ends
    if os.getppid() != parent:
        return  # (the parent ended while this one started)
    os.sched_setaffinity(0, {cpu})
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(WATCH_PRIORITY))
    try:
        stat = os.open("/proc/stat", os.O_RDONLY)
    except OSError:
        stat = -1
    base = cpu_steal_ticks(stat, cpu) if stat >= 0 else 0
    with path.open("a", buffering=1) as out:
        out.write(f"# cpu {cpu} watching\n")
        next_s = time.monotonic()
        k = 0
        while not stop:
            next_s += PERIOD_S
            wait = next_s - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            late = time.monotonic() - next_s
            k += 1
            if late > NOTE_LATE_S:
                now = cpu_steal_ticks(stat, cpu) if stat >= 0 else 0
                out.write(f"{cpu} {time.time() - late:.6f} {late:.6f} {(now - base) / 100:.2f}\n")
                base = now
                next_s = time.monotonic()  # from now on: one pause noted once
            elif k % 5 == 0 and stat >= 0:  # the stolen time 10 ms ago at most
                base = cpu_steal_ticks(stat, cpu)
            if k % 250 == 0 and os.getppid() != parent:
                break


class HostWatch:
    """A watcher on every usable CPU while the ``with`` block runs (none where real-time
    scheduling or CPU pinning is refused: :attr:`problem` says why).

    :meth:`pauses` are the CPUs' pauses so far; :meth:`summary` a line for a report."""

    def __init__(self) -> None:
        self.problem: str | None = None
        self._procs: list[subprocess.Popen[bytes]] = []
        self._dir = Path(tempfile.mkdtemp(prefix="cvtbench-hostwatch-"))
        self._path = self._dir / "pauses.txt"
        self._steal0: int | None = None
        self._steal1: int | None = None
        self._t0 = self._t1 = 0.0
        #: what the watchers noted, read at the stop (None: still watching)
        self._seen: str | None = None

    def __enter__(self) -> HostWatch:
        return self.start()

    def start(self) -> HostWatch:
        """Start a watcher on every usable CPU and wait (up to 10 s) until each watches."""
        self._t0 = time.monotonic()
        self._steal0 = steal_ticks()
        if not hasattr(os, "sched_setaffinity"):
            self.problem = "no CPU pinning on this system"
            return self
        try:
            for cpu in sorted(os.sched_getaffinity(0)):
                proc = subprocess.Popen(
                    [sys.executable, "-m", "tools.rt.hostwatch", "--cpu", str(cpu),
                     "--file", str(self._path), "--parent", str(os.getpid())],
                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                    start_new_session=True)  # (a terminal's Ctrl-C is not theirs)
                self._procs.append(proc)
            return self._started()
        except BaseException:
            self._stop()  # (interrupted while they start: none is left running)
            raise

    def _started(self) -> HostWatch:
        # each says it is watching (or fails: no real-time scheduling)
        end = time.monotonic() + 10.0
        while time.monotonic() < end:
            if any(p.poll() is not None for p in self._procs):
                err = b"".join(p.stderr.read() if p.stderr and p.poll() is not None else b""
                               for p in self._procs).decode(errors="replace").strip()
                self.problem = err.splitlines()[-1] if err else "a watcher ended at its start"
                self._stop()
                return self
            if self._path.exists() and self._path.read_text().count("watching") \
                    >= len(self._procs):
                return self
            time.sleep(0.02)
        self.problem = "the watchers did not start within 10 s"
        self._stop()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()

    def stop(self) -> None:
        """End the watch (what it saw stays readable; once)."""
        if self._t1:
            return
        self._t1 = time.monotonic()
        self._steal1 = steal_ticks()
        self._stop()
        try:
            self._seen = self._path.read_text() if self._path.exists() else ""
            self._path.unlink(missing_ok=True)
            self._dir.rmdir()
        except OSError:
            pass

    def _stop(self) -> None:
        for proc in self._procs:
            if proc.poll() is None:
                proc.terminate()
            elif self.problem is None and self._t1:
                self.problem = f"a watcher ended during the watch (exit code {proc.returncode})"
        for proc in self._procs:
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            if proc.stderr:
                proc.stderr.close()
        self._procs = []

    def pids(self) -> list[int]:
        """The watchers' process IDs, one per CPU in CPU order (none once stopped)."""
        return [proc.pid for proc in self._procs]

    def pauses(self, at_least_s: float = PAUSE_S, since_wall_s: float = 0.0,
               until_wall_s: float = float("inf"), hosts: bool | None = True) -> list[Pause]:
        """Every CPU's pauses of ``at_least_s`` or more so far (that began between the two
        wall-clock times), in time order: the host's (``hosts``), the others (False), or
        all (None)."""
        if self._seen is not None:
            seen = self._seen
        else:
            seen = self._path.read_text() if self._path.exists() else ""
        out = []
        for line in seen.splitlines():
            if line.startswith("#") or not line.strip():
                continue
            cpu, wall, late, stolen = line.split()
            pause = Pause(int(cpu), float(wall), float(late), float(stolen))
            if (pause.late_s >= at_least_s and since_wall_s <= pause.wall_s <= until_wall_s
                    and (hosts is None or pause.hosts == hosts)):
                out.append(pause)
        return sorted(out, key=lambda p: p.wall_s)

    def steal_ms(self) -> int | None:
        """CPU time the host took from this machine (all CPUs) since the start (ms; None
        where /proc/stat has no steal column)."""
        steal1 = self._steal1 if self._t1 else steal_ticks()
        if self._steal0 is None or steal1 is None:
            return None
        return (steal1 - self._steal0) * 10

    def summary(self, since_wall_s: float = 0.0, until_wall_s: float = float("inf")) -> str:
        """One line: the pauses of PAUSE_S or more (between the two wall-clock times), the
        longest, the time stolen since the start."""
        if self.problem:
            return f"no watch on the host ({self.problem})"
        pauses = self.pauses(PAUSE_S, since_wall_s, until_wall_s)
        others = self.pauses(PAUSE_S, since_wall_s, until_wall_s, hosts=False)
        stolen = self.steal_ms()
        span = (self._t1 or time.monotonic()) - self._t0
        steal = "" if stolen is None else \
            f"; {stolen} ms of CPU time stolen by the host in {span:.0f} s"
        other = "" if not others else \
            f"; {len(others)} more with no time stolen (not the host's)"
        if not pauses:
            return f"the host paused no CPU for {PAUSE_S * 1e3:.0f} ms or more{other}{steal}"
        longest = max(p.late_s for p in pauses)
        times = "once" if len(pauses) == 1 else f"{len(pauses)} times"
        return (f"the host paused a CPU {times} for {PAUSE_S * 1e3:.0f} ms or more "
                f"(the longest {longest * 1e3:.0f} ms){other}{steal}")

    def keys(self, since_wall_s: float = 0.0, until_wall_s: float = float("inf")
             ) -> dict[str, object]:
        """summary.json's ``host_*`` keys (``cvtbench hil``, docs/OUTPUTS.md)."""
        if self.problem:
            return {"host_watch": self.problem}
        pauses = self.pauses(PAUSE_S, since_wall_s, until_wall_s)
        others = self.pauses(PAUSE_S, since_wall_s, until_wall_s, hosts=False)
        return {"host_watch": "watched",
                "host_pauses": len(pauses),
                "host_pauses_without_steal": len(others),
                "host_pause_max_ms": round(max((p.late_s for p in pauses), default=0.0) * 1e3,
                                           1),
                "host_steal_ms": self.steal_ms()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.rt.hostwatch",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--cpu", type=int, help="(a watcher: the CPU it watches)")
    parser.add_argument("--file", help="(a watcher: where it notes its pauses)")
    parser.add_argument("--parent", type=int, help="(a watcher: it ends with this process)")
    parser.add_argument("--seconds", type=float, default=10.0,
                        help="watch every CPU this long (at most, with --until-quiet) and "
                             "print what was seen")
    parser.add_argument("--until-quiet", type=float, metavar="S",
                        help="stop once S seconds went by with no pause of 20 ms or more "
                             "(.ci/run, before the wall-clock tests)")
    args = parser.parse_args(argv)
    if args.cpu is not None:
        try:
            watch(args.cpu, Path(args.file), args.parent or os.getppid())
        except PermissionError:
            print("no permission for real-time scheduling (needs root or CAP_SYS_NICE)",
                  file=sys.stderr)
            return 1
        except OSError as exc:
            print(f"watching CPU {args.cpu} refused ({exc.strerror})", file=sys.stderr)
            return 1
        return 0
    with HostWatch() as host:
        start = quiet_since = time.time()
        while host.problem is None and time.time() - start < args.seconds:
            time.sleep(0.25)
            pauses = host.pauses()
            if pauses:
                quiet_since = max(quiet_since, pauses[-1].wall_s + pauses[-1].late_s)
            if args.until_quiet is not None and time.time() - quiet_since >= args.until_quiet:
                break
    if args.until_quiet is not None and host.problem is None:
        quiet = time.time() - quiet_since >= args.until_quiet
        print(f"{'quiet' if quiet else 'not quiet'} for {args.until_quiet:g} s after "
              f"{time.time() - start:.0f} s of watching")
    print(host.summary())
    for pause in host.pauses(hosts=None):
        print(f"  cpu {pause.cpu} at {pause.wall_s:.3f}: {pause.late_s * 1e3:.1f} ms late, "
              f"{pause.stolen_s * 1e3:.0f} ms stolen{'' if pause.hosts else ' (not the host)'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
