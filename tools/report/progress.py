"""Feedback on long work, on stderr: tqdm bars on a terminal, nothing else.

Decisions (one for every command):

* A bar only when stderr is a terminal and ``--quiet`` is not given; in a
  pipe or a log file (CI, tests) the commands print no bar at all, so no
  output depends on a TTY.  ``case_progress`` alone also writes plain lines
  off a terminal (one per tenth of the cases): a study's log then shows how
  far it got.
* Every bar ends with its own newline when its work ends (100 %, or closed
  on an error), so the command's result line always starts a line of its own.
* :func:`announce_compiling` prints one line before the compiled kernels are
  built the first time (numba's cache is empty or stale): the first run
  spends seconds there with nothing else to show.

tqdm is a dependency (``pyproject.toml``); it is imported only when a bar is
drawn.
"""

from __future__ import annotations

import os
import shutil
import stat
import sys
from collections.abc import Callable
from typing import IO, Any

COMPILING = ("compiling the TCU and plant kernels (first run after an install or an "
             "edit: a few seconds, more on a loaded machine)...")


def _tqdm() -> Any:
    """tqdm's bar class, without its monitor thread: our bars are updated by the work
    itself (``mininterval``), and a process that draws one may fork node processes
    later (``cvtbench hil``, or a test that starts nodes as hil does): a thread left
    behind in it makes that fork unsafe."""
    from tqdm import tqdm  # start-up: tqdm only when a bar is drawn (a terminal)

    tqdm.monitor_interval = 0
    return tqdm


class Bar:
    """A callable ``f(fraction)`` over a tqdm bar of ``total`` units; it closes
    itself (newline) at ``fraction >= 1``; :meth:`close` ends it early.  The bar
    starts at the first call, so its clock and ETA are the work's own (not a
    warm-up before it)."""

    def __init__(self, label: str, total: float, unit: str, stream: IO[str],
                 auto_close: bool = True) -> None:
        self.label, self.unit, self.stream = label, unit, stream
        self.auto_close = auto_close
        self.total = float(total)
        self.bar: Any = None
        self.closed = False

    def _start(self) -> Any:
        tqdm = _tqdm()
        digits = 1 if self.total < 100 else 0
        return tqdm(total=round(self.total, 1), desc=self.label, unit=self.unit,
                    file=self.stream, leave=True, mininterval=0.2, **_size(),
                    bar_format="{desc}: {percentage:3.0f}%|{bar}| "
                               f"{{n:.{digits}f}}/{{total:.{digits}f}} "
                               "{unit} [{elapsed}<{remaining}]{postfix}")

    def __call__(self, fraction: float) -> None:
        if self.closed:
            return
        if self.bar is None:
            self.bar = self._start()
        value = round(min(max(fraction, 0.0), 1.0) * self.total, 1)
        self.bar.update(value - self.bar.n)
        if fraction >= 1.0 and self.auto_close:
            self.close()

    def resize(self, total: float) -> None:
        """What a fraction of 1 is, once the work knows (before the bar starts:
        ``simulate`` sets the drive's length in simulated seconds)."""
        if self.bar is None:
            self.total = float(total)

    def note(self, text: str) -> None:
        """What the work does now, after the bar (``writing signals.csv``)."""
        if self.closed:
            return
        if self.bar is None:
            self.bar = self._start()
        self.bar.set_postfix_str(text, refresh=True)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            if self.bar is not None:
                self.bar.close()


def _size() -> dict[str, int]:
    """tqdm's ``ncols`` and ``nrows``: the terminal's, 80 x 24 where it reports none
    (a pty without a size, where tqdm would hide its bar as "more hidden")."""
    size = shutil.get_terminal_size((80, 24))
    return {"ncols": size.columns or 80, "nrows": max(size.lines, 2) if size.lines else 24}


def _stream(stream: IO[str] | None) -> IO[str]:
    return sys.stderr if stream is None else stream


def wanted(quiet: bool = False, stream: IO[str] | None = None) -> bool:
    """A bar is drawn: not quiet and the stream is a terminal."""
    if quiet:
        return False
    isatty = getattr(_stream(stream), "isatty", None)
    return bool(isatty and isatty())


def terminal_progress(label: str, enabled: bool | None = None, total: float = 100.0,
                      unit: str = "%", stream: IO[str] | None = None,
                      auto_close: bool = True) -> Bar | None:
    """A :class:`Bar` on a terminal (or where ``enabled``), else None.  ``total``
    and ``unit``: what a fraction of 1 is (``1089``, ``"s simulated"``);
    ``auto_close`` False: open until :meth:`Bar.close` (work after the last step)."""
    if enabled is None:
        enabled = wanted(stream=stream)
    if not enabled:
        return None
    return Bar(label, total, unit, _stream(stream), auto_close)


def reading_progress(path: Any, label: str = "analyze",
                     enabled: bool | None = None, stream: IO[str] | None = None) -> Bar | None:
    """A bar over the bytes of the file ``path`` (MB), on a terminal; None
    elsewhere or for a file of unknown size (a pipe)."""
    try:
        info = os.stat(path)
    except OSError:
        return None
    if not stat.S_ISREG(info.st_mode):
        return None
    if enabled is None:
        enabled = wanted(stream=stream)
    if not enabled:
        return None
    # open until closed: after the read, its notes say what the analysis does
    return Bar(label, info.st_size / 1e6, "MB read", _stream(stream), auto_close=False)


def close(progress: Any) -> None:
    """End a bar (newline) if there is one and it is still open."""
    if progress is not None and hasattr(progress, "close"):
        progress.close()


def announce_compiling(*kernels: Any, quiet: bool = False,
                       stream: IO[str] | None = None) -> bool:
    """Print :data:`COMPILING` when one of ``kernels`` (default: all made so far)
    must be compiled before it runs (``needs_compiling`` of the project's jit helper);
    True when it printed.  Terminal or not: it is one line."""
    # start-up: numba only when a run asks (not named in full: that would stamp
    # this file as a kernel's)
    from cvtbase import jit

    if quiet or not jit.needs_compiling(*kernels):
        return False
    out = _stream(stream)
    out.write(COMPILING + "\n")
    out.flush()
    return True


def case_progress(label: str, tty: bool | None = None,
                  stream: IO[str] | None = None) -> Callable[[object, float | None], None]:
    """A callback ``f(stats, eta_s)`` for case runs: on a terminal a tqdm bar
    ``label: 12/40 cases, 1 failed, ~35 s left``; else one plain line per tenth of
    the cases (and the last)."""
    out = _stream(stream)
    if tty is None:
        tty = wanted(stream=out)
    last = [-1]
    bar: list[Any] = []

    def report(stats: object, eta_s: float | None) -> None:
        done = getattr(stats, "done", 0) + getattr(stats, "skipped", 0)
        total = getattr(stats, "total", 0)
        failed = getattr(stats, "failed", 0)
        eta = f", ~{eta_s:.0f} s left" if eta_s is not None and done < total else ""
        if tty:
            tqdm = _tqdm()
            if not bar:
                bar.append(tqdm(total=total, desc=label, unit="case", file=out, leave=True,
                                **_size(),
                                bar_format="{desc}: {n}/{total} cases{postfix} |{bar}| [{elapsed}]",
                                mininterval=0))
            b = bar[0]
            b.set_postfix_str(f"{failed} failed{eta}", refresh=False)
            b.update(done - b.n)
            if done >= total:
                b.close()
            return
        text = f"{label}: {done}/{total} cases, {failed} failed{eta}"
        tenth = done * 10 // max(total, 1)
        if tenth == last[0] and done < total:
            return
        last[0] = tenth
        out.write(text + "\n")
        out.flush()

    return report
