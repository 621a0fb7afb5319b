"""The watch on the host (tools/rt/hostwatch.py), which decides whether a failed
wall-clock test is run again: it must see a CPU taken from it, and tell the host's
pause (its CPU's time stolen meanwhile) from one of ours."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tools.rt.hostwatch import PAUSE_S, HostWatch

pytestmark = pytest.mark.realtime


def _watching() -> HostWatch:
    host = HostWatch().start()
    if host.problem and "permission" in host.problem:
        pytest.skip(host.problem)  # (real-time scheduling needs root or CAP_SYS_NICE)
    assert host.problem is None, host.problem
    return host


@pytest.mark.flaky(reruns=0)  # (its own judge)
def test_a_watcher_held_for_60_ms_is_a_pause_of_ours_not_the_hosts() -> None:
    host = _watching()
    try:
        before = host.pauses(hosts=None)
        watcher = host.pids()[0]  # the first CPU's
        stopped = time.time()
        os.kill(watcher, signal.SIGSTOP)  # held by us: no time stolen from its CPU
        time.sleep(0.060)
        os.kill(watcher, signal.SIGCONT)
        time.sleep(0.050)
    finally:
        host.stop()
    new = [p for p in host.pauses(hosts=None) if p not in before]
    assert new, host.summary()
    pause = max(new, key=lambda p: p.late_s)
    assert pause.cpu == min(os.sched_getaffinity(0))
    assert 0.055 <= pause.late_s < 0.5, pause
    assert stopped - 0.01 <= pause.wall_s <= stopped + 0.05, (pause.wall_s, stopped)
    assert PAUSE_S <= 0.05  # a pause the rule would look at
    # /proc/stat: the host stole little or no time from that CPU while we held the
    # watcher (a busy host may take a tick of it), not half of the pause
    assert pause.stolen_s < pause.late_s / 2 and not pause.hosts, pause
    assert pause not in host.pauses() and pause in host.pauses(hosts=False)
    assert "with no time stolen (not the host's)" in host.summary()


def test_a_watcher_whose_parent_is_not_the_one_named_ends_at_once(tmp_path: Path) -> None:
    """(a parent that ended while its watcher started: the watcher does not run on)"""
    done = subprocess.run([sys.executable, "-m", "tools.rt.hostwatch", "--cpu", "0",
                           "--file", str(tmp_path / "p.txt"), "--parent", "1"],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    assert not (tmp_path / "p.txt").exists()
