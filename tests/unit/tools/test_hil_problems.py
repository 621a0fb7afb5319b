"""``hil`` does not call a run a success that was not one (tools.rt.hil.run_problem)."""

from __future__ import annotations

from tools.rt.hil import run_problem, start_hint, with_host

END = 1_798_000_100.0  # the wall clock (epoch seconds) at the run's end
RUN_S = 100.0


def _summary(last_frame_s: float = END - 0.2, **extra: object) -> dict[str, object]:
    start = END - RUN_S - 5.0  # the TCU's first frame, before the plant's
    return {"log_start_time_s": start, "duration_s": last_frame_s - start, **extra}


def test_a_clean_run_is_a_success() -> None:
    assert run_problem(_summary(tcu_ticks_DEGRADED=0), END, RUN_S, []) is None


def test_a_recording_that_stopped_early_is_a_failure() -> None:
    problem = run_problem(_summary(END - 7.0), END, RUN_S, [])
    assert problem is not None and "stopped 7.0 s before the run's end" in problem
    assert "93.0 s into the 100.0 s run" in problem


def test_time_degraded_without_a_fault_is_a_failure() -> None:
    problem = run_problem(_summary(tcu_ticks_DEGRADED=700), END, RUN_S, [])
    assert problem is not None and "7000 ms DEGRADED" in problem
    # with a fault asked, DEGRADED is the TCU reacting to it
    assert run_problem(_summary(tcu_ticks_DEGRADED=700), END, RUN_S, ["silence@5-6"]) is None


def test_a_node_that_fell_behind_is_a_failure() -> None:
    problem = run_problem(_summary(plant_fell_behind=True, plant_deadline_misses=9358,
                                   plant_cycles=9359), END, RUN_S, [])
    assert problem is not None and "plant fell behind" in problem and "9358" in problem


def test_the_start_hint_names_the_timeout_and_the_causes() -> None:
    hint = start_hint(True, 20.0)
    assert "--start-timeout 20 s" in hint and "compiles" in hint and "emulated" in hint
    assert start_hint(False, 20.0) == ""  # a child that died says why itself


def test_a_log_on_another_clock_is_not_compared_with_the_wall_clock() -> None:
    summary = {"log_start_time_s": 0.0, "duration_s": 10.0}  # simulated time
    assert run_problem(summary, END, RUN_S, []) is None


def test_a_timing_failure_while_the_host_paused_says_so() -> None:
    problem = run_problem(_summary(tcu_ticks_DEGRADED=97), END, RUN_S, [])
    assert problem is not None
    line = "the host paused a CPU 17 times for 20 ms or more (the longest 40 ms)"
    told = with_host(problem, {"host_pauses": 17}, line)
    assert told.startswith(problem) and f"meanwhile {line}" in told
    assert "not the nodes" in told
    # no pause (or no watch): the problem as it was
    assert with_host(problem, {"host_pauses": 0}, line) == problem
    assert with_host(problem, {"host_watch": "one CPU: not watched"}, line) == problem
    # a failure not of timing is not the host's, pause or none
    stopped = run_problem(_summary(END - 7.0), END, RUN_S, [])
    assert stopped is not None and with_host(stopped, {"host_pauses": 17}, line) == stopped
