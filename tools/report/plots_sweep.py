"""The plots of ``cvtbench sweep`` (matplotlib; skipped with a line where it is missing)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np


def plot_sweep(path: Path, rows: list[dict[str, Any]]) -> None:
    """Fuel, launch times and the fuel / reserve trade-off over p (sweep.png)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("sweep: matplotlib not installed, no plot", file=sys.stderr)
        return
    p = [r["probability"] for r in rows]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    axes[0].plot(p, [r["fuel_g_per_km"] for r in rows], "o-")
    axes[0].set_ylabel("fuel [g/km]")
    axes[1].plot(p, [r["time_0_30_kmh_s"] for r in rows], "o-", color="tab:red",
                 label="full pedal")
    axes[1].plot(p, [r["time_0_30_kmh_half_pedal_s"] for r in rows], "s--", color="tab:purple",
                 label="half pedal")
    axes[1].set_ylabel("0-30 km/h [s]")
    axes[1].legend(fontsize=8)
    axes[2].plot([r["fuel_g_per_km"] for r in rows], [r["accel_reserve_mean_mps2"] for r in rows],
                 "o-", color="tab:green")
    for r in rows:
        axes[2].annotate(f"p={r['probability']:g}", (r["fuel_g_per_km"], r["accel_reserve_mean_mps2"]))
    axes[2].set_xlabel("fuel [g/km]")
    axes[2].set_ylabel("mean acceleration reserve [m/s2]")
    for ax in axes[:2]:
        ax.set_xlabel("target probability p")
    fig.suptitle("economy (p = 0) vs sporty (p = 1)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fig9(path: Path, traces: dict[float, dict[str, np.ndarray]]) -> None:
    """Like the paper's Fig. 9: target vs actual engine speed for p = 1, 0 and 0.5."""
    names = {1.0: "sporty line (p = 1)", 0.0: "economy line (p = 0)", 0.5: "p = 0.5"}
    runs = {label: traces[p] for p, label in names.items() if p in traces}
    if not runs:
        return
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return
    from tools.report.plots_sim import plot_tracking

    plot_tracking(path, runs)
