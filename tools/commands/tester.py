"""``cvtbench tester``: send TESTER_Bench frames (mode, p, limp home) on any python-can bus.

The frames carry the alive counter and CRC8 a TCU checks, so a TCU started
in bench mode (``cvtbench ecu --bench``) obeys them: while it receives them,
and for 450 ms after the last one (4.5 cycle times of the DBC's 100 ms).
One frame by default; ``--count N`` sends N every ``--period`` (default
0.1 s, the DBC's cycle); ``--period`` without ``--count`` sends until
``--duration`` or Ctrl-C.  Examples::

    cvtbench tester -i remote -c ws://127.0.0.1:54701/ --mode sporty --probability 0.8 \\
        --period 0.1 --duration 30
    cvtbench tester -i socketcan -c vcan0 --limp-home --count 5

A TCU rejects an alive counter equal to the last one it accepted, even after
a timeout: the first counter is random (``--counter N`` sets it) and the
result line names the next one, to continue a sequence with ``--counter``.
"""

from __future__ import annotations

import argparse

from cvtbase.bounds import duration, number_in
from cvtbase.errors import InputError
from tools.rt.bus import add_bus_arguments, open_bus
from tools.rt.tester import FORCE_MODES, BenchRequest, random_counter, send_bench
from tools.sim.scenario import probability

HELP = "send TESTER_Bench frames (mode, p, limp home) with counter and CRC on a CAN bus"


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser("tester", help=HELP, description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mode", choices=tuple(FORCE_MODES), default="auto",
                        help="ForceMode: auto (the TCU's classifier, default), economy, sporty")
    parser.add_argument("--probability", type=probability, metavar="P",
                        help="fix the TCU's p (0..1, resolution 0.001; default: its own)")
    parser.add_argument("--limp-home", action="store_true", help="request limp home")
    parser.add_argument("--count", type=count_of_frames, metavar="N",
                        help="frames to send (default 1, or until --duration with --period)")
    parser.add_argument("--period", type=period, metavar="S",
                        help="seconds between frames (default 0.1, the DBC's cycle)")
    parser.add_argument("--duration", type=duration, metavar="S", help="seconds to send for")
    parser.add_argument("--counter", type=alive_counter, metavar="N",
                        help="alive counter of the first frame, 0..15 (default: random)")
    add_bus_arguments(parser)
    parser.set_defaults(handler=run)


count_of_frames = number_in(1, 10_000_000, "1..10000000 frames", whole=True)
period = number_in(0.001, 3600.0, "0.001..3600 seconds")
alive_counter = number_in(0, 15, "an alive counter 0..15", whole=True)


def run(args: argparse.Namespace) -> int:
    # start-up: what the command runs on is imported when it runs, not for
    # --help or a usage error
    from dbc.codec import default_codec

    if args.duration is not None and args.count is not None:
        raise InputError("give --count or --duration, not both")
    if args.duration is not None and args.period is None:
        raise InputError("--duration needs --period (frames every S seconds)")
    count = args.count if args.count is not None else (None if args.period is not None else 1)
    request = BenchRequest(args.mode, args.probability, args.limp_home)
    codec = default_codec()
    counter = random_counter() if args.counter is None else args.counter
    bus = open_bus(args)
    try:
        result = send_bench(bus, codec, request, counter, count=count,
                            period_s=args.period if args.period is not None else 0.1,
                            duration_s=args.duration)
    finally:
        bus.shutdown()
    p = "own" if args.probability is None else f"{args.probability:g}"
    print(f"tester: {result.frames_sent} TESTER_Bench frame(s) sent (mode {args.mode}, p {p}, "
          f"limp home {'on' if args.limp_home else 'off'}), counters from {counter}; "
          f"next --counter {result.next_counter}"
          + (f", {result.send_errors} send errors" if result.send_errors else "")
          + (" (interrupted)" if result.interrupted else ""))
    if result.interrupted:
        return 130
    return 1 if result.send_errors else 0
