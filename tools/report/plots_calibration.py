"""Calibration plots: the target lines like the paper's Fig. 8.

matplotlib is imported when a plot is drawn, so the rest of cvtbench works
without it; a missing matplotlib is a user error with an install hint.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from cvtbase.errors import InputError
from ecu.lines import DerivedLines


def plot_fig8(lines: DerivedLines, path: Path) -> None:
    """Two panels, sporty (a) and economy (b): raw dotted, feasible solid."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("--plot needs matplotlib (pip install 'cvtbench[plot]')") from None
    pedal_pct = [x / 10.0 for x in lines.pedal_raw]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    panels = (
        ("(a) driving efficiency (sporty)", lines.sporty_raw_rpm, lines.sporty_rpm, "tab:red"),
        ("(b) fuel efficiency (economy)", lines.economy_raw_rpm, lines.economy_rpm, "tab:blue"),
    )
    for ax, (title, raw, feasible, colour) in zip(axes, panels, strict=True):
        ax.plot(pedal_pct, raw, ":", color=colour, label="from the engine map")
        ax.plot(pedal_pct, feasible, "-", color=colour, label="feasible (Bonsen)")
        ax.axhline(lines.idle_speed_rpm, color="grey", lw=0.5)
        ax.axhline(lines.governor_speed_rpm, color="grey", lw=0.5)
        ax.set_title(title)
        ax.set_xlabel("pedal position (%)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right")
    axes[0].set_ylabel("target engine speed (rpm)")
    fig.tight_layout()
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".png",
                               dir=path.parent if str(path.parent) else ".")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=120)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
