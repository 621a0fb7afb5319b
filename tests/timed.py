"""Wall-clock tests on a shared machine: a test that failed, for whatever reason, while
the host paused a CPU for PAUSE_S or more (:class:`tools.rt.hostwatch.HostWatch`: a
watcher late with half of that or more of its CPU's time stolen meanwhile) is run again, up to
:data:`ATTEMPTS` in all; one that failed with no such pause fails at once. So a fault
of ours that shows only now and then could pass while the host pauses the machine;
one that shows every time, or without a pause, fails.

Every ``realtime`` test runs with a watch from its setup to its teardown (the hooks
below, which tests/conftest.py takes; elsewhere a plugin: ``-p tests.timed``) and is
marked for pytest-rerunfailures with :func:`host_paused` as its condition. A test whose
timed run is a module's fixture (tests/system/test_hil.py) has that fixture judge and
run it again itself (:func:`attempts`).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from typing import Any, TypeVar

import pytest

from tools.rt.hostwatch import PAUSE_S, HostWatch

#: runs of one timing check at most (the first and two more)
ATTEMPTS = 3

WATCH = pytest.StashKey[HostWatch]()

T = TypeVar("T")


#: ``CVTBENCH_TIMED_ANY_PAUSE=1``: any pause of the watcher counts, its CPU's time stolen
#: or not (tests/system/test_timed_rerun.py stands in for the host with SIGSTOP)
ANY_PAUSE = "CVTBENCH_TIMED_ANY_PAUSE"


def paused(host: HostWatch) -> bool:
    """The host paused a CPU for PAUSE_S or more during the watch."""
    return bool(host.pauses(hosts=None if os.environ.get(ANY_PAUSE) == "1" else True))


def start_watch(item: pytest.Item) -> None:
    host = item.stash[WATCH] = HostWatch()  # (kept first: a stop reaches a half start)
    host.start()


def stop_watch(item: pytest.Item) -> HostWatch | None:
    host = item.stash.get(WATCH, None)
    if host is not None:
        host.stop()
    return host


def say(config: pytest.Config, line: str) -> None:
    """A line on the terminal, not captured with a test's output."""
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line(line)
    else:
        print(line, file=sys.stderr)


def host_paused(item: pytest.Item) -> Callable[[BaseException | None], bool]:
    """pytest-rerunfailures' condition for ``item``: its attempt failed while the host
    paused a CPU for PAUSE_S or more (said on the terminal)."""

    def condition(error: BaseException | None) -> bool:
        host = item.stash.get(WATCH, None)
        if host is None or not paused(host):
            return False
        if error is None:  # (asked of every attempt: one that passed has no error)
            return True
        what = f"{type(error).__name__}: {str(error).strip().splitlines()[:1]}"
        run = getattr(item, "execution_count", 1)  # (pytest-rerunfailures counts them)
        then = "running it again" if run < ATTEMPTS else f"its last run of {ATTEMPTS}"
        say(item.config, f"{item.nodeid}: run {run} failed ({what}) while {host.summary()}: "
                         f"{then}")
        return True

    return condition


def attempts(config: pytest.Config, run: Callable[[int], T],
             judge: Callable[[T], str | None], host_paused: Callable[[T], bool]) -> T:
    """``run(attempt)`` until ``judge`` finds no problem in what it gave (None), at most
    ATTEMPTS times: again only when ``host_paused`` says the host paused a CPU for
    PAUSE_S or more during that run (hil's own watch: summary.json's ``host_pauses``);
    the last run's result otherwise (the tests judge it). Each run again is said on the
    terminal."""
    for attempt in range(1, ATTEMPTS + 1):
        result = run(attempt)
        problem = judge(result)
        if problem is None or not host_paused(result) or attempt == ATTEMPTS:
            return result
        say(config, f"run {attempt}: {problem}, while the host paused a CPU; running again")
    raise AssertionError("unreachable")


def _realtime(item: pytest.Item) -> bool:
    return item.get_closest_marker("realtime") is not None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Every wall-clock test is run again (up to tests.timed.ATTEMPTS in all) when it
    failed while the host paused a CPU: pytest-rerunfailures with that condition."""
    if config.option.usepdb:
        return  # (pytest-rerunfailures refuses --pdb with reruns: the debugger instead)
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


__all__ = ["ATTEMPTS", "PAUSE_S", "attempts", "host_paused", "paused", "pytest_collection_modifyitems",
           "pytest_runtest_makereport", "pytest_runtest_setup", "pytest_runtest_teardown"]
