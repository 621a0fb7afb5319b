"""``cvtbench sweep``: the trade-off over p, a small study on Dask, resumable."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from tools.cli import main


def test_sweep_shows_fuel_rising_and_half_pedal_launch_time_falling_with_p(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    args = ["sweep", "--cycle", "manhattan_bus", "--duration", "300",
            "--probability", "0,0.5,1", "--out", str(out), "--jobs", "2"]
    assert main(args) == 0
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert [float(r["probability"]) for r in rows] == [0.0, 0.5, 1.0]
    fuel = [float(r["fuel_g_per_km"]) for r in rows]
    launch = [float(r["time_0_30_kmh_half_pedal_s"]) for r in rows]
    full = [float(r["time_0_30_kmh_s"]) for r in rows]
    reserve = [float(r["accel_reserve_mean_mps2"]) for r in rows]
    assert fuel[0] < fuel[2]  # economy burns less than sporty
    assert launch[2] < launch[0] - 0.3  # sporty reaches 30 km/h sooner at half pedal
    assert abs(full[2] - full[0]) < 0.2  # at full pedal both lines ask for maximum power
    assert reserve[2] > reserve[0]  # and keeps more acceleration in reserve
    assert all(float(r["fuel_Nm3_per_100km"]) > 0 for r in rows)
    data = json.loads((out / "sweep.json").read_text())
    assert data["cycle"] == "manhattan_bus.csv"
    for name in ("sweep.png", "fig9.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # each value of p is a stored case: a rerun skips them and writes the same table
    stamps = {p: p.stat().st_mtime_ns for p in (out / "cases").glob("*.json")}
    assert len(stamps) == 3
    before = (out / "sweep.csv").read_text()
    assert main(args) == 0
    assert {p: p.stat().st_mtime_ns for p in (out / "cases").glob("*.json")} == stamps
    assert (out / "sweep.csv").read_text() == before
