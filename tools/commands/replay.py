"""``cvtbench replay LOG``: rerun the TCU on a recorded log and diff its outputs.

Like openpilot's ``process_replay``: a fresh :class:`ecu.node.EcuNode` (with
``--calibration``) gets every non-TCU frame of the log through
``on_frame(msg, t)`` in log order, with the log's own timestamps as the
clock, as fast as possible.  At each recorded ``TCU_Command`` frame time
``t`` it is ticked (``tick(t)``) and the signals of the ``TCU_Command``,
``TCU_Target`` and ``TCU_EngineRequest`` frames it sends are compared with the recorded ones.

Per signal: max absolute difference, Pearson r (eq. 3), number of
mismatching ticks and the first mismatching time.  A signal agrees when every
|difference| is within its tolerance; the default tolerance is 0 (exact, in
raw units: a log from ``cvtbench sim`` replays bit-exact since the TCU step
is integer-only and deterministic).  ``--tolerance SIGNAL=VALUE`` (physical
units) loosens one signal, e.g. for a log from a different build.

Exit 0 when every signal agrees, 1 when one does not (diff table on stdout),
2 for a user error.  Writes ``DIR/replay.json`` and, with matplotlib,
``DIR/replay_mismatch.png`` (recorded vs replayed of each mismatching signal, and
under it their difference with the tolerance band and the first mismatch).

``--mode``/``--probability`` and the calibration must be those the log was
made with.  Unless given, they come from the files ``cvtbench sim`` writes
beside the log: ``summary.json`` (keys ``force_mode`` and ``probability_raw``)
and ``calibration.yaml`` (the complete calibration the run used); otherwise
``auto``, no fixed p and the shipped calibration.  Where each came from is
printed (and the version the log was made with, ``run_version``).

Frames with IDs unknown to the DBC are skipped and counted (so the replayed
TCU's ``RxUnknownIdCount`` may differ; TCU_Status and TCU_RxErrors are not
compared).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from tools.analysis.arguments import MODE_CODES, add_dbc_argument
from tools.report.outputs import OutputDir, output_path, result_line
from tools.sim.scenario import probability

HELP = "rerun the TCU on a recorded log and diff its outputs against the recording"


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "replay",
        help=HELP,
        description=HELP + ". Exit 0 when every compared signal agrees within its tolerance "
        "(default exact), 1 when one does not, 2 on bad input.",
    )
    parser.add_argument("log", metavar="LOG", help="recorded bus log (candump -L .log, .asc, ...)")
    parser.add_argument("--calibration", metavar="YAML",
                        help="TCU calibration (default: the run's, calibration.yaml beside "
                        "the log, else shipped)")
    parser.add_argument("--vehicle", metavar="NAME|YAML",
                        help="the vehicle the log was made with: the TCU's ratio limits "
                             "(default: the run's calibration.yaml, else table1)")
    parser.add_argument(
        "--out", metavar="DIR", type=output_path,
        help="output folder (default: <log stem>_replay beside LOG)"
    )
    parser.add_argument(
        "--mode", choices=tuple(MODE_CODES),
        help="forced classifier output the log was made with (default: from summary.json "
        "beside the log, else auto)",
    )
    parser.add_argument(
        "--probability", type=probability, metavar="P",
        help="fixed p the log was made with (default: from summary.json beside the log, else none)",
    )
    parser.add_argument(
        "--tolerance", action="append", default=[], metavar="SIGNAL=VALUE",
        help="allowed |recorded - replayed| of one signal, physical units (repeatable; default 0)",
    )
    parser.add_argument(
        "--skip-bad-lines", action="store_true",
        help="skip malformed log lines (counted, with a warning) instead of stopping",
    )
    add_dbc_argument(parser)
    parser.add_argument("--no-plots", action="store_true", help="do not draw the mismatch PNG")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    start = time.perf_counter()
    from tools.analysis.replay import replay  # start-up: not for --help or a usage error

    log = Path(args.log)
    out_dir = Path(args.out) if args.out else log.with_name(f"{log.stem}_replay")
    OutputDir(out_dir, [log, args.dbc, args.calibration]).check_inputs()
    run = replay(log, calibration=args.calibration, mode=args.mode,
                 probability=args.probability, tolerances=args.tolerance, dbc=args.dbc,
                 skip_bad_lines=args.skip_bad_lines, vehicle=args.vehicle)
    print(f"replay: {run.setup.describe()}")
    names = run.write(out_dir, plots=not args.no_plots)
    print(run.table())
    ticks = run.result.info["ticks"]
    if run.agrees:
        print(result_line("replay", out_dir, names, time.perf_counter() - start,
                          f"{ticks} ticks, all {len(run.diffs)} signals agree"))
        return 0
    bad = [d.signal for d in run.diffs if not d.agrees]
    print(f"replay: {ticks} ticks, {len(bad)} signal(s) differ: {', '.join(bad)} -> {out_dir}")
    return 1
