"""The speed-dynamics check on the integer step: each speed within what the bus can do."""

from __future__ import annotations

from ecu.calibration import load_calibration
from ecu.core import DEGRADED, PLAUSIBILITY_DYNAMICS, RUN, TcuInputs, TcuOutputs, new_state, step
from tests.plausible import make_plausible

CAL = load_calibration()
PL = CAL.plausibility
#: 40 km/h in output speed raw (0.25 rpm)
CRUISE_RAW = 11040


def drive(speeds: list[int], brake_raw: int = 0, valid: list[bool] | None = None,
          ratio_raw: int = 1000, follow: bool = False) -> list[TcuOutputs]:
    """Steps at a locked ratio (``follow``: the command's, an actuator without lag) with
    the output speed of each step (all three speeds agreeing, as make_plausible sets
    them)."""
    state, outs = new_state(CAL), []
    for k, speed in enumerate(speeds):
        if follow and outs:
            ratio_raw = outs[-1].ratio_command_raw
        inp = make_plausible(TcuInputs(inputs_valid=valid[k] if valid else True,
                                       actual_ratio_raw=ratio_raw, output_speed_raw=speed,
                                       brake_raw=brake_raw, pedal_raw=1000))
        out = step(state, inp, CAL, TcuOutputs())
        outs.append(out)
    return outs


def flagged(outs: list[TcuOutputs]) -> list[int]:
    return [k for k, o in enumerate(outs) if o.implausible & PLAUSIBILITY_DYNAMICS]


def test_all_three_speeds_jumping_to_a_fraction_together_are_caught_in_the_debounce() -> None:
    outs = drive([CRUISE_RAW] * 100 + [CRUISE_RAW * 6 // 10] * 100)
    assert flagged(outs)[0] == 100 + PL.debounce_steps - 1
    assert outs[102].tcu_state == DEGRADED
    # held at the lie, it stays implausible: coasting the bus loses 6 raw per step
    assert flagged(outs)[-1] == 199


def test_braking_at_the_service_brakes_rate_is_plausible_coasting_at_it_is_not() -> None:
    fall = PL.coast_fall_max_raw_per_step + PL.brake_fall_max_raw_per_step - 5
    speeds = [CRUISE_RAW] * 50 + [CRUISE_RAW - fall * k for k in range(1, 100)]
    assert flagged(drive(speeds, brake_raw=1000)) == []
    assert flagged(drive(speeds, brake_raw=0)) != []


def test_accelerating_faster_than_the_bus_can_is_implausible() -> None:
    rise = PL.speed_rise_max_raw_per_step
    ok = [4000] * 50 + [4000 + (rise - 2) * k for k in range(1, 100)]
    fast = [4000] * 50 + [4000 + (rise + PL.speed_step_tolerance_raw + 5) * k
                          for k in range(1, 100)]
    assert flagged(drive(ok)) == []
    assert flagged(drive(fast)) != []


def test_after_missing_frames_the_speed_may_have_moved_as_far_as_the_bus_could() -> None:
    # 2 s without frames: 40 km/h -> 0 at full brake (1.6 s) was possible
    valid = [True] * 100 + [False] * 200 + [True] * 100
    outs = drive([CRUISE_RAW] * 300 + [0] * 100, valid=valid)
    assert flagged(outs) == []
    # 0.5 s without frames: it was not
    valid = [True] * 100 + [False] * 50 + [True] * 250
    outs = drive([CRUISE_RAW] * 150 + [0] * 250, valid=valid)
    assert flagged(outs) != []


def test_the_over_speed_bound_opens_no_faster_than_the_bus_can_brake() -> None:
    # the lie held at 0: DEGRADED; the window's highest ratio stays at what the last
    # plausible speed allows, never the launch ratio the lie would ask for
    outs = drive([CRUISE_RAW] * 100 + [0] * 300, ratio_raw=CAL.ratio.initial_raw, follow=True)
    assert outs[99].tcu_state == RUN
    assert outs[110].tcu_state == DEGRADED
    assert max(o.ratio_limit_max_raw for o in outs[100:]) <= outs[99].ratio_limit_max_raw
