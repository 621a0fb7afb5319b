"""Child processes for ``cvtbench hil``: start, watch, stop cleanly.

Children are stopped with SIGINT first (every cvtbench subcommand and
``python -m can.logger`` flush and close their files on it), then SIGTERM,
then SIGKILL, each after a grace period.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO


@dataclass
class Child:
    name: str
    argv: list[str]
    proc: subprocess.Popen[str]
    stderr_path: Path
    stdout: IO[str] | None = None
    expected_exit: bool = False
    lines: list[str] = field(default_factory=list)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stderr_tail(self, n: int = 3) -> str:
        try:
            lines = self.stderr_path.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return " | ".join(lines[-n:])


def python_module(module: str, *args: str) -> list[str]:
    return [sys.executable, "-m", module, *args]


def start(name: str, argv: list[str], workdir: Path, capture_stdout: bool = False) -> Child:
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
    )
    err.close()
    return Child(name, argv, proc, stderr_path, proc.stdout if capture_stdout else None)


def wait_for_output(child: Child, needle: str, timeout_s: float) -> str:
    """Read the child's stdout until a line contains ``needle``; return that line."""
    assert child.stdout is not None
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = child.stdout.readline()
        if line:
            child.lines.append(line)
            if needle in line:
                return line
        elif not child.alive():
            break
    raise RuntimeError(
        f"{child.name} did not start ({child.stderr_tail() or 'no output'})"
    )


def stop(child: Child, grace_s: float = 3.0) -> int | None:
    """SIGINT, then SIGTERM, then SIGKILL; returns the exit code."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if not child.alive():
            break
        try:
            child.proc.send_signal(sig)
        except ProcessLookupError:
            break
        try:
            child.proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            continue
    if child.stdout is not None:
        child.stdout.close()
    return child.proc.poll()
