"""``cvtbench paper``: the paper's Figs. 5, 7, 8, 9 and 10 from this bench, each a PNG
and the CSV of the data drawn, and ``paper.json`` with the figures docs/PAPER.md sets
beside the paper's (:mod:`tools.analysis.paper`)."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from tools.report.outputs import output_path, result_line
from tools.sim.scenario import VEHICLE_HELP

HELP = "the paper's Figs. 5, 7, 8, 9 and 10 as PNGs with their CSVs"


def add_subparser(sub: Any) -> None:
    parser = sub.add_parser(
        "paper", help=HELP,
        description=HELP + ": AT vs CVT on one throttle (fig5), the lines on the engine and "
        "BSFC maps (fig7), raw vs feasible lines (fig8), sporty, economy and p = 0.5 "
        "tracking (fig9), the mode and p from a scripted driver (fig10); paper.json holds "
        "the figures docs/PAPER.md compares with the paper's.")
    parser.add_argument("--out", required=True, type=output_path, metavar="DIR",
                        help="output folder")
    parser.add_argument("--vehicle", metavar="NAME|YAML", help=VEHICLE_HELP)
    parser.add_argument(
        "--control", choices=("coordinated", "ratio-only"),
        help="the TCU's control mode in Figs. 9 and 10: coordinated (it asks the engine for "
        "the pedal's power and sets the ratio) or ratio-only (the paper's set-up: the engine "
        "follows the pedal, the TCU sets the ratio); default: the calibration's (coordinated)")
    parser.add_argument("--quick", action="store_true",
                        help="short runs (seconds, not minutes): the same files, less driving")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    # start-up: what the command runs on is imported when it runs, not for
    # --help or a usage error
    from tools.analysis.paper import paper
    from tools.sim.warm import compile_ahead

    start = time.perf_counter()

    def note(text: str) -> None:
        print(f"paper: {text}", file=sys.stderr, flush=True)

    compile_ahead()
    result = paper(args.out, vehicle=args.vehicle, quick=args.quick, note=note,
                   control=args.control)
    f5 = result.figures["fig5"]
    print(result_line("paper", args.out, result.written, time.perf_counter() - start,
                      f"AT vs CVT speed: max difference {f5['speed_max_error_kmh']:.2f} km/h, "
                      f"r = {f5['speed_pearson_r']:.4f}"))
    return 0
