"""What ``cvtbench sim`` writes: contract-3 keys, cannot-follow intervals, PNG plots."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from cvtbase.csvio import read_columns
from tools.cli import main

CONTRACT_KEYS = {"duration_s", "distance_km", "max_speed_kmh", "fuel_g", "fuel_Nm3",
                 "wheel_energy_pos_kWh"}
CYCLE_KEYS = {"speed_max_error_kmh", "speed_pearson_r"}
TCU_KEYS = {"mode_share_sporty", "mode_share_economy", "ratio_tracking_rmse",
            "engine_speed_tracking_rmse_rpm", "deadline_misses", "invalid_frames"}
RUN_KEYS = {"version", "command", "drive", "vehicle", "calibration", "transmission", "tcu",
            "mode", "probability", "faults", "seed", "duration_s", "dt_s"}
PNG = b"\x89PNG\r\n\x1a\n"


def test_summary_has_every_contract_key_for_each_kind_of_run(sim_run) -> None:  # type: ignore[no-untyped-def]
    for args, extra in ((("--cycle", "cbd_bus", "--duration", "40"), CYCLE_KEYS | TCU_KEYS),
                        (("--cycle", "cbd_bus", "--duration", "40", "--no-tcu"), CYCLE_KEYS),
                        (("--pedal", "tests/data/tip_in.csv"), TCU_KEYS)):
        _, summary = sim_run(*args)
        missing = (CONTRACT_KEYS | extra) - set(summary)
        assert not missing, (args, missing)
        # flat, but for the one object describing the run (docs/OUTPUTS.md, "run")
        assert all(isinstance(v, (int, float, str, bool)) or v is None
                   for k, v in summary.items() if k != "run")
        assert set(summary["run"]) == RUN_KEYS, args


def test_cannot_follow_intervals_are_where_the_driver_was_at_full_pedal(sim_run) -> None:  # type: ignore[no-untyped-def]
    out, summary = sim_run("--cycle", "manhattan_bus", "--duration", "120")
    rows = list(csv.DictReader((out / "cannot_follow.csv").open()))
    assert len(rows) == summary["cannot_follow_intervals"] >= 1
    cols = read_columns(out / "signals.csv", ("time_s", "pedal_pct"))
    for row in rows:
        start, end = float(row["start_s"]), float(row["end_s"])
        inside = (cols["time_s"] >= start) & (cols["time_s"] <= end)
        assert np.max(cols["pedal_pct"][inside]) >= 99.0


def test_sim_draws_fig10_and_fig9_style_pngs(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["sim", "--out", str(out), "--cycle", "cbd_bus", "--duration", "20",
                 "--quiet"]) == 0
    for name in ("overview.png", "tracking.png"):
        assert (out / name).read_bytes()[:8] == PNG, name
    assert json.loads((out / "summary.json").read_text())["tcu"] is True
    assert not [p for p in out.iterdir() if p.name.startswith(".partial")]
