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
import time
from typing import Any

from cvtbase.bounds import duration, plant_step
from tools.report.outputs import OutputDir, output_path, result_line
from tools.sim.scenario import add_vehicle_arguments, input_files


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
    """A bar per run on a terminal (it ends its line at 100 %), else None."""
    from tools.report.progress import terminal_progress  # start-up: not for --help

    return terminal_progress(label)


def run(args: argparse.Namespace) -> int:
    # start-up: what the command runs on is imported when it runs, not for
    # --help or a usage error
    from tools.analysis.compare import compare

    start = time.perf_counter()
    OutputDir(args.out, input_files(args)).check_inputs()
    result = compare(pedal=args.pedal, cycle=args.cycle, vehicle=args.vehicle,
                     duration=args.duration, dt=args.dt,
                     progress=lambda name: _progress(f"compare {name}"),
                     command=getattr(args, "command_line", None))
    names = result.write(args.out)
    s = result.summary
    r = s.get("speed_pearson_r")  # None for a run too short or too still to correlate
    print(result_line("compare", args.out, names, time.perf_counter() - start,
                      f"AT {s['at_distance_km']:.2f} km, CVT {s['cvt_distance_km']:.2f} km, "
                      f"speed r = {'n/a' if r is None else format(r, '.3f')}"))
    return 0
