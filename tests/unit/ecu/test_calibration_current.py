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


def test_calibrate_writes_the_fig8_plot(tmp_path: Path) -> None:
    out, plot = tmp_path / "c.yaml", tmp_path / "fig8.png"
    assert main(["calibrate", "--out", str(out), "--plot", str(plot)]) == 0
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_calibrate_with_a_missing_vehicle_is_a_user_error(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    code = main(["calibrate", "--vehicle", str(tmp_path / "nope.yaml"),
                 "--out", str(tmp_path / "c.yaml")])
    assert code == 2
    assert "nope.yaml" in capsys.readouterr().err
    assert not (tmp_path / "c.yaml").exists()
