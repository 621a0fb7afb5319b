"""Classifier rules and their edges, on the pure step (10 ms per sample).

Calibration: window 3 s (301 samples, ages 0..300), rise > 200 raw within
80 steps, sporty above 800 raw, economy band 100..800 raw with change <= 100
raw, dwell 300 steps.  Pedal 50 raw (5 %) is below the economy band, so it
triggers no rule and makes a neutral base.
"""

from __future__ import annotations

from ecu.calibration import load_calibration
from ecu.core import MODE_ECONOMY, MODE_NONE, MODE_SPORTY, TcuInputs, TcuOutputs, new_state, step

CAL = load_calibration()
BASE = 50  # 5 %: no rule fires


def run_pedal(pedals: list[int], force: list[int] | None = None) -> list[int]:
    """Drive mode after each step; inputs valid from the first step (RUN at once)."""
    state = new_state(CAL)
    out = TcuOutputs()
    inp = TcuInputs(inputs_valid=True, actual_ratio_raw=4714)
    modes = []
    for k, pedal in enumerate(pedals):
        inp.pedal_raw = pedal
        inp.force_mode = force[k] if force else 0
        step(state, inp, CAL, out)
        modes.append(out.drive_mode)
    return modes


def test_calibration_holds_the_paper_thresholds() -> None:
    cc = CAL.classifier
    assert (cc.window_steps, cc.rise_steps, cc.dwell_steps) == (300, 80, 300)
    assert (cc.rise_threshold_raw, cc.sporty_pedal_above_raw) == (200, 800)
    assert (cc.economy_pedal_min_raw, cc.economy_pedal_max_raw, cc.economy_max_change_raw) == (
        100, 800, 100)


def test_rise_of_exactly_20_points_is_not_sporty() -> None:
    modes = run_pedal([BASE] * 50 + [BASE + 200] * 200)
    assert MODE_SPORTY not in modes


def test_rise_just_over_20_points_is_sporty_at_once() -> None:
    modes = run_pedal([BASE] * 50 + [BASE + 201] * 200)
    assert modes[49] == MODE_NONE
    assert modes[50] == MODE_SPORTY


def _two_step_rise(steps_between: int) -> list[int]:
    """BASE, then +100 raw, then +201 raw in total; ``steps_between`` steps
    from the last BASE sample to the first sample at the top."""
    middle = steps_between - 1
    return [BASE] * 50 + [BASE + 100] * middle + [BASE + 201] * 200


def test_rise_within_exactly_0_8_s_is_sporty() -> None:
    modes = run_pedal(_two_step_rise(80))
    assert MODE_SPORTY in modes
    assert modes.index(MODE_SPORTY) == 50 + 79


def test_rise_over_0_81_s_is_not_sporty() -> None:
    assert MODE_SPORTY not in run_pedal(_two_step_rise(81))


def test_pedal_at_exactly_80_pct_is_not_sporty_but_economy() -> None:
    modes = run_pedal([800] * 400)
    assert MODE_SPORTY not in modes
    assert modes[-1] == MODE_ECONOMY


def test_pedal_just_above_80_pct_is_sporty_at_once() -> None:
    modes = run_pedal([801] * 10)
    assert modes[0] == MODE_SPORTY


def test_short_spike_above_80_pct_is_sporty() -> None:
    modes = run_pedal([700] * 100 + [801] + [700] * 50)
    assert modes[99] == MODE_NONE
    assert modes[100] == MODE_SPORTY


def test_economy_needs_a_full_3_s_window() -> None:
    modes = run_pedal([300] * 400)
    assert modes[299] == MODE_NONE  # 300 samples = 2.99 s
    assert modes[300] == MODE_ECONOMY  # 301 samples = 3.00 s


def test_economy_band_lower_edge_is_inclusive() -> None:
    assert run_pedal([100] * 400)[-1] == MODE_ECONOMY
    assert MODE_ECONOMY not in run_pedal([99] * 400)


def test_economy_change_of_exactly_10_points_is_economy() -> None:
    pedals = ([300] * 50 + [400] * 50) * 4
    assert run_pedal(pedals)[-1] == MODE_ECONOMY


def test_economy_change_just_over_10_points_is_not_economy() -> None:
    pedals = ([300] * 50 + [401] * 50) * 4
    assert set(run_pedal(pedals)) == {MODE_NONE}


def test_economy_band_must_hold_for_every_sample_of_the_window() -> None:
    modes = run_pedal([99] + [250] * 310)  # one sample out of band, first in the window
    assert modes[300] == MODE_NONE  # the 99 sample has age 300: still in the window
    assert modes[301] == MODE_ECONOMY  # it has left


def test_next_selection_waits_3_s_after_the_last() -> None:
    # economy selected at step 300; a tip-in at step 450 may only switch at 600
    pedals = [300] * 450 + [600] * 300
    modes = run_pedal(pedals)
    assert modes[300] == MODE_ECONOMY
    assert modes[599] == MODE_ECONOMY
    assert modes[600] == MODE_SPORTY


def test_selection_exactly_at_dwell_end_is_allowed() -> None:
    pedals = [300] * 600 + [600] * 10  # tip-in exactly 3 s after the economy selection
    modes = run_pedal(pedals)
    assert modes[600] == MODE_SPORTY


def test_mode_holds_when_no_rule_fires() -> None:
    modes = run_pedal([BASE] * 10 + [BASE + 300] * 10 + [BASE] * 1000)
    assert modes[10] == MODE_SPORTY
    assert modes[-1] == MODE_SPORTY


def test_rise_counts_while_its_start_is_in_the_window() -> None:
    # the rise starts at step 9 (last BASE sample); economy is forced from step 0,
    # then released: sporty follows only if the start (age <= 300) is still in the window
    pedals = [BASE] * 10 + [300] * 400

    def released_at(k: int) -> int:
        force = [MODE_ECONOMY] * k + [0] * (len(pedals) - k)
        return run_pedal(pedals, force)[k]

    assert released_at(309) == MODE_SPORTY
    assert released_at(310) == MODE_ECONOMY


def test_force_mode_overrides_the_classifier_and_the_dwell() -> None:
    pedals = [BASE] * 10 + [900] * 100
    force = [0] * 20 + [MODE_ECONOMY] * 90
    modes = run_pedal(pedals, force)
    assert modes[19] == MODE_SPORTY
    assert modes[20] == MODE_ECONOMY  # at once, although sporty was chosen 0.1 s before
