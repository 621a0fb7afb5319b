"""The trade-off plot of ``cvtbench study`` (matplotlib; skipped where it is missing)."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

from tools.report import plots_style as st

MARKERS = "osD^vP*X<>"


def plot_tradeoff(path: Path | None, rows: list[dict[str, Any]], x_key: str, y_key: str,
                  y_label: str, name: str | None = None) -> Any:
    """Fuel per wheel energy against a performance time (``y_key``, axis ``y_label``: the
    0-30 km/h launch or the tip-in), one panel per drive: colour
    the vehicle, marker the calibration, each point labelled with its p; the Pareto
    front (rows with ``pareto``) joined by a line and ringed.
    None without matplotlib or without a finished case, else the Figure (``name``: the study's,
    in the title)."""
    try:
        plt = st.pyplot()
    except ImportError:
        print("study: matplotlib not installed, no plot", file=sys.stderr)
        return None
    ok = [r for r in rows if r["status"] == "ok" and _finite(r.get(x_key))
          and _finite(r.get(y_key))]
    if not ok:
        return None
    drives = sorted({r["drive"] for r in ok})
    vehicles = sorted({r["vehicle"] for r in ok})
    calibrations = sorted({r["calibration"] for r in ok})
    ncols = min(2, len(drives))
    nrows = math.ceil(len(drives) / ncols)
    fig, axes = st.figure(nrows, height=4.2, cols=ncols, width=6.2 * ncols, sharex=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, drive in zip(axes.flat, drives, strict=False):
        group = [r for r in ok if r["drive"] == drive]
        for r in group:
            colour = colours[vehicles.index(r["vehicle"]) % len(colours)]
            marker = MARKERS[calibrations.index(r["calibration"]) % len(MARKERS)]
            ax.plot(r[x_key], r[y_key], marker=marker, color=colour, ls="none", ms=7,
                    alpha=0.85)
            ax.annotate(f"p={r['p']}", (r[x_key], r[y_key]), textcoords="offset points",
                        xytext=(8, 6), fontsize=7, color="0.3")
        front = sorted((r for r in group if r.get("pareto")), key=lambda r: r[x_key])
        if front:
            ax.plot([r[x_key] for r in front], [r[y_key] for r in front], "-", color="k",
                    lw=1.0, zorder=0)
            ax.plot([r[x_key] for r in front], [r[y_key] for r in front], "o", ms=13,
                    mfc="none", mec="k", mew=1.0)
        ax.set_title(drive, fontsize=10)
        ax.set_xlabel("fuel per wheel energy [g/kWh]")
        ax.set_ylabel(y_label)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(drives):]:
        ax.set_visible(False)
    handles = [plt.Line2D([], [], color=colours[i % len(colours)], marker="o", ls="none",
                          label=f"vehicle {v}") for i, v in enumerate(vehicles)]
    handles += [plt.Line2D([], [], color="0.4", marker=MARKERS[i % len(MARKERS)], ls="none",
                           label=f"calibration {c}") for i, c in enumerate(calibrations)]
    handles.append(plt.Line2D([], [], color="k", marker="o", mfc="none", ms=10,
                              label="Pareto front (per drive)"))
    fig.legend(handles=handles, loc="lower center", ncol=min(4, len(handles)), fontsize=8,
               frameon=False)
    head = (f"study {name}: " if name else "study: ") + (
        f"{len(ok)} finished cases, {len(drives)} drive(s), {len(vehicles)} vehicle(s), "
        f"{len(calibrations)} calibration(s)")
    legend_rows = -(-len(handles) // min(4, len(handles)))
    return st.finish(fig, path, head, ["fuel against performance: lower left is better; "
                                       "each point labelled with its p"],
                     right=0.99, bottom=(0.25 + 0.2 * legend_rows) / fig.get_size_inches()[1])


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and math.isfinite(value)
