"""``cvtbench sim --vehicle overdrive``: the plant gets the wide CVT and the TCU the
ratio limits of the same vehicle, closed loop through real frames."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from tools.cli import main


def _column(path: Path, name: str) -> list[float]:
    with path.open(newline="") as handle:
        return [float(row[name]) for row in csv.DictReader(handle)]


@pytest.mark.parametrize(("vehicle", "floor"), [("overdrive", 0.5), ("table1", 0.974)])
def test_the_tcu_commands_the_span_of_the_vehicle_selected(
        tmp_path: Path, vehicle: str, floor: float) -> None:
    out = tmp_path / vehicle
    assert main(["sim", "--vehicle", vehicle, "--cycle", "manhattan_bus", "--duration", "50",
                 "--mode", "economy", "--out", str(out), "--no-plots", "--quiet"]) == 0
    command = _column(out / "signals.csv", "ratio_command")
    assert min(command) >= floor - 1e-9
    if vehicle == "overdrive":
        assert min(command) < 0.9  # into the overdrive the AT's span does not have
    else:
        assert min(command) == pytest.approx(0.974)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["invalid_frames"] == 0 and summary["degraded_share"] == 0.0
