"""Tip-in and steady pedal traces: mode decisions and the target probability."""

from __future__ import annotations

import dataclasses
import math

from ecu.calibration import Calibration, load_calibration
from ecu.core import MODE_ECONOMY, MODE_SPORTY, TcuInputs, TcuOutputs, new_state, step
from tests.plausible import make_plausible

CAL = load_calibration()
#: the fast law of earlier versions, as a calibration: p a 1.5 s lag toward the mode
FAST = dataclasses.replace(CAL, probability=dataclasses.replace(
    CAL.probability, block_ms=10, horizon_ms=1500, backdate=0))


def run(pedals: list[int], cal: Calibration = CAL,
        **fixed: int) -> tuple[list[int], list[float], list[TcuOutputs]]:
    state, out = new_state(cal), TcuOutputs()
    # the actuator starts where the command does (a jump of the engine speed breaks physics)
    inp = TcuInputs(inputs_valid=True, actual_ratio_raw=cal.ratio.initial_raw,
                    output_speed_raw=3000, **fixed)
    modes, probability, outs = [], [], []
    for pedal in pedals:
        inp.pedal_raw = pedal
        step(state, make_plausible(inp), cal, out)
        inp.actual_ratio_raw = out.ratio_command_raw  # an actuator without lag
        modes.append(out.drive_mode)
        probability.append(out.target_probability_raw / 1000.0)
        outs.append(TcuOutputs(**{k: getattr(out, k) for k in out.__slots__}))
    return modes, probability, outs


# 5 s steady 30 %, tip-in to 70 % over 0.3 s at t = 5 s, then 10 s steady 70 %
TIP_IN = [300] * 500 + [300 + round(400 * i / 30) for i in range(30)] + [700] * 1000
#: the tip-in's climb leaves 30 % after sample 500 (the ramp's first sample is 30 % too)
CLIMB_FOOT = 500


def test_steady_pedal_selects_economy_and_p_falls() -> None:
    modes, p, _ = run([300] * 500)
    assert modes[300] == MODE_ECONOMY
    assert p[299] == p[301] == 0.5  # the prior until the first block with a classified step
    assert p[-1] < 0.5


def test_tip_in_selects_sporty_within_one_window() -> None:
    modes, _, _ = run(TIP_IN)
    first = modes.index(MODE_SPORTY)
    assert 500 <= first <= 530 + 300


def test_steady_pedal_after_a_tip_in_brings_economy_back() -> None:
    modes, _, _ = run(TIP_IN)
    sporty_at = modes.index(MODE_SPORTY)
    back = modes.index(MODE_ECONOMY, sporty_at)
    # the ramp samples below 60 % (up to sample 523) must leave the 3 s window,
    # and the 3 s dwell after the sporty selection must pass
    assert back == max(523 + 301, sporty_at + 300)


def test_probability_moves_once_a_block_by_the_share_of_sporty() -> None:
    """p += block / horizon x classified share x (sporty share - p), per block; a
    selection's steps back to where its evidence began (from the script: the tip-in's
    foot for SPORTY, the 3 s calm window for ECONOMY) move to the new mode at
    block / horizon / block each."""
    modes, p, _ = run(TIP_IN)
    block = CAL.probability.block_steps
    alpha = CAL.probability.block_ms / CAL.probability.horizon_ms
    sporty_at = modes.index(MODE_SPORTY)
    economy_again = modes.index(MODE_ECONOMY, sporty_at)
    moved = {sporty_at: sporty_at - CLIMB_FOOT, economy_again: -CAL.classifier.window_steps}
    # ECONOMY at 3 s, so the dwell holds SPORTY back to 6 s: back-dated over the wait
    assert sporty_at == 2 * CAL.classifier.dwell_steps and moved[sporty_at] == 100
    expected = 0.5
    for end in range(block - 1, len(TIP_IN), block):
        steps = modes[end - block + 1:end + 1]
        classified = [m for m in steps if m in (MODE_SPORTY, MODE_ECONOMY)]
        if classified:
            share = classified.count(MODE_SPORTY) / len(classified)
            expected += alpha * len(classified) / block * (share - expected)
        expected += alpha / block * sum(v for k, v in moved.items() if end - block < k <= end)
        assert abs(p[end] - expected) <= 0.001
        assert len(set(p[end - block + 1:end])) <= 1  # p held within the block


def test_without_backdating_p_counts_the_modes_as_selected() -> None:
    """probability.backdate 0: the modes' own steps, the law before back-dating."""
    cal = dataclasses.replace(CAL, probability=dataclasses.replace(CAL.probability, backdate=0))
    modes, p, _ = run(TIP_IN, cal)
    block = CAL.probability.block_steps
    alpha = CAL.probability.block_ms / CAL.probability.horizon_ms
    expected = 0.5
    for end in range(block - 1, len(TIP_IN), block):
        classified = [m for m in modes[end - block + 1:end + 1] if m != 0]
        if classified:
            share = classified.count(MODE_SPORTY) / len(classified)
            expected += alpha * len(classified) / block * (share - expected)
        assert abs(p[end] - expected) <= 0.001


def test_fast_law_is_a_calibration_a_first_order_lag() -> None:
    tau_s = FAST.probability.horizon_ms / 1000.0
    modes, p, _ = run(TIP_IN, FAST)
    sporty_at = modes.index(MODE_SPORTY)
    back = modes.index(MODE_ECONOMY, sporty_at)
    p0 = p[sporty_at - 1]
    for k in range(sporty_at, back):
        t = (k - sporty_at + 1) * 0.01
        assert abs(p[k] - (1 - (1 - p0) * math.exp(-t / tau_s))) <= 0.003
    assert all(b <= a for a, b in zip(p[back:], p[back + 1:], strict=False))


def test_target_engine_speed_blends_the_two_lines_by_p() -> None:
    _, p, outs = run(TIP_IN)
    for k in (100, 520, 700, 1400):
        o = outs[k]
        blend = p[k] * o.sporty_engine_speed_raw + (1 - p[k]) * o.economy_engine_speed_raw
        assert abs(o.target_engine_speed_raw - blend) <= 1.0


def test_probability_override_fixes_p() -> None:
    modes, p, _ = run(TIP_IN, probability_override_raw=250)
    assert MODE_SPORTY in modes
    assert set(p) == {0.25}


def test_force_mode_sporty_drives_p_to_one() -> None:
    modes, p, _ = run([300] * 2000, force_mode=MODE_SPORTY)
    assert set(modes) == {MODE_SPORTY}
    assert all(b >= a for a, b in zip(p, p[1:], strict=False)) and p[-1] > 0.5
    assert run([300] * 2000, FAST, force_mode=MODE_SPORTY)[1][-1] >= 0.995


def test_launch_below_the_output_speed_threshold_targets_the_launch_ratio() -> None:
    state, out = new_state(CAL), TcuOutputs()
    inp = TcuInputs(inputs_valid=True, actual_ratio_raw=4714, pedal_raw=500,
                    output_speed_raw=CAL.ratio.launch_output_speed_raw - 1)
    for _ in range(50):
        step(state, make_plausible(inp), CAL, out)
    assert out.target_ratio_raw == CAL.ratio.launch_raw
    inp.output_speed_raw = 4000  # 1000 rpm: the line decides, well below launch
    for _ in range(400):
        step(state, make_plausible(inp), CAL, out)
        inp.actual_ratio_raw = out.ratio_command_raw
    expected = round(out.target_engine_speed_raw * 4000 / 4000)
    assert abs(out.target_ratio_raw - expected) <= 1


def test_a_forced_change_and_the_first_selection_are_not_back_dated() -> None:
    """Only the classifier's own change between ECONOMY and SPORTY moves steps: p is
    the same with and without back-dating when the first selection (from NONE) is
    followed by forced modes."""
    cal0 = dataclasses.replace(CAL, probability=dataclasses.replace(CAL.probability, backdate=0))
    pedals = [300] * 700 + [900] * 400 + [300] * 700
    force = [0] * 700 + [MODE_SPORTY] * 400 + [MODE_ECONOMY] * 700
    runs = []
    for cal in (CAL, cal0):
        state, out = new_state(cal), TcuOutputs()
        inp = TcuInputs(inputs_valid=True, actual_ratio_raw=2000, output_speed_raw=3000)
        p = []
        for pedal, forced in zip(pedals, force, strict=True):
            inp.pedal_raw, inp.force_mode = pedal, forced
            step(state, make_plausible(inp), cal, out)
            inp.actual_ratio_raw = out.ratio_command_raw
            p.append(out.target_probability_raw)
        runs.append(p)
    assert runs[0] == runs[1] and runs[0][-1] < runs[0][1099] and runs[0][699] < 500
