"""``cvtbench calibrate``: derive the TCU target lines from the engine maps and write them.

The gains and limits are data, edited by hand in
``ecu/calibration_default.yaml``; this command writes the derived target
lines (:mod:`tools.analysis.calibrate`).  The shipped
``ecu/target_lines.yaml`` is its output for the shipped vehicle::

    cvtbench calibrate --out ecu/target_lines.yaml --plot plots/

With ``--base YAML`` (a ``--calibration`` file) it writes a complete
calibration instead: those gains over the shipped ones, and the lines.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any


def add_subparser(sub: Any) -> None:
    parser = sub.add_parser(
        "calibrate",
        help="derive the target lines from the engine maps and write them for the TCU",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument("--vehicle", metavar="NAME|YAML",
                        help="vehicle: table1 (default), overdrive or a vehicle YAML")
    parser.add_argument("--out", metavar="YAML", default="target_lines.yaml",
                        help="target lines to write (default: target_lines.yaml)")
    parser.add_argument("--base", metavar="YAML",
                        help="write a complete calibration: these gains and limits (only the "
                             "keys to change, over the shipped ones) with the lines")
    parser.add_argument("--plot", metavar="DIR",
                        help="also draw the lines into DIR: fig7_engine_map.png (on the engine "
                             "and BSFC maps, the paper's Fig. 7) and fig8_lines.png (raw dotted, "
                             "feasible solid, Fig. 8)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    # start-up: what the command runs on is imported when it runs, not for
    # --help or a usage error
    from tools.analysis.calibrate import calibrate

    start = time.perf_counter()
    out = Path(args.out)
    plot = Path(args.plot) if args.plot else None
    calibrate(args.vehicle, out, args.base, plot)
    print(f"calibrate: wrote {out}"
          + (f", {plot}/fig7_engine_map.png and {plot}/fig8_lines.png" if plot else "")
          + f" in {time.perf_counter() - start:.1f} s")
    return 0
