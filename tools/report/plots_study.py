"""The trade-off plot of ``cvtbench study`` (matplotlib; skipped where it is missing)."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

MARKERS = "osD^vP*X<>"


def plot_tradeoff(path: Path, rows: list[dict[str, Any]], x_key: str, y_key: str,
                  launch_pedal_pct: float) -> bool:
    """Fuel per wheel energy against the 0-30 km/h time, one panel per drive: colour
    the vehicle, marker the calibration, each point labelled with its p; the Pareto
    front (rows with ``pareto``) joined by a line and ringed.  False without
    matplotlib or without a finished case."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("study: matplotlib not installed, no plot", file=sys.stderr)
        return False
    ok = [r for r in rows if r["status"] == "ok" and _finite(r.get(x_key))
          and _finite(r.get(y_key))]
    if not ok:
        return False
    drives = sorted({r["drive"] for r in ok})
    vehicles = sorted({r["vehicle"] for r in ok})
    calibrations = sorted({r["calibration"] for r in ok})
    ncols = min(2, len(drives))
    nrows = math.ceil(len(drives) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(6.2 * ncols, 4.4 * nrows), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, drive in zip(axes.flat, drives, strict=False):
        group = [r for r in ok if r["drive"] == drive]
        for r in group:
            colour = colours[vehicles.index(r["vehicle"]) % len(colours)]
            marker = MARKERS[calibrations.index(r["calibration"]) % len(MARKERS)]
            ax.plot(r[x_key], r[y_key], marker=marker, color=colour, ls="none", ms=7,
                    alpha=0.85)
            ax.annotate(f"p={r['p']}", (r[x_key], r[y_key]), textcoords="offset points",
                        xytext=(5, 3), fontsize=7, color="0.3")
        front = sorted((r for r in group if r.get("pareto")), key=lambda r: r[x_key])
        if front:
            ax.plot([r[x_key] for r in front], [r[y_key] for r in front], "-", color="k",
                    lw=1.0, zorder=0)
            ax.plot([r[x_key] for r in front], [r[y_key] for r in front], "o", ms=13,
                    mfc="none", mec="k", mew=1.0)
        ax.set_title(drive, fontsize=10)
        ax.set_xlabel("fuel per wheel energy [g/kWh]")
        ax.set_ylabel(f"0-30 km/h at {launch_pedal_pct:g} % pedal [s]")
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
    fig.suptitle("fuel against performance: lower left is better")
    fig.tight_layout(rect=(0, 0.06 if len(handles) <= 4 else 0.1, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and math.isfinite(value)
