"""summary.json and signals.csv of a simulation run (SPEC contract 3).

Keys (SI-ish units in the names): ``duration_s``, ``distance_km``,
``max_speed_kmh``, ``fuel_g``, ``fuel_Nm3``, ``wheel_energy_pos_kWh``
(integral of max(F_x v, 0) dt); with a cycle ``speed_max_error_kmh`` and
``speed_pearson_r`` (eq. 3, cycle vs achieved, at the 10 ms samples); with
the TCU ``mode_share_sporty``, ``mode_share_economy``,
``ratio_tracking_rmse``, ``engine_speed_tracking_rmse_rpm``,
``deadline_misses``, ``invalid_frames`` (frames rejected by the TCU's
receive checks).  See docs/OUTPUTS.md for every key.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from tools.metrics import pearson_r
from tools.tcu_metrics import tcu_metrics

CSV_FORMATS = {
    "time_s": "{:.3f}",
    "gear": "{:.0f}",
    "drive_mode": "{:.0f}",
    "tcu_state": "{:.0f}",
    "tcu_inputs_valid": "{:.0f}",
}


def write_signals_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    names = list(columns)
    fmts = [CSV_FORMATS.get(name, "{:.6g}") for name in names]
    arrays = [columns[name] for name in names]
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(names)
        for i in range(len(arrays[0]) if arrays else 0):
            writer.writerow([fmt.format(col[i]) for fmt, col in zip(fmts, arrays, strict=True)])


def cycle_metrics(time_s: np.ndarray, speed_kmh: np.ndarray, cycle: Any) -> dict[str, float]:
    ref = np.interp(time_s, cycle.time_s, cycle.speed_kmh)
    out: dict[str, float] = {
        "speed_max_error_kmh": float(np.max(np.abs(ref - speed_kmh))),
        "speed_pearson_r": pearson_r(ref, speed_kmh),
        "cycle_distance_km": float(np.trapezoid(ref, time_s) / 3600.0),
    }
    followable = getattr(cycle, "followable_mask", None)
    if callable(followable):
        mask = followable(time_s, speed_kmh)
        if np.any(mask):
            out["speed_max_error_followable_kmh"] = float(
                np.max(np.abs(ref[mask] - speed_kmh[mask]))
            )
    return out


def sil_summary(result: Any, params: Any, cycle: Any = None) -> dict[str, Any]:
    cols = result.columns
    plant = result.plant
    t = cols["time_s"]
    summary: dict[str, Any] = {
        "duration_s": float(t[-1] - t[0]) if t.size else 0.0,
        "distance_km": plant.distance_m / 1000.0,
        "max_speed_kmh": float(np.max(cols["vehicle_speed_kmh"])),
        "fuel_g": plant.fuel_g,
        "fuel_Nm3": plant.fuel_g / 1000.0 / params.engine.fuel_density_kg_per_nm3,
        "wheel_energy_pos_kWh": plant.wheel_energy_pos_j / 3.6e6,
        "transmission": plant.transmission,
        "tcu": result.tcu is not None,
        "frames_logged": result.frames_logged,
    }
    if summary["distance_km"] > 0:
        summary["fuel_g_per_km"] = summary["fuel_g"] / summary["distance_km"]
        summary["fuel_Nm3_per_100km"] = summary["fuel_Nm3"] / summary["distance_km"] * 100.0
    if cycle is not None:
        summary.update(cycle_metrics(t, cols["vehicle_speed_kmh"], cycle))
    tcu = result.tcu
    if tcu is not None:
        summary.update(
            tcu_metrics(
                cols["drive_mode"],
                cols["tcu_state"],
                cols["target_ratio"],
                cols["tcu_actual_ratio"],
                cols["target_engine_speed_rpm"],
                cols["engine_speed_rpm"],
                cols["tcu_vehicle_speed_kmh"],
            )
        )
        counts = tcu.rx.counts
        summary["deadline_misses"] = tcu.deadline_misses
        summary["loop_overruns"] = tcu.overruns
        summary["invalid_frames"] = counts.rejected
        summary["rx_timeouts"] = counts.timeouts
        for reason in ("unknown_id", "length", "crc", "counter", "range"):
            summary[f"invalid_frames_{reason}"] = getattr(counts, reason)
        summary["lost_frames"] = counts.lost_frames
        summary["degraded_share"] = float(np.mean(cols["tcu_state"] == 2))
    plant_counts = result.plant_node.rx.counts
    summary["plant_invalid_frames"] = plant_counts.rejected
    return summary
