"""The fixed-point step agrees with the float reference: ratio within 0.005, same modes.

Each TCU drives its own copy of a synthetic response: the output speed
follows the pedal open loop (first order, 4 s), the actual ratio follows that
TCU's own command (first order, 0.1 s like the plant's actuator, quantised to
0.001 like the bus), vehicle and engine speed consistent with them (the
plausibility checks pass), except where a test makes a signal lie.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ecu.calibration import load_calibration
from ecu.core import TcuInputs, TcuOutputs, new_state, step
from ecu.reference import ReferenceTcu
from tests.mixed_driver import mixed_driver

CAL = load_calibration()
DT_S = 0.01
RATIO_TOLERANCE = 0.005
RPM_PER_KMH = CAL.plausibility.output_per_vehicle_speed_q12 * 25 / 4096


def pedal_trace(points: list[tuple[float, float]], duration_s: float) -> list[float]:
    """Piecewise-linear pedal (%) through ``(time_s, pedal_pct)`` points."""
    out = []
    for k in range(int(round(duration_s / DT_S))):
        t = k * DT_S
        pct = points[-1][1]
        for (t0, p0), (t1, p1) in zip(points, points[1:], strict=False):
            if t0 <= t < t1:
                pct = p0 + (p1 - p0) * (t - t0) / (t1 - t0)
                break
        out.append(pct)
    return out


class Response:
    """Output speed from the pedal, actual ratio from the command."""

    def __init__(self) -> None:
        self.output_speed_rpm = 0.0
        self.actual_ratio = CAL.ratio.initial_raw / 1000.0

    def inputs(self, pedal_pct: float, valid: bool) -> TcuInputs:
        return TcuInputs(
            pedal_raw=round(pedal_pct * 10),
            output_speed_raw=round(self.output_speed_rpm * 4),
            actual_ratio_raw=round(self.actual_ratio * 1000),
            vehicle_speed_raw=round(self.output_speed_rpm / RPM_PER_KMH * 100),
            engine_speed_raw=round(max(self.actual_ratio * self.output_speed_rpm, 700.0)),
            inputs_valid=valid,
        )

    def advance(self, pedal_pct: float, command: float) -> None:
        self.output_speed_rpm += (pedal_pct * 25.0 - self.output_speed_rpm) * DT_S / 4.0
        self.actual_ratio += (command - self.actual_ratio) * DT_S / 0.1


#: the worst engine torque request and target probability differences seen by compare
WORST: dict[str, float] = {}


def compare(pedals: list[float], valid: list[bool] | None = None) -> tuple[float, int, int]:
    """Run both; return (max ratio difference, mode mismatches, sporty steps); the
    worst torque request (relative to 1 % of the request, at least 1 Nm) and
    probability differences in :data:`WORST`."""
    state, out = new_state(CAL), TcuOutputs()
    reference = ReferenceTcu(CAL)
    fixed_plant, float_plant = Response(), Response()
    worst, mismatches, sporty = 0.0, 0, 0
    WORST.update(torque=0.0, probability=0.0)
    for k, pedal in enumerate(pedals):
        ok = valid[k] if valid else True
        step(state, fixed_plant.inputs(pedal, ok), CAL, out)
        ref = reference.step(float_plant.inputs(pedal, ok))
        fixed_cmd = out.ratio_command_raw / 1000.0
        worst = max(worst, abs(fixed_cmd - ref.ratio_command))
        mismatches += out.drive_mode != ref.drive_mode or out.tcu_state != ref.tcu_state
        sporty += out.drive_mode == 2
        torque = out.engine_torque_request_raw / 10.0
        mismatches += out.engine_request_active != ref.engine_request_active
        WORST["torque"] = max(WORST["torque"], abs(torque - ref.engine_torque_request_nm)
                              / max(1.0, 0.01 * ref.engine_torque_request_nm))
        WORST["probability"] = max(WORST["probability"], abs(
            out.target_probability_raw / 1000.0 - ref.target_probability))
        fixed_plant.advance(pedal, fixed_cmd)
        float_plant.advance(pedal, ref.ratio_command)
    return worst, mismatches, sporty


SCENARIOS = {
    "launch_and_steady": [(0, 0), (1, 0), (2, 35), (60, 35)],
    "tip_ins": [(0, 20), (5, 20), (5.3, 60), (12, 60), (12.2, 25), (20, 25), (20.4, 90),
                (24, 90), (25, 40), (40, 40)],
    "slow_ramps": [(0, 10), (20, 75), (30, 75), (50, 12), (60, 12)],
    "pedal_edges": [(0, 10), (4, 10), (4.01, 30.1), (8, 30.1), (8.8, 50.2), (14, 80),
                    (20, 80), (20.01, 80.1), (25, 50)],
}


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_fixed_point_ratio_within_0_005_and_modes_identical(name: str) -> None:
    pedals = pedal_trace(SCENARIOS[name], SCENARIOS[name][-1][0])
    worst, mismatches, _ = compare(pedals)
    assert mismatches == 0
    assert worst <= RATIO_TOLERANCE
    assert WORST["torque"] <= 1.0  # within 1 % (or 1 Nm) of the float request
    assert WORST["probability"] <= 0.002


def test_agreement_on_a_mixed_driver() -> None:
    """Sporty episodes (held above 80 %, repeated tip-ins) between economy driving, the
    dwell holding some sporty selections back: p back-dated alike in both."""
    driver = mixed_driver(0.6, 100.0)
    pedals = driver.pedal(np.arange(10000) * DT_S).tolist()
    worst, mismatches, sporty = compare(pedals)
    assert mismatches == 0 and worst <= RATIO_TOLERANCE and sporty > 0
    assert WORST["probability"] <= 0.002


def test_agreement_through_input_loss_and_recovery() -> None:
    pedals = pedal_trace(SCENARIOS["tip_ins"], 40.0)
    valid = [not (1000 <= k < 1150 or 2500 <= k < 2504) for k in range(len(pedals))]
    worst, mismatches, sporty = compare(pedals, valid)
    assert mismatches == 0
    assert worst <= RATIO_TOLERANCE
    assert sporty > 0


def test_comparison_detects_a_different_algorithm() -> None:
    # a reference with another PI gain must fail the tolerance: the check has teeth
    other = dataclasses.replace(CAL, pi=dataclasses.replace(CAL.pi, kp_q8=CAL.pi.kp_q8 * 8))
    state, out = new_state(CAL), TcuOutputs()
    reference = ReferenceTcu(other)
    fixed_plant, float_plant = Response(), Response()
    worst = 0.0
    for pedal in pedal_trace(SCENARIOS["tip_ins"], 25.0):
        step(state, fixed_plant.inputs(pedal, True), CAL, out)
        ref = reference.step(float_plant.inputs(pedal, True))
        worst = max(worst, abs(out.ratio_command_raw / 1000.0 - ref.ratio_command))
        fixed_plant.advance(pedal, out.ratio_command_raw / 1000.0)
        float_plant.advance(pedal, ref.ratio_command)
    assert worst > RATIO_TOLERANCE


def test_agreement_on_supervision_a_late_plant_and_a_stuck_actuator() -> None:
    # 10 s without inputs (no speed estimate: nothing narrows), then driving; from 30 s
    # the actual ratio sticks for 2 s: both flag the ratio check in the same steps and
    # keep the same protection window
    pedals = pedal_trace(SCENARIOS["tip_ins"], 40.0)
    state, out = new_state(CAL), TcuOutputs()
    reference = ReferenceTcu(CAL)
    fixed_plant, float_plant = Response(), Response()
    flagged, worst_limit = 0, 0.0
    for k, pedal in enumerate(pedals):
        valid = k >= 1000
        if 3000 <= k < 3200:  # stuck: the plants stop following
            fixed_plant.actual_ratio = float_plant.actual_ratio = 2.0
        fixed_in, float_in = fixed_plant.inputs(pedal, valid), float_plant.inputs(pedal, valid)
        step(state, fixed_in, CAL, out)
        ref = reference.step(float_in)
        assert out.implausible == ref.implausible, k
        assert out.tcu_state == ref.tcu_state, k
        flagged += out.implausible != 0
        worst_limit = max(worst_limit, abs(out.ratio_limit_max_raw / 1000.0 - ref.ratio_limit_max))
        if k < 1000:
            assert out.ratio_limit_max_raw == CAL.ratio.max_raw
        fixed_plant.advance(pedal, out.ratio_command_raw / 1000.0)
        float_plant.advance(pedal, ref.ratio_command)
    assert flagged > 0
    assert worst_limit <= RATIO_TOLERANCE


def test_agreement_on_speeds_that_lie_together() -> None:
    # from 20 s all three speeds read 0 for 3 s (consistent with each other, not with
    # physics): both flag speed_dynamics in the same steps, go DEGRADED alike, and
    # keep the same protection window (the over-speed bound opening at the brake's rate)
    pedals = pedal_trace(SCENARIOS["tip_ins"], 30.0)
    state, out = new_state(CAL), TcuOutputs()
    reference = ReferenceTcu(CAL)
    fixed_plant, float_plant = Response(), Response()
    flagged, worst_limit = 0, 0.0
    for k, pedal in enumerate(pedals):
        fixed_in, float_in = fixed_plant.inputs(pedal, True), float_plant.inputs(pedal, True)
        if 2000 <= k < 2300:
            for inp in (fixed_in, float_in):
                inp.output_speed_raw = inp.vehicle_speed_raw = inp.engine_speed_raw = 0
        step(state, fixed_in, CAL, out)
        ref = reference.step(float_in)
        assert out.implausible == ref.implausible, k
        assert out.tcu_state == ref.tcu_state, k
        flagged += (out.implausible & 8) != 0
        worst_limit = max(worst_limit, abs(out.ratio_limit_max_raw / 1000.0 - ref.ratio_limit_max))
        fixed_plant.advance(pedal, out.ratio_command_raw / 1000.0)
        float_plant.advance(pedal, ref.ratio_command)
    assert flagged >= 290  # from the debounce on, the whole lie
    assert worst_limit <= RATIO_TOLERANCE
