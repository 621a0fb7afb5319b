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
