"""The watch on the host (tools/rt/hostwatch.py), which decides whether a failed
wall-clock test is run again: it must see a CPU taken from it, and say so."""

from __future__ import annotations

import os
import signal
import time

import pytest

from tools.rt.hostwatch import PAUSE_S, HostWatch

pytestmark = pytest.mark.realtime


@pytest.mark.flaky(reruns=0)  # (its own judge)
def test_a_watcher_stopped_for_60_ms_is_a_pause_of_60_ms_on_its_cpu() -> None:
    with HostWatch() as host:
        assert host.problem is None, host.problem
        before = host.pauses()
        watcher = host.pids()[0]  # the first CPU's
        stopped = time.time()
        os.kill(watcher, signal.SIGSTOP)  # as a host would: the CPU taken from it
        time.sleep(0.060)
        os.kill(watcher, signal.SIGCONT)
        time.sleep(0.050)
    new = [p for p in host.pauses() if p not in before]
    assert new, host.summary()
    pause = max(new, key=lambda p: p.late_s)
    assert pause.cpu == min(os.sched_getaffinity(0))
    assert 0.055 <= pause.late_s < 0.5, pause
    assert stopped - 0.01 <= pause.wall_s <= stopped + 0.05, (pause.wall_s, stopped)
    assert "paused a CPU" in host.summary() and host.pauses(0.5) == []
    assert PAUSE_S <= 0.05  # the 60 ms above is one the tests run again for
