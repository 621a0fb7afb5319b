"""``cvtbench compare``: the AT and the CVT (own shift map, no TCU) on the same
pedal input, like the paper's Fig. 5.

Writes ``DIR/compare.json`` (speed agreement, distances, shift-shock figures),
``DIR/signals_at.csv``, ``DIR/signals_cvt.csv`` and, with matplotlib,
``DIR/compare.png``.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from cvtbase import metrics
from cvtbase.errors import InputError
from plant_emulator.drivers import PedalTrace
from plant_emulator.params import load_vehicle_params
from plant_emulator.run import Trace, simulate, summary
from tools.report.outputs import OutputDir, write_json

#: a sample-to-sample ratio change above this (per 10 ms) is a step
RATIO_STEP_THRESHOLD = 0.1


def add_subparser(sub: Any) -> None:
    parser = sub.add_parser(
        "compare",
        help="AT vs CVT (no TCU) on the same pedal input (Fig. 5)",
        description="Run the AT and the CVT on its own shift map with the same pedal trace "
                    "and compare speed, distance and shift shock.",
    )
    parser.add_argument("--pedal", required=True, metavar="CSV",
                        help="pedal trace, header time_s,pedal_pct[,brake_pct]")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
    parser.add_argument("--vehicle", metavar="YAML", help="vehicle parameters (default: Table I bus)")
    parser.add_argument("--duration", type=float, metavar="S", help="simulated seconds (default: the trace's)")
    parser.add_argument("--dt", type=float, metavar="S", help="integration step (default from the vehicle file)")
    parser.set_defaults(handler=run)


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


def compare_traces(at: Trace, cvt: Trace) -> dict[str, Any]:
    """compare.json content; shift windows are the AT's gear changes, for both."""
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
        for key, value in summary(trace).items():
            if key != "transmission":
                out[f"{name}_{key}"] = value
        for key, value in shift_shock(trace, events).items():
            out[f"{name}_{key}"] = value
    return out


def _progress(label: str) -> Any:
    if not sys.stderr.isatty():
        return None

    def report(fraction: float) -> None:
        end = "\n" if fraction >= 1.0 else ""
        print(f"\r{label}: {100.0 * fraction:5.1f} %", end=end, file=sys.stderr, flush=True)

    return report


def run(args: argparse.Namespace) -> int:
    params = load_vehicle_params(args.vehicle)
    driver = PedalTrace.from_csv(args.pedal)
    if args.duration is not None and not args.duration > 0.0:
        raise InputError(f"--duration: expected a positive number of seconds, got {args.duration:g}")
    if args.dt is not None and not 0.0 < args.dt <= 0.01:
        raise InputError(f"--dt: expected a step in (0, 0.01] s, got {args.dt:g}")
    traces = {
        name: simulate(params, driver, name, args.duration, args.dt, progress=_progress(f"compare {name}"))
        for name in ("at", "cvt")
    }
    result = compare_traces(traces["at"], traces["cvt"])
    result["pedal_file"] = str(args.pedal)
    result["vehicle_file"] = str(args.vehicle) if args.vehicle else "default (Table I)"
    with OutputDir(args.out) as out:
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
    return 0
