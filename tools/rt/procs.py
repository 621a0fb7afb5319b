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
from collections.abc import Callable, Mapping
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


def _prctl(option: int, value: int | bytes) -> None:  # pragma: no cover - in the child
    """Linux's ``prctl(option, value)``; nothing where there is none."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(option, ctypes.c_char_p(value) if isinstance(value, bytes) else value,
                   0, 0, 0)
    except (OSError, AttributeError):
        pass


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    _prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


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


#: ``CVTBENCH_HIL_START``: how hil starts its children, ``fork`` (the default on Linux) or
#: ``exec`` (a new interpreter each, as elsewhere)
START_METHOD_ENV = "CVTBENCH_HIL_START"


def fork_start_method() -> bool:
    """True where hil forks its children from itself (:func:`start_forked`): Linux, unless
    ``CVTBENCH_HIL_START=exec``."""
    method = os.environ.get(START_METHOD_ENV, "").strip().lower()
    if method == "exec":
        return False
    return hasattr(os, "fork") and sys.platform.startswith("linux")


#: the functions hil's children run, by the module of their ``python -m MODULE`` command
#: line (``tools.cli``: its ``main``; ``tools.rt.record``: its ``main``), given by the caller
Entries = Mapping[str, Callable[[list[str]], int]]


def _entry(argv: list[str], entries: Entries
           ) -> tuple[Callable[[list[str]], int], list[str]] | None:
    """The function a ``python -m MODULE ARGS`` command line runs (from ``entries``), with
    its arguments; None for any other command line."""
    if len(argv) < 3 or argv[0] != sys.executable or argv[1] != "-m":
        return None
    function = entries.get(argv[2])
    return None if function is None else (function, argv[3:])


class ForkedProcess:
    """What hil uses of ``subprocess.Popen``, for a child forked from this process
    (:func:`start_forked`): ``pid``, ``args``, ``stdout``, ``returncode``, ``poll``,
    ``wait``, ``send_signal``; the child is reaped by ``poll`` or ``wait``, as Popen's."""

    def __init__(self, pid: int, args: list[str], stdout: IO[str] | None) -> None:
        self.pid = pid
        self.args = args
        self.stdout = stdout
        self.returncode: int | None = None

    def _reaped(self, flags: int) -> int | None:
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, flags)
            except ChildProcessError:  # reaped elsewhere: its code is unknown
                self.returncode = -1
                return self.returncode
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def poll(self) -> int | None:
        return self._reaped(os.WNOHANG)

    def wait(self, timeout: float | None = None) -> int:
        if timeout is None:
            code = self._reaped(0)
            assert code is not None
            return code
        deadline = time.monotonic() + timeout
        while self.poll() is None:
            if time.monotonic() >= deadline:
                raise subprocess.TimeoutExpired(self.args, timeout)
            time.sleep(0.01)
        assert self.returncode is not None
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.returncode is None:
            os.kill(self.pid, sig)


def start_forked(name: str, argv: list[str], workdir: Path, capture_stdout: bool = False,
                 entries: Entries | None = None) -> Child:
    """:func:`start`, but for a ``python -m MODULE ...`` command line whose module has a
    function in ``entries`` (hil's: ``tools.cli``, ``tools.rt.record``) a fork of this
    process that runs that function there: what this
    process has imported and the kernels it has loaded (``tools.rt.preload``) are the
    child's at once, instead of each child importing and loading them again (in the
    emulated vcan guest three node processes took about 30 s to start on its one CPU).
    The child is set up as :func:`start`'s: a session of its own, SIGTERM when hil
    dies, stdin from /dev/null, stdout a pipe (or /dev/null), stderr the file, default
    signal handlers; it ends with the command's exit code.  Other command lines:
    :func:`start`.  Call it only from a process without other threads (a fork keeps
    the calling thread alone): ``cvtbench hil``'s main thread."""
    entry = _entry(argv, entries or {})
    if entry is None:
        return start(name, argv, workdir, capture_stdout)
    function, args = entry
    stderr_path = workdir / f".{name}.stderr"
    read_fd, write_fd = os.pipe() if capture_stdout else (-1, -1)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()  # nothing buffered here is written twice
        except (AttributeError, OSError, ValueError):
            pass
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child (its outcome is the tests' subject)
        _run_forked(function, args, argv, write_fd, stderr_path, name)
    if capture_stdout:
        os.close(write_fd)
    stdout = os.fdopen(read_fd, "r") if capture_stdout else None
    return Child(name, argv, ForkedProcess(pid, argv, stdout),  # type: ignore[arg-type]
                 stderr_path, stdout)


def _set_name(name: str) -> None:  # pragma: no cover - runs in the child
    """The process's name (``ps -o comm``, ``top``, ``pkill NAME``): 15 bytes at most."""
    _prctl(15, name.encode()[:15])  # PR_SET_NAME


def _run_forked(function: Callable[[list[str]], int], args: list[str], argv: list[str],
                stdout_fd: int, stderr_path: Path,
                name: str) -> None:  # pragma: no cover - the child
    """In the forked child: the process set up as :func:`start` sets one up, named
    ``cvtbench-NAME``, then the command; never returns."""
    code = 1
    try:
        os.setsid()
        _die_with_parent()
        _set_name(f"cvtbench-{name}")
        signal.signal(signal.SIGINT, signal.default_int_handler)
        for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGUSR1, signal.SIGUSR2):
            signal.signal(sig, signal.SIG_DFL)
        null = os.open(os.devnull, os.O_RDWR)
        err = os.open(stderr_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(null, 0)
        os.dup2(stdout_fd if stdout_fd >= 0 else null, 1)
        os.dup2(err, 2)
        for fd in {null, err, stdout_fd} - {-1, 0, 1, 2}:
            os.close(fd)
        # the streams anew on the new descriptors, line by line (as PYTHONUNBUFFERED); the
        # interpreter's own (sys.__stdout__ ...) write to the same descriptors, flushed
        # before the fork
        sys.stdin = open(0, closefd=False)  # noqa: SIM115
        sys.stdout = open(1, "w", buffering=1, closefd=False)  # noqa: SIM115
        sys.stderr = open(2, "w", buffering=1, closefd=False)  # noqa: SIM115
        sys.argv = [argv[2], *args]
        code = function(args)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if not isinstance(exc.code, int | None):
            print(exc.code, file=sys.stderr)
    except BaseException:
        import traceback  # start-up: only for a failing child

        traceback.print_exc()
        code = 1
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code if isinstance(code, int) and 0 <= code < 256 else 1)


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
