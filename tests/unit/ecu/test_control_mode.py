"""The control mode (calibration ``engine_request.control_mode``, DBC
``TCU_Command.ControlMode``): coordinated, the TCU asks the engine for the pedal's
power as a torque; ratio-only (the paper's set-up), the request is inactive (0 Nm,
0 kW) in every state and the TCU still places the engine speed by the ratio.  The
integer step and the float reference alike."""

from __future__ import annotations

import dataclasses

from ecu.calibration import load_calibration
from ecu.core import COORDINATED, RATIO_ONLY, TcuInputs, TcuOutputs, new_state, step
from ecu.reference import ReferenceTcu

CAL = load_calibration()
RATIO_ONLY_CAL = dataclasses.replace(
    CAL, engine_request=dataclasses.replace(CAL.engine_request, control_mode=RATIO_ONLY))


def driving(pedal: int, output_raw: int = 4000, ratio: int = 2000,
            valid: bool = True) -> TcuInputs:
    """Rolling at 1000 rpm output, engine at ratio x output (plausible)."""
    engine = ratio * output_raw // 4000
    return TcuInputs(pedal_raw=pedal, brake_raw=0, output_speed_raw=output_raw,
                     vehicle_speed_raw=round(output_raw * 0.25 / 69.0588 * 100),
                     actual_ratio_raw=ratio, engine_speed_raw=engine, inputs_valid=valid)


def run(cal: object, inputs: list[TcuInputs]) -> list[TcuOutputs]:
    state, rows = new_state(cal), []  # type: ignore[arg-type]
    for i in inputs:
        rows.append(dataclasses.replace(step(state, i, cal, TcuOutputs())))  # type: ignore[arg-type]
    return rows


SEQUENCE = ([driving(300)] * 50 + [driving(700)] * 50 + [driving(0)] * 20
            + [driving(500, valid=False)] * 20 + [driving(500)] * 200)


def test_the_shipped_calibration_is_coordinated() -> None:
    assert CAL.engine_request.control_mode == COORDINATED
    rows = run(CAL, SEQUENCE)
    assert all(r.control_mode == COORDINATED for r in rows)
    run_rows = [r for r in rows if r.tcu_state == 1]
    assert run_rows and all(r.engine_request_active == 1 for r in run_rows)
    assert max(r.engine_torque_request_raw for r in run_rows) > 0


def test_ratio_only_sends_no_engine_request_in_any_state_and_still_sets_the_ratio() -> None:
    rows = run(RATIO_ONLY_CAL, SEQUENCE)
    coordinated = run(CAL, SEQUENCE)
    assert {r.tcu_state for r in rows} >= {1, 2}  # RUN and DEGRADED both seen
    assert all(r.control_mode == RATIO_ONLY for r in rows)
    assert all(r.engine_request_active == 0 and r.engine_torque_request_raw == 0
               and r.demanded_power_raw == 0 for r in rows)
    # the ratio is still the TCU's, on the ratio-only lines (over the throttle):
    # given the coordinated mode's lines, the same set-point and line as coordinated
    # (the inertia feed-forward only ever went into the torque request)
    lines = CAL.lines
    same_lines = dataclasses.replace(RATIO_ONLY_CAL, lines=dataclasses.replace(
        lines, throttle_sporty_engine_speed_rpm=lines.sporty_engine_speed_rpm,
        throttle_economy_engine_speed_rpm=lines.economy_engine_speed_rpm))
    same = run(same_lines, SEQUENCE)
    assert [r.target_ratio_raw for r in same] == [r.target_ratio_raw for r in coordinated]
    assert [r.target_engine_speed_raw for r in same] == [
        r.target_engine_speed_raw for r in coordinated]
    assert [r.target_engine_speed_raw for r in rows] != [
        r.target_engine_speed_raw for r in coordinated]


def test_each_mode_reads_its_own_lines() -> None:
    lines = CAL.lines
    for cal, sporty, economy in (
            (CAL, lines.sporty_engine_speed_rpm, lines.economy_engine_speed_rpm),
            (RATIO_ONLY_CAL, lines.throttle_sporty_engine_speed_rpm,
             lines.throttle_economy_engine_speed_rpm)):
        for k, x in enumerate(lines.pedal_breakpoints_raw):
            row = run(cal, [driving(x)] * 3)[-1]
            assert (row.sporty_engine_speed_raw, row.economy_engine_speed_raw) == (
                sporty[k], economy[k]), (cal.engine_request.control_mode, x)


def test_the_reference_agrees_in_both_modes() -> None:
    for cal in (CAL, RATIO_ONLY_CAL):
        fixed = run(cal, SEQUENCE)
        reference = ReferenceTcu(cal)
        for k, (i, f) in enumerate(zip(SEQUENCE, fixed, strict=True)):
            ref = reference.step(i)
            assert (ref.control_mode, ref.engine_request_active) == (
                f.control_mode, f.engine_request_active), k
            if not f.engine_request_active:
                assert ref.engine_torque_request_nm == 0.0, k
