"""``cvtbench sweep``: the fuel / performance trade-off over the target probability p.

For each p (fixed with ``--probability`` in the TCU), two closed-loop runs in
simulated time, in parallel worker processes:

* the drive cycle: fuel in g/km and Nm^3/100 km, and the mean acceleration
  reserve: over samples above 5 km/h with the pedal pressed, the extra
  acceleration the engine could give at its current speed and the current
  ratio, ``(T_full(n) - T_e) * ratio * final_drive / r / m`` in m/s^2;
* launches from standstill, the time from 0 to 30 km/h: at full pedal (where
  both target lines sit at the speed of maximum power, so p changes little)
  and at half pedal (where the lines are furthest apart).

Writes DIR/sweep.csv, DIR/sweep.json and, with matplotlib, DIR/sweep.png (the
trade-off) and DIR/fig9.png (like the paper's Fig. 9: target vs actual engine
speed for p = 1 (sporty line), p = 0 (economy line) and p = 0.5, whichever of
them the sweep ran, over the cycle's first 150 s).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from cvtbase.errors import InputError
from tools.report.outputs import OutputDir, write_json
from tools.sim.scenario import DEFAULT_CYCLE, add_vehicle_arguments, resolve_csv

HELP = "fuel vs performance over the target probability p"
LAUNCH_TARGET_KMH = 30.0
LAUNCH_DURATION_S = 60.0
FIG9_SECONDS = 150.0
FIG9_COLUMNS = ("time_s", "engine_speed_rpm", "target_engine_speed_rpm",
                "sporty_engine_speed_rpm", "economy_engine_speed_rpm")


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser("sweep", help=HELP, description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cycle", default=DEFAULT_CYCLE, metavar="CSV",
                        help=f"drive cycle CSV or built-in name (default {DEFAULT_CYCLE})")
    parser.add_argument("--probability", default="0,0.25,0.5,0.75,1", metavar="P,P,...",
                        help="comma-separated values of p (default 0,0.25,0.5,0.75,1)")
    parser.add_argument("--out", default=None, metavar="DIR", help="output folder (default out/sweep)")
    parser.add_argument("--calibration", metavar="YAML", help="TCU calibration")
    parser.add_argument("--duration", type=float, metavar="S", help="limit the cycle to S seconds")
    parser.add_argument("--jobs", type=int, default=None, help="worker processes (default: CPUs)")
    add_vehicle_arguments(parser)
    parser.set_defaults(handler=run)


def parse_probabilities(text: str) -> list[float]:
    values = []
    for part in text.split(","):
        part = part.strip()
        try:
            value = float(part)
        except ValueError:
            raise InputError(f"--probability: {part!r} is not a number (expected e.g. 0,0.5,1)") from None
        if not 0.0 <= value <= 1.0:
            raise InputError(f"--probability: {value:g} is outside 0..1")
        values.append(value)
    if not values:
        raise InputError("--probability: give at least one value")
    return values


def _launch_time_s(params: Any, cal: Any, p_raw: int, pedal_pct: float) -> float:
    """0 to 30 km/h from standstill with the pedal stepped to ``pedal_pct`` at 1 s."""
    from plant_emulator.drivers import PedalTrace
    from tools.sim.sil import SilConfig, run_sil

    launch = PedalTrace(np.array([0.0, 1.0, 1.001, LAUNCH_DURATION_S]),
                        np.array([0.0, 0.0, pedal_pct, pedal_pct]))
    run = run_sil(params, launch, cal, SilConfig(probability_raw=p_raw))
    t, v = run.columns["time_s"], run.columns["vehicle_speed_kmh"]
    reached = np.nonzero(v >= LAUNCH_TARGET_KMH)[0]
    return float(t[reached[0]] - 1.0) if reached.size else float("nan")


def _one(job: dict[str, Any]) -> dict[str, Any]:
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
    launch_s = {pedal: _launch_time_s(params, cal, p_raw, pedal) for pedal in (100.0, 50.0)}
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


def run(args: argparse.Namespace) -> int:
    from ecu.calibration import load_calibration
    from plant_emulator.params import load_vehicle_params

    values = parse_probabilities(args.probability)
    cycle = resolve_csv(args.cycle)
    load_vehicle_params(args.vehicle)  # fail early, in this process, with one line
    load_calibration(args.calibration)
    from plant_emulator.drivers import CycleFollower

    CycleFollower.from_csv(cycle, load_vehicle_params(args.vehicle))
    jobs = [{"p": p, "cycle": str(cycle), "vehicle": args.vehicle,
             "calibration": args.calibration, "duration": args.duration} for p in values]
    workers = max(1, min(len(jobs), args.jobs or os.cpu_count() or 1))
    print(f"sweep: {len(jobs)} values of p on {cycle.name}, {workers} processes", file=sys.stderr)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        rows = list(pool.map(_one, jobs))
    traces = {row["probability"]: row.pop("trace") for row in rows}
    out_dir = Path(args.out or "out/sweep")
    with OutputDir(out_dir) as out:
        with out.path("sweep.csv").open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        write_json(out.path("sweep.json"), {"cycle": cycle.name, "rows": rows})  # type: ignore[dict-item]
        _plot(out.path("sweep.png"), rows)
        _plot_fig9(out.path("fig9.png"), traces)
    print(f"{'p':>5} {'g/km':>8} {'Nm3/100km':>10} {'0-30 s':>7} {'0-30 s at 50%':>14} "
          f"{'reserve m/s2':>13}")
    for row in rows:
        print(f"{row['probability']:5.2f} {row['fuel_g_per_km']:8.1f} "
              f"{row['fuel_Nm3_per_100km']:10.2f} {row['time_0_30_kmh_s']:7.2f} "
              f"{row['time_0_30_kmh_half_pedal_s']:14.2f} {row['accel_reserve_mean_mps2']:13.3f}")
    return 0


def _plot(path: Path, rows: list[dict[str, Any]]) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("sweep: matplotlib not installed, no plot", file=sys.stderr)
        return
    p = [r["probability"] for r in rows]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    axes[0].plot(p, [r["fuel_g_per_km"] for r in rows], "o-")
    axes[0].set_ylabel("fuel [g/km]")
    axes[1].plot(p, [r["time_0_30_kmh_s"] for r in rows], "o-", color="tab:red",
                 label="full pedal")
    axes[1].plot(p, [r["time_0_30_kmh_half_pedal_s"] for r in rows], "s--", color="tab:purple",
                 label="half pedal")
    axes[1].set_ylabel("0-30 km/h [s]")
    axes[1].legend(fontsize=8)
    axes[2].plot([r["fuel_g_per_km"] for r in rows], [r["accel_reserve_mean_mps2"] for r in rows],
                 "o-", color="tab:green")
    for r in rows:
        axes[2].annotate(f"p={r['probability']:g}", (r["fuel_g_per_km"], r["accel_reserve_mean_mps2"]))
    axes[2].set_xlabel("fuel [g/km]")
    axes[2].set_ylabel("mean acceleration reserve [m/s2]")
    for ax in axes[:2]:
        ax.set_xlabel("target probability p")
    fig.suptitle("economy (p = 0) vs sporty (p = 1)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_fig9(path: Path, traces: dict[float, dict[str, np.ndarray]]) -> None:
    names = {1.0: "sporty line (p = 1)", 0.0: "economy line (p = 0)", 0.5: "p = 0.5"}
    runs = {label: traces[p] for p, label in names.items() if p in traces}
    if not runs:
        return
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return
    from tools.report.plots_sim import plot_tracking

    plot_tracking(path, runs)
