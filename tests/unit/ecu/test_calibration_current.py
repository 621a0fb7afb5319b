"""The shipped target lines are what ``cvtbench calibrate`` writes today."""

from __future__ import annotations

from pathlib import Path

from ecu.calibration import load_calibration, target_lines_path
from tools.cli import main


def test_shipped_calibration_is_current(tmp_path: Path) -> None:
    out = tmp_path / "target_lines.yaml"
    assert main(["calibrate", "--out", str(out)]) == 0
    shipped = target_lines_path().read_text(encoding="utf-8")
    assert out.read_text(encoding="utf-8") == shipped, (
        "ecu/target_lines.yaml is stale: run "
        "`cvtbench calibrate --out ecu/target_lines.yaml`"
    )
    assert load_calibration(out) == load_calibration()


def test_calibrate_writes_the_fig7_and_fig8_plots(tmp_path: Path) -> None:
    out, plots = tmp_path / "c.yaml", tmp_path / "plots"
    assert main(["calibrate", "--out", str(out), "--plot", str(plots)]) == 0
    for name in ("fig7_engine_map.png", "fig8_lines.png"):
        assert (plots / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_calibrate_for_the_overdrive_writes_its_ratio_limits_with_the_lines(
        tmp_path: Path) -> None:
    base, out = tmp_path / "base.yaml", tmp_path / "full.yaml"
    base.write_text("pi: {kp_q8: 100}\n")
    assert main(["calibrate", "--vehicle", "overdrive", "--base", str(base),
                 "--out", str(out)]) == 0
    cal = load_calibration(out)
    assert (cal.ratio.min_raw, cal.ratio.max_raw, cal.pi.kp_q8) == (500, 4714, 100)
    # its own lines: the paper's 5 % / 300 rpm output-speed step at its 0.5 floor
    # allows only 150 rpm of engine speed per step, so they rise slower from idle
    from tools.analysis.calibrate import derive_vehicle_lines, target_lines
    assert cal.lines == target_lines(derive_vehicle_lines("overdrive"))
    assert cal.lines.sporty_engine_speed_rpm[1] - 700 < (
        load_calibration().lines.sporty_engine_speed_rpm[1] - 700)
    assert cal.engine == load_calibration().engine  # every group written


def test_calibrate_with_a_missing_vehicle_is_a_user_error(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    code = main(["calibrate", "--vehicle", str(tmp_path / "nope.yaml"),
                 "--out", str(tmp_path / "c.yaml")])
    assert code == 2
    assert "nope.yaml" in capsys.readouterr().err
    assert not (tmp_path / "c.yaml").exists()


def test_the_engine_request_demands_the_power_the_lines_are_drawn_for() -> None:
    """pedal x power_max is the P the lines assume (ecu/lines.py: pedal x the rated
    power); the shipped vehicle's full-load power peaks at that rated power."""
    import numpy as np

    from plant_emulator.engine import Engine
    from plant_emulator.params import load_vehicle_params

    engine = load_vehicle_params().engine
    power_kw = load_calibration().engine_request.power_max_10w / 100.0
    assert power_kw == engine.rated_power_kw
    model = Engine(engine)
    speeds = np.arange(700.0, 2800.0, 10.0)
    peak = max(model.full_load_torque_nm(float(n)) * n * np.pi / 30.0 for n in speeds) / 1000.0
    assert abs(peak - power_kw) / power_kw < 0.01
