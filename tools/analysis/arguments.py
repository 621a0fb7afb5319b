"""What the analysis commands' parsers name, without the analysis (start-up: a
usage error or ``--help`` loads neither numpy nor the DBC)."""

from __future__ import annotations

import argparse

#: replay's ``--mode``: the TCU's forced mode by name
MODE_NAMES = {0: "auto", 1: "economy", 2: "sporty"}
MODE_CODES = {name: code for code, name in MODE_NAMES.items()}


def add_dbc_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--dbc", metavar="FILE",
        help="decode the log with this DBC (e.g. an older version or a vendor's; "
        "default: the shipped DBC)",
    )
