"""Figures.  matplotlib is optional: import this module only when plotting
(``import tools.report.plots`` raises ImportError without matplotlib)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLORS = {"at": "tab:red", "cvt": "tab:blue"}


def plot_fig5(traces: Mapping[str, Any], path: Path, title: str = "AT vs CVT on the same pedal input") -> None:
    """Fig. 5 of the paper: gear/ratio, engine speed, transmission torque and
    vehicle speed over time for each trace (``{"at": Trace, "cvt": Trace}``)."""
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(9, 10))
    panels = (
        ("ratio", "ratio (-)"),
        ("engine_speed_rpm", "engine speed (rpm)"),
        ("trans_output_torque_nm", "transmission torque (Nm)"),
        ("vehicle_speed_kmh", "vehicle speed (km/h)"),
    )
    for name, trace in traces.items():
        t = trace["time_s"]
        for ax, (column, _label) in zip(axes, panels, strict=True):
            ax.plot(t, trace[column], color=COLORS.get(name), lw=1.0, label=name.upper())
    for ax, (_column, label) in zip(axes, panels, strict=True):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[0].set_title(title)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
