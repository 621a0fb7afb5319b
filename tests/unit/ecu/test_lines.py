"""The target lines from the engine maps (ecu/lines.py) and their feasibility step.

Definitions in ecu/lines.py and docs/ARCHITECTURE.md "Target lines": the pedal
demands ``P_dem = pedal x P_max``; sporty = largest torque reserve for it,
economy = least fuel rate for it; feasible = each 5 % step one the drivetrain
makes within the response time.
"""

from __future__ import annotations

import math

import pytest

from ecu.calibration import load_calibration
from ecu.lines import (
    RPM_PER_RAD_S,
    SPORTY_POWER_RESERVE_PCT,
    THROTTLE_MIN_POWER_KW,
    THROTTLE_SPORTY_HOLD_PCT,
    derive_lines,
    economy_speed_rpm,
    is_feasible,
    make_feasible,
    max_rise_rpm,
    output_rise_at_floor_rpm,
    reachable_output_rpm,
    throttle_power_kw,
    throttle_sporty_speed_rpm,
)
from plant_emulator.engine import Engine
from plant_emulator.params import load_vehicle_params
from tools.analysis.calibrate import drivetrain

PARAMS = load_vehicle_params()
ENGINE = Engine(PARAMS.engine)
DRIVE = drivetrain(PARAMS)
LINES = derive_lines(ENGINE, DRIVE)  # both lines for the linear demand map
REQUEST = load_calibration().engine_request
#: the shipped lines: each drawn for its demand map (the sporty one progressive), the
#: sporty lines with their reserves (ecu.lines SPORTY_POWER_RESERVE_PCT, THROTTLE_SPORTY_HOLD_PCT)
SHIPPED = derive_lines(ENGINE, DRIVE, REQUEST.sporty_progression_pct,
                       REQUEST.economy_progression_pct, SPORTY_POWER_RESERVE_PCT,
                       THROTTLE_SPORTY_HOLD_PCT)
#: the same demand maps with the sporty lines at the torque-reserve speed and the knee alone
PLAIN = derive_lines(ENGINE, DRIVE, REQUEST.sporty_progression_pct,
                     REQUEST.economy_progression_pct)


def w(rpm: float) -> float:
    return rpm / RPM_PER_RAD_S


def test_the_pedal_demands_a_share_of_the_full_load_curves_maximum_power() -> None:
    top = max(ENGINE.full_load_torque_nm(n) * w(n) / 1000 for n in range(700, 2801, 5))
    assert LINES.max_power_kw == pytest.approx(top)
    assert LINES.max_power_kw == pytest.approx(80.9, abs=0.05)  # Table I
    assert LINES.max_power_speed_rpm == 2300.0
    for x, p in zip(LINES.pedal_raw, LINES.power_kw, strict=True):
        assert p == pytest.approx(x / 1000 * top)


@pytest.mark.parametrize("k", [1, 4, 8, 12, 16, 19])
def test_sporty_is_the_speed_of_the_largest_torque_reserve(k: int) -> None:
    p_w = LINES.power_kw[k] * 1000
    n = LINES.sporty_raw_rpm[k]
    best = ENGINE.full_load_torque_nm(n) - p_w / w(n)
    for other in range(700, 2301, 5):
        reserve = ENGINE.full_load_torque_nm(other) - p_w / w(other)
        assert reserve <= best + 1e-9
    assert LINES.sporty_raw_rpm[-1] == 2300.0  # full pedal: only P_max's speed makes it


def test_with_no_demand_both_lines_are_at_idle_and_stay_there_when_made_feasible() -> None:
    """Zero pedal: the engine gives no power, so there is no reserve to hold; the
    sporty line does not hold the peak-torque speed there (that would brake the
    bus on the engine at every lift-off), and the feasibility step does not lift
    the point: the line rises from idle as fast as the drivetrain allows."""
    assert LINES.power_kw[0] == 0.0
    assert LINES.sporty_raw_rpm[0] == LINES.economy_raw_rpm[0] == 700.0
    assert LINES.sporty_rpm[0] == LINES.economy_rpm[0] == 700
    assert LINES.sporty_rpm[1] - LINES.sporty_rpm[0] == math.floor(
        max_rise_rpm(700, LINES.power_kw[1], DRIVE))
    assert LINES.sporty_raw_rpm[1] > LINES.sporty_rpm[1]  # the raw line leads: cut to feasible


def test_economy_burns_least_for_the_demanded_power_and_less_than_sporty() -> None:
    for k in range(1, len(LINES.pedal_raw)):
        p_w = LINES.power_kw[k] * 1000
        n = LINES.economy_raw_rpm[k]
        fuel = ENGINE.fuel_rate_gps(n, p_w / w(n))
        for other in (n - 50, n + 50, LINES.sporty_raw_rpm[k], LINES.sporty_rpm[k]):
            other_fuel = ENGINE.fuel_rate_gps(other, p_w / w(other))
            if other >= 700 and not math.isnan(other_fuel):
                assert fuel <= other_fuel + 1e-12
    assert economy_speed_rpm(ENGINE, 0.0) == 700.0


def test_the_shipped_tables_are_the_feasible_lines_integer_and_sporty_above_economy() -> None:
    cal = load_calibration()
    assert cal.lines.sporty_engine_speed_rpm == SHIPPED.sporty_rpm
    assert cal.lines.economy_engine_speed_rpm == SHIPPED.economy_rpm
    for table, power in ((SHIPPED.sporty_rpm, SHIPPED.sporty_power_kw),
                         (SHIPPED.economy_rpm, SHIPPED.power_kw)):
        assert all(isinstance(v, int) for v in table)
        assert is_feasible(table, power, 700, 2800, DRIVE)
    assert all(s >= e for s, e in zip(SHIPPED.sporty_rpm, SHIPPED.economy_rpm, strict=True))
    # the map's economy line jumps 1980 -> 2300 rpm in the last 5 %: not a step the
    # drivetrain makes in 1 s with 4 kW more, so the feasible line leads it below
    raw = [round(v) for v in SHIPPED.economy_raw_rpm]
    assert not is_feasible(raw, SHIPPED.power_kw, 700, 2800, DRIVE)
    assert SHIPPED.economy_rpm[-1] < 2300


def test_the_ratio_only_lines_are_over_the_throttle_feasible_and_shipped() -> None:
    """Sporty at the throttle's knee (its most power), economy at the lower of its
    least-BSFC speed and the least-fuel speed for the power the pedal asks."""
    cal = load_calibration()
    t = SHIPPED.throttle
    assert cal.lines.throttle_sporty_engine_speed_rpm == t.sporty_rpm
    assert cal.lines.throttle_economy_engine_speed_rpm == t.economy_rpm
    for table, power in ((t.sporty_rpm, t.sporty_power_kw), (t.economy_rpm, t.economy_power_kw)):
        assert all(isinstance(v, int) for v in table)
        assert is_feasible(table, power, 700, 2800, DRIVE)
    assert all(s >= e for s, e in zip(t.sporty_rpm, t.economy_rpm, strict=True))
    grid = [700.0 + 5 * i for i in range(321)]
    for x, knee in zip(SHIPPED.pedal_raw, PLAIN.throttle.sporty_raw_rpm, strict=True):
        best = max(throttle_power_kw(ENGINE, n, x) for n in grid)
        if best > THROTTLE_MIN_POWER_KW:
            assert throttle_power_kw(ENGINE, knee, x) == best
        else:
            assert knee == 700.0
    # at 50 % the knee is the speed of most power; economy lower, and at full
    # throttle economy stays at the least-BSFC speed (1500 rpm), sporty at 2300
    k50 = SHIPPED.pedal_raw.index(500)
    assert t.sporty_rpm[k50] - t.economy_rpm[k50] > 400
    assert (t.sporty_rpm[-1], t.economy_rpm[-1]) == (2300, 1500)
    assert all(e <= d for e, d in zip(t.economy_raw_rpm, SHIPPED.economy_rpm, strict=True))


def test_the_sporty_lines_hold_their_reserves() -> None:
    """Coordinated sporty: f of the way from the torque-reserve speed to the speed of
    P_max (where the power reserve P_full - P_dem peaks at every demand); ratio-only
    sporty: at a lighter throttle at least the knee of the hold throttle."""
    f = SPORTY_POWER_RESERVE_PCT / 100.0
    assert 0.0 < f <= 1.0 and 0 < THROTTLE_SPORTY_HOLD_PCT < 100
    top = SHIPPED.max_power_speed_rpm
    for p, n_t, n in zip(SHIPPED.sporty_power_kw, PLAIN.sporty_raw_rpm, SHIPPED.sporty_raw_rpm,
                         strict=True):
        assert n == (pytest.approx(n_t + f * (top - n_t)) if p > 0.0 else 700.0)
    assert all(s >= s0 for s, s0 in zip(SHIPPED.sporty_rpm, PLAIN.sporty_rpm, strict=True))
    hold = throttle_sporty_speed_rpm(ENGINE, THROTTLE_SPORTY_HOLD_PCT * 10)
    assert hold == 1900.0  # the 60 % throttle's knee on Table I
    for knee, n in zip(PLAIN.throttle.sporty_raw_rpm, SHIPPED.throttle.sporty_raw_rpm,
                       strict=True):
        assert n == (max(knee, hold) if knee > 700.0 else 700.0)
    # made feasible, the held line rises from idle as the drivetrain allows and then holds
    sporty = SHIPPED.throttle.sporty_rpm
    k60 = SHIPPED.pedal_raw.index(600)
    assert sporty[k60] == 1900 and all(v <= 1900 for v in sporty[:k60])
    # from 35 % up it holds more than each knee; below, the feasibility step (the
    # midpoint of its two passes) puts it under the knee at 15-25 % (docs/TRADEOFF.md)
    k35 = SHIPPED.pedal_raw.index(350)
    assert all(s > s0 for s, s0 in zip(sporty[k35:k60], PLAIN.throttle.sporty_rpm[k35:k60],
                                       strict=True))
    assert all(s >= s0 for s, s0 in zip(sporty[k60:], PLAIN.throttle.sporty_rpm[k60:],
                                        strict=True))


def test_each_feasible_step_pays_its_inertia_with_the_pedal_steps_extra_power() -> None:
    for table in (LINES.sporty_rpm, LINES.economy_rpm):
        for i in range(len(table) - 1):
            energy_j = 0.5 * DRIVE.input_inertia_kgm2 * (w(table[i + 1]) ** 2 - w(table[i]) ** 2)
            extra_j = (LINES.power_kw[i + 1] - LINES.power_kw[i]) * 1000 * DRIVE.response_time_s
            assert energy_j <= extra_j + 1e-6
            # and the ratio rate makes it where the ratio range first reaches the point
            out_lo, _ = reachable_output_rpm(table[i + 1], DRIVE)
            rate_rpm = DRIVE.ratio_rate_per_s * out_lo * DRIVE.response_time_s
            assert table[i + 1] - table[i] <= rate_rpm + 1e-6


def test_the_papers_example_a_5_pct_step_asking_300_rpm_of_output_speed_is_removed() -> None:
    """At the ratio floor the engine speed is ratio_min x output speed: a line step
    of dn asks the output speed for dn / ratio_min (paper Sec. III, 5 % / 300 rpm)."""
    raw = [round(v) for v in LINES.economy_raw_rpm]
    asked = [output_rise_at_floor_rpm(b - a, DRIVE) for a, b in zip(raw, raw[1:], strict=False)]
    assert max(asked) > 300.0  # the map's line has such a step (the last 5 %) ...
    for table in (LINES.sporty_rpm, LINES.economy_rpm):  # ... the feasible lines none
        steps = [output_rise_at_floor_rpm(b - a, DRIVE) for a, b in zip(table, table[1:],
                                                                          strict=False)]
        assert max(steps) < 300.0
    # a synthetic line with that step, from 1000 rpm: cut to what 4 kW spins up in 1 s
    line = make_feasible([1000, 1000 + 300], [10.0, 14.0], 700, 2800, DRIVE)
    assert line[1] - line[0] == math.floor(max_rise_rpm(line[0], 4.0, DRIVE))
    assert output_rise_at_floor_rpm(line[1] - line[0], DRIVE) < 300.0


def test_make_feasible_keeps_range_and_order_and_stays_near_the_raw_line() -> None:
    power = [0.0, 4.0, 8.0, 12.0, 16.0, 20.0]
    raw = [600, 700, 1500, 1400, 2300, 3000]
    out = make_feasible(raw, power, 700, 2800, DRIVE)
    assert is_feasible(out, power, 700, 2800, DRIVE)
    assert not is_feasible(raw, power, 700, 2800, DRIVE)
    assert out[0] >= 700 and out[-1] <= 2800
    already = list(LINES.sporty_rpm)
    assert make_feasible(already, list(LINES.power_kw), 700, 2800, DRIVE) == already


def test_a_heavier_input_or_a_slower_response_flattens_the_lines() -> None:
    import dataclasses

    heavy = derive_lines(ENGINE, dataclasses.replace(DRIVE, input_inertia_kgm2=4.0))
    steps = [b - a for a, b in zip(heavy.economy_rpm, heavy.economy_rpm[1:], strict=False)]
    base = [b - a for a, b in zip(LINES.economy_rpm, LINES.economy_rpm[1:], strict=False)]
    assert max(steps) < max(base)


def test_each_line_is_drawn_for_its_own_demand_map() -> None:
    """The sporty map x (1 + k (1 - x)) asks more at part pedal, the same at rest and at
    full pedal; its torque-reserve line sits at or above the linear map's."""
    linear = LINES
    k = REQUEST.sporty_progression_pct / 100.0
    assert k > 0 and REQUEST.economy_progression_pct == 0
    for x, p_lin, p_s in zip(SHIPPED.pedal_raw, linear.power_kw, SHIPPED.sporty_power_kw,
                             strict=True):
        assert math.isclose(p_s, p_lin * (1.0 + k * (1.0 - x / 1000.0)))
    assert SHIPPED.sporty_power_kw[0] == 0.0 and SHIPPED.sporty_power_kw[-1] == LINES.power_kw[-1]
    assert SHIPPED.economy_rpm == linear.economy_rpm
    assert all(s >= s0 for s, s0 in zip(SHIPPED.sporty_rpm, linear.sporty_rpm, strict=True))
