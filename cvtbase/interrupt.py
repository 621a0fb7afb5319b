"""Ctrl-C / SIGTERM as a request that cannot be lost.

The command's handler (:func:`tools.cli.main`) calls :func:`request` and then
raises ``KeyboardInterrupt`` as Python's own handler does.  A library that
swallows that exception (a bare ``except:`` in an import, say) would otherwise
lose the interrupt and the run would go on to its end; the SIL's loop therefore
also calls :func:`check` now and then, which raises it again while a request is
pending.
"""

from __future__ import annotations

_requested = False


def request() -> None:
    """An interrupt was asked for (a signal handler calls this)."""
    global _requested
    _requested = True


def requested() -> bool:
    """True once an interrupt was asked for in this process."""
    return _requested


def check() -> None:
    """Raise ``KeyboardInterrupt`` if an interrupt was asked for."""
    if _requested:
        raise KeyboardInterrupt


def reset() -> None:
    """Forget a request (tests, and programs that run the command more than once)."""
    global _requested
    _requested = False
