"""``cvtbench sweep``: the trade-off over p, a small study on Dask, resumable."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from ecu.calibration import load_calibration
from tools.cli import main


@pytest.mark.slow  # a long run: its own CI step (-m slow)
def test_sweep_shows_fuel_rising_and_half_pedal_launch_time_falling_with_p(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    args = ["sweep", "--cycle", "manhattan_bus", "--duration", "300",
            "--probability", "0,0.5,1", "--out", str(out), "--jobs", "2",
            "--control", "coordinated"]
    assert main(args) == 0
    table = list(csv.DictReader((out / "sweep.csv").open()))
    # the cycle first, then the fixed (open-loop) pedal: p = 0, 0.5, 1 and the plain map
    assert [(r["drive_kind"], r["p"]) for r in table] == [
        (kind, p) for kind in ("cycle", "pedal") for p in ("map", "0", "0.5", "1")]
    rows = [r for r in table if r["drive_kind"] == "cycle" and r["p"] != "map"]
    assert [float(r["probability"]) for r in rows] == [0.0, 0.5, 1.0]
    fuel = [float(r["fuel_g_per_km"]) for r in rows]
    launch = [float(r["time_0_30_kmh_half_pedal_s"]) for r in rows]
    full = [float(r["time_0_30_kmh_s"]) for r in rows]
    reserve = [float(r["accel_reserve_mean_mps2"]) for r in rows]
    assert fuel[0] < fuel[2]  # economy burns less than sporty
    assert launch[2] < launch[0]  # sporty reaches 30 km/h sooner at half pedal
    # at full pedal both lines ask for maximum power: the same launch, but for the
    # clutch's fill economy's neutral at stop pays when the brake goes (sporty's stop
    # stays in drive; docs/TRADEOFF.md)
    fill_s = load_calibration().neutral_at_stop.fill_ms / 1000.0
    assert abs((full[0] - full[2]) - fill_s) < 0.2, (full, fill_s)
    assert reserve[2] > reserve[0]  # and keeps more acceleration in reserve
    assert all(float(r["fuel_Nm3_per_100km"]) > 0 for r in table)
    for r in table:
        assert float(r["wheel_energy_pos_kWh"]) > 0 and float(r["engine_g_per_kWh"]) > 200
        assert 0.0 <= float(r["actual_ratio_at_min_share"]) <= 1.0
        if r["p"] == "map":  # no TCU: no line, no ratio command
            assert r["ratio_at_min_share"] == r["engine_line_error_rpm_median_all"] == ""
            continue
        shares = float(r["ratio_at_min_share"]) + float(r["ratio_at_max_share"])
        assert 0.0 <= shares <= 1.0
        assert (float(r["engine_line_error_rpm_median_masked_off_limits"])
                <= float(r["engine_line_error_rpm_median_all"]) + 1.0)
        assert (float(r["engine_line_error_rpm_p95_all"])
                >= float(r["engine_line_error_rpm_median_all"]))
    # the fixed pedal is the same for every p: the engine's g/kWh decides there
    pedal = {r["p"]: r for r in table if r["drive_kind"] == "pedal"}
    # on the same pedal sporty's progressive demand map asks more power of the engine
    assert float(pedal["1"]["wheel_energy_pos_kWh"]) > float(pedal["0"]["wheel_energy_pos_kWh"])
    data = json.loads((out / "sweep.json").read_text())
    assert data["cycle"] == "manhattan_bus.csv"
    assert {t["drive_kind"] for t in data["tradeoff"]} == {"cycle", "pedal"}
    for name in ("sweep.png", "fig9.png", "engine_map.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # each value of p is a stored case: a rerun skips them and writes the same table
    stamps = {p: p.stat().st_mtime_ns for p in (out / "cases").glob("*.json")}
    assert len(stamps) == 8
    before = (out / "sweep.csv").read_text()
    assert main(args) == 0
    assert {p: p.stat().st_mtime_ns for p in (out / "cases").glob("*.json")} == stamps
    assert (out / "sweep.csv").read_text() == before


@pytest.mark.slow  # 5 runs and their drivability runs, ~17 s: its own CI step (-m slow)
def test_sweep_runs_both_control_modes_side_by_side(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "both"
    assert main(["sweep", "--cycle", "nycc", "--duration", "20", "--probability", "0,1",
                 "--no-fixed-pedal", "--out", str(out), "--jobs", "1"]) == 0
    table = list(csv.DictReader((out / "sweep.csv").open()))
    assert [(r["control"], r["p"]) for r in table] == [
        ("-", "map"), ("coordinated", "0"), ("coordinated", "1"), ("ratio-only", "0"),
        ("ratio-only", "1")]
    printed = capsys.readouterr().out
    assert "control" in printed.splitlines()[0]
    # the engine against its line over every driving sample beside the masked figure
    # and the shares at each limit, labelled (issue 22, item 5)
    head = printed.splitlines()[0]
    assert head.index("line all med") < head.index("masked med") < head.index("at min")
    assert "masked med / p95: the same only where the ratio command is off its limits" in printed
    # nycc's first 20 s do not drive above 5 km/h: no driving sample, empty (NaN) figures
    # (the slow sweep above checks them on Manhattan)
    keys = ("engine_line_error_rpm_median_all", "engine_line_error_rpm_p95_all",
            "engine_line_error_rpm_median_masked_off_limits", "ratio_at_min_share")
    assert all(r[key] == "" for r in table for key in keys)
    assert "cycle, table1, coordinated: economy against sporty" in printed
    assert "cycle, table1, ratio-only: economy against sporty" in printed
    data = json.loads((out / "sweep.json").read_text())
    assert {t["control"] for t in data["tradeoff"]} == {"coordinated", "ratio-only"}
    assert main(["sweep", "--control", "paper", "--out", str(tmp_path / "x")]) == 2


@pytest.mark.slow  # 6 runs and their drivability runs: its own CI step (-m slow)
def test_sweep_takes_driver_styles_side_by_side_on_the_lockstep_lane(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--driver calm,aggressive``: each style its own cases (the map's too), a column
    of the table, its own trade-off line; the cases on the lock-step lane, said so."""
    out = tmp_path / "drivers"
    assert main(["sweep", "--cycle", "manhattan_bus", "--duration", "60", "--probability",
                 "0,1", "--control", "coordinated", "--driver", "calm,aggressive",
                 "--no-fixed-pedal", "--out", str(out), "--jobs", "1"]) == 0
    table = list(csv.DictReader((out / "sweep.csv").open()))
    assert [(r["driver"], r["p"]) for r in table] == [
        ("calm", "map"), ("calm", "0"), ("calm", "1"),
        ("aggressive", "map"), ("aggressive", "0"), ("aggressive", "1")]
    fuel = {(r["driver"], r["p"]): float(r["fuel_g"]) for r in table}
    # the same cycle, pressed harder: more fuel at every p, and on the map
    assert all(fuel[("aggressive", p)] > fuel[("calm", p)] for p in ("map", "0", "1"))
    captured = capsys.readouterr()
    assert "driver" in captured.out.splitlines()[0]
    assert "cycle, table1, calm driver, coordinated: economy against sporty" in captured.out
    assert "cycle, table1, aggressive driver, coordinated: economy against sporty" in captured.out
    assert "lock-step lane" in captured.err
    rows = [json.loads(p.read_text()) for p in (out / "cases").glob("*.json")]
    assert rows and {r["row"]["bus"] for r in rows} == {"lockstep"}
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((out / "sweep.json").read_text())["bus"] == "lockstep"
    assert main(["sweep", "--driver", "sleepy", "--out", str(tmp_path / "x")]) == 2
