"""``cvtbench study STUDY.yaml --out DIR``: every case of a calibration study, on Dask.

The study file lists the axes (cycles, pedal traces, vehicles, calibrations,
p values or modes, transmissions, faults, durations) whose product is the
cases, or an explicit list of cases (docs/OUTPUTS.md, "cvtbench study").
Each case is a Dask task: on a LocalCluster of one single-threaded worker
per CPU by default, or on an existing cluster with --scheduler
tcp://HOST:PORT (or $DASK_SCHEDULER_ADDRESS; the workers need the project
installed).  Every result is stored as it finishes (DIR/cases/), so a rerun
skips finished cases and runs failed ones again; Ctrl-C stops with what is
done.  Writes DIR/results.csv (and results.parquet with pyarrow), one row per
case, DIR/tradeoff.png (fuel per wheel energy against the 0-30 km/h time, the
Pareto front marked) and DIR/report.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cvtbase.bounds import duration, number_in
from cvtbase.errors import InputError
from tools.sim.lanes import BUS_LANES

HELP = "run a calibration study (many cases) on Dask"


#: argparse type: a number of cases
case_count = number_in(1, None, "a whole number of cases >= 1", whole=True)


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser("study", help=HELP, description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("study", metavar="STUDY.yaml", help="the study file")
    parser.add_argument("--out", metavar="DIR", help="output folder (default out/study/NAME)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        help="an existing Dask scheduler (default: $DASK_SCHEDULER_ADDRESS, "
                        "else a local cluster)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="local cluster: N worker processes (default: CPUs)")
    parser.add_argument("--profile", action="store_true",
                        help="local cluster: keep Dask's statistical profiler on (the "
                        "dashboard's Profile page; it slows the cases a few per cent)")
    parser.add_argument("--limit", type=case_count, metavar="N",
                        help="only the first N cases (the axes' product in the order drive, driver, "
                        "vehicle, calibration, control, p, transmission, faults, duration, the "
                        "last fastest; or the cases list): a quick look")
    parser.add_argument("--duration", type=duration, metavar="S",
                        help="cut every case's drive at S simulated seconds (its launches and "
                        "tip-in keep their length): a quick look")
    parser.add_argument("--dry-run", action="store_true",
                        help="print the cases (done or to run) and the estimated time, run "
                        "nothing")
    parser.add_argument("--bus", choices=BUS_LANES, default=None,
                        help="the lane the cases run on: lockstep (the default, or the study "
                        "file's 'bus': frames handed from node to node, faster) or virtual "
                        "(python-can's virtual bus); the same results either way")
    parser.add_argument("--no-plots", action="store_true", help="no trade-off plot")
    parser.add_argument("--quiet", action="store_true", help="no progress")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    # start-up: what the command runs on is imported when it runs, not for
    # --help or a usage error
    from tools.report.progress import case_progress
    from tools.sim.study import ResultStore, dry_run_lines, load_study, run_cases, write_outputs
    from tools.sim.warm import compile_ahead

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers: expected at least 1, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise InputError("--workers sizes the local cluster; with --scheduler the cluster "
                         "has its own workers")
    study = load_study(args.study, limit=args.limit, duration_s=args.duration, bus=args.bus)
    out = Path(args.out or f"out/study/{study.name}")
    if args.dry_run:
        store = ResultStore(out) if (out / "cases").is_dir() else None  # makes no folder
        print("\n".join(dry_run_lines(study, store, args.workers)))
        return 0
    store = ResultStore(out)

    def say(text: str) -> None:
        print(f"study: {text}", file=sys.stderr)

    compile_ahead(args.quiet)
    progress = None if args.quiet else case_progress("study")
    stats = run_cases(study.cases, store, scheduler=args.scheduler, workers=args.workers,
                      progress=progress, info=None if args.quiet else say,
                      profile=args.profile)
    rows = write_outputs(study, out, store, stats, plots=not args.no_plots,
                         warn=lambda text: say(f"warning: {text}"))
    ok = sum(r["status"] == "ok" for r in rows)
    print(f"study {study.name}: {ok} of {len(study.cases)} cases finished, "
          f"{len(rows) - ok} failed ({stats.done} run now, {stats.skipped} done before) "
          f"-> {out}/results.csv, {out}/report.md")
    if stats.interrupted:
        raise KeyboardInterrupt
    return 1 if len(rows) - ok else 0

