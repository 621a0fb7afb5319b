"""The fuel / performance trade-off over the target probability p (``cvtbench sweep``).

A small study (:mod:`tools.sim.study`, so on Dask, resumable): one drive
cycle, one vehicle and calibration, one case per value of p (fixed with
``probability_raw`` in the TCU).  Each case gives

* on the drive cycle: fuel in g/km and Nm^3/100 km, and the mean acceleration
  reserve (:func:`tools.sim.summary.tradeoff_figures`);
* launches from standstill, the time from 0 to 30 km/h: at full pedal and at
  half pedal;
* the engine speed, its target and both lines over the cycle's first 150 s
  (for Fig. 9).

:func:`write_sweep` writes sweep.csv, sweep.json and the plots
(:mod:`tools.report.plots_sweep`); a failing plot leaves the tables.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tools.report.outputs import write_json
from tools.sim.study import ResultStore, Study, study_from_mapping
from tools.sim.summary import launch_key

FIG9_SECONDS = 150.0
FIG9_COLUMNS = ("time_s", "engine_speed_rpm", "target_engine_speed_rpm",
                "sporty_engine_speed_rpm", "economy_engine_speed_rpm", "ratio")
#: sweep.csv's columns: the row's name <- the study's
SWEEP_COLUMNS = {
    "probability": "probability",
    "fuel_g": "fuel_g",
    "distance_km": "distance_km",
    "fuel_g_per_km": "fuel_g_per_km",
    "fuel_Nm3_per_100km": "fuel_Nm3_per_100km",
    "fuel_g_per_wheel_kWh": "fuel_g_per_wheel_kWh",
    "accel_reserve_mean_mps2": "accel_reserve_mean_mps2",
    "time_0_30_kmh_s": launch_key(100.0),
    "time_0_30_kmh_half_pedal_s": launch_key(50.0),
    "speed_pearson_r": "speed_pearson_r",
    "ratio_tracking_rmse": "ratio_tracking_rmse",
    "worker": "worker",
    "case": "case",
}


def sweep_study(values: list[float], cycle: Path, vehicle: str | None,
                calibration: str | None, duration: float | None) -> Study:
    """The sweep as a study: one case per value of p."""
    data: dict[str, Any] = {
        "name": "sweep",
        "cycles": [str(cycle)],
        "vehicles": [vehicle or "table1"],
        "calibrations": [calibration or "default"],
        "p": list(values),
        "durations": [duration],
        "launch_pedal_pct": [100.0, 50.0],
        "trace": {"every_s": 0.01, "until_s": FIG9_SECONDS, "columns": list(FIG9_COLUMNS)},
    }
    return study_from_mapping(data, "cvtbench sweep", Path.cwd())


def sweep_rows(study: Study, store: ResultStore) -> tuple[
        list[dict[str, Any]], list[dict[str, Any]], dict[float, dict[str, np.ndarray]]]:
    """(rows of the finished cases in order of p, failed rows, Fig. 9 traces by p)."""
    rows, failed, traces = [], [], {}
    for row in store.rows(study.cases):
        if row["status"] != "ok":
            failed.append(row)
            continue
        rows.append({name: row.get(source) for name, source in SWEEP_COLUMNS.items()})
        trace = store.trace(row["case"])
        if trace is not None:
            traces[row["probability"]] = trace
    return rows, failed, traces


def write_sweep(out_dir: Path, cycle_name: str, rows: list[dict[str, Any]],
                traces: dict[float, dict[str, np.ndarray]], warn: Any = None,
                vehicle: str | None = None, calibration: str | None = None) -> None:
    """sweep.csv, sweep.json and, with matplotlib, sweep.png and fig9.png; the tables
    first, so a failing plot (reported through ``warn``) leaves them.  ``vehicle``
    and ``calibration`` (files, None: shipped) name the run in the plots' titles."""
    from functools import partial

    from ecu.calibration import load_calibration
    from plant_emulator.params import default_vehicle_path
    from tools.report.plots_style import RunInfo, name_of
    from tools.report.plots_sweep import plot_fig9, plot_sweep

    out_dir.mkdir(parents=True, exist_ok=True)
    with (out_dir / "sweep.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(SWEEP_COLUMNS))
        writer.writeheader()
        writer.writerows({k: ("" if v is None else v) for k, v in row.items()} for row in rows)
    write_json(out_dir / "sweep.json", {"cycle": cycle_name, "rows": rows})  # type: ignore[dict-item]
    if not rows:
        return
    plot_rows = [{k: (float("nan") if v is None else v) for k, v in row.items()} for row in rows]
    info = RunInfo(command="sweep", cycle=name_of(cycle_name),
                   vehicle=name_of(vehicle or default_vehicle_path()),
                   calibration=name_of(calibration),
                   probability=", ".join(f"{r['probability']:g}" for r in rows)
                   + " (one run each)")
    cal = load_calibration(calibration)
    limits = (cal.ratio.min_raw / 1000.0, cal.ratio.max_raw / 1000.0)
    plots: list[tuple[str, Any, Any]] = [
        ("sweep.png", partial(plot_sweep, info=info), plot_rows),
        ("fig9.png", partial(plot_fig9, info=info, ratio_limits=limits), traces)]
    for name, plot, data in plots:
        try:
            plot(out_dir / name, data)
        except Exception as exc:  # noqa: BLE001 - the tables are written; say what failed
            if warn is not None:
                warn(f"{name} failed ({type(exc).__name__}: {exc}); sweep.csv is complete")


@dataclass
class SweepResult:
    """A finished sweep (its files are in ``out``, written as it ran).

    ``rows``     one dict per finished value of p, the columns of sweep.csv;
    ``failed``   the rows of cases that failed (with ``error``);
    ``traces``   p -> the first 150 s of ``time_s``, ``engine_speed_rpm`` and its
                 target and lines (Fig. 9), ``{column: 1-D array}``;
    ``out``      the folder (sweep.csv, sweep.json, sweep.png, fig9.png, cases/).
    """

    rows: list[dict[str, Any]]
    failed: list[dict[str, Any]]
    traces: dict[float, dict[str, np.ndarray]]
    out: Path
    interrupted: bool = False


def sweep(
    *,
    probabilities: Any = (0.0, 0.25, 0.5, 0.75, 1.0),
    cycle: str | Path = "manhattan_bus",
    vehicle: str | Path | None = None,
    calibration: str | Path | None = None,
    duration: float | None = None,
    out: str | Path = "out/sweep",
    jobs: int | None = None,
    scheduler: str | None = None,
    progress: Any = None,
    info: Any = None,
    warn: Any = None,
) -> SweepResult:
    """The fuel / performance trade-off over p: one closed-loop case per value of
    ``probabilities`` (each 0..1) on ``cycle`` (a built-in name or a CSV path), as
    Dask tasks on a local cluster of ``jobs`` processes (or ``scheduler``), stored
    in ``out`` as they finish (a rerun skips finished values); then sweep.csv,
    sweep.json and the plots.  ``vehicle`` / ``calibration``: YAML paths."""
    import os

    from cvtbase.errors import InputError
    from tools.sim.scenario import resolve_csv
    from tools.sim.study import run_cases

    if isinstance(probabilities, int | float):
        probabilities = [probabilities]
    values = []
    for value in probabilities:
        if isinstance(value, bool) or not isinstance(value, int | float) or \
                not 0.0 <= value <= 1.0:
            raise InputError(f"probabilities: {value!r} is not a number 0..1")
        values.append(float(value))
    if not values:
        raise InputError("probabilities: give at least one value")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise InputError(f"jobs: expected at least 1, got {jobs!r}")
    if duration is not None and (isinstance(duration, bool) or not isinstance(
            duration, int | float) or not duration > 0):
        raise InputError(f"duration: expected a positive number of seconds, got {duration!r}")
    for name, value in (("vehicle", vehicle), ("calibration", calibration)):
        if value is not None and not isinstance(value, str | Path):
            raise InputError(f"{name}: expected a YAML path, got {type(value).__name__}")
    cycle_path = resolve_csv(str(cycle))
    study = sweep_study(values, cycle_path, None if vehicle is None else str(vehicle),
                        None if calibration is None else str(calibration), duration)
    folder = Path(out)
    store = ResultStore(folder)
    workers = max(1, min(len(study.cases), jobs or os.cpu_count() or 1))
    if info is not None:
        info(f"{len(study.cases)} values of p on {cycle_path.name}")
    stats = run_cases(study.cases, store, scheduler=scheduler, workers=workers,
                      progress=progress, info=info)
    rows, failed, traces = sweep_rows(study, store)
    write_sweep(folder, cycle_path.name, rows, traces, warn=warn,
                vehicle=None if vehicle is None else str(vehicle),
                calibration=None if calibration is None else str(calibration))
    return SweepResult(rows, failed, traces, folder, stats.interrupted)
