"""``cvtbench compare``: AT vs CVT on one pedal input (Fig. 5) or one cycle, and its errors."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from plant_emulator.params import default_vehicle_path
from tools.cli import main

PEDAL = "time_s,pedal_pct,brake_pct\n0,100,0\n12,100,0\n12.5,0,0\n16,0,40\n"


@pytest.fixture(scope="module")
def compared(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("compare")
    pedal = root / "pedal.csv"
    pedal.write_text(PEDAL, encoding="utf-8")
    out = root / "out"
    assert main(["compare", "--pedal", str(pedal), "--out", str(out)]) == 0
    return out


def test_compare_writes_json_both_signal_csvs_and_the_figure(compared: Path) -> None:
    names = sorted(p.name for p in compared.iterdir() if not p.name.startswith("."))
    assert names == ["compare.json", "compare.png", "signals_at.csv", "signals_cvt.csv"]
    header = (compared / "signals_cvt.csv").read_text().splitlines()[0].split(",")
    for column in ("time_s", "pedal_pct", "brake_pct", "vehicle_speed_kmh", "engine_speed_rpm",
                   "turbine_speed_rpm", "ratio", "gear", "engine_torque_nm",
                   "trans_output_torque_nm", "fuel_rate_gps", "wheel_force_n"):
        assert column in header


def test_compare_json_shows_the_fig5_findings(compared: Path) -> None:
    result = json.loads((compared / "compare.json").read_text())
    assert result["at_shift_count"] >= 2
    assert result["at_ratio_steps"] >= 2 and result["cvt_ratio_steps"] == 0
    assert result["cvt_max_torque_dip_in_shift_nm"] < result["at_max_torque_dip_in_shift_nm"]
    assert result["cvt_max_engine_speed_drop_in_shift_rpm"] < result["at_max_engine_speed_drop_in_shift_rpm"]
    assert result["cvt_distance_km"] > result["at_distance_km"]
    assert 0.9 < result["speed_pearson_r"] <= 1.0 and result["speed_max_error_kmh"] > 0.0
    assert result["at_duration_s"] == pytest.approx(16.0)


def test_compare_on_a_cycle_gives_each_runs_cycle_figures(tmp_path: Path) -> None:
    """--cycle: both runs follow the cycle with the driver model; each gets the whole-cycle
    max error, the max error where the vehicle can follow, and r (eq. 3)."""
    cycle = tmp_path / "cycle.csv"
    cycle.write_text("time_s,speed_kmh\n0,0\n2,0\n10,30\n30,30\n40,0\n45,0\n",
                     encoding="utf-8")
    out = tmp_path / "out"
    assert main(["compare", "--cycle", str(cycle), "--out", str(out)]) == 0
    result = json.loads((out / "compare.json").read_text())
    assert result["cycle_file"] == str(cycle) and "pedal_file" not in result
    for name in ("at", "cvt"):
        whole = result[f"{name}_speed_max_error_kmh"]
        followable = result[f"{name}_speed_max_error_followable_kmh"]
        assert 0.0 < followable <= whole
        assert result[f"{name}_cannot_follow_s"] > 0.0  # 0-30 km/h in 10 s needs full pedal
        assert 0.98 < result[f"{name}_speed_pearson_r"] <= 1.0
    assert result["cvt_distance_km"] == pytest.approx(result["at_distance_km"], rel=0.05)


def test_compare_takes_a_pedal_trace_or_a_cycle_not_both(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "--pedal", "a.csv", "--cycle", "nycc",
                 "--out", str(tmp_path / "o")]) == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_compare_without_matplotlib_says_so_once_and_writes_the_rest(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "tools.report.plots", None)  # import fails like a missing package
    pedal = tmp_path / "pedal.csv"
    pedal.write_text(PEDAL, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["compare", "--pedal", str(pedal), "--out", str(out), "--duration", "3"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "matplotlib" in err[0]
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["compare.json", "signals_at.csv", "signals_cvt.csv"]


def _assert_user_error(capsys: pytest.CaptureFixture[str], code: int, out: Path, *needles: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    for needle in needles:
        assert needle in err[0], err[0]
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("time_s,brake_pct\n0,1\n", "line 1: missing column 'pedal_pct'"),
        ("time_s,pedal_pct\n0,1\n1,x\n", "line 3"),
        ("time_s,pedal_pct\n0,1\n2,1\n1,1\n", "line 4"),
    ],
)
def test_compare_bad_pedal_csv_exits_2_with_one_line_and_no_output(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, where: str) -> None:
    pedal = tmp_path / "bad.csv"
    pedal.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    code = main(["compare", "--pedal", str(pedal), "--out", str(out)])
    _assert_user_error(capsys, code, out, str(pedal), where)


@pytest.mark.parametrize(
    ("old", "new", "where"),
    [
        ("  mass_kg: 9930.0", "", "missing key 'vehicle.mass_kg'"),
        ("  mass_kg: 9930.0", "  mass_kg: -9930", "'vehicle.mass_kg': value -9930.0 must be > 0.0"),
        ("  mass_kg: 9930.0", "  mass_kg: 9930.0\n  colour: red", "unknown key 'vehicle.colour'"),
    ],
)
def test_compare_bad_vehicle_yaml_exits_2_with_one_line_and_no_output(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, where: str) -> None:
    vehicle = tmp_path / "vehicle.yaml"
    vehicle.write_text(default_vehicle_path().read_text().replace(old, new, 1), encoding="utf-8")
    pedal = tmp_path / "pedal.csv"
    pedal.write_text(PEDAL, encoding="utf-8")
    out = tmp_path / "out"
    code = main(["compare", "--pedal", str(pedal), "--out", str(out), "--vehicle", str(vehicle)])
    _assert_user_error(capsys, code, out, str(vehicle), where)


def test_compare_rejects_a_non_positive_duration(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pedal = tmp_path / "pedal.csv"
    pedal.write_text(PEDAL, encoding="utf-8")
    out = tmp_path / "out"
    code = main(["compare", "--pedal", str(pedal), "--out", str(out), "--duration", "0"])
    _assert_user_error(capsys, code, out, "--duration")
