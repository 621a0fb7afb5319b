"""The fuel / performance trade-off over the whole Manhattan cycle, both vehicles
(issue #11, "Done when"): economy burns less per positive wheel energy than sporty,
and sporty's wheels no longer do work the cycle does not need.

Before the engine request paid the inertia torque of the set-point's engine-speed
change (and before that change was limited to what the engine can pay), a pedal
press on the steep sporty line first took torque from the wheels, the driver
model answered with more pedal and the two oscillated: sporty's wheels did 14 %
(Table I) and 35 % (overdrive) more positive work than economy's, and economy
looked 4.3 % / 12.2 % *worse* per positive wheel kWh.  Then, with the pedal
released, the set-point came down faster than the engine's drag slows it and
the engine's inertia drove sporty's bus on against the driver's brakes (0.21 kWh
of its wheel work on the overdrive); the tip-out rate stops that (-5.5 % -> -7.6 %).
Neutral at standstill took the idle against the converter at stall out of both
modes' fuel (151 g -> 86 g standing on Manhattan): -8.1 %, the issue's goal of at
least 8 % on the overdrive (README, "The trade-off").  Since issue 22 it is
economy's alone (p at most 50 %): a sporty driver's stops stay in drive, for a
launch from the brake without the clutch's fill, and pay the idle in drive; this
test holds the gaps, and that economy's lines are within a few per cent of the
static optimum of their own drive.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tools.cli import main


@pytest.mark.slow  # two whole cycles per vehicle, open and closed loop: its own CI step
def test_economy_below_sporty_per_positive_wheel_energy_on_both_vehicles(
        tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    assert main(["sweep", "--cycle", "manhattan_bus", "--probability", "0,1",
                 "--vehicle", "table1", "--vehicle", "overdrive", "--out", str(out),
                 "--jobs", "2", "--control", "coordinated"]) == 0
    data = json.loads((out / "sweep.json").read_text())
    cycle = {t["vehicle"]: t for t in data["tradeoff"] if t["drive_kind"] == "cycle"}
    per_wheel = {v: t["economy_vs_sporty_fuel_g_per_wheel_kWh_pct"] for v, t in cycle.items()}
    assert per_wheel["table1"] <= -5.0, per_wheel  # issue 22: at least 5 % on Table I (-10.1)
    assert per_wheel["overdrive"] <= -8.0, per_wheel  # the 8 % on the wider span (-13.9)
    for v, t in cycle.items():
        # no pedal oscillation, no lift-off push paid for as wheel work: sporty within
        # 2 % of economy (1.0 / 1.2 %)
        assert t["economy_vs_sporty_wheel_energy_pos_kWh_pct"] > -2.0, (v, t)
        assert t["economy_vs_sporty_fuel_g_per_km_pct"] < -4.0, (v, t)
    # what sporty buys: on the overdrive its line holds the engine where the torque
    # reserve is, so a tip-in from a 20 % cruise gains 5 km/h sooner (2.3 against 2.8 s);
    # on Table I the 0.974 floor holds both lines at the same engine speed there
    rows = {(r["vehicle"], r["p"]): r for r in data["rows"] if r["drive_kind"] == "cycle"}
    od_eco, od_sporty = rows[("overdrive", "0")], rows[("overdrive", "1")]
    assert od_sporty["tipin_time_5_kmh_s"] < od_eco["tipin_time_5_kmh_s"] - 0.3, (od_eco, od_sporty)
    # the tip-in starts from a held 20 km/h, where the pedal holding it is small (sporty's
    # progressive map needs even less): sporty's line still holds the engine higher
    assert od_sporty["tipin_engine_speed_rpm"] > od_eco["tipin_engine_speed_rpm"] + 150
    assert od_sporty["tipin_time_5_kmh_s"] < 0.9 * od_eco["tipin_time_5_kmh_s"]  # 22 % sooner
    t1_eco, t1_sporty = rows[("table1", "0")], rows[("table1", "1")]
    assert abs(t1_sporty["tipin_engine_speed_rpm"] - t1_eco["tipin_engine_speed_rpm"]) < 50
    # on the floor both, so what sporty buys there is its demand map (20 % sooner)
    assert t1_sporty["tipin_time_5_kmh_s"] < 0.85 * t1_eco["tipin_time_5_kmh_s"]
    # the static optimum of economy's drive (each locked, driven sample at its least-fuel
    # engine speed within the ratio range, no inertia): economy's lines are close to it
    # (the overdrive 2.4 %, Table I 4.4 %), their choice of engine speed within 1 %
    # (0.9 / 0.5 %; README, "How far a ratio schedule could go"); sporty's lines hold
    # the engine well above the best speed (7.3 % on the overdrive)
    for v, t in cycle.items():
        assert 0.0 < t["economy_above_optimum_pct"] < 6.0, (v, t)
        assert 0.0 <= t["economy_speed_choice_pct"] < 1.5, (v, t)
        assert t["economy_optimum_vs_sporty_fuel_g_per_wheel_kWh_pct"] < per_wheel[v], (v, t)
    assert od_sporty["optimum_speed_choice_pct"] > 4.0, od_sporty
    for row in data["rows"]:
        if row["drive_kind"] == "cycle":  # every run, the map's included, burnt at least that
            assert row["optimum_fuel_g"] <= row["fuel_g"], row


def _gaps(rows: dict, vehicle: str, control: str) -> dict[str, float]:
    """Sporty (p = 1) against economy (p = 0): how much sooner, and economy's fuel below."""
    eco, sporty = rows[(vehicle, control, "0")], rows[(vehicle, control, "1")]
    return {
        "tipin": 1.0 - sporty["tipin_time_5_kmh_s"] / eco["tipin_time_5_kmh_s"],
        "launch": 1.0 - sporty["time_0_20_kmh_half_pedal_s"] / eco["time_0_20_kmh_half_pedal_s"],
        "fuel": 1.0 - eco["fuel_g_per_wheel_kWh"] / sporty["fuel_g_per_wheel_kWh"],
    }


@pytest.mark.slow  # ten cases of a whole cycle and its drivability runs: its own CI step
def test_sporty_buys_response_and_economy_saves_fuel_in_both_control_modes(
        tmp_path: Path) -> None:
    """Issue 22, item 2, measured as docs/TRADEOFF.md shows it (one sweep, the shipped
    calibration): a tip-in at 20 km/h to 60 % pedal gains 5 km/h at least 20 % sooner in
    sporty, a launch to 20 km/h at 50 % pedal at least 5 % sooner, and economy burns at
    least 5 % less per positive wheel kWh on Manhattan, more on the overdrive bus.  The
    one exception is the ratio-only tip-in on Table I, bounded by the engine's
    part-throttle torque curve at the 0.974 ratio floor: see the test below.  The
    launches start from a braked stop, where economy's neutral at stop pays the
    clutch's fill and sporty's drive stays engaged."""
    out = tmp_path / "sweep"
    assert main(["sweep", "--probability", "0,1", "--vehicle", "table1", "--vehicle",
                 "overdrive", "--no-fixed-pedal", "--out", str(out), "--jobs", "2"]) == 0
    data = json.loads((out / "sweep.json").read_text())
    rows = {(r["vehicle"], r["control"], r["p"]): r for r in data["rows"]
            if r["drive_kind"] == "cycle"}
    gaps = {(v, c): _gaps(rows, v, c) for v in ("table1", "overdrive")
            for c in ("coordinated", "ratio-only")}
    for (v, c), g in gaps.items():
        assert g["launch"] >= 0.05, (v, c, g)  # 25 / 22 %, ratio-only 11 / 12 %
        # 10.1 / 13.9 %, ratio-only 9.3 / 13.1 %
        assert g["fuel"] >= 0.05, (v, c, g)
        if (v, c) != ("table1", "ratio-only"):
            assert g["tipin"] >= 0.20, (v, c, g)  # 20.4 / 21.9 %, overdrive ratio-only 27 %
    for c in ("coordinated", "ratio-only"):
        assert gaps[("overdrive", c)]["fuel"] > gaps[("table1", c)]["fuel"], c
    t1 = gaps[("table1", "ratio-only")]
    assert t1["tipin"] >= 0.0, t1  # 2.0 % (target 20: bounded, below)


@pytest.mark.slow
def test_no_ratio_only_line_reaches_a_20_percent_quicker_tipin_on_table1(tmp_path: Path) -> None:
    """Why the ratio-only Table I tip-in is short of 20 %: the best line for that very
    test (examples/ratio_only_tipin_bound.yaml: the engine held at the 60 % throttle's
    knee, 1900 rpm, at every pedal, so nothing is left to pay when the pedal steps; not
    feasible, not shipped) gains the 5 km/h only about 16 % sooner than economy on the
    ratio floor.  The TCU owns no torque in this mode, so no line does better."""
    out = tmp_path / "bound"
    bound = Path(__file__).resolve().parents[2] / "examples" / "ratio_only_tipin_bound.yaml"
    assert main(["sweep", "--probability", "0,1", "--vehicle", "table1", "--control",
                 "ratio-only", "--no-fixed-pedal", "--out", str(out), "--jobs", "2",
                 "--calibration", str(bound)]) == 0
    data = json.loads((out / "sweep.json").read_text())
    rows = {(r["vehicle"], r["control"], r["p"]): r for r in data["rows"]
            if r["drive_kind"] == "cycle"}
    g = _gaps(rows, "table1", "ratio-only")
    assert 0.10 < g["tipin"] < 0.20, g  # 16.5 %
    # held at the knee before the step: the engine turns at its most power for 60 %
    assert rows[("table1", "ratio-only", "1")]["tipin_engine_speed_rpm"] > 1850
