"""Shared fixtures. Closed-loop runs are cached per session: they are deterministic."""

from __future__ import annotations

import fcntl
import gc
import json
import os
import tempfile
import weakref
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import can
import pytest


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile the loop's kernels missing from numba's cache once, the TCU's and the
    plant's side by side (tools/sim/warm.py), before xdist starts its workers: else
    each worker compiles the same kernels at its first simulation (a fresh clone's
    test run took 48 s longer than a warm one on 2 cores)."""
    if hasattr(session.config, "workerinput"):  # an xdist worker: the controller did it
        return
    if os.environ.get("CVTBENCH_KERNELS_WARM") == "1":
        # the caller checked the cache itself (.ci/run before the vcan guest, where
        # importing the kernels just to look costs 25 s of emulated CPU)
        return
    from tools.sim.warm import warm_kernels

    took = warm_kernels()
    if took is not None:
        print(f"\ncompiled the TCU's and the plant's kernels in {took:.1f} s (numba's cache)")


#: every python-can bus made in this process and not yet known to be shut down: the
#: check below looks at these instead of scanning the heap (``gc.get_objects()`` after a
#: full collection cost ~0.1 s a test with numba, matplotlib and dask loaded: 900 tests,
#: some 45 s of a 2-worker run)
_BUSES: weakref.WeakSet[can.BusABC] = weakref.WeakSet()
#: a bus that could not be tracked (no weak reference): then the heap is scanned
_UNTRACKED = [False]


def _tracked_new(cls: type, *args: Any, **kwargs: Any) -> Any:
    bus = object.__new__(cls)
    try:
        _BUSES.add(bus)
    except TypeError:
        _UNTRACKED[0] = True
    return bus


can.BusABC.__new__ = _tracked_new  # type: ignore[method-assign, assignment]


def close_open_buses() -> int:
    """Shut down every python-can bus of this process still open (after a collection:
    a bus only garbage held is not counted); returns how many there were."""
    if not _BUSES and not _UNTRACKED[0]:
        return 0  # no bus alive: nothing to collect or check
    gc.collect()
    candidates = (list(_BUSES) if not _UNTRACKED[0]
                  else [obj for obj in gc.get_objects() if isinstance(obj, can.BusABC)])
    open_buses = [bus for bus in candidates if not getattr(bus, "_is_shutdown", True)]
    for bus in open_buses:
        bus.shutdown()
    for bus in candidates:
        _BUSES.discard(bus)  # shut down now, or before: not looked at again
    return len(open_buses)


@pytest.fixture(autouse=True)
def _no_bus_left_open() -> Any:
    """Fail a test that leaves a python-can bus open (as python-can's own suite does)."""
    yield
    left = close_open_buses()
    assert not left, f"test left {left} bus(es) open"


@pytest.fixture(scope="session")
def sim_run(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """``sim_run(*args) -> (dir, summary)``: run ``cvtbench sim`` once per argument set."""
    from tools.cli import main

    cache: dict[tuple[str, ...], tuple[Path, dict[str, Any]]] = {}

    def run(*args: str) -> tuple[Path, dict[str, Any]]:
        if args not in cache:
            out = tmp_path_factory.mktemp("sim")
            code = main(["sim", "--out", str(out), "--no-plots", "--quiet", *args])
            assert code == 0, f"cvtbench sim {' '.join(args)} exited {code}"
            cache[args] = (out, json.loads((out / "summary.json").read_text()))
        return cache[args]

    return run


#: one lock file for every pytest process on this machine (xdist workers included)
MACHINE_LOCK = Path(tempfile.gettempdir()) / "cvtbench-tests-machine.lock"


@contextmanager
def machine(exclusive: bool) -> Iterator[None]:
    """Real-time tests measure timing: they hold the machine alone (exclusive lock),
    every other test shares it. Under ``pytest -n 2`` the other worker's simulation
    would otherwise compete for the CPU with the processes being timed."""
    with MACHINE_LOCK.open("a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


#: tests.timed: a wall-clock test that failed while the host paused a CPU is run again;
#: pytester: tests/system/test_timed_rerun.py runs a pytest session of its own
pytest_plugins = ["tests.timed", "pytester"]


@pytest.fixture(autouse=True)
def _share_the_machine(request: pytest.FixtureRequest) -> Iterator[None]:
    if request.node.get_closest_marker("realtime"):
        yield  # the test or its fixture takes the machine itself
        return
    with machine(exclusive=False):
        yield


@pytest.fixture
def whole_machine() -> Iterator[None]:
    with machine(exclusive=True):
        yield
