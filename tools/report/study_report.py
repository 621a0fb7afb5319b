"""``report.md`` of ``cvtbench study``: what ran, the Pareto front per drive, failures."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None or isinstance(value, float) and not math.isfinite(value):
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def write_report(path: Path, study: Any, rows: list[dict[str, Any]], stats: Any,
                 tradeoff: tuple[str, str], plot_name: str | None,
                 performance: str = "0-30 km/h from standstill [s]") -> None:
    x_key, y_key = tradeoff
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] != "ok"]
    simulated = sum(r.get("simulated_s") or 0.0 for r in ok)
    case_wall = sum(r.get("case_wall_time_s") or 0.0 for r in ok)
    workers = sorted({str(r["worker"]) for r in ok if r.get("worker")})
    lines = [
        f"# Study {study.name}",
        "",
        f"Study file `{study.source}`: {len(study.cases)} cases; {len(ok)} finished, "
        f"{len(failed)} failed, {len(study.cases) - len(rows)} not run"
        + (" (interrupted)" if stats.interrupted else "") + ".",
        "",
        f"This run: {stats.done} cases run, {stats.skipped} already finished before it, "
        f"{stats.wall_s:.1f} s wall. All finished cases together: {simulated:.0f} s simulated "
        f"in {case_wall:.0f} s of case time on {len(workers)} worker(s)"
        + (f" ({', '.join(workers)})" if workers else "") + ".",
        "",
        "The cases ran on " + ("the lock-step lane (`--bus lockstep`: the frames handed "
                               "from node to node, the same bytes as python-can's virtual "
                               "bus, faster)" if getattr(study, "bus", "virtual") == "lockstep"
                               else "python-can's virtual bus (`--bus virtual`)") + ".",
        "",
        f"Trade-off: `{x_key}` (fuel burnt per kWh of positive wheel work) against `{y_key}` "
        f"({performance}); both lower is better. The Pareto front is taken per "
        "drive (column `pareto` in results.csv).",
        "",
    ]
    if plot_name:
        lines += [f"![trade-off]({plot_name})", ""]
    for drive in sorted({r["drive"] for r in ok}):
        front = sorted((r for r in ok if r["drive"] == drive and r.get("pareto")),
                       key=lambda r: r.get(x_key) or 0.0)
        lines += [f"## {drive}: Pareto front ({len(front)} of "
                  f"{sum(r['drive'] == drive for r in ok)} cases)", "",
                  "| vehicle | calibration | p | transmission | faults | g/kWh wheel | "
                  f"{y_key} | g/km | case |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in front:
            lines.append(f"| {r['vehicle']} | {r['calibration']} | {r['p']} | "
                         f"{r['transmission']} | {r['faults']} | {_fmt(r.get(x_key), 4)} | "
                         f"{_fmt(r.get(y_key))} | {_fmt(r.get('fuel_g_per_km'), 4)} | "
                         f"`{r['case']}` |")
        lines.append("")
    if failed:
        lines += ["## Failed cases", "", "| drive | vehicle | calibration | p | error | case |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for r in failed:
            error = str(r.get("error") or "").replace("|", "\\|")
            lines.append(f"| {r['drive']} | {r['vehicle']} | {r['calibration']} | {r['p']} | "
                         f"{error} | `{r['case']}` |")
        lines.append("")
    lines += ["Every case's parameters and figures: `results.csv` (and `results.parquet` with "
              "pyarrow); one file per case under `cases/`.", ""]
    path.write_text("\n".join(lines), encoding="utf-8")
