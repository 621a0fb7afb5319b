"""``cvtbench compare``: the AT and the CVT (own shift map, no TCU) on the same
pedal input, like the paper's Fig. 5.

Writes ``DIR/compare.json`` (speed agreement, distances, shift-shock figures),
``DIR/signals_at.csv``, ``DIR/signals_cvt.csv`` and, with matplotlib,
``DIR/compare.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cvtbase.bounds import duration, plant_step
from cvtbase.errors import InputError
from plant_emulator.drivers import PedalTrace
from tools.analysis.compare import compare_runs, compare_traces, write_compare
from tools.report.outputs import OutputDir, output_path
from tools.sim.scenario import load_checked_vehicle


def add_subparser(sub: Any) -> None:
    parser = sub.add_parser(
        "compare",
        help="AT vs CVT (no TCU) on the same pedal input (Fig. 5)",
        description="Run the AT and the CVT on its own shift map with the same pedal trace "
                    "and compare speed, distance and shift shock.",
    )
    parser.add_argument("--pedal", required=True, metavar="CSV",
                        help="pedal trace, header time_s,pedal_pct[,brake_pct]")
    parser.add_argument("--out", required=True, type=output_path, metavar="DIR", help="output folder")
    parser.add_argument("--vehicle", metavar="YAML", help="vehicle parameters (default: Table I bus)")
    parser.add_argument("--duration", type=duration, metavar="S", help="simulated seconds (default: the trace's)")
    parser.add_argument("--dt", type=plant_step, metavar="S",
                        help="integration step dividing 10 ms (default from the vehicle file)")
    parser.set_defaults(handler=run)


def _progress(label: str) -> Any:
    """A bar per run on a terminal (it ends its line at 100 %), else None."""
    from tools.report.progress import terminal_progress

    return terminal_progress(label)


def run(args: argparse.Namespace) -> int:
    OutputDir(args.out, [args.pedal, args.vehicle]).check_inputs()
    params = load_checked_vehicle(args.vehicle)
    driver = PedalTrace.from_csv(args.pedal)
    if args.duration is not None and not args.duration > 0.0:
        raise InputError(f"--duration: expected a positive number of seconds, got {args.duration:g}")
    if args.dt is not None and not 0.0 < args.dt <= 0.01:
        raise InputError(f"--dt: expected a step in (0, 0.01] s, got {args.dt:g}")
    traces = compare_runs(params, driver, args.duration, args.dt,
                          progress=lambda name: _progress(f"compare {name}"))
    result = compare_traces(traces["at"], traces["cvt"])
    result["pedal_file"] = str(args.pedal)
    result["vehicle_file"] = str(args.vehicle) if args.vehicle else "default (Table I)"
    write_compare(Path(args.out), traces, result)
    return 0
