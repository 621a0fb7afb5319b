"""``cvtbench a2l``: the TCU's A2L, generated from its layout declaration.

The A2L (ASAP2 1.7, :mod:`ecu.a2l`) describes what a measurement and calibration
tool sees over XCP on CAN (docs/XCP.md): MEASUREMENTs for the TCU's state, inputs
and outputs, CHARACTERISTICs for every calibration value, at the addresses the
TCU's XCP slave serves (:mod:`ecu.xcp_map`), for the calibration the TCU runs::

    cvtbench a2l --out tcu.a2l [--vehicle NAME|YAML] [--calibration YAML]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cvtbase.errors import InputError

HELP = "write the TCU's A2L (XCP on CAN) from its layout declaration"


def add_subparser(sub: Any) -> None:
    parser = sub.add_parser("a2l", help=HELP, description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", metavar="FILE", required=True, help="the A2L file to write")
    parser.add_argument("--calibration", metavar="YAML",
                        help="the calibration the TCU runs (default: shipped): the lines' "
                             "length and the classifier's queues size the memory")
    parser.add_argument("--vehicle", metavar="NAME|YAML",
                        help="the vehicle the TCU drives (table1, overdrive or a vehicle YAML; "
                             "default table1), as for cvtbench ecu")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    # start-up: the TCU's layout, the DBC (numba) and the vehicle not for a usage error
    from dbc.codec import default_codec
    from ecu.a2l import a2l
    from tools.sim.scenario import load_checked_vehicle, load_tcu_calibration

    calibration = load_tcu_calibration(load_checked_vehicle(args.vehicle), args.calibration)
    codec = default_codec()
    text = a2l(calibration, codec.message("XCP_Command").frame_id,
               codec.message("XCP_Response").frame_id)
    out = Path(args.out)
    try:
        out.write_text(text, encoding="ascii")
    except OSError as exc:
        raise InputError(f"{out}: cannot write ({exc.strerror})") from exc
    print(f"a2l: wrote {out} ({text.count('/begin MEASUREMENT')} measurements, "
          f"{text.count('/begin CHARACTERISTIC')} characteristics)")
    return 0
