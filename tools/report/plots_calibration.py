"""Calibration plots: the target lines like the paper's Figs. 7 and 8, in the
common style (:mod:`tools.report.plots_style`).

matplotlib is imported when a plot is drawn, so the rest of cvtbench works
without it; a missing matplotlib is a user error with an install hint.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cvtbase.errors import InputError
from ecu.lines import DerivedLines, omega
from tools.report import plots_style as st


def _pyplot() -> None:
    try:
        st.pyplot()
    except ImportError:
        raise InputError("--plot needs matplotlib (pip install 'cvtbench[plot]')") from None


def plot_fig8(lines: DerivedLines, path: Path | None, vehicle: str | None = None,
              command: str = "calibrate") -> Any:
    """Two panels, sporty (a) and economy (b): raw dotted, feasible solid (the
    coordinated mode's, over the pedal as a power demand), the ratio-only mode's
    feasible lines over the pedal as the throttle dashed, the engine's idle and
    governor speeds as limits; returns the Figure."""
    _pyplot()
    pedal_pct = [x / 10.0 for x in lines.pedal_raw]
    fig, axes = st.figure(1, height=3.8, cols=2, sharex=False)
    t = lines.throttle
    panels = (
        ("(a) driving efficiency (sporty)", lines.sporty_raw_rpm, lines.sporty_rpm,
         t.sporty_rpm, "tab:red"),
        ("(b) fuel efficiency (economy)", lines.economy_raw_rpm, lines.economy_rpm,
         t.economy_rpm, "tab:blue"),
    )
    top = lines.governor_speed_rpm * 1.05
    for ax, (title, raw, feasible, throttle, colour) in zip(axes[0], panels, strict=True):
        ax.plot(pedal_pct, raw, ":", color=colour, lw=1.2)
        ax.plot(pedal_pct, feasible, "-", color=colour, lw=1.4)
        ax.plot(pedal_pct, throttle, "--", color=colour, lw=1.2, alpha=0.7)
        st.limits(ax, (lines.idle_speed_rpm, lines.governor_speed_rpm),
                  "idle .. governor, rpm:")
        ax.set_ylim(0, top)
        ax.set_title(title, loc="left")
        ax.set_xlabel("pedal position [%]")
    axes[0, 0].set_ylabel("target engine speed [rpm]")
    axes[0, 1].sharey(axes[0, 0])
    # the legend in grey: the style is what it names, each panel has its own colour
    axes[0, 1].plot([], [], ":", color="0.25", lw=1.2, label="from the engine map")
    axes[0, 1].plot([], [], "-", color="0.25", lw=1.4, label="feasible (Bonsen)")
    axes[0, 1].plot([], [], "--", color="0.25", lw=1.2, alpha=0.7,
                    label="ratio-only: over the\nthrottle (feasible)")
    st.legend_outside(axes[0, 1])
    head = f"{command}: vehicle {vehicle or 'vehicle_table1'} - Fig. 8: target lines"
    return st.finish(fig, path, head, ["the TCU blends the two lines with p: "
                                       "target = p * sporty + (1 - p) * economy"], right=0.80)


def _operating_torque(power_kw: tuple[float, ...], speeds: tuple[float, ...] | tuple[int, ...]
                      ) -> list[float]:
    """The engine torque of each line point: ``P_dem / omega(n)`` (the line's own demand)."""
    return [p * 1000.0 / omega(n) for p, n in zip(power_kw, speeds, strict=True)]


def plot_fig7(lines: DerivedLines, engine: Any, path: Path | None,
              vehicle: str | None = None, command: str = "calibrate") -> Any:
    """Paper Fig. 7: the lines on (a) the engine map and (b) the BSFC map.

    (a) torque over speed: the full-load curve, the demanded power of every
    other pedal breakpoint as a constant-power curve, and the sporty line's
    operating points (speed, ``P_dem / omega``); (b) BSFC contours (g/kWh)
    under the full-load curve with the economy line.  Raw lines dotted,
    feasible solid, both lines on both maps.
    """
    _pyplot()
    speeds = np.arange(lines.idle_speed_rpm, lines.governor_speed_rpm + 1.0, 20.0)
    full = np.array([engine.full_load_torque_nm(float(n)) for n in speeds])
    torques = np.arange(5.0, float(full.max()) + 5.0, 5.0)
    bsfc = np.full((torques.size, speeds.size), np.nan)
    for j, n in enumerate(speeds):
        for i, torque in enumerate(torques):
            if torque <= full[j]:
                bsfc[i, j] = engine.bsfc_g_per_kwh(float(n), float(torque))
    fig, grid = st.figure(1, height=4.4, cols=2, sharex=False)
    axes = grid[0]
    axes[1].sharey(axes[0])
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
        for name, raw, feasible, power, colour in (
                ("sporty", lines.sporty_raw_rpm, lines.sporty_rpm, lines.sporty_power_kw,
                 "tab:red"),
                ("economy", lines.economy_raw_rpm, lines.economy_rpm, lines.power_kw,
                 "tab:blue")):
            ax.plot(raw, _operating_torque(power, raw), ":", color=colour, lw=1.5,
                    label=f"{name}, from the map")
            ax.plot(feasible, _operating_torque(power, feasible), "-", color=colour, lw=1.2,
                    marker=".", ms=4, label=f"{name}, feasible")
        ax.set_xlabel("engine speed [rpm]")
        ax.set_xlim(lines.idle_speed_rpm - 50, lines.governor_speed_rpm + 50)
        ax.set_ylim(0, float(full.max()) * 1.08)
        ax.grid(True, alpha=0.3)
    axes[0].set_title("(a) engine map: sporty line", loc="left")
    axes[1].set_title("(b) BSFC map (g/kWh): economy line", loc="left")
    axes[0].set_ylabel("engine torque [Nm]")
    st.legend_outside(axes[1])
    head = f"{command}: vehicle {vehicle or 'vehicle_table1'} - Fig. 7: lines on the engine maps"
    return st.finish(fig, path, head, ["grey: demanded power P = pedal x P_max, every 10 % "
                                       "pedal; dotted: from the map, solid: feasible"],
                     right=0.80)
