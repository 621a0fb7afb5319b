"""Calibration plots: the target lines like the paper's Figs. 7 and 8.

matplotlib is imported when a plot is drawn, so the rest of cvtbench works
without it; a missing matplotlib is a user error with an install hint.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

from cvtbase.errors import InputError
from ecu.lines import DerivedLines, omega


def _pyplot():  # type: ignore[no-untyped-def]
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("--plot needs matplotlib (pip install 'cvtbench[plot]')") from None
    return plt


def _save(fig, path: Path) -> None:  # type: ignore[no-untyped-def]
    import matplotlib.pyplot as plt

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


def _operating_torque(lines: DerivedLines, speeds: tuple[float, ...] | tuple[int, ...]
                      ) -> list[float]:
    """The engine torque of each line point: ``P_dem / omega(n)``."""
    return [p * 1000.0 / omega(n) for p, n in zip(lines.power_kw, speeds, strict=True)]


def plot_fig7(lines: DerivedLines, engine: Any, path: Path) -> None:
    """Paper Fig. 7: the lines on (a) the engine map and (b) the BSFC map.

    (a) torque over speed: the full-load curve, the demanded power of every
    other pedal breakpoint as a constant-power curve, and the sporty line's
    operating points (speed, ``P_dem / omega``); (b) BSFC contours (g/kWh)
    under the full-load curve with the economy line.  Raw lines dotted,
    feasible solid, both lines on both maps.
    """
    import numpy as np

    plt = _pyplot()
    speeds = np.arange(lines.idle_speed_rpm, lines.governor_speed_rpm + 1.0, 20.0)
    full = np.array([engine.full_load_torque_nm(float(n)) for n in speeds])
    torques = np.arange(5.0, float(full.max()) + 5.0, 5.0)
    bsfc = np.full((torques.size, speeds.size), np.nan)
    for j, n in enumerate(speeds):
        for i, torque in enumerate(torques):
            if torque <= full[j]:
                bsfc[i, j] = engine.bsfc_g_per_kwh(float(n), float(torque))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    for ax in axes:
        ax.plot(speeds, full, "k-", lw=1.5, label="full load")
    for k in range(2, len(lines.pedal_raw), 2):
        power_w = lines.power_kw[k] * 1000.0
        torque = power_w / (speeds / 30.0 * np.pi)
        ok = torque <= full + 1e-9
        axes[0].plot(speeds[ok], torque[ok], color="0.75", lw=0.6)
        if k % 4 == 0:
            n_label = speeds[ok][-1] if ok.any() else speeds[-1]
            axes[0].annotate(f"{lines.pedal_raw[k] / 10:.0f} %", (n_label, power_w /
                             (n_label / 30.0 * np.pi)), fontsize=7, color="0.4",
                             xytext=(2, 0), textcoords="offset points")
    levels = [218, 220, 225, 230, 240, 250, 265, 280, 300, 330, 370, 420, 500]
    cs = axes[1].contour(speeds, torques, bsfc, levels=levels, colors="0.55", linewidths=0.7)
    axes[1].clabel(cs, fmt="%d", fontsize=7)
    for ax in axes:
        for name, raw, feasible, colour in (
                ("sporty", lines.sporty_raw_rpm, lines.sporty_rpm, "tab:red"),
                ("economy", lines.economy_raw_rpm, lines.economy_rpm, "tab:blue")):
            ax.plot(raw, _operating_torque(lines, raw), ":", color=colour, lw=1.5,
                    label=f"{name}, from the map")
            ax.plot(feasible, _operating_torque(lines, feasible), "-", color=colour, lw=1.2,
                    marker=".", ms=4, label=f"{name}, feasible")
        ax.set_xlabel("engine speed (rpm)")
        ax.set_xlim(lines.idle_speed_rpm - 50, lines.governor_speed_rpm + 50)
        ax.set_ylim(0, float(full.max()) * 1.08)
        ax.grid(True, alpha=0.3)
    axes[0].set_title("(a) engine map: maximum engine performance (sporty) line\n"
                      "grey: demanded power P = pedal x P_max, every 10 % pedal")
    axes[1].set_title("(b) BSFC map (g/kWh): minimum fuel consumption (economy) line")
    axes[0].set_ylabel("engine torque (Nm)")
    axes[1].legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    _save(fig, path)


def plot_fig8(lines: DerivedLines, path: Path) -> None:
    """Paper Fig. 8 on one plot: both lines over pedal, raw dotted, feasible solid."""
    plt = _pyplot()
    pedal_pct = [x / 10.0 for x in lines.pedal_raw]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for title, raw, feasible, colour in (
            ("driving efficiency (sporty)", lines.sporty_raw_rpm, lines.sporty_rpm, "tab:red"),
            ("fuel efficiency (economy)", lines.economy_raw_rpm, lines.economy_rpm, "tab:blue")):
        ax.plot(pedal_pct, raw, ":", color=colour, lw=1.8, label=f"{title}, from the map")
        ax.plot(pedal_pct, feasible, "-", color=colour, marker=".", label=f"{title}, feasible")
    ax.axhline(lines.idle_speed_rpm, color="grey", lw=0.5)
    ax.axhline(lines.governor_speed_rpm, color="grey", lw=0.5)
    d = lines.drivetrain
    ax.set_title("Target lines (dotted: from the maps; solid: feasible, each 5 % step\n"
                 f"made in {d.response_time_s:g} s with {d.input_inertia_kgm2:g} kg m2 input "
                 f"inertia and {d.ratio_rate_per_s:g} /s ratio rate)", fontsize=9)
    ax.set_xlabel("pedal position (%)")
    ax.set_ylabel("target engine speed (rpm)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    _save(fig, path)
