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
import sys
from pathlib import Path

from cvtbase.errors import InputError
from tools.sim.scenario import DEFAULT_CYCLE, add_vehicle_arguments, resolve_csv
from tools.sim.sweep import run_sweep, sweep_jobs, worker_count, write_sweep

HELP = "fuel vs performance over the target probability p"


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


def run(args: argparse.Namespace) -> int:
    from ecu.calibration import load_calibration
    from plant_emulator.drivers import CycleFollower
    from plant_emulator.params import load_vehicle_params

    values = parse_probabilities(args.probability)
    cycle = resolve_csv(args.cycle)
    load_vehicle_params(args.vehicle)  # fail early, in this process, with one line
    load_calibration(args.calibration)
    CycleFollower.from_csv(cycle, load_vehicle_params(args.vehicle))
    jobs = sweep_jobs(values, cycle, args.vehicle, args.calibration, args.duration)
    workers = worker_count(len(jobs), args.jobs)
    print(f"sweep: {len(jobs)} values of p on {cycle.name}, {workers} processes", file=sys.stderr)
    rows, traces = run_sweep(jobs, workers)
    write_sweep(Path(args.out or "out/sweep"), cycle.name, rows, traces)
    print(f"{'p':>5} {'g/km':>8} {'Nm3/100km':>10} {'0-30 s':>7} {'0-30 s at 50%':>14} "
          f"{'reserve m/s2':>13}")
    for row in rows:
        print(f"{row['probability']:5.2f} {row['fuel_g_per_km']:8.1f} "
              f"{row['fuel_Nm3_per_100km']:10.2f} {row['time_0_30_kmh_s']:7.2f} "
              f"{row['time_0_30_kmh_half_pedal_s']:14.2f} {row['accel_reserve_mean_mps2']:13.3f}")
    return 0
