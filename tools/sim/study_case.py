"""One case of a study, run where a Dask worker runs it (:func:`run_case`).

A case arrives self-contained (a picklable mapping built by
:mod:`tools.sim.study`): the drive as arrays, the vehicle and the
calibration as already-checked YAML data, the TCU settings, faults and
options.  Nothing is read from the client's disk, so a worker on another
machine needs only the project installed.  The case runs the lock-step SIL
(:func:`tools.sim.sil.run_sil`) without a bus log, computes the summary
(:func:`tools.metrics.summary.sil_summary`) and the trade-off figures
(:func:`tools.metrics.summary.tradeoff_figures`, with the launch runs of
:func:`launch_columns`), and returns one flat row.  A failure is returned as
a row with ``status: error`` and the error, never raised: one bad case does
not stop the others, and Dask does not retry it.
"""

from __future__ import annotations

import os
import socket
import time
import traceback
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from cvtbase.config import build_dataclass
from cvtbase.timing import CONTROL_PERIOD_S
from ecu.calibration import Calibration
from plant_emulator.drivers import CycleFollower, PedalTrace
from plant_emulator.params import VehicleParams
from tools.metrics.summary import (
    LAUNCH_BRAKE_PCT,
    LAUNCH_STEP_S,
    sil_summary,
    tipin_driver,
    tipin_figures,
    tradeoff_figures,
    write_signals_csv,
)
from tools.sim.faults import parse_faults
from tools.sim.sil import SilConfig, run_sil

#: launch runs last this long (the pedal is stepped at summary.LAUNCH_STEP_S)
LAUNCH_DURATION_S = 60.0


def worker_name() -> str:
    """The Dask worker's address, or ``local:<pid>`` outside a worker."""
    try:
        from distributed import get_worker  # start-up, optional: only on a Dask worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def build_inputs(case: dict[str, Any]) -> tuple[Any, Any, Any, Any]:
    """(vehicle params, calibration or None, driver, cycle or None) of ``case``."""
    params = build_dataclass(case["vehicle_data"], VehicleParams, case["vehicle_source"])
    cal = None
    if case["use_tcu"]:
        cal = build_dataclass(case["calibration_data"], Calibration, case["calibration_source"])
    drive = case["drive_data"]
    if case["drive_kind"] == "cycle":
        cycle = CycleFollower(np.asarray(drive["time_s"]), np.asarray(drive["speed_kmh"]), params,
                              case["params"]["drive"], style=case.get("driver_style"))
        return params, cal, cycle, cycle
    pedal = PedalTrace(np.asarray(drive["time_s"]), np.asarray(drive["pedal_pct"]),
                       np.asarray(drive["brake_pct"]), case["params"]["drive"])
    return params, cal, pedal, None


def sil_config(case: dict[str, Any], duration_s: float | None) -> Any:
    return SilConfig(transmission=case["transmission"], use_tcu=case["use_tcu"],
                     force_mode=case["force_mode"], probability_raw=case["probability_raw"],
                     duration_s=duration_s, bus=case.get("bus", "virtual"))


def launch_columns(params: Any, cal: Any, case: dict[str, Any],
                   pedal_pct: float) -> Mapping[str, np.ndarray]:
    """A launch from a braked stop: standing braked until LAUNCH_STEP_S, then the brake
    released and the pedal stepped to ``pedal_pct`` at once, 60 s, no faults."""
    launch = PedalTrace(np.array([0.0, LAUNCH_STEP_S, LAUNCH_STEP_S + 0.001, LAUNCH_DURATION_S]),
                        np.array([0.0, 0.0, pedal_pct, pedal_pct]),
                        np.array([LAUNCH_BRAKE_PCT, LAUNCH_BRAKE_PCT, 0.0, 0.0]),
                        source=f"launch {pedal_pct:g} %")
    return run_sil(params, launch, cal, sil_config(case, None)).columns


def tipin_columns(params: Any, cal: Any, case: dict[str, Any]) -> Mapping[str, np.ndarray]:
    """The tip-in run (:func:`tools.metrics.summary.tipin_driver`), no faults."""
    return run_sil(params, tipin_driver(params), cal, sil_config(case, None)).columns


def run_case(case: dict[str, Any]) -> dict[str, Any]:
    """Run one case; returns ``{"key", "status", "error", "row", "trace"}``."""
    start = time.perf_counter()
    worker = worker_name()
    try:
        row, trace = _run(case)
        status, error = "ok", None
    except Exception as exc:  # noqa: BLE001 - recorded with the case, the study goes on
        row, trace = {}, None
        status = "error"
        error = f"{type(exc).__name__}: {exc}"
        if not str(exc):
            error += " " + traceback.format_exc(limit=-1).strip().splitlines()[-1]
    row["case_wall_time_s"] = time.perf_counter() - start
    row["worker"] = worker
    return {"key": case["key"], "status": status, "error": error, "row": row, "trace": trace}


def _run(case: dict[str, Any]) -> tuple[dict[str, Any], dict[str, list[float]] | None]:
    params, cal, driver, cycle = build_inputs(case)
    faults = parse_faults(list(case["faults"]), seed=case["seed"])
    files = Path(case["files_dir"]) if case["write"] else None
    if files is not None:
        files.mkdir(parents=True, exist_ok=True)
    log_path = files / "bus.log" if files is not None and "bus_log" in case["write"] else None
    wall_start = time.perf_counter()
    result = run_sil(params, driver, cal, sil_config(case, case["duration_s"]),
                     log_path=log_path, frame_filter=faults)
    wall_s = time.perf_counter() - wall_start
    summary = sil_summary(result, params, cycle)
    summary["force_mode"] = case["force_mode"]
    summary["probability_raw"] = case["probability_raw"]
    summary["bus"] = case.get("bus", "virtual")
    if faults is not None:  # what the injector did, as sim's summary
        for kind in sorted({fault.kind for fault in faults.faults}):
            summary[f"faults_injected_{kind}"] = faults.counts[kind]
    summary["wall_time_s"] = wall_s
    summary["real_time_factor"] = summary["duration_s"] / wall_s if wall_s > 0 else None
    if files is not None and "signals" in case["write"]:
        write_signals_csv(files / "signals.csv", result.columns)
    launches = {pedal: launch_columns(params, cal, case, pedal)
                for pedal in case["launch_pedal_pct"]}
    summary.update(tradeoff_figures(summary, result.columns, params, launches))
    performance = list(launches.values())
    if launches:  # with the launches, the tip-in (the other performance figure)
        tipin = tipin_columns(params, cal, case)
        summary.update(tipin_figures(tipin))
        performance.append(tipin)
    simulated = summary["duration_s"] + sum(float(c["time_s"][-1]) for c in performance)
    summary["simulated_s"] = simulated
    trace = None
    spec = case["trace"]
    if spec is not None:
        trace = decimate(result.columns, spec["columns"], spec["every_s"], spec["until_s"])
    return summary, trace


def decimate(columns: Mapping[str, np.ndarray], names: list[str], every_s: float,
             until_s: float | None) -> dict[str, list[float]]:
    """Every ``every_s`` of the named columns (10 ms samples), up to ``until_s``; a
    column the run has not got (the TCU's, without a TCU) is left out."""
    t = columns["time_s"]
    dt = float(t[1] - t[0]) if t.size > 1 else CONTROL_PERIOD_S
    step = max(1, round(every_s / dt))
    keep = np.ones(t.size, dtype=bool) if until_s is None else t <= until_s + 1e-9
    index = np.nonzero(keep)[0][::step]
    return {name: columns[name][index].tolist() for name in names if name in columns}
