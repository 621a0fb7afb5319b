"""The fuel / performance trade-off over the target probability p (``cvtbench sweep``).

A small study (:mod:`tools.sim.study`, so on Dask, resumable): one drive
cycle, one vehicle and calibration, one case per value of p (fixed with
``probability_raw`` in the TCU).  Each case gives

* on the drive cycle: fuel in g/km and Nm^3/100 km, and the mean acceleration
  reserve (:func:`tools.metrics.summary.tradeoff_figures`);
* launches from standstill, the time from 0 to 30 km/h: at full pedal and at
  half pedal;
* the engine speed, its target and both lines over the cycle's first 150 s
  (for Fig. 9);
* fuel per positive wheel energy (g/kWh), the engine's own g/kWh, the positive
  wheel energy, the share of driving at the ratio's limits (the actual ratio, TCU or
  not; the TCU's ratio command);
* with the TCU, the engine against the TCU's blended line (TargetEngineSpeed):
  median and 95th percentile over every driving sample and, masked, over those
  with the ratio command off its limits (:mod:`tools.metrics.tcu_metrics`);
* the least fuel per positive wheel energy a ratio schedule could have given on
  the same drive with speed changes at no cost (:func:`tools.metrics.summary.static_optimum`),
  how far above it the run was and how much of that its choice of engine speed;

for each value of p and the plain CVT map (``map``: no TCU, ``--no-tcu``), for
each vehicle, on the drive cycle (a closed-loop driver) and on a fixed pedal
(:func:`fixed_pedal_trace`: open loop, the same pedal for every p, so the
driver model's share of a difference is what the two drives disagree on).

:func:`write_sweep` writes sweep.csv, sweep.json and the plots
(:mod:`tools.report.plots_sweep`); a failing plot leaves the tables.
"""

from __future__ import annotations

import csv
import dataclasses
import os
import tempfile
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from cvtbase.csvio import read_columns
from cvtbase.errors import InputError
from cvtbase.timing import CONTROL_PERIOD_S
from ecu.calibration import load_calibration
from plant_emulator.drivers import STYLES, CycleFollower
from plant_emulator.engine import Engine
from plant_emulator.params import DEFAULT_VEHICLE, load_vehicle_params
from tools.metrics.summary import OPTIMUM_KEYS, PHASES, TIPIN_KEYS, launch_key
from tools.metrics.tcu_metrics import ENGINE_LINE_KEYS
from tools.report.outputs import write_json
from tools.sim.choices import CONTROL_MODES
from tools.sim.lanes import BATCH_DEFAULT, check_bus
from tools.sim.scenario import load_checked_vehicle, load_tcu_calibration, resolve_csv
from tools.sim.study import (
    ResultStore,
    Study,
    dry_run_lines,
    lane_text,
    run_cases,
    study_from_mapping,
)

FIG9_SECONDS = 150.0
FIG9_COLUMNS = ("time_s", "engine_speed_rpm", "target_engine_speed_rpm",
                "sporty_engine_speed_rpm", "economy_engine_speed_rpm", "ratio",
                "engine_torque_nm")
#: sweep.csv's columns: the row's name <- the study's
SWEEP_COLUMNS = {
    "drive_kind": "drive_kind",
    "vehicle": "vehicle",
    "driver": "driver",
    "control": "control",
    "p": "p",
    "probability": "probability",
    "fuel_g": "fuel_g",
    "distance_km": "distance_km",
    "fuel_g_per_km": "fuel_g_per_km",
    "fuel_Nm3_per_100km": "fuel_Nm3_per_100km",
    "wheel_energy_pos_kWh": "wheel_energy_pos_kWh",
    "fuel_g_per_wheel_kWh": "fuel_g_per_wheel_kWh",
    "traction_fuel_g_per_wheel_kWh": "traction_fuel_g_per_wheel_kWh",
    "engine_g_per_kWh": "engine_g_per_kWh",
    "engine_energy_pos_kWh": "engine_energy_pos_kWh",
    "accel_reserve_mean_mps2": "accel_reserve_mean_mps2",
    "time_0_30_kmh_s": launch_key(100.0),
    "time_0_30_kmh_half_pedal_s": launch_key(50.0),
    "time_0_20_kmh_half_pedal_s": launch_key(50.0, 20.0),
    "reserve_power_mean_kW": "reserve_power_mean_kW",
    **{key: key for key in TIPIN_KEYS},
    "actual_ratio_at_min_share": "actual_ratio_at_min_share",
    "actual_ratio_at_max_share": "actual_ratio_at_max_share",
    "ratio_at_min_share": "ratio_at_min_share",
    "ratio_at_max_share": "ratio_at_max_share",
    "engine_speed_tracking_rmse_rpm": "engine_speed_tracking_rmse_rpm",
    **{key: key for key in ENGINE_LINE_KEYS},
    **{f"phase_{name}_{suffix}": f"phase_{name}_{suffix}"
       for name in PHASES for suffix in ("s", "fuel_g", "engine_kWh", "engine_g_per_kWh")},
    "part_pedal_engine_load_median": "part_pedal_engine_load_median",
    **{key: key for key in OPTIMUM_KEYS},
    "speed_pearson_r": "speed_pearson_r",
    "ratio_tracking_rmse": "ratio_tracking_rmse",
    "worker": "worker",
    "case": "case",
}
#: the p axis's value of the plain CVT on its own map (no TCU)
NO_TCU = "map"
#: the driver styles in the tables' order (a pedal trace has none: ``-``)
DRIVER_ORDER = {"calm": 0, "normal": 1, "aggressive": 2, "-": 3}


def vehicle_entry(vehicle: str | None) -> str:
    """A study's vehicle entry for ``vehicle`` (a built-in name or a YAML path; None:
    the default).  The study derives the TCU's ratio range from the vehicle's CVT."""
    return vehicle or DEFAULT_VEHICLE


def fixed_pedal_trace(cycle: Path, vehicle: str | None, duration: float | None,
                      path: Path, style: str | None = None) -> Path:
    """The open-loop pedal for the fixed-pedal comparison: the pedal and brake the
    driver model used on ``cycle`` with the plain CVT map (no TCU), written to
    ``path``; replayed unchanged for every p, so any difference is the
    powertrain's, none the driver's."""
    # start-up: the SIL (the TCU's step too) not for `cvtbench --help`
    from tools.sim.sil import SilConfig, run_sil

    params = load_vehicle_params(vehicle)
    cols = read_columns(cycle, ("time_s", "speed_kmh"))
    driver = CycleFollower(cols["time_s"], cols["speed_kmh"], params, cycle.name,
                           style=style)
    result = run_sil(params, driver, None, SilConfig(transmission="cvt", use_tcu=False,
                                                     duration_s=duration))
    c = result.columns
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        handle.write("time_s,pedal_pct,brake_pct\n")
        handle.writelines(f"{t:.2f},{a:.3f},{b:.3f}\n" for t, a, b in zip(
            c["time_s"].tolist(), c["pedal_pct"].tolist(), c["brake_pct"].tolist(),
            strict=True))
    return path


def sweep_study(values: list[float], cycle: Path, vehicle: str | list[str | None] | None,
                calibration: str | None, duration: float | None,
                fixed_pedal: Path | None = None, no_tcu: bool = True,
                controls: tuple[str, ...] = ("coordinated", "ratio-only"),
                limit: int | None = None, bus: str = BATCH_DEFAULT,
                drivers: tuple[str, ...] = ("normal",)) -> Study:
    """The sweep as a study: one case per value of p (and the plain CVT map), per
    control mode, vehicle and driver style on the cycle and (with ``fixed_pedal``)
    on that open-loop pedal, on the lane ``bus``."""
    vehicles = vehicle if isinstance(vehicle, list) else [vehicle]
    data: dict[str, Any] = {
        "name": "sweep",
        "cycles": [str(cycle)],
        "vehicles": [vehicle_entry(v) for v in vehicles],
        "drivers": list(drivers),
        "calibrations": [calibration or "default"],
        "controls": list(controls),
        "p": list(values) + ([NO_TCU] if no_tcu else []),
        "durations": [duration],
        "launch_pedal_pct": [100.0, 50.0],
        "trace": {"every_s": CONTROL_PERIOD_S, "until_s": FIG9_SECONDS, "columns": list(FIG9_COLUMNS)},
    }
    if fixed_pedal is not None:
        data["pedals"] = [str(fixed_pedal)]
    return study_from_mapping(data, "cvtbench sweep", Path.cwd(), limit=limit, bus=bus)


def sweep_rows(study: Study, store: ResultStore) -> tuple[
        list[dict[str, Any]], list[dict[str, Any]], dict[float, dict[str, np.ndarray]]]:
    """(rows of the finished cases in order of drive, vehicle and p, failed rows, the
    Fig. 9 traces by p of the first vehicle's cycle runs)."""
    rows, failed, traces = [], [], {}
    first_vehicle = first_control = first_driver = None
    for row in store.rows(study.cases):
        if row["status"] != "ok":
            failed.append(row)
            continue
        rows.append({name: row.get(source) for name, source in SWEEP_COLUMNS.items()})
        first_vehicle = first_vehicle or row.get("vehicle")
        if row.get("control") not in (None, "-"):
            first_control = first_control or row.get("control")
        if row.get("drive_kind") == "cycle":
            first_driver = first_driver or row.get("driver")
        trace = store.trace(row["case"])
        if (trace is not None and row.get("drive_kind") == "cycle"
                and row.get("vehicle") == first_vehicle and row.get("probability") is not None
                and row.get("control") == first_control and row.get("driver") == first_driver):
            traces[row["probability"]] = trace
    rows.sort(key=lambda r: (r["drive_kind"] != "cycle", str(r["vehicle"]),
                             DRIVER_ORDER.get(str(r["driver"]), 9),
                             r["probability"] is not None, str(r["control"]),
                             -1.0 if r["probability"] is None else r["probability"]))
    return rows, failed, traces


def engine_map_inputs(vehicle: str | None, calibration: str | None
                      ) -> tuple[Any, Any, float, tuple[int, int]]:
    """(the engine, the target lines, the power at full pedal in kW, the demand maps'
    progressions: sporty, economy) for the engine-map plot of ``vehicle`` with
    ``calibration``."""
    params = load_vehicle_params(vehicle)
    cal = load_calibration(calibration)
    rq = cal.engine_request
    return (Engine(params.engine), cal.lines, rq.power_max_10w / 100.0,
            (rq.sporty_progression_pct, rq.economy_progression_pct))


def tradeoff_summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per drive kind, vehicle and control mode: economy (p = 0) against sporty (p = 1)
    of the same control mode and against
    the plain CVT map, in fuel per positive wheel energy (%), and how much of the
    g/km difference is the engine's g/kWh and how much the wheel work; how far
    economy is above the static optimum of its own drive
    (``economy_above_optimum_pct``, of it ``economy_speed_choice_pct`` its choice
    of engine speed) and that optimum against sporty
    (``economy_optimum_vs_sporty_fuel_g_per_wheel_kWh_pct``: an optimistic
    figure, with speed changes at no cost)."""
    out = []
    groups: dict[tuple[Any, Any, Any, Any], dict[Any, dict[str, Any]]] = {}
    plain_rows = {(r["drive_kind"], r["vehicle"], r.get("driver")): r
                  for r in rows if r["probability"] is None}
    for r in rows:
        if r["probability"] is not None:
            groups.setdefault((r["drive_kind"], r["vehicle"], r.get("driver"),
                               r.get("control")), {})[r["probability"]] = r

    def pct(a: Any, b: Any) -> float:
        return 100.0 * (a / b - 1.0) if a and b else float("nan")

    for (kind, vehicle, driver, control), by_p in groups.items():
        eco, sporty = by_p.get(0.0), by_p.get(1.0)
        plain = plain_rows.get((kind, vehicle, driver))
        if eco is None:
            continue
        entry: dict[str, Any] = {"drive_kind": kind, "vehicle": vehicle, "driver": driver,
                                 "control": control}
        for name, other in (("sporty", sporty), ("map", plain)):
            if other is None:
                continue
            for key in ("fuel_g_per_wheel_kWh", "traction_fuel_g_per_wheel_kWh",
                        "engine_g_per_kWh", "wheel_energy_pos_kWh", "fuel_g_per_km"):
                entry[f"economy_vs_{name}_{key}_pct"] = pct(eco[key], other[key])
        entry["economy_above_optimum_pct"] = eco.get("optimum_excess_pct", float("nan"))
        entry["economy_speed_choice_pct"] = eco.get("optimum_speed_choice_pct", float("nan"))
        if sporty is not None:
            # economy's drive at its static optimum against sporty (speed changes free)
            entry["economy_optimum_vs_sporty_fuel_g_per_wheel_kWh_pct"] = pct(
                eco.get("optimum_fuel_g_per_wheel_kWh"), sporty["fuel_g_per_wheel_kWh"])
        out.append(entry)
    return out


def tradeoff_lines(entries: list[dict[str, Any]]) -> list[str]:
    """One line per drive and vehicle of :func:`tradeoff_summary` with economy and
    sporty: economy against sporty (and the map) per positive wheel energy and per km,
    and how far economy is above its drive's static optimum."""

    def pct(value: Any) -> str:
        return f"{value:+.1f} %" if isinstance(value, float) and np.isfinite(value) else "n/a"

    lines = []
    styles = {e.get("driver") for e in entries if e.get("driver") not in (None, "-")}
    for e in entries:
        if "economy_vs_sporty_fuel_g_per_wheel_kWh_pct" not in e:
            continue
        kind = "cycle" if e["drive_kind"] == "cycle" else "fixed pedal"
        # the driver named where it is not the one default style of the whole sweep
        who = f", {e['driver']} driver" if e.get("driver") not in (None, "-") and (
            len(styles) > 1 or e["driver"] != "normal") else ""
        text = (f"{kind}, {e['vehicle']}{who}, {e.get('control')}: economy against sporty "
                f"{pct(e['economy_vs_sporty_fuel_g_per_wheel_kWh_pct'])} fuel per positive "
                f"wheel kWh ({pct(e['economy_vs_sporty_fuel_g_per_km_pct'])} per km)")
        if "economy_vs_map_fuel_g_per_wheel_kWh_pct" in e:
            text += f", against the map {pct(e['economy_vs_map_fuel_g_per_wheel_kWh_pct'])}"
        above = e.get("economy_above_optimum_pct")
        if isinstance(above, float) and np.isfinite(above):
            text += (f"; {above:.1f} % above its drive's static optimum, "
                     f"{e.get('economy_speed_choice_pct', float('nan')):.1f} % of it its choice "
                     "of engine speed")
        lines.append(text)
    return lines


def sweep_run_info(cycle_name: str, rows: list[dict[str, Any]],
                   calibration: str | None = None) -> Any:
    """The plots' :class:`~tools.report.plots_style.RunInfo` of a sweep: its cycle,
    every vehicle and each p once (``map`` for the plain CVT map), no one mode."""
    from tools.report.plots_style import RunInfo, name_of  # start-up: plots only

    ps = sorted({r["probability"] for r in rows if r["probability"] is not None})
    p_text = ", ".join([f"{p:g}" for p in ps]
                       + ([NO_TCU] if any(r["probability"] is None for r in rows) else []))
    return RunInfo(command="sweep", cycle=name_of(cycle_name),
                   vehicle=", ".join(dict.fromkeys(str(r["vehicle"]) for r in rows)),
                   calibration=name_of(calibration), mode="",
                   probability=f"{p_text} (one run each)")


def write_sweep(out_dir: Path, cycle_name: str, rows: list[dict[str, Any]],
                traces: dict[float, dict[str, np.ndarray]], warn: Any = None,
                vehicle: str | None = None, calibration: str | None = None,
                engine_map: tuple[Any, Any, float, tuple[int, int]] | None = None,
                bus: str = BATCH_DEFAULT) -> None:
    """sweep.csv, sweep.json and, with matplotlib, sweep.png, fig9.png and (with
    ``engine_map``: the engine, the target lines and the power at full pedal)
    engine_map.png; the tables first, so a failing plot (reported through ``warn``)
    leaves them.  ``vehicle`` and ``calibration`` (files or built-in names, None:
    shipped) name the run in the plots' titles; ``bus``: the lane the cases ran on
    (sweep.json's ``bus``)."""
    # start-up: the plotting modules and tools.sim.choices not for `cvtbench --help`
    from tools.report.plots_sweep import plot_engine_map, plot_fig9, plot_sweep
    from tools.sim.choices import vehicle_name

    out_dir.mkdir(parents=True, exist_ok=True)
    with (out_dir / "sweep.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(SWEEP_COLUMNS))
        writer.writeheader()
        writer.writerows({k: ("" if v is None else v) for k, v in row.items()} for row in rows)
    write_json(out_dir / "sweep.json", {"cycle": cycle_name, "bus": bus,
                                        "rows": rows,  # type: ignore[dict-item]
                                        "tradeoff": tradeoff_summary(rows)})
    if not rows:
        return
    plot_rows = [{k: (float("nan") if v is None else v) for k, v in row.items()} for row in rows]
    # sweep.png: every vehicle of the sweep; fig9 and engine_map: the first one's traces
    info_all = sweep_run_info(cycle_name, rows, calibration)
    info = dataclasses.replace(info_all, vehicle=vehicle_name(vehicle))
    cal = load_tcu_calibration(load_checked_vehicle(vehicle), calibration)
    limits = (cal.ratio.min_raw / 1000.0, cal.ratio.max_raw / 1000.0)
    plots: list[tuple[str, Any, Any]] = [
        ("sweep.png", partial(plot_sweep, info=info_all), plot_rows),
        ("fig9.png", partial(plot_fig9, info=info, ratio_limits=limits), traces)]
    if engine_map is not None:
        engine, lines, power_kw, progression = engine_map
        plots.append(("engine_map.png",
                      lambda path, data: plot_engine_map(path, engine, lines, power_kw, data,
                                                         info=info,
                                                         progression_pct=progression),
                      traces))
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
    #: ``dry_run``: the cases and the estimate (:func:`tools.sim.study.dry_run_lines`),
    #: nothing run or written
    plan: list[str] = dataclasses.field(default_factory=list)


def sweep(
    *,
    probabilities: Any = (0.0, 0.25, 0.5, 0.75, 1.0),
    cycle: str | Path = "manhattan_bus",
    vehicle: str | Path | list[str | Path] | None = None,
    calibration: str | Path | None = None,
    duration: float | None = None,
    fixed_pedal: bool = True,
    out: str | Path = "out/sweep",
    jobs: int | None = None,
    scheduler: str | None = None,
    progress: Any = None,
    info: Any = None,
    warn: Any = None,
    control: str | list[str] | tuple[str, ...] = ("coordinated", "ratio-only"),
    limit: int | None = None,
    dry_run: bool = False,
    bus: str = BATCH_DEFAULT,
    driver: str | list[str] | tuple[str, ...] = "normal",
) -> SweepResult:
    """The fuel / performance trade-off over p: one closed-loop case per value of
    ``probabilities`` (each 0..1) on ``cycle`` (a built-in name or a CSV path), as
    Dask tasks on a local cluster of ``jobs`` processes (or ``scheduler``), stored
    in ``out`` as they finish (a rerun skips finished values); then sweep.csv,
    sweep.json and the plots.  ``vehicle``: a built-in name or a YAML path, or a list
    of them (each vehicle its own cases); ``calibration``: a YAML path;
    ``fixed_pedal``: also each case on an open-loop pedal trace (the first vehicle's
    driver on the cycle, ``fixed_pedal.csv``) and the plain CVT map; ``control``: the
    control modes (``coordinated``, ``ratio-only``; default both, side by side), each
    over the calibration.  ``limit``: only the first ``limit`` cases (in the order
    drive: the cycle, then the fixed pedal; vehicle; control; p); ``dry_run``: only the cases and the estimated time
    (``SweepResult.plan``), nothing run nor written; ``bus``: the lane the cases run on,
    ``lockstep`` (default) or ``virtual`` (python-can's virtual bus): the same results;
    ``driver``: the cycle follower's driving style (``calm``, ``normal``, ``aggressive``),
    or a list of them, each its own cases (the fixed pedal is the first one's)."""
    check_bus(bus)
    drivers = (driver,) if isinstance(driver, str) else tuple(driver)
    if not drivers or any(d not in STYLES for d in drivers):
        raise InputError(f"driver: expected {', '.join(STYLES)} (or a list of them), "
                         f"got {driver!r}")
    drivers = tuple(dict.fromkeys(drivers))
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
    controls = (control,) if isinstance(control, str) else tuple(control)
    if not controls or any(c not in CONTROL_MODES for c in controls):
        raise InputError(f"control: expected {' and/or '.join(CONTROL_MODES)}, got {control!r}")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise InputError(f"jobs: expected at least 1, got {jobs!r}")
    if duration is not None and (isinstance(duration, bool) or not isinstance(
            duration, int | float) or not duration > 0):
        raise InputError(f"duration: expected a positive number of seconds, got {duration!r}")
    vehicles = vehicle if isinstance(vehicle, list | tuple) else [vehicle]
    for name, value in [*(("vehicle", v) for v in vehicles), ("calibration", calibration)]:
        if value is not None and not isinstance(value, str | Path):
            raise InputError(f"{name}: expected a YAML path, got {type(value).__name__}")
    names = [None if v is None else str(v) for v in vehicles] or [None]
    cal_name = None if calibration is None else str(calibration)

    load_calibration(cal_name)  # a bad file: its one-line error before any output
    cycle_path = resolve_csv(str(cycle))
    folder = Path(out)
    if dry_run:  # the fixed pedal's trace only to count its cases: in a folder of its own
        with tempfile.TemporaryDirectory(prefix="cvtbench-sweep-") as scratch:
            fixed = fixed_pedal_trace(cycle_path, names[0], duration,
                                      Path(scratch) / "fixed_pedal.csv",
                                      drivers[0]) if fixed_pedal else None
            study = sweep_study(values, cycle_path, names, cal_name, duration, fixed,
                                controls=tuple(dict.fromkeys(controls)), limit=limit,
                                bus=bus, drivers=drivers)
        done = ResultStore(folder) if (folder / "cases").is_dir() else None
        workers = max(1, min(len(study.cases), jobs or os.cpu_count() or 1))
        return SweepResult([], [], {}, folder, plan=dry_run_lines(study, done, workers))
    fixed = fixed_pedal_trace(cycle_path, names[0], duration,
                              folder / "fixed_pedal.csv", drivers[0]) if fixed_pedal else None
    study = sweep_study(values, cycle_path, names, cal_name, duration, fixed,
                        controls=tuple(dict.fromkeys(controls)), limit=limit,
                        bus=bus, drivers=drivers)
    store = ResultStore(folder)
    workers = max(1, min(len(study.cases), jobs or os.cpu_count() or 1))
    if info is not None:
        info(f"{len(study.cases)} cases (p, control mode, driver, vehicle, drive) on "
             f"{cycle_path.name}, "
             f"on {lane_text(bus)}")
    stats = run_cases(study.cases, store, scheduler=scheduler, workers=workers,
                      progress=progress, info=info)
    rows, failed, traces = sweep_rows(study, store)
    write_sweep(folder, cycle_path.name, rows, traces, warn=warn, vehicle=names[0],
                calibration=cal_name, engine_map=engine_map_inputs(names[0], cal_name),
                bus=bus)
    return SweepResult(rows, failed, traces, folder, stats.interrupted)
