"""Calibration plots: the target lines like the paper's Fig. 8, in the common
style (:mod:`tools.report.plots_style`).

matplotlib is imported when a plot is drawn, so the rest of cvtbench works
without it; a missing matplotlib is a user error with an install hint.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cvtbase.errors import InputError
from ecu.lines import DerivedLines
from tools.report import plots_style as st


def plot_fig8(lines: DerivedLines, path: Path | None, vehicle: str | None = None) -> Any:
    """Two panels, sporty (a) and economy (b): raw dotted, feasible solid, the
    engine's idle and governor speeds as limits; returns the Figure."""
    try:
        st.pyplot()
    except ImportError:
        raise InputError("--plot needs matplotlib (pip install 'cvtbench[plot]')") from None
    pedal_pct = [x / 10.0 for x in lines.pedal_raw]
    fig, axes = st.figure(1, height=3.8, cols=2, sharex=False)
    panels = (
        ("(a) driving efficiency (sporty)", lines.sporty_raw_rpm, lines.sporty_rpm, "tab:red"),
        ("(b) fuel efficiency (economy)", lines.economy_raw_rpm, lines.economy_rpm, "tab:blue"),
    )
    top = lines.governor_speed_rpm * 1.05
    for ax, (title, raw, feasible, colour) in zip(axes[0], panels, strict=True):
        ax.plot(pedal_pct, raw, ":", color=colour, lw=1.2, label="from the engine map")
        ax.plot(pedal_pct, feasible, "-", color=colour, lw=1.4, label="feasible (Bonsen)")
        st.limits(ax, (lines.idle_speed_rpm, lines.governor_speed_rpm),
                  "idle .. governor, rpm:")
        ax.set_ylim(0, top)
        ax.set_title(title, loc="left")
        ax.set_xlabel("pedal position [%]")
    axes[0, 0].set_ylabel("target engine speed [rpm]")
    axes[0, 1].sharey(axes[0, 0])
    st.legend_outside(axes[0, 1])
    head = f"calibrate: vehicle {vehicle or 'vehicle_table1'} - Fig. 8: target lines"
    return st.finish(fig, path, head, ["the TCU blends the two lines with p: "
                                       "target = p * sporty + (1 - p) * economy"], right=0.80)
