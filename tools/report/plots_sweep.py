"""The plots of ``cvtbench sweep`` in the common style (:mod:`tools.report.plots_style`;
matplotlib, skipped with a line where it is missing)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from tools.report import plots_style as st


def plot_sweep(path: Path | None, rows: list[dict[str, Any]],
               info: st.RunInfo | None = None) -> Any:
    """Fuel, launch times and the fuel / reserve trade-off over p (sweep.png);
    returns the Figure (None without matplotlib)."""
    try:
        st.pyplot()
    except ImportError:
        print("sweep: matplotlib not installed, no plot", file=sys.stderr)
        return None
    p = [r["probability"] for r in rows]
    fig, axes = st.figure(1, height=3.6, cols=3, sharex=False, width=st.WIDTH)
    ax0, ax1, ax2 = axes[0]
    ax0.plot(p, [r["fuel_g_per_km"] for r in rows], "o-", color="tab:blue")
    ax0.set_ylabel("fuel [g/km]")
    ax0.set_title("fuel on the cycle", loc="left")
    ax1.plot(p, [r["time_0_30_kmh_s"] for r in rows], "o-", color="tab:red",
             label="full pedal")
    ax1.plot(p, [r["time_0_30_kmh_half_pedal_s"] for r in rows], "s--", color="tab:purple",
             label="half pedal")
    ax1.set_ylabel("0-30 km/h [s]")
    ax1.set_title("launch time", loc="left")
    ax2.plot([r["fuel_g_per_km"] for r in rows], [r["accel_reserve_mean_mps2"] for r in rows],
             "o-", color="tab:green")
    for r in rows:
        ax2.annotate(f"p={r['probability']:g}", (r["fuel_g_per_km"], r["accel_reserve_mean_mps2"]),
                     textcoords="offset points", xytext=(4, 4), fontsize=7, color="0.3")
    ax2.set_xlabel("fuel [g/km]")
    ax2.set_ylabel("mean acceleration reserve [m/s2]")
    ax2.set_title("trade-off: upper left is better", loc="left")
    for ax in (ax0, ax1):
        ax.set_xlabel("target probability p (0 economy, 1 sporty)")
    ax1.legend(loc="upper left", bbox_to_anchor=(0.0, -0.22), ncol=2)
    head = (info or st.RunInfo(command="sweep")).title()
    return st.finish(fig, path, head, ["one run per value of p, fixed in the TCU"], right=0.98)


def plot_fig9(path: Path | None, traces: dict[float, dict[str, np.ndarray]],
              info: st.RunInfo | None = None,
              ratio_limits: tuple[float, float] | None = None) -> Any:
    """Like the paper's Fig. 9: target vs actual engine speed for p = 1, 0 and 0.5
    (the samples with the ratio at a limit shaded); returns the Figure or None."""
    names = {1.0: "sporty line (p = 1)", 0.0: "economy line (p = 0)", 0.5: "p = 0.5"}
    runs = {label: traces[p] for p, label in names.items() if p in traces}
    if not runs:
        return None
    try:
        st.pyplot()
    except ImportError:
        return None
    from tools.report.plots_sim import plot_tracking

    head = (info or st.RunInfo(command="sweep")).title() + " - Fig. 9: target vs actual engine speed"
    return plot_tracking(path, runs, None, ratio_limits, title=head)
