"""``cvtbench diag``: a UDS tester (ISO 14229 over ISO-TP) for the TCU on any python-can bus.

Requests go to 0x7E1 (``--functional``: 0x7DF, single-frame requests only),
responses come from 0x7E9 (docs/DIAGNOSTICS.md).  Each run is one connection:
``write-did`` and ``io-control`` open the extended session and unlock
SecurityAccess themselves; the session falls back to default 5 s (S3) after
the last request, which also releases any I/O control.

Exit codes: 0 done, 1 the TCU answered with a negative response or not at all,
2 bad input.

Examples::

    cvtbench diag -i virtual -c bench read-did vin software-version engine-speed
    cvtbench diag -i socketcan -c vcan0 read-dtc --snapshot
    cvtbench diag -i socketcan -c vcan0 write-did FD00 120
    cvtbench diag -i socketcan -c vcan0 io-control mode sporty --hold 10
"""

from __future__ import annotations

import argparse
import logging
import sys

from cvtbase.bounds import duration
from cvtbase.errors import InputError
from tools.rt.bus import add_bus_arguments, open_bus

HELP = "UDS tester: read/write DIDs, read/clear DTCs, I/O control, session, reset"


def _hex(text: str) -> int:
    try:
        return int(text, 16)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a hex number") from None


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser("diag", help=HELP, description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bus_arguments(parser)
    parser.add_argument("--timeout", type=duration, default=2.0, metavar="S",
                        help="seconds to wait for each response (default 2)")
    parser.add_argument("--functional", action="store_true",
                        help="send the requests functionally (0x7DF)")
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    read = actions.add_parser("read-did", help="ReadDataByIdentifier")
    read.add_argument("dids", nargs="+", metavar="DID",
                      help="a name (vin, software-version, engine-speed, ...) or hex number")
    write = actions.add_parser("write-did", help="WriteDataByIdentifier (a calibration value)")
    write.add_argument("did", metavar="DID")
    write.add_argument("value", type=int, metavar="VALUE", help="the raw value (as the YAML)")
    dtc = actions.add_parser("read-dtc", help="ReadDTCInformation by status mask")
    dtc.add_argument("--mask", type=_hex, default=0x2F, metavar="HEX",
                     help="status mask (default 2F: failed, this cycle, pending, confirmed, "
                          "since clear)")
    dtc.add_argument("--snapshot", action="store_true", help="each DTC's snapshot record")
    clear = actions.add_parser("clear-dtc", help="ClearDiagnosticInformation")
    clear.add_argument("--group", type=_hex, default=0xFFFFFF, metavar="HEX",
                       help="a DTC number or FFFFFF for all (default)")
    io = actions.add_parser("io-control", help="InputOutputControlByIdentifier: mode or p")
    io.add_argument("what", choices=("mode", "p"))
    io.add_argument("value", metavar="VALUE",
                    help="mode: none, economy, sporty; p: 0..1; release: control back")
    io.add_argument("--hold", type=duration, default=5.0, metavar="S",
                    help="seconds to hold it (TesterPresent meanwhile; default 5)")
    session = actions.add_parser("session", help="DiagnosticSessionControl")
    session.add_argument("name", choices=("default", "extended", "programming"))
    reset = actions.add_parser("reset", help="ECUReset (at standstill)")
    reset.add_argument("kind", nargs="?", choices=("hard", "soft"), default="hard")
    parser.set_defaults(handler=run)


def _io_value(what: str, text: str) -> int | None:
    from tools.rt.diag import MODES  # start-up: udsoncan not for --help

    if text == "release":
        return None
    if what == "mode":
        if text not in MODES:
            raise InputError(f"io-control mode {text!r}: expected none, economy, sporty "
                             "or release")
        return MODES[text]
    try:
        p = float(text)
    except ValueError:
        p = float("nan")
    if not 0.0 <= p <= 1.0:
        raise InputError(f"io-control p {text!r}: expected a number 0..1 or release")
    return round(p * 1000)


def run(args: argparse.Namespace) -> int:
    from udsoncan.exceptions import (  # start-up: udsoncan not for --help
        NegativeResponseException,
        TimeoutException,
        UnexpectedResponseException,
    )

    from tools.rt import diag  # start-up: udsoncan not for --help

    # udsoncan logs each failure itself; the one line below says it
    logging.getLogger("UdsClient").setLevel(logging.CRITICAL)

    # the arguments first: bad input never opens the bus
    dids = [diag.parse_did(d) for d in getattr(args, "dids", [])]
    did = diag.parse_did(args.did) if args.action == "write-did" else None
    value = _io_value(args.what, args.value) if args.action == "io-control" else None
    bus = open_bus(args)
    try:
        bus.set_filters(diag.RESPONSE_FILTERS)  # the tester hears the TCU's responses only
        with diag.open_client(bus, functional=args.functional, timeout_s=args.timeout) as c:
            if args.action == "read-did":
                lines = diag.read_dids(c, dids)
            elif args.action == "write-did":
                assert did is not None
                lines = diag.write_did(c, did, args.value)
            elif args.action == "read-dtc":
                lines = diag.read_dtcs(c, args.mask, args.snapshot)
            elif args.action == "clear-dtc":
                lines = diag.clear_dtcs(c, args.group)
            elif args.action == "io-control":
                lines = diag.io_control(c, args.what, value, args.hold)
            elif args.action == "session":
                lines = diag.session(c, args.name)
            else:
                lines = diag.reset(c, args.kind)
    except NegativeResponseException as exc:
        response = exc.response
        service = response.service.get_name() if response.service is not None else "?"
        print(f"diag: negative response 0x{response.code:02X} ({response.code_name}) to "
              f"{service}", file=sys.stderr)
        return 1
    except TimeoutException as exc:
        print(f"diag: no response from the TCU ({exc})", file=sys.stderr)
        return 1
    except UnexpectedResponseException as exc:
        print(f"diag: unexpected response ({exc})", file=sys.stderr)
        return 1
    finally:
        bus.shutdown()
    for line in lines:
        print(line)
    return 0
