"""``cvtbench sweep``: the trade-off over p, in parallel processes."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from tools.cli import main


def test_sweep_shows_fuel_rising_and_half_pedal_launch_time_falling_with_p(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    code = main(["sweep", "--cycle", "manhattan_bus", "--duration", "300",
                 "--probability", "0,0.5,1", "--out", str(out), "--jobs", "2"])
    assert code == 0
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
