"""The AT against the CVT on its own shift map (no TCU), on the same pedal input:
speed agreement, distances and shift shock (``cvtbench compare``, paper Fig. 5).

:func:`compare_runs` simulates both, :func:`write_compare` writes
``compare.json``, ``signals_at.csv``, ``signals_cvt.csv`` and, with
matplotlib, ``compare.png``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cvtbase import metrics
from plant_emulator.drivers import CycleFollower, PedalTrace
from plant_emulator.params import VehicleParams
from plant_emulator.run import Trace, simulate, summary
from tools.report.outputs import OutputDir, write_json

#: a sample-to-sample ratio change above this (per 10 ms) is a step
RATIO_STEP_THRESHOLD = 0.1


def shift_shock(trace: Trace, events_s: np.ndarray) -> dict[str, float]:
    """Shift-shock figures of one trace, measured around the given shift moments."""
    t = trace.time_s
    drops = metrics.engine_speed_drops_rpm(t, trace["engine_speed_rpm"], events_s)
    dips = metrics.torque_dips_nm(t, trace["trans_output_torque_nm"], events_s)
    return {
        "peak_jerk_mps3": metrics.peak_jerk_mps3(t, trace["accel_mps2"]),
        "peak_jerk_in_shift_mps3": metrics.peak_jerk_in_windows_mps3(t, trace["accel_mps2"], events_s),
        "ratio_steps": float(metrics.ratio_steps(trace["ratio"], RATIO_STEP_THRESHOLD)),
        "max_engine_speed_drop_in_shift_rpm": max(drops, default=0.0),
        "max_torque_dip_in_shift_nm": max(dips, default=0.0),
    }


def compare_traces(at: Trace, cvt: Trace, cycle: Any = None) -> dict[str, Any]:
    """compare.json content; shift windows are the AT's gear changes, for both.

    With ``cycle`` (both driven by the cycle follower) each run's summary also
    has its cycle-following figures (``at_speed_max_error_kmh`` whole cycle,
    ``at_speed_max_error_followable_kmh`` where the vehicle can follow,
    ``at_speed_pearson_r``, the same for ``cvt_``).
    """
    events = metrics.shift_times(at.time_s, at["gear"])
    speed_at = at["vehicle_speed_kmh"]
    speed_cvt = cvt["vehicle_speed_kmh"]
    out: dict[str, Any] = {
        "speed_max_error_kmh": metrics.max_abs_error(speed_at, speed_cvt),
        "speed_pearson_r": metrics.pearson_r(speed_at, speed_cvt),
        "cvt_minus_at_mean_speed_kmh": float(np.mean(speed_cvt - speed_at)),
        "at_shift_count": int(events.size),
    }
    for name, trace in (("at", at), ("cvt", cvt)):
        for key, value in summary(trace, cycle).items():
            if key != "transmission":
                out[f"{name}_{key}"] = value
        for key, value in shift_shock(trace, events).items():
            out[f"{name}_{key}"] = value
    return out


def compare_runs(
    params: VehicleParams, driver: PedalTrace | CycleFollower, duration_s: float | None = None,
    dt_s: float | None = None,
    progress: Callable[[str], Callable[[float], None] | None] = lambda name: None,
) -> dict[str, Trace]:
    """The AT and the CVT (no TCU) on ``driver`` (a pedal trace, or a cycle follower:
    each run gets a fresh copy); ``progress(name)`` a callback per run."""
    import copy

    return {
        name: simulate(params, copy.deepcopy(driver), name, duration_s, dt_s,
                       progress=progress(name))
        for name in ("at", "cvt")
    }


def write_compare(out_dir: Path, traces: dict[str, Trace], result: dict[str, Any]) -> None:
    """compare.json, the two signals CSVs and, with matplotlib, compare.png."""
    with OutputDir(out_dir) as out:
        write_json(out.path("compare.json"), result)
        for name, trace in traces.items():
            trace.write_csv(out.path(f"signals_{name}.csv"))
        try:
            from tools.report.plots import plot_fig5
        except ImportError:
            print("cvtbench compare: matplotlib is not installed, compare.png not written "
                  "(pip install cvtbench[plot])", file=sys.stderr)
        else:
            plot_fig5(traces, out.path("compare.png"))
