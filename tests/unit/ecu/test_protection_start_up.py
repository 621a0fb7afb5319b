"""Engine protection before the first valid inputs: no estimate, nothing narrows.

On a real bus the TCU may start seconds before the plant. An over-speed bound
that rose from power-on (the speed "unknown" since then) had narrowed the
protection window to the bottom of the ratio range after ~9 s, INIT held the
command there, and the vehicle launched at 0.974 (``cvtbench hil`` on the bus
server).  Both implementations: the integer step and the float reference.
"""

from __future__ import annotations

from ecu.calibration import load_calibration
from ecu.core import INIT, RUN, TcuInputs, TcuOutputs, new_state, step
from ecu.reference import ReferenceTcu
from tests.plausible import make_plausible

CAL = load_calibration()


def test_no_inputs_for_a_minute_leave_the_whole_range_and_the_initial_command() -> None:
    state, out = new_state(CAL), TcuOutputs()
    ref = ReferenceTcu(CAL)
    for _ in range(6000):
        step(state, TcuInputs(), CAL, out)
        r = ref.step(TcuInputs())
        assert out.tcu_state == INIT and r.tcu_state == INIT
        assert out.ratio_limit_max_raw == CAL.ratio.max_raw
        assert r.ratio_limit_max == CAL.ratio.max_raw / 1000.0
        assert out.ratio_command_raw == CAL.ratio.initial_raw
        assert r.ratio_command == CAL.ratio.initial_raw / 1000.0


def test_the_first_valid_inputs_set_the_estimate_and_the_launch_is_at_the_launch_ratio() -> None:
    state, out = new_state(CAL), TcuOutputs()
    ref = ReferenceTcu(CAL)
    for _ in range(1000):  # 10 s without a plant
        step(state, TcuInputs(), CAL, out)
        ref.step(TcuInputs())
    inp = make_plausible(TcuInputs(pedal_raw=1000, output_speed_raw=0, actual_ratio_raw=4714,
                                   inputs_valid=True))
    step(state, inp, CAL, out)
    r = ref.step(inp)
    assert out.tcu_state == RUN and r.tcu_state == RUN
    assert out.ratio_command_raw == CAL.ratio.launch_raw
    assert abs(r.ratio_command - CAL.ratio.launch_raw / 1000.0) < 1e-9
    # at rest, unqualified yet: the estimate (0) rises while not trusted, from 0, not
    # from 10 s of growth
    assert out.ratio_limit_max_raw == CAL.ratio.max_raw


def test_at_40_kmh_the_first_inputs_bound_the_command_at_once() -> None:
    # a TCU that starts while the vehicle rolls at 40 km/h: the first inputs set the
    # estimate, the over-speed limit follows from them
    state, out = new_state(CAL), TcuOutputs()
    output_raw = round(40.0 * 69.0588 * 4)
    inp = make_plausible(TcuInputs(pedal_raw=1000, output_speed_raw=output_raw,
                                   actual_ratio_raw=975, inputs_valid=True))
    step(state, inp, CAL, out)
    assert out.ratio_limit_max_raw <= CAL.engine.limit_rpm * 4000 // output_raw + 1
