"""``cvtbench analyze LOG``: decode a recorded bus log and compute what it allows.

Outputs, in ``--out DIR`` (default ``<log stem>_analysis/`` beside the log):
``signals.csv``, ``summary.json`` and, with matplotlib, ``overview.png`` and
``tracking.png``; the analysis itself is :mod:`tools.analysis.analyze`.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from tools.analysis.arguments import add_dbc_argument
from tools.report.outputs import OutputDir, output_path, result_line

HELP = "decode a recorded bus log through the DBC: signals.csv, summary.json, plots"


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "analyze",
        help=HELP,
        description=HELP + ". LOG: candump -L text (.log) or any format python-can reads "
        "(.asc, .blf, .csv, .trc, ...). Frames with IDs unknown to the DBC are skipped and "
        "counted; a malformed line stops the run naming its line (see --skip-bad-lines); an "
        "unterminated last line (file cut short) is dropped with a warning.",
    )
    parser.add_argument("log", metavar="LOG", help="recorded bus log")
    parser.add_argument(
        "--out", metavar="DIR", type=output_path,
        help="output folder (default: <log stem>_analysis beside LOG)"
    )
    parser.add_argument(
        "--skip-bad-lines", action="store_true",
        help="skip malformed lines (counted, with a warning) instead of stopping",
    )
    add_dbc_argument(parser)
    parser.add_argument("--no-plots", action="store_true", help="do not draw PNG plots")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    # start-up: what the command runs on is imported when it runs, not for
    # --help or a usage error
    from tools.analysis.analyze import analysis, default_out_dir
    from tools.report.progress import close, reading_progress

    start = time.perf_counter()
    log = Path(args.log)
    out_dir = Path(args.out) if args.out else default_out_dir(log)
    OutputDir(out_dir, [log, args.dbc]).check_inputs()
    progress = None if args.quiet else reading_progress(log)
    try:
        result = analysis(log, dbc=args.dbc, skip_bad_lines=args.skip_bad_lines,
                          progress=progress)
        names = result.write(out_dir, plots=not args.no_plots, progress=progress)
    finally:
        close(progress)  # the bar's own line ends before the result line
    summary = result.summary
    print(result_line(
        "analyze", out_dir, names, time.perf_counter() - start,
        f"{summary['frames_decoded']} frames, {summary['duration_s']:.1f} s, "
        f"{summary['e2e_rejected']} E2E rejections, {summary['unknown_id_frames']} unknown-ID "
        "frames skipped"))
    return 0
