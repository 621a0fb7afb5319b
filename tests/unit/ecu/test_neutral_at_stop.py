"""Neutral at standstill (ecu.core ``_neutral_at_stop``): the forward clutch released
while the vehicle stands braked with the pedal released, engaged again the step
either changes; the engine request asks 0 Nm while released and for the clutch's
fill time after.  The integer step and the float reference alike."""

from __future__ import annotations

import dataclasses

from ecu.calibration import load_calibration
from ecu.core import TcuInputs, TcuOutputs, new_state, step
from ecu.reference import ReferenceTcu

CAL = load_calibration()
NAS = CAL.neutral_at_stop


def standstill(pedal: int, brake: int, valid: bool = True) -> TcuInputs:
    """Standing at the launch ratio, engine at idle (the plausibility checks pass)."""
    return TcuInputs(pedal_raw=pedal, brake_raw=brake, output_speed_raw=0, vehicle_speed_raw=0,
                     actual_ratio_raw=CAL.ratio.launch_raw, engine_speed_raw=700,
                     inputs_valid=valid)


def run(cal: object, inputs: list[TcuInputs]) -> list[TcuOutputs]:
    state, rows = new_state(cal), []  # type: ignore[arg-type]
    for i in inputs:
        out = step(state, i, cal, TcuOutputs())  # type: ignore[arg-type]
        rows.append(dataclasses.replace(out))
    return rows


def test_released_after_the_delay_engaged_at_once_and_the_engine_held_for_the_fill() -> None:
    braked, go = standstill(0, 300), standstill(400, 0)  # 30 % brake; then 40 % pedal
    n = NAS.delay_steps + 50
    rows = run(CAL, [braked] * n + [go] * (NAS.fill_steps + 20))
    assert rows[5].tcu_state == 1  # RUN from the start (valid inputs)
    released = [r.neutral_request for r in rows]
    first = released.index(1)
    # the delay counts from the first step in RUN: within a step or two of delay_steps
    assert NAS.delay_steps - 1 <= first <= NAS.delay_steps + 2, first
    assert all(released[first:n]) and not any(released[n:])  # engaged the step the pedal moves
    torque = [r.engine_torque_request_raw for r in rows]
    assert all(t == 0 for t in torque[n:n + NAS.fill_steps])  # idle while the clutch fills
    assert all(t > 0 for t in torque[n + NAS.fill_steps:])  # then the pedal's demand
    assert NAS.fill_steps == 30 and NAS.delay_steps == 100


def test_not_without_the_brake_nor_moving_nor_outside_run_nor_disabled() -> None:
    n = NAS.delay_steps + 50
    assert not any(r.neutral_request for r in run(CAL, [standstill(0, 0)] * n))  # no brake
    assert not any(r.neutral_request for r in run(CAL, [standstill(30, 300)] * n))  # pedal 3 %
    rolling = dataclasses.replace(standstill(0, 300), output_speed_raw=NAS.output_speed_max_raw
                                  + 1, vehicle_speed_raw=1)
    assert not any(r.neutral_request for r in run(CAL, [rolling] * n))
    # inputs lost: DEGRADED, engaged at once, no hold
    rows = run(CAL, [standstill(0, 300)] * n + [standstill(0, 300, valid=False)] * 20)
    assert rows[n - 1].neutral_request == 1
    assert rows[n].tcu_state == 2 and not any(r.neutral_request for r in rows[n:])
    off = dataclasses.replace(CAL, neutral_at_stop=dataclasses.replace(NAS, enabled=0))
    assert not any(r.neutral_request for r in run(off, [standstill(0, 300)] * n))


def test_the_reference_agrees_step_by_step() -> None:
    seq = ([standstill(0, 300)] * (NAS.delay_steps + 30) + [standstill(0, 0)] * 5
           + [standstill(0, 300)] * (NAS.delay_steps + 10) + [standstill(250, 0)] * 60
           + [standstill(0, 300, valid=False)] * 10)
    fixed = run(CAL, seq)
    reference = ReferenceTcu(CAL)
    for k, (i, f) in enumerate(zip(seq, fixed, strict=True)):
        ref = reference.step(i)
        assert ref.neutral_request == f.neutral_request, k
        assert abs(ref.engine_torque_request_nm - f.engine_torque_request_raw / 10.0) <= max(
            1.0, 0.01 * ref.engine_torque_request_nm), k


def braked_at(p_raw: int) -> TcuInputs:
    """Standing braked with the target probability overridden to ``p_raw`` (0.1 %)."""
    return dataclasses.replace(standstill(0, 300), probability_override_raw=p_raw)


def test_a_sporty_drivers_stops_keep_the_drive_engaged() -> None:
    n = NAS.delay_steps + 50
    assert NAS.probability_max_raw == 500
    assert not any(r.neutral_request for r in run(CAL, [braked_at(501)] * n))  # p above: drive
    assert run(CAL, [braked_at(500)] * n)[-1].neutral_request == 1  # at it: released
    # released at p 0.5, the stop stays in neutral when p rises (no engaging while standing)
    rows = run(CAL, [braked_at(500)] * n + [braked_at(900)] * 50)
    assert all(r.neutral_request for r in rows[n - 10:])
    # standing in drive at p 0.9, released once p falls to 0.4 while still standing
    rows = run(CAL, [braked_at(900)] * n + [braked_at(400)] * 5)
    assert not any(r.neutral_request for r in rows[:n])
    assert all(r.neutral_request for r in rows[n:])
    # and engaged when the stop ends, whatever p
    rows = run(CAL, [braked_at(0)] * n + [dataclasses.replace(standstill(300, 0),
                                                              probability_override_raw=0)] * 5)
    assert rows[n - 1].neutral_request == 1 and not any(r.neutral_request for r in rows[n:])


def test_the_reference_agrees_about_p_step_by_step() -> None:
    seq = ([braked_at(501)] * (NAS.delay_steps + 5) + [braked_at(500)] * 3
           + [braked_at(999)] * 20 + [standstill(0, 0)] * 3 + [braked_at(700)] * 10
           + [braked_at(499)] * (NAS.delay_steps + 5) + [braked_at(1000)] * 5)
    fixed = run(CAL, seq)
    reference = ReferenceTcu(CAL)
    for k, (i, f) in enumerate(zip(seq, fixed, strict=True)):
        assert reference.step(i).neutral_request == f.neutral_request, k
    assert any(f.neutral_request for f in fixed) and not all(f.neutral_request for f in fixed)
