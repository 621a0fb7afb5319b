"""Calibration loading (strict, errors name file and key); the lines: tests/unit/ecu/test_lines.py."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from cvtbase.errors import ConfigError
from ecu.calibration import default_calibration_path, load_calibration, target_lines_path

#: a complete calibration in one file: the gains and limits, then the lines
TEXT = default_calibration_path().read_text(encoding="utf-8") + target_lines_path().read_text(
    encoding="utf-8")


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cal.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_shipped_calibration_loads_with_derived_step_counts() -> None:
    cal = load_calibration()
    assert cal.classifier.window_steps == 300
    pr = cal.probability
    assert pr.block_steps * 10 == pr.block_ms
    assert pr.alpha_q16 == round(65536 * pr.block_ms / pr.horizon_ms)


def test_unknown_key_names_file_and_key(tmp_path: Path) -> None:
    path = write(tmp_path, TEXT.replace("  kp_q8:", "  kp_gain: 1\n  kp_q8:"))
    with pytest.raises(ConfigError, match=r"cal\.yaml.*pi\.kp_gain"):
        load_calibration(path)


def test_value_out_of_bounds_names_the_key(tmp_path: Path) -> None:
    path = write(tmp_path, TEXT.replace("safe_ratio_raw: 2341", "safe_ratio_raw: 5001"))
    with pytest.raises(ConfigError, match=r"states\.safe_ratio_raw.*<= 5000"):
        load_calibration(path)


def test_time_not_a_multiple_of_the_step_is_refused(tmp_path: Path) -> None:
    path = write(tmp_path, TEXT.replace("dwell_ms: 3000", "dwell_ms: 3005"))
    with pytest.raises(ConfigError, match="dwell_ms = 3005 ms is not a multiple"):
        load_calibration(path)


def test_breakpoints_must_increase(tmp_path: Path) -> None:
    path = write(tmp_path, TEXT.replace("[0, 50, 100,", "[0, 100, 50,"))
    with pytest.raises(ConfigError, match="pedal_breakpoints_raw.*strictly increasing"):
        load_calibration(path)


def test_float_gain_is_refused(tmp_path: Path) -> None:
    text = re.sub(r"kp_q8: \d+", "kp_q8: 0.25", TEXT)
    assert text != TEXT
    path = write(tmp_path, text)
    with pytest.raises(ConfigError, match="pi.kp_q8.*expected an integer"):
        load_calibration(path)
