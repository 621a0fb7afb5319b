"""Child processes for ``cvtbench hil``: start, watch, stop cleanly.

Each child runs in a session (and process group) of its own, so a Ctrl-C at
the terminal reaches ``hil`` alone, which stops the children in its order;
on Linux a child also gets SIGTERM if ``hil`` itself dies (``PR_SET_PDEATHSIG``).
Children are stopped with SIGINT first (every cvtbench subcommand and
``python -m can.logger`` flush and close their files on it), or first with
the nodes' end-of-run request where the run was not interrupted (so a node's
``--stats-json`` says ``"interrupted": false``), then SIGTERM, then SIGKILL to
the whole group, each after a grace period, and are always reaped.  Reading a child's output never blocks longer than a poll interval,
so a caller can look at a stop request between reads.
"""

from __future__ import annotations

import ctypes
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

#: default seconds each child has to print its ready line (``hil --start-timeout``):
#: a first run compiles the TCU's and the plant's kernels (numba's cache is cold)
START_TIMEOUT_S = 20.0


@dataclass
class Child:
    name: str
    argv: list[str]
    proc: subprocess.Popen[str]
    stderr_path: Path
    stdout: IO[str] | None = None
    expected_exit: bool = False
    lines: list[str] = field(default_factory=list)
    _buffer: bytes = b""

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        """Running (not yet exited); does not reap an exited child (see :func:`stop`)."""
        return not _exited(self, 0.0)

    def exit_description(self) -> str:
        """"exit code N" or "signal N" of an exited child (not reaped)."""
        code = self.proc.returncode
        if code is None:
            try:
                info = os.waitid(os.P_PID, self.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
            except ChildProcessError:
                info = None
            if info is None:
                return "unknown exit"
            killed = info.si_code in (os.CLD_KILLED, os.CLD_DUMPED)
            code = -info.si_status if killed else info.si_status
        return f"signal {-code}" if code < 0 else f"exit code {code}"

    def stderr_tail(self, n: int = 3) -> str:
        try:
            lines = self.stderr_path.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return " | ".join(lines[-n:])


def python_module(module: str, *args: str) -> list[str]:
    return [sys.executable, "-m", module, *args]


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def start(name: str, argv: list[str], workdir: Path, capture_stdout: bool = False) -> Child:
    """Start ``argv`` in its own session; its stderr goes to ``workdir/.NAME.stderr``."""
    stderr_path = workdir / f".{name}.stderr"
    err = stderr_path.open("w")
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    proc = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE if capture_stdout else subprocess.DEVNULL,
        stderr=err,
        stdin=subprocess.DEVNULL,
        text=True,
        env=env,
        start_new_session=True,
        preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
    )
    err.close()
    return Child(name, argv, proc, stderr_path, proc.stdout if capture_stdout else None)


def wait_for_output(child: Child, needle: str, timeout_s: float,
                    should_stop: Callable[[], bool] | None = None) -> str:
    """Read the child's stdout until a line contains ``needle``; return that line.

    Polls every 50 ms; ``should_stop()`` true ends the wait with
    :class:`Interrupted`.
    """
    assert child.stdout is not None
    fd = child.stdout.fileno()
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if should_stop is not None and should_stop():
            raise Interrupted
        while b"\n" in child._buffer:
            raw, child._buffer = child._buffer.split(b"\n", 1)
            line = raw.decode("utf-8", "replace") + "\n"
            child.lines.append(line)
            if needle in line:
                return line
        ready, _, _ = select.select([fd], [], [], 0.05)
        if ready:
            chunk = os.read(fd, 65536)
            if chunk:
                child._buffer += chunk
                continue
            break  # end of output: the child closed it or exited
        elif not child.alive():
            break
    raise RuntimeError(
        f"{child.name} did not start ({child.stderr_tail() or 'no output'})"
    )


class Interrupted(Exception):
    """A stop was requested (a signal) while waiting for a child."""


def stop(child: Child, grace_s: float = 3.0, end_signal: int | None = None) -> int | None:
    """``end_signal`` if given (a node's end-of-run request:
    :data:`tools.rt.realtime.END_OF_RUN_SIGNAL`), then SIGINT, then SIGTERM, then
    SIGKILL to its process group, each after ``grace_s``; always reaped.

    Returns the exit code.
    """
    first = () if end_signal is None else (end_signal,)
    for sig in (*first, signal.SIGINT, signal.SIGTERM):
        if child.proc.returncode is not None or _exited(child, 0.0):
            break
        try:
            child.proc.send_signal(sig)
        except ProcessLookupError:
            break
        if _exited(child, grace_s):
            break
    kill_group(child)
    if child.stdout is not None:
        child.stdout.close()
    return child.proc.returncode


def _exited(child: Child, timeout_s: float) -> bool:
    """True once the child has exited, without reaping it (its pid stays reserved,
    so its process group can still be signalled safely)."""
    if child.proc.returncode is not None:
        return True
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            info = os.waitid(os.P_PID, child.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
        except ChildProcessError:
            return True
        if info is not None:
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)


def kill_group(child: Child) -> None:
    """SIGKILL whatever is left of the child's process group, then reap the child."""
    if child.proc.returncode is None:
        # not reaped yet: its pid, the group's id, cannot have been reused
        try:
            os.killpg(child.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    child.proc.wait()
