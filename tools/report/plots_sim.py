"""PNG plots of a closed-loop run (matplotlib, optional extra)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_run(path: Path, cols: dict[str, np.ndarray], with_tcu: bool) -> None:
    """Overview like the paper's Fig. 10: pedal, speed, engine speed, ratio, mode and p."""
    plt = _pyplot()
    rows = 5 if with_tcu else 4
    fig, axes = plt.subplots(rows, 1, figsize=(11, 2.2 * rows), sharex=True)
    t = cols["time_s"]
    ax = axes[0]
    ax.plot(t, cols["pedal_pct"], label="pedal %", lw=0.8)
    ax.plot(t, cols["brake_pct"], label="brake %", lw=0.8)
    ax.set_ylabel("%")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[1]
    ax.plot(t, cols["vehicle_speed_kmh"], lw=0.8, label="vehicle speed")
    ax.set_ylabel("km/h")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[2]
    ax.plot(t, cols["engine_speed_rpm"], lw=0.8, label="engine speed")
    if with_tcu:
        ax.plot(t, cols["target_engine_speed_rpm"], lw=0.8, ls="--", label="target (blended)")
    ax.set_ylabel("rpm")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[3]
    ax.plot(t, cols["ratio"], lw=0.8, label="actual ratio")
    if with_tcu:
        ax.plot(t, cols["target_ratio"], lw=0.8, ls="--", label="target ratio")
        ax.plot(t, cols["ratio_command"], lw=0.6, alpha=0.7, label="ratio command")
    ax.set_ylabel("ratio")
    ax.legend(loc="upper right", fontsize=8)
    if with_tcu:
        ax = axes[4]
        ax.plot(t, cols["target_probability"], lw=0.9, label="target probability p")
        ax.step(t, cols["drive_mode"] / 2.0, lw=0.8, where="post",
                label="mode (0 none, .5 economy, 1 sporty)")
        ax.plot(t, np.where(cols["tcu_state"] == 1, np.nan, 0.5), lw=3, label="TCU not in RUN")
        ax.set_ylabel("p / mode")
        ax.set_ylim(-0.05, 1.05)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_tracking(path: Path, runs: dict[str, dict[str, np.ndarray]]) -> None:
    """Like Fig. 9: target vs actual engine speed for several runs (sporty, economy, p=0.5)."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(runs), 1, figsize=(10, 2.6 * len(runs)), sharex=True,
                             squeeze=False)
    for ax, (name, cols) in zip(axes[:, 0], runs.items(), strict=True):
        t = cols["time_s"]
        ax.plot(t, cols["engine_speed_rpm"], lw=0.9, label="engine speed")
        ax.plot(t, cols["target_engine_speed_rpm"], lw=0.9, ls="--", label="target")
        ax.plot(t, cols["sporty_engine_speed_rpm"], lw=0.6, alpha=0.6, label="sporty line")
        ax.plot(t, cols["economy_engine_speed_rpm"], lw=0.6, alpha=0.6, label="economy line")
        ax.set_title(name, fontsize=10)
        ax.set_ylabel("rpm")
        ax.legend(loc="lower right", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
