"""``cvtbench compare``: the AT and the CVT (own shift map, no TCU) on the same
pedal input, like the paper's Fig. 5.

Writes ``DIR/compare.json`` (speed agreement, distances, shift-shock figures),
``DIR/signals_at.csv``, ``DIR/signals_cvt.csv`` and, with matplotlib,
``DIR/compare.png``.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from cvtbase.bounds import duration, plant_step
from tools.analysis.compare import compare
from tools.report.outputs import OutputDir, output_path, result_line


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
    start = time.perf_counter()
    OutputDir(args.out, [args.pedal, args.vehicle]).check_inputs()
    result = compare(pedal=args.pedal, vehicle=args.vehicle, duration=args.duration, dt=args.dt,
                     progress=lambda name: _progress(f"compare {name}"),
                     command=getattr(args, "command_line", None))
    names = result.write(args.out)
    s = result.summary
    print(result_line("compare", args.out, names, time.perf_counter() - start,
                      f"AT {s['at_distance_km']:.2f} km, CVT {s['cvt_distance_km']:.2f} km, "
                      f"speed r = {s['speed_pearson_r']:.3f}"))
    return 0
