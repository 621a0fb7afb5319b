"""``cvtbench sweep``: the fuel / performance trade-off over the target probability p.

A small study (see ``cvtbench study``): one case per value of p (fixed with
``--probability`` in the TCU), as Dask tasks on a local cluster (or
--scheduler), each stored as it finishes in DIR/cases/ so a rerun skips the
finished ones.  Each case gives:

* the drive cycle: fuel in g/km and Nm^3/100 km, and the mean acceleration
  reserve: over samples above 5 km/h with the pedal pressed, the extra
  acceleration the engine could give at its current speed and the current
  ratio, ``(T_full(n) - T_e) * ratio * final_drive / r / m`` in m/s^2;
* launches from standstill, the time from 0 to 30 km/h: at full pedal (where
  both target lines sit at the speed of maximum power, so p changes little)
  and at half pedal (where the lines are furthest apart).

* fuel per positive wheel energy (g/kWh: what the traction cost), the engine's
  own g/kWh (fuel over its positive brake work), the positive wheel energy and
  the share of driving with the ratio at its bottom or top;
* with the TCU, the engine against the TCU's blended target line: median and
  95th percentile over every driving sample and, masked, only where the ratio
  command is off its limits, beside the share at each limit (docs/OUTPUTS.md);
* ``optimum``: the least fuel per positive wheel energy a ratio schedule could
  have given on the same drive (each driven, locked sample at the engine speed
  of least fuel for its power within the ratio range, speed changes at no cost):
  an optimistic reference for what the lines leave on the table.

Every value of p runs in each --control mode (default both, coordinated and
ratio-only, side by side in the table and in the trade-off lines) beside the
plain CVT on its own map (p = map, no TCU, as
`cvtbench sim --no-tcu`), for each --vehicle (repeat it; the TCU's ratio range is
set to each vehicle's CVT), on the drive cycle (a closed-loop driver: it presses
harder where the vehicle is slower) and on a fixed pedal (open loop: the pedal
the driver used with the plain map, DIR/fixed_pedal.csv, the same for every p),
so the driver model's share of a difference shows.

Writes DIR/sweep.csv, DIR/sweep.json (with "tradeoff": economy against sporty
and against the map, in %) and, with matplotlib, DIR/sweep.png (the
trade-off), DIR/fig9.png (like the paper's Fig. 9: target vs actual engine
speed for p = 1 (sporty line), p = 0 (economy line) and p = 0.5, whichever of
them the sweep ran, over the cycle's first 150 s) and DIR/engine_map.png (the
engine's operating points of those runs on its map with both lines).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

from cvtbase.bounds import number_in
from cvtbase.errors import InputError
from tools.report.outputs import result_line
from tools.sim.lanes import BATCH_DEFAULT, BUS_LANES
from tools.sim.scenario import DEFAULT_CYCLE, positive_float

HELP = "fuel vs performance over the target probability p"
#: under the table: what its engine-to-line columns are
LINE_LEGEND = ("line all med / p95: |engine - TCU's blended target| in rpm over every driving "
               "sample (TCU in RUN, >= 5 km/h, pedal > 1 %); masked med / p95: the same only "
               "where the ratio command is off its limits; at min / at max: share of the "
               "driving samples with the ratio command at its bottom / top")


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser("sweep", help=HELP, description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cycle", default=DEFAULT_CYCLE, metavar="CSV",
                        help=f"drive cycle CSV or built-in name (default {DEFAULT_CYCLE})")
    parser.add_argument("--probability", default="0,0.25,0.5,0.75,1", metavar="P,P,...",
                        help="comma-separated values of p (default 0,0.25,0.5,0.75,1)")
    parser.add_argument("--out", default=None, metavar="DIR", help="output folder (default out/sweep)")
    parser.add_argument("--calibration", metavar="YAML", help="TCU calibration")
    parser.add_argument("--duration", type=positive_float, metavar="S",
                        help="limit the cycle to S seconds")
    parser.add_argument("--jobs", type=int, default=None,
                        help="local worker processes (default: CPUs, at most one per value of p)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        help="an existing Dask scheduler (default: $DASK_SCHEDULER_ADDRESS, "
                        "else a local cluster)")
    parser.add_argument("--vehicle", action="append", metavar="YAML",
                        help="vehicle parameters or a built-in name (default: Table I); "
                        "repeat for several vehicles")
    parser.add_argument("--control", default="coordinated,ratio-only", metavar="MODE,MODE",
                        help="control modes, side by side: coordinated (the TCU asks the "
                        "engine for the pedal's power), ratio-only (the paper's: the engine "
                        "follows the pedal, the TCU sets the ratio); default both")
    parser.add_argument("--limit", type=number_in(1, None, "a whole number of cases >= 1",
                                                  whole=True), metavar="N",
                        help="only the first N cases (in the order drive: the cycle then the fixed "
                        "pedal; vehicle; control; p): a quick look")
    parser.add_argument("--dry-run", action="store_true",
                        help="print the cases and the estimated time, run nothing")
    parser.add_argument("--driver", default="normal", metavar="STYLE[,STYLE]",
                        help="the cycle follower's driving style: calm, normal (default), "
                        "aggressive, or several comma-separated, each its own cases "
                        "(docs/DRIVERS.md; the fixed pedal is the first one's)")
    parser.add_argument("--bus", choices=BUS_LANES, default=BATCH_DEFAULT,
                        help="the lane the cases run on: lockstep (default: frames handed "
                        "from node to node, faster) or virtual (python-can's virtual bus); "
                        "the same results either way")
    parser.add_argument("--no-fixed-pedal", action="store_true",
                        help="the drive cycle only, no fixed-pedal (open-loop) comparison")
    parser.set_defaults(handler=run)


def parse_probabilities(text: str) -> list[float]:
    values = []
    for part in text.split(","):
        part = part.strip()
        try:
            value = float(part)
        except ValueError:
            raise InputError(f"--probability: {part!r} is not a number (expected e.g. 0,0.5,1)") from None
        if not 0.0 <= value <= 1.0:
            raise InputError(f"--probability: {value:g} is outside 0..1")
        values.append(value)
    if not values:
        raise InputError("--probability: give at least one value")
    return values


def parse_drivers(text: str) -> list[str]:
    values = [part.strip() for part in text.split(",") if part.strip()]
    bad = [v for v in values if v not in ("calm", "normal", "aggressive")]
    if bad or not values:
        raise InputError(f"--driver: expected calm, normal and/or aggressive "
                         f"(comma-separated), got {text!r}")
    return values


def parse_controls(text: str) -> list[str]:
    values = [part.strip() for part in text.split(",") if part.strip()]
    bad = [v for v in values if v not in ("coordinated", "ratio-only")]
    if bad or not values:
        raise InputError(f"--control: expected coordinated and/or ratio-only (comma-separated), "
                         f"got {text!r}")
    return values


def _fmt(value: Any, width: int, digits: int) -> str:
    if not isinstance(value, int | float) or not math.isfinite(value):
        return f"{'-':>{width}}"
    return f"{value:{width}.{digits}f}"


def run(args: argparse.Namespace) -> int:
    # start-up: what the command runs on is imported when it runs, not for
    # --help or a usage error
    from tools.report.progress import case_progress
    from tools.sim.sweep import sweep, tradeoff_lines, tradeoff_summary
    from tools.sim.warm import compile_ahead

    start = time.perf_counter()

    def say(text: str) -> None:
        print(f"sweep: {text}", file=sys.stderr)

    if not args.dry_run:
        compile_ahead()
    result = sweep(probabilities=parse_probabilities(args.probability), cycle=args.cycle,
                   vehicle=args.vehicle or [None], calibration=args.calibration,
                   duration=args.duration, fixed_pedal=not args.no_fixed_pedal,
                   out=args.out or "out/sweep", jobs=args.jobs, scheduler=args.scheduler,
                   progress=case_progress("sweep"), info=say,
                   warn=lambda text: say(f"warning: {text}"),
                   control=parse_controls(args.control), limit=args.limit,
                   dry_run=args.dry_run, bus=args.bus, driver=parse_drivers(args.driver))
    if args.dry_run:
        print("\n".join(result.plan))
        return 0
    rows = result.rows
    print(f"{'drive':>6} {'vehicle':>10} {'driver':>10} {'control':>11} {'p':>5} {'g/km':>7} "
          f"{'g/wheel kWh':>12} "
          f"{'optimum':>8} {'engine g/kWh':>13} {'wheel kWh':>10} {'0-20 s at 50%':>14} "
          f"{'tip-in +5 s':>12} {'reserve kW':>10} {'line all med':>12} {'p95':>6} {'masked med':>10} "
          f"{'p95':>6} {'at min':>6} {'at max':>6}")
    for row in rows:
        print(f"{str(row['drive_kind'])[:6]:>6} {str(row['vehicle'])[:10]:>10} "
              f"{str(row.get('driver'))[:10]:>10} "
              f"{str(row['control'])[:11]:>11} {str(row['p']):>5} {_fmt(row['fuel_g_per_km'], 7, 1)} "
              f"{_fmt(row['fuel_g_per_wheel_kWh'], 12, 1)} "
              f"{_fmt(row.get('optimum_fuel_g_per_wheel_kWh'), 8, 1)} "
              f"{_fmt(row['engine_g_per_kWh'], 13, 1)} "
              f"{_fmt(row['wheel_energy_pos_kWh'], 10, 3)} "
              f"{_fmt(row.get('time_0_20_kmh_half_pedal_s'), 14, 2)} "
              f"{_fmt(row.get('tipin_time_5_kmh_s'), 12, 2)} "
              f"{_fmt(row.get('reserve_power_mean_kW'), 10, 1)} "
              f"{_fmt(row.get('engine_line_error_rpm_median_all'), 12, 1)} "
              f"{_fmt(row.get('engine_line_error_rpm_p95_all'), 6, 0)} "
              f"{_fmt(row.get('engine_line_error_rpm_median_masked_off_limits'), 10, 1)} "
              f"{_fmt(row.get('engine_line_error_rpm_p95_masked_off_limits'), 6, 0)} "
              f"{_fmt(row.get('ratio_at_min_share'), 6, 2)} "
              f"{_fmt(row.get('ratio_at_max_share'), 6, 2)}")
    print(LINE_LEGEND)
    for line in tradeoff_lines(tradeoff_summary(rows)):
        print(line)
    for row in result.failed:
        say(f"p = {row['p']} failed: {row['error']}")
    if result.interrupted:
        raise KeyboardInterrupt
    names = [p.name for p in sorted(result.out.iterdir())
             if p.is_file() and p.name.startswith(("sweep.", "fig9.", "engine_map.",
                                                   "fixed_pedal."))]
    print(result_line("sweep", result.out, names, time.perf_counter() - start,
                      f"{len(rows)} cases" + (f", {len(result.failed)} failed"
                                                    if result.failed else "")))
    return 1 if result.failed else 0

