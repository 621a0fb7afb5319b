"""Wall-clock tests on a shared machine: a timing check that failed while the host paused
a CPU (:class:`tools.rt.hostwatch.HostWatch`) is run again, up to :data:`ATTEMPTS` in
all; one that failed with no such pause fails at once.

Every ``realtime`` test runs with a watch from its setup to its teardown
(tests/conftest.py) and is marked for pytest-rerunfailures with :func:`host_paused` as
its condition. A test whose timed run is a module's fixture (tests/system/test_hil.py)
watches that run itself (:func:`watched`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TypeVar

import pytest

from tools.rt.hostwatch import PAUSE_S, HostWatch

#: runs of one timing check at most (the first and two more)
ATTEMPTS = 3

WATCH = pytest.StashKey[HostWatch]()

T = TypeVar("T")


def start_watch(item: pytest.Item) -> None:
    item.stash[WATCH] = HostWatch().__enter__()


def stop_watch(item: pytest.Item) -> HostWatch | None:
    host = item.stash.get(WATCH, None)
    if host is not None:
        host.stop()
    return host


def host_paused(item: pytest.Item) -> Callable[[BaseException | None], bool]:
    """pytest-rerunfailures' condition for ``item``: its attempt failed while the host
    paused a CPU for PAUSE_S or more (said on the terminal)."""

    def condition(error: BaseException | None) -> bool:
        host = item.stash.get(WATCH, None)
        if host is None or not host.pauses():
            return False
        reporter = item.config.pluginmanager.get_plugin("terminalreporter")
        line = f"{item.nodeid}: failed while {host.summary()}: running it again"
        if reporter is not None:
            reporter.write_line(line)
        else:
            print(line, file=sys.stderr)
        return True

    return condition


@contextmanager
def watched() -> Iterator[HostWatch]:
    with HostWatch() as host:
        yield host


def attempts(run: Callable[[int], T], judge: Callable[[T], str | None]) -> T:
    """``run(attempt)`` until ``judge`` finds no problem in what it gave (None), at most
    ATTEMPTS times: again only when the host paused a CPU for PAUSE_S or more during the
    run; the last run's result otherwise (the tests judge it)."""
    for attempt in range(1, ATTEMPTS + 1):
        with watched() as host:
            result = run(attempt)
        problem = judge(result)
        if problem is None or not host.pauses() or attempt == ATTEMPTS:
            if problem is not None:
                print(f"run {attempt}: {problem} ({host.summary()})")
            return result
        print(f"run {attempt}: {problem}, while {host.summary()}; running again")
    raise AssertionError("unreachable")


__all__ = ["ATTEMPTS", "PAUSE_S", "attempts", "host_paused", "start_watch", "stop_watch"]
