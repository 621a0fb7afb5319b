"""The plots of ``cvtbench sweep`` in the common style (:mod:`tools.report.plots_style`;
matplotlib, skipped with a line where it is missing)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from tools.metrics.summary import TIPIN_LABEL, TIPIN_SPEED_KMH, TIPIN_TO_PCT
from tools.report import plots_style as st
from tools.report.plots_sim import plot_tracking


def plot_sweep(path: Path | None, rows: list[dict[str, Any]],
               info: st.RunInfo | None = None) -> Any:
    """Fuel per wheel energy, the engine's g/kWh and the half-pedal launch over p, one
    line per drive (cycle, fixed pedal) and vehicle; the plain CVT map as a dashed
    level (sweep.png); returns the Figure (None without matplotlib)."""
    try:
        st.pyplot()
    except ImportError:
        print("sweep: matplotlib not installed, no plot", file=sys.stderr)
        return None
    # one line per drive, vehicle, driver style and control mode (the map's runs, with
    # no TCU and so no control mode, join the lines of their drive, vehicle and driver)
    controls = sorted({str(r.get("control")) for r in rows
                       if r.get("control") not in (None, "-")})
    drivers = {str(r.get("driver")) for r in rows if r.get("driver") not in (None, "-")}
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        own = r.get("control")
        mine: list[Any] = [own] if own not in (None, "-") else list(controls) or [None]
        for control in mine:
            groups.setdefault((r.get("drive_kind", "cycle"), r.get("vehicle", ""),
                               r.get("driver") or "-", control), []).append(r)

    OPTIMUM_KEY = "optimum_fuel_g_per_wheel_kWh"

    panels = (("fuel_g_per_wheel_kWh", "fuel per positive wheel energy [g/kWh]"),
              ("engine_g_per_kWh", "engine fuel per brake energy [g/kWh]"),
              ("time_0_30_kmh_half_pedal_s", "0-30 km/h at half pedal [s]"),
              ("tipin_time_5_kmh_s", TIPIN_LABEL))
    # the map's tip-in starts from another speed (its pedal is a throttle): no level
    no_map_level = {"tipin_time_5_kmh_s"}
    # two by two, the legend to the right of the grid (beside a row of three panels it
    # squeezed them: tight_layout made room for it)
    fig, grid = st.figure(2, height=3.0, cols=2, sharex=False, width=st.WIDTH)
    axes = [grid[0, 0], grid[0, 1], grid[1, 0], grid[1, 1]]
    colors = st.pyplot().rcParams["axes.prop_cycle"].by_key()["color"]
    # the plain map's level per panel: (value -> the drives it is for, their colour)
    plain_levels: list[dict[float, tuple[list[str], str]]] = [{} for _ in panels]
    with_optimum = False
    for i, ((kind, vehicle, driver, control), group) in enumerate(
            sorted(groups.items(), key=str)):
        color = colors[i % len(colors)]
        tcu = [r for r in group if isinstance(r["probability"], float)
               and np.isfinite(r["probability"])]
        plain = [r for r in group if r not in tcu]
        label = f"{vehicle}, {'cycle' if kind == 'cycle' else 'fixed pedal'}"
        if len(drivers) > 1 and driver != "-":
            label += f", {driver} driver"
        if len(controls) > 1 and control is not None:
            label += f", {control}"
        for ax, (key, _), levels in zip(axes, panels, plain_levels, strict=True):
            ax.plot([r["probability"] for r in tcu], [r.get(key, np.nan) for r in tcu], "o-",
                    color=color, label=label)
            optimum = [float(r.get(OPTIMUM_KEY) or np.nan) for r in tcu]
            if key == "fuel_g_per_wheel_kWh" and np.isfinite(optimum).any():
                ax.plot([r["probability"] for r in tcu], optimum, "o:", color=color,
                        markerfacecolor="none")
                with_optimum = True
            for r in plain if key not in no_map_level else ():
                value = float(r.get(key, float("nan")))
                if not np.isfinite(value):
                    continue
                # within 0.05 %: the same level (the two drives' map runs differ in the
                # last digits of the fixed pedal's CSV)
                near = [v for v in levels if abs(v - value) <= 5e-4 * abs(v)]
                levels.setdefault(near[0] if near else value, ([], color))[0].append(label)
    # one dashed level per value: the map drives the same whatever the TCU's vehicle
    # range, and the fixed pedal is the map's own pedal, so the levels often coincide
    for ax, levels in zip(axes, plain_levels, strict=True):
        for value, (drives, color) in levels.items():
            every = len(drives) == sum(len(v[0]) for v in levels.values()) and len(drives) > 1
            ax.axhline(value, color="0.3" if every else color, linestyle="--", linewidth=1.0,
                       label="CVT map, no TCU" + (" (every vehicle and drive)" if every
                                                  else f": {', '.join(drives)}"))
    for ax, (_, ylabel) in zip(axes, panels, strict=True):
        ax.set_xlabel("target probability p (0 economy, 1 sporty)")
        ax.set_ylabel(ylabel)
    if with_optimum:  # one legend entry for every drive's optimum
        axes[0].plot([], [], "o:", color="0.3", markerfacecolor="none",
                     label="hollow, dotted: the static optimum of that run's drive")
    handles, labels = axes[0].get_legend_handles_labels()
    for ax in axes[1:]:  # a map level found in another panel only
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    axes[1].legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    head = (info or st.RunInfo(command="sweep", mode="")).title()
    return st.finish(fig, path, head, ["one run per value of p, fixed in the TCU; dashed: "
                                       "the CVT's own map, no TCU; the launch and tip-in "
                                       "runs are the same for the cycle, the fixed pedal "
                                       "and every driver style",
                                       "static optimum: the least fuel any ratio schedule "
                                       "could have burnt on that drive (no inertia cost)",
                                       f"tip-in: the driver holds {TIPIN_SPEED_KMH:g} km/h, "
                                       f"then steps the pedal to {TIPIN_TO_PCT:g} %; the map's "
                                       "pedal is a throttle, left out"],
                     right=0.72)


def plot_engine_map(path: Path | None, engine: Any, lines: Any, power_max_kw: float,
                    traces: dict[float, dict[str, np.ndarray]],
                    info: st.RunInfo | None = None,
                    progression_pct: tuple[int, int] = (0, 0)) -> Any:
    """The engine's operating points on its map with both target lines (the picture the
    paper's Fig. 9 stands for): BSFC contours, the full-load curve, the sporty and
    economy lines as (engine speed, torque P_dem / speed) over the pedal, and the
    engine speed and torque of each run (p = 1, 0, ...) while driving.
    ``progression_pct``: the demand maps' k (sporty, economy; the calibration's
    ``engine_request``), each line drawn at its own map's torque."""
    try:
        st.pyplot()
    except ImportError:
        return None
    speeds = np.linspace(700.0, 2800.0, 90)
    full = np.array([engine.full_load_torque_nm(float(n)) for n in speeds])
    torques = np.linspace(10.0, float(full.max()), 80)
    bsfc = np.array([[engine.bsfc_g_per_kwh(float(n), float(t))
                      if t <= engine.full_load_torque_nm(float(n)) else np.nan
                      for n in speeds] for t in torques])
    fig, grid = st.figure(1, height=4.6, sharex=False)
    ax = grid[0, 0]
    levels = [220, 225, 230, 240, 250, 270, 300, 350, 450]
    cs = ax.contour(speeds, torques, bsfc, levels=levels, colors="0.6", linewidths=0.8)
    ax.clabel(cs, fmt="%d", fontsize=7)
    ax.plot(speeds, full, "k-", linewidth=1.5, label="full load")
    pedal = np.array(lines.pedal_breakpoints_raw) / 1000.0
    for name, rpm, style, k in (
            ("sporty line", lines.sporty_engine_speed_rpm, "r-", progression_pct[0]),
            ("economy line", lines.economy_engine_speed_rpm, "b-", progression_pct[1])):
        n = np.array(rpm, dtype=float)
        demand = pedal * (1.0 + k / 100.0 * (1.0 - pedal)) * power_max_kw * 1000.0
        ax.plot(n, demand / (n * np.pi / 30.0), style, linewidth=2, label=name)
    marks = {1.0: ("tab:red", "p = 1"), 0.0: ("tab:blue", "p = 0"), 0.5: ("tab:purple", "p = 0.5")}
    for p in traces:  # a single run (cvtbench sim): its median p
        marks.setdefault(p, ("tab:green", f"median p = {p:g}"))
    for p, (color, label) in marks.items():
        trace = traces.get(p)
        if trace is None or "engine_torque_nm" not in trace:
            continue
        t = np.asarray(trace["engine_torque_nm"])
        keep = t > 5.0
        ax.scatter(np.asarray(trace["engine_speed_rpm"])[keep], t[keep], s=2, alpha=0.25,
                   color=color, label=f"operating points, {label}")
    ax.set_xlim(650, 2850)
    ax.set_ylim(0, float(full.max()) * 1.08)
    ax.set_xlabel("engine speed [rpm]")
    ax.set_ylabel("engine torque [Nm]")
    st.legend_outside(ax, markerscale=4)
    head = (info or st.RunInfo(command="sweep")).title()
    return st.finish(fig, path, head, ["engine operating points while driving on the map "
                                       "with both target lines (contours: BSFC g/kWh)"])


def plot_fig9(path: Path | None, traces: dict[float, dict[str, np.ndarray]],
              info: st.RunInfo | None = None,
              ratio_limits: tuple[float, float] | None = None) -> Any:
    """Like the paper's Fig. 9: target vs actual engine speed for p = 1, 0 and 0.5
    (the samples with the ratio at a limit shaded); returns the Figure or None."""
    names = {1.0: "(a) sporty line (p = 1)", 0.0: "(b) economy line (p = 0)",
             0.5: "(c) p = 0.5 between them"}
    runs = {label: traces[p] for p, label in names.items() if p in traces}
    if not runs:
        return None
    try:
        st.pyplot()
    except ImportError:
        return None

    head = (info or st.RunInfo(command="sweep")).title() + " - Fig. 9: target vs actual engine speed"
    return plot_tracking(path, runs, None, ratio_limits, title=head)
