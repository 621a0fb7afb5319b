"""The rule for wall-clock tests (tests/timed.py), in a pytest run of its own: a test
that failed while the host paused a CPU is run again; one that failed with no pause
fails at once, run once; one that fails every time fails after its third run."""

from __future__ import annotations

from pathlib import Path

import pytest

pytestmark = pytest.mark.realtime

ROOT = Path(__file__).resolve().parents[2]

TESTS = '''
import os, signal, time
from pathlib import Path
import pytest
from tests.timed import WATCH

pytestmark = pytest.mark.realtime

def runs(name):
    path = Path(name)
    n = int(path.read_text()) if path.exists() else 0
    path.write_text(str(n + 1))
    return n + 1

def hold_the_watcher(request):
    pid = request.node.stash[WATCH].pids()[0]
    os.kill(pid, signal.SIGSTOP)  # as the host would take its CPU: 60 ms
    time.sleep(0.060)
    os.kill(pid, signal.SIGCONT)
    time.sleep(0.050)

def test_failed_while_paused(request):
    if runs("paused.txt") == 1:
        hold_the_watcher(request)
        assert False, "late"

def test_failed_with_no_pause():
    runs("plain.txt")
    assert False, "our own"

def test_always_failed_while_paused(request):
    runs("always.txt")
    hold_the_watcher(request)
    assert False, "every run"

@pytest.mark.flaky(reruns=0)
def test_opted_out_paused(request):
    runs("opted.txt")
    hold_the_watcher(request)
    assert False, "judged elsewhere"
'''


@pytest.mark.flaky(reruns=0)  # (its own judge)
def test_a_failure_during_a_host_pause_runs_again_and_others_do_not(
        pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch) -> None:
    from tools.rt.hostwatch import HostWatch

    with HostWatch() as host:
        if host.problem and "permission" in host.problem:
            pytest.skip(host.problem)  # (real-time scheduling needs root or CAP_SYS_NICE)
    monkeypatch.setenv("PYTHONPATH", str(ROOT))
    # SIGSTOP stands in for the host here: its pause has no time stolen from the CPU
    monkeypatch.setenv("CVTBENCH_TIMED_ANY_PAUSE", "1")
    pytester.makeini("[pytest]\nmarkers =\n    realtime: wall-clock\n")
    pytester.makepyfile(test_rule=TESTS)
    result = pytester.runpytest_subprocess("-p", "tests.timed", "-p", "no:cacheprovider",
                                           "-m", "realtime", "-rA")
    outcomes = result.parseoutcomes()
    assert (outcomes.get("passed"), outcomes.get("failed"), outcomes.get("rerun")) == (1, 3, 3), \
        result.stdout.str()
    assert (pytester.path / "paused.txt").read_text() == "2"
    assert (pytester.path / "plain.txt").read_text() == "1"
    assert (pytester.path / "opted.txt").read_text() == "1"
    assert (pytester.path / "always.txt").read_text() == "3"
    out = result.stdout.str()
    assert "test_failed_while_paused: run 1 failed (AssertionError: ['late" in out, out
    assert "test_always_failed_while_paused: run 2 failed" in out
    assert "test_always_failed_while_paused: run 3 failed" in out and "its last run of 3" in out
    # (the stand-in's pause, with no time stolen, as the watch reports it)
    assert "1 more with no time stolen (not the host's)" in out, out
    # a failed test's report says what the host did meanwhile
    assert "host watch" in out and "the host paused no CPU for 20 ms or more" in out, out
