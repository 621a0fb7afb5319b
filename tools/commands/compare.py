"""``cvtbench compare``: the AT and the CVT (own shift map, no TCU) on the same
pedal input, like the paper's Fig. 5 (``--pedal``), or both following the same
drive cycle with the driver model (``--cycle``: each run's cycle-following
figures too).

Writes ``DIR/compare.json`` (speed agreement, distances, shift-shock figures),
``DIR/signals_at.csv``, ``DIR/signals_cvt.csv`` and, with matplotlib,
``DIR/compare.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from cvtbase.bounds import duration, plant_step
from cvtbase.errors import InputError
from plant_emulator.drivers import CycleFollower, PedalTrace
from tools.analysis.compare import compare_runs, compare_traces, write_compare
from tools.report.outputs import OutputDir, output_path
from tools.sim.scenario import add_vehicle_arguments, input_files, load_checked_vehicle, resolve_csv


def add_subparser(sub: Any) -> None:
    parser = sub.add_parser(
        "compare",
        help="AT vs CVT (no TCU) on the same pedal input (Fig. 5)",
        description="Run the AT and the CVT on its own shift map with the same pedal trace "
                    "and compare speed, distance and shift shock.",
    )
    drive = parser.add_mutually_exclusive_group(required=True)
    drive.add_argument("--pedal", metavar="CSV",
                       help="pedal trace, header time_s,pedal_pct[,brake_pct] (open loop, as "
                            "the paper's Fig. 5); or a built-in name")
    drive.add_argument("--cycle", metavar="CSV",
                       help="drive cycle, header time_s,speed_kmh, followed by the driver model "
                            "in both runs (closed loop); or a built-in cycle name")
    parser.add_argument("--out", required=True, type=output_path, metavar="DIR", help="output folder")
    add_vehicle_arguments(parser)
    parser.add_argument("--duration", type=duration, metavar="S", help="simulated seconds (default: the trace's)")
    parser.add_argument("--dt", type=plant_step, metavar="S",
                        help="integration step dividing 10 ms (default from the vehicle file)")
    parser.set_defaults(handler=run)


def _progress(label: str) -> Any:
    if not sys.stderr.isatty():
        return None

    def report(fraction: float) -> None:
        end = "\n" if fraction >= 1.0 else ""
        print(f"\r{label}: {100.0 * fraction:5.1f} %", end=end, file=sys.stderr, flush=True)

    return report


def run(args: argparse.Namespace) -> int:
    OutputDir(args.out, input_files(args)).check_inputs()
    params = load_checked_vehicle(args.vehicle)
    cycle = None
    if args.pedal:
        driver: PedalTrace | CycleFollower = PedalTrace.from_csv(resolve_csv(args.pedal))
    else:
        driver = cycle = CycleFollower.from_csv(resolve_csv(args.cycle), params)
    if args.duration is not None and not args.duration > 0.0:
        raise InputError(f"--duration: expected a positive number of seconds, got {args.duration:g}")
    if args.dt is not None and not 0.0 < args.dt <= 0.01:
        raise InputError(f"--dt: expected a step in (0, 0.01] s, got {args.dt:g}")
    traces = compare_runs(params, driver, args.duration, args.dt,
                          progress=lambda name: _progress(f"compare {name}"))
    result = compare_traces(traces["at"], traces["cvt"], cycle)
    result["pedal_file" if args.pedal else "cycle_file"] = str(args.pedal or args.cycle)
    result["vehicle_file"] = str(args.vehicle) if args.vehicle else "default (Table I)"
    write_compare(Path(args.out), traces, result)
    return 0
