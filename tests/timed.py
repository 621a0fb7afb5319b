"""Wall-clock tests on a shared machine: a timing check that failed while the host paused
a CPU (:class:`tools.rt.hostwatch.HostWatch`) is run again, up to :data:`ATTEMPTS` in
all; one that failed with no such pause fails at once.

Every ``realtime`` test runs with a watch from its setup to its teardown (the hooks
below, which tests/conftest.py takes; elsewhere a plugin: ``-p tests.timed``) and is
marked for pytest-rerunfailures with :func:`host_paused` as its condition. A test whose
timed run is a module's fixture (tests/system/test_hil.py) has that fixture judge and
run it again itself (:func:`attempts`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, TypeVar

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
        if error is None:  # (asked of every attempt: one that passed has no error)
            return True
        reporter = item.config.pluginmanager.get_plugin("terminalreporter")
        what = f"{type(error).__name__}: {str(error).strip().splitlines()[:1]}"
        line = f"{item.nodeid}: failed ({what}) while {host.summary()}: running it again"
        if reporter is not None:
            reporter.write_line(line)
        else:
            print(line, file=sys.stderr)
        return True

    return condition


def attempts(run: Callable[[int], T], judge: Callable[[T], str | None]) -> T:
    """``run(attempt)`` until ``judge`` finds no problem in what it gave (None), at most
    ATTEMPTS times: again only when the host paused a CPU for PAUSE_S or more during the
    run; the last run's result otherwise (the tests judge it)."""
    for attempt in range(1, ATTEMPTS + 1):
        with HostWatch() as host:
            result = run(attempt)
        problem = judge(result)
        if problem is None or not host.pauses() or attempt == ATTEMPTS:
            if problem is not None:
                print(f"run {attempt}: {problem} ({host.summary()})")
            return result
        print(f"run {attempt}: {problem}, while {host.summary()}; running again")
    raise AssertionError("unreachable")


def _realtime(item: pytest.Item) -> bool:
    return item.get_closest_marker("realtime") is not None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Every wall-clock test is run again (up to tests.timed.ATTEMPTS in all) when it
    failed while the host paused a CPU: pytest-rerunfailures with that condition."""
    for item in items:
        if _realtime(item) and item.get_closest_marker("flaky") is None:
            item.add_marker(pytest.mark.flaky(reruns=ATTEMPTS - 1, condition=host_paused(item)))


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    """A wall-clock test's watch on the host starts before its fixtures (a module's timed
    run among them) and ends after their teardown."""
    if _realtime(item):
        start_watch(item)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None) -> Any:
    try:
        return (yield)
    finally:
        if _realtime(item):
            stop_watch(item)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Any:
    """A failed wall-clock test's report says what the host did meanwhile."""
    report = yield
    if report.failed and _realtime(item):
        host = item.stash.get(WATCH, None)
        if host is not None:
            report.sections.append(("host watch", host.summary()))
    return report


__all__ = ["ATTEMPTS", "PAUSE_S", "attempts", "host_paused", "pytest_collection_modifyitems",
           "pytest_runtest_makereport", "pytest_runtest_setup", "pytest_runtest_teardown"]
