"""Progress on long runs: a single updating line on stderr when it is a terminal."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable


def terminal_progress(label: str, enabled: bool | None = None) -> Callable[[float], None] | None:
    """A callback ``f(fraction)`` printing ``label  42%`` on a TTY, else None."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    start = time.monotonic()
    last = [-1]

    def report(fraction: float) -> None:
        percent = int(fraction * 100)
        if percent == last[0]:
            return
        last[0] = percent
        elapsed = time.monotonic() - start
        end = "\n" if percent >= 100 else ""
        sys.stderr.write(f"\r{label} {percent:3d}%  {elapsed:6.1f} s{end}")
        sys.stderr.flush()

    return report


def case_progress(label: str, tty: bool | None = None) -> Callable[[object, float | None], None]:
    """A callback ``f(stats, eta_s)`` for case runs: ``label: 12/40 cases, 1 failed,
    ~35 s left``; one updating line on a TTY, else one line per tenth of the cases."""
    if tty is None:
        tty = sys.stderr.isatty()
    last = [-1]

    def report(stats: object, eta_s: float | None) -> None:
        done = getattr(stats, "done", 0) + getattr(stats, "skipped", 0)
        total = getattr(stats, "total", 0)
        failed = getattr(stats, "failed", 0)
        eta = f", ~{eta_s:.0f} s left" if eta_s is not None and done < total else ""
        text = f"{label}: {done}/{total} cases, {failed} failed{eta}"
        if tty:
            sys.stderr.write(f"\r{text}   " + ("\n" if done >= total else ""))
        else:
            tenth = done * 10 // max(total, 1)
            if tenth == last[0] and done < total:
                return
            last[0] = tenth
            sys.stderr.write(text + "\n")
        sys.stderr.flush()

    return report
