"""The fuel / performance trade-off over the target probability p (``cvtbench sweep``).

For each p (fixed with ``probability_raw`` in the TCU), two closed-loop runs
in simulated time, in parallel worker processes (:func:`run_sweep`):

* the drive cycle: fuel in g/km and Nm^3/100 km, and the mean acceleration
  reserve: over samples above 5 km/h with the pedal pressed, the extra
  acceleration the engine could give at its current speed and the current
  ratio, ``(T_full(n) - T_e) * ratio * final_drive / r / m`` in m/s^2;
* launches from standstill, the time from 0 to 30 km/h: at full pedal and at
  half pedal (:func:`launch_time_s`).

:func:`write_sweep` writes sweep.csv, sweep.json and the plots
(:mod:`tools.report.plots_sweep`).
"""

from __future__ import annotations

import csv
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from tools.report.outputs import OutputDir, write_json
from tools.report.plots_sweep import plot_fig9, plot_sweep

LAUNCH_TARGET_KMH = 30.0
LAUNCH_DURATION_S = 60.0
FIG9_SECONDS = 150.0
FIG9_COLUMNS = ("time_s", "engine_speed_rpm", "target_engine_speed_rpm",
                "sporty_engine_speed_rpm", "economy_engine_speed_rpm")


def launch_time_s(params: Any, cal: Any, p_raw: int, pedal_pct: float) -> float:
    """0 to 30 km/h from standstill with the pedal stepped to ``pedal_pct`` at 1 s."""
    from plant_emulator.drivers import PedalTrace
    from tools.sim.sil import SilConfig, run_sil

    launch = PedalTrace(np.array([0.0, 1.0, 1.001, LAUNCH_DURATION_S]),
                        np.array([0.0, 0.0, pedal_pct, pedal_pct]))
    run = run_sil(params, launch, cal, SilConfig(probability_raw=p_raw))
    t, v = run.columns["time_s"], run.columns["vehicle_speed_kmh"]
    reached = np.nonzero(v >= LAUNCH_TARGET_KMH)[0]
    return float(t[reached[0]] - 1.0) if reached.size else float("nan")


def sweep_point(job: dict[str, Any]) -> dict[str, Any]:
    """One value of p: cycle run and launch run (in a worker process)."""
    from ecu.calibration import load_calibration
    from plant_emulator.drivers import CycleFollower
    from plant_emulator.engine import Engine
    from plant_emulator.params import load_vehicle_params
    from tools.sim.sil import SilConfig, run_sil
    from tools.sim.summary import sil_summary

    params = load_vehicle_params(job["vehicle"])
    cal = load_calibration(job["calibration"])
    p_raw = round(job["p"] * 1000)
    cycle = CycleFollower.from_csv(job["cycle"], params)
    result = run_sil(params, cycle, cal,
                     SilConfig(probability_raw=p_raw, duration_s=job["duration"]))
    summary = sil_summary(result, params, cycle)
    cols = result.columns
    engine = Engine(params.engine)
    body = params.vehicle
    mask = (cols["vehicle_speed_kmh"] > 5.0) & (cols["pedal_pct"] > 1.0)
    full = np.array([engine.full_load_torque_nm(n) for n in cols["engine_speed_rpm"][mask]])
    reserve = ((full - cols["engine_torque_nm"][mask]) * cols["ratio"][mask]
               * body.final_drive_ratio / body.tyre_radius_m / body.mass_kg)
    launch_s = {pedal: launch_time_s(params, cal, p_raw, pedal) for pedal in (100.0, 50.0)}
    keep = cols["time_s"] <= FIG9_SECONDS
    trace = {name: cols[name][keep] for name in FIG9_COLUMNS}
    return {
        "trace": trace,
        "probability": job["p"],
        "fuel_g": summary["fuel_g"],
        "distance_km": summary["distance_km"],
        "fuel_g_per_km": summary.get("fuel_g_per_km"),
        "fuel_Nm3_per_100km": summary.get("fuel_Nm3_per_100km"),
        "accel_reserve_mean_mps2": float(np.mean(reserve)) if reserve.size else float("nan"),
        "time_0_30_kmh_s": launch_s[100.0],
        "time_0_30_kmh_half_pedal_s": launch_s[50.0],
        "speed_pearson_r": summary.get("speed_pearson_r"),
        "ratio_tracking_rmse": summary.get("ratio_tracking_rmse"),
    }


def sweep_jobs(values: list[float], cycle: Path, vehicle: str | None,
               calibration: str | None, duration: float | None) -> list[dict[str, Any]]:
    """One job (a :func:`sweep_point` argument, picklable) per value of p."""
    return [{"p": p, "cycle": str(cycle), "vehicle": vehicle, "calibration": calibration,
             "duration": duration} for p in values]


def worker_count(n_jobs: int, jobs: int | None = None) -> int:
    """``jobs`` worker processes (default: the CPUs), no more than there are jobs."""
    return max(1, min(n_jobs, jobs or os.cpu_count() or 1))


def run_sweep(jobs: list[dict[str, Any]], workers: int
              ) -> tuple[list[dict[str, Any]], dict[float, dict[str, np.ndarray]]]:
    """The rows (one per job, in order) and the Fig. 9 traces by p."""
    with ProcessPoolExecutor(max_workers=workers) as pool:
        rows = list(pool.map(sweep_point, jobs))
    traces = {row["probability"]: row.pop("trace") for row in rows}
    return rows, traces


def write_sweep(out_dir: Path, cycle_name: str, rows: list[dict[str, Any]],
                traces: dict[float, dict[str, np.ndarray]]) -> None:
    """sweep.csv, sweep.json and, with matplotlib, sweep.png and fig9.png."""
    with OutputDir(out_dir) as out:
        with out.path("sweep.csv").open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        write_json(out.path("sweep.json"), {"cycle": cycle_name, "rows": rows})  # type: ignore[dict-item]
        plot_sweep(out.path("sweep.png"), rows)
        plot_fig9(out.path("fig9.png"), traces)
