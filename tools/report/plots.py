"""Fig. 5 of ``cvtbench compare`` in the common style (:mod:`tools.report.plots_style`).
matplotlib is optional: import this module only when plotting
(``import tools.report.plots`` raises ImportError without matplotlib)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib  # noqa: F401  (ImportError here: the caller says matplotlib is missing)

from tools.report import plots_style as st

COLORS = {name: style["color"] for name, style in st.TRANSMISSION.items()}


def plot_fig5(traces: Mapping[str, Any], path: Path | None,
              title: str = "AT vs CVT on the same pedal input",
              info: st.RunInfo | None = None) -> Any:
    """Fig. 5 of the paper: pedal, gear/ratio, engine speed, transmission torque and
    vehicle speed over time for each trace (``{"at": Trace, "cvt": Trace}``);
    returns the Figure."""
    panels = (
        ("pedal_pct", "pedal [%]"),
        ("ratio", "ratio [-]"),
        ("engine_speed_rpm", "engine [rpm]"),
        ("trans_output_torque_nm", "trans. torque [Nm]"),
        ("vehicle_speed_kmh", "speed [km/h]"),
    )
    fig, axes = st.figure(len(panels), height=1.9, height_ratios=(0.6, 1, 1, 1, 1))
    first = next(iter(traces.values()))
    for ax, (column, label) in zip(axes[:, 0], panels, strict=True):
        if column == "pedal_pct":
            ax.plot(first["time_s"], first[column], color="tab:green", lw=0.9,
                    label="pedal (both runs)")
        else:
            for name, trace in traces.items():
                ax.plot(trace["time_s"], trace[column], label=name.upper(),
                        **st.TRANSMISSION.get(name, {"lw": 1.0}))
        ax.set_ylabel(label)
        st.legend_outside(ax)
    axes[-1, 0].set_xlabel("time [s]")
    head = title if info is None else f"{info.title()} - {title}"
    return st.finish(fig, path, head,
                     ["AT: effective ratio of its gears (steps are shifts); CVT: its own "
                      "shift map, no TCU"])
