"""The paper's figures from this bench (``cvtbench paper``): Figs. 5, 7, 8, 9 and 10,
each a PNG and the CSV of the data drawn, and ``paper.json`` with the figures
docs/PAPER.md sets beside the paper's.

Nothing here simulates or plots on its own: Fig. 5 is :func:`tools.analysis.compare.compare`
(AT and CVT, no TCU, one throttle trace) drawn by :func:`tools.report.plots.plot_fig5`;
Figs. 7 and 8 are :func:`tools.analysis.calibrate.derive_vehicle_lines` drawn by
:mod:`tools.report.plots_calibration`; Fig. 9 is three runs of
:func:`tools.sim.simulate.simulate` with p fixed at 1, 0 and 0.5 on a drive cycle,
drawn by :func:`tools.report.plots_sweep.plot_fig9`; Fig. 10 is one run with p
free on a scripted stop-and-go driver (:data:`DRIVER_ROUTE`), drawn by
:func:`tools.report.plots_sim.plot_run`.  ``quick`` shortens every run (tests).
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cvtbase.errors import InputError
from ecu.lines import omega
from plant_emulator.engine import Engine
from tools.analysis.calibrate import derive_vehicle_lines
from tools.analysis.compare import compare
from tools.report.outputs import OutputDir, json_clean, write_json
from tools.sim.choices import check_control, control_name, vehicle_choice, vehicle_name
from tools.sim.scenario import load_tcu_calibration

#: the paper's own figures (Section II: the AT model against the vehicle test)
PAPER_AT_MAX_ERROR_KMH = 2.93
PAPER_AT_CORRELATION_PCT = 99.68

#: Fig. 5's throttle (time s, pedal %): a part-throttle launch, full throttle through
#: both AT upshifts, a coast, a part-throttle pull and off (our own trace: the paper's
#: test throttle is not published)
THROTTLE_POINTS: tuple[tuple[float, float], ...] = (
    (0.0, 0.0), (1.0, 0.0), (2.0, 60.0), (12.0, 60.0), (13.0, 100.0), (22.0, 100.0),
    (23.0, 0.0), (36.0, 0.0), (37.0, 50.0), (50.0, 50.0), (51.0, 0.0), (60.0, 0.0))
#: Fig. 10's driver: a bus's stop-and-go route, one stop per letter; by the paper's
#: rule ``E`` is driven as economy (a launch held between 10 and 80 %, moving less than
#: 10 %-points for 3 s) and ``S`` as sporty (the pedal up by more than 20 %-points
#: within 0.8 s, held above 80 %); between stops the driver brakes to a standstill
DRIVER_ROUTE = "EEEEESSSSSSEEEEE"
#: one stop of each kind: (time from its start s, pedal %, brake %), and its length s
DRIVER_STOPS: dict[str, tuple[tuple[tuple[float, float, float], ...], float]] = {
    "E": (((0.0, 0.0, 0.0), (1.5, 28.0, 0.0), (6.0, 31.0, 0.0), (11.0, 27.0, 0.0),
           (12.0, 0.0, 0.0), (13.0, 0.0, 0.0), (14.0, 0.0, 40.0), (20.0, 0.0, 40.0),
           (20.5, 0.0, 0.0)), 22.0),
    "S": (((0.0, 0.0, 0.0), (0.5, 90.0, 0.0), (5.0, 90.0, 0.0), (7.0, 0.0, 0.0),
           (8.0, 0.0, 0.0), (9.0, 0.0, 50.0), (16.0, 0.0, 50.0), (16.5, 0.0, 0.0)), 18.0),
}


def driver_points(route: str = DRIVER_ROUTE) -> list[tuple[float, float, float]]:
    """The (time s, pedal %, brake %) points of ``route``, stop after stop."""
    points, t0 = [], 0.0
    for kind in route:
        stop, length = DRIVER_STOPS[kind]
        points += [(t0 + t, pedal, brake) for t, pedal, brake in stop]
        t0 += length
    points.append((t0, 0.0, 0.0))
    return points


def sporty_span(route: str = DRIVER_ROUTE) -> dict[str, float]:
    """When the route's sporty stops begin and end (s): ``{"sporty_start": .., "sporty_end": ..}``."""
    starts = np.cumsum([0.0] + [DRIVER_STOPS[k][1] for k in route])
    kinds = [i for i, k in enumerate(route) if k == "S"]
    return {"sporty_start": float(starts[kinds[0]]), "sporty_end": float(starts[kinds[-1] + 1])}


#: Fig. 9: the drive cycle and the p of its three panels (a) sporty, (b) economy, (c)
FIG9_CYCLE = "manhattan_bus"
FIG9_PROBABILITIES = (1.0, 0.0, 0.5)
#: seconds of each run, full and quick
DURATIONS_S = {"fig5": (60.0, 16.0), "fig9": (150.0, 12.0),
               "fig10": (driver_points()[-1][0], 30.0)}

FIG5_CSV = "fig5_at_vs_cvt.csv"
FIG7_CSV = "fig7_engine_map.csv"
FIG8_CSV = "fig8_lines.csv"
FIG9_CSV = "fig9_tracking.csv"
FIG10_CSV = "fig10_driver.csv"
#: the columns of each CSV
FIG5_SIGNALS = ("ratio", "gear", "engine_speed_rpm", "trans_output_torque_nm",
                "vehicle_speed_kmh")
FIG5_COLUMNS = ("time_s", "pedal_pct",
                *(f"{name}_{column}" for name in ("at", "cvt") for column in FIG5_SIGNALS))
FIG7_COLUMNS = ("line", "source", "pedal_pct", "demand_kw", "engine_speed_rpm",
                "engine_torque_nm", "bsfc_g_per_kwh", "full_load_torque_nm")
FIG8_COLUMNS = ("pedal_pct", "sporty_raw_rpm", "sporty_feasible_rpm", "economy_raw_rpm",
                "economy_feasible_rpm", "idle_rpm", "governor_rpm")
FIG9_COLUMNS = ("p", "time_s", "engine_speed_rpm", "target_engine_speed_rpm",
                "sporty_engine_speed_rpm", "economy_engine_speed_rpm", "ratio",
                "vehicle_speed_kmh")
FIG10_COLUMNS = ("time_s", "pedal_pct", "brake_pct", "vehicle_speed_kmh", "drive_mode", "target_probability",
                 "engine_speed_rpm", "target_engine_speed_rpm", "ratio", "target_ratio",
                 "tcu_state")


def points_trace(points: Sequence[tuple[float, ...]], duration_s: float,
                 step_s: float = 0.1) -> dict[str, np.ndarray]:
    """A pedal trace (``time_s``, ``pedal_pct`` and, with a third value in the points,
    ``brake_pct``) sampled every ``step_s`` from the piecewise-linear ``points``, cut
    at ``duration_s``."""
    t = np.round(np.arange(0.0, duration_s + step_s / 2, step_s), 6)
    columns = list(zip(*points, strict=True))
    trace = {"time_s": t, "pedal_pct": np.interp(t, columns[0], columns[1])}
    if len(columns) > 2:
        trace["brake_pct"] = np.interp(t, columns[0], columns[2])
    return trace


def write_csv(path: Path, columns: Sequence[str], rows: Any) -> int:
    """``rows`` (sequences in ``columns``' order) under their header; returns the count."""
    n = 0
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in row])
            n += 1
    return n


def _columns_rows(cols: dict[str, np.ndarray], names: Sequence[str],
                  extra: Sequence[Any] = ()) -> Any:
    arrays = [np.asarray(cols[name]).tolist() for name in names]
    for values in zip(*arrays, strict=True):
        yield (*extra, *values)


@dataclass
class PaperResult:
    """What ``cvtbench paper`` wrote: the files and the measured figures (paper.json)."""

    out: Path
    written: list[str]
    figures: dict[str, Any] = field(default_factory=dict)


def _fig5(out: OutputDir, vehicle: Any, duration: float, note: Callable[[str], None]
          ) -> dict[str, Any]:
    # start-up: matplotlib's modules only when the figures are drawn
    from tools.report.plots import plot_fig5
    from tools.report.plots_style import RunInfo

    note(f"Fig. 5: the AT and the CVT (no TCU) on one throttle trace, {duration:g} s")
    result = compare(pedal=points_trace(THROTTLE_POINTS, duration), vehicle=vehicle,
                     duration=duration)
    at, cvt = result.traces["at"], result.traces["cvt"]
    n = min(at.time_s.size, cvt.time_s.size)
    cols = {"time_s": at.time_s[:n], "pedal_pct": at["pedal_pct"][:n]}
    for name, trace in (("at", at), ("cvt", cvt)):
        for column in FIG5_SIGNALS:
            cols[f"{name}_{column}"] = trace[column][:n]
    write_csv(out.path(FIG5_CSV), FIG5_COLUMNS, _columns_rows(cols, FIG5_COLUMNS))
    info = RunInfo.from_summary(result.summary, "paper")
    info.transmission, info.tcu, info.faults, info.pedal = "at_vs_cvt", False, [], "fig5 throttle"
    plot_fig5(result.traces, out.path("fig5_at_vs_cvt.png"), "Fig. 5: AT vs CVT", info)
    s = result.summary
    r = s["speed_pearson_r"]
    return {
        "duration_s": duration,
        "speed_max_error_kmh": s["speed_max_error_kmh"],
        "speed_pearson_r": r,
        "speed_r_squared": r * r,
        "cvt_minus_at_mean_speed_kmh": s["cvt_minus_at_mean_speed_kmh"],
        "at_distance_km": s["at_distance_km"], "cvt_distance_km": s["cvt_distance_km"],
        "at_shift_count": s["at_shift_count"],
        **{f"{name}_{key}": s[f"{name}_{key}"] for name in ("at", "cvt")
           for key in ("max_engine_speed_drop_in_shift_rpm", "max_torque_dip_in_shift_nm",
                       "peak_jerk_in_shift_mps3", "fuel_g")},
    }


def _lines(out: OutputDir, vehicle: Any, note: Callable[[str], None]) -> dict[str, Any]:
    # start-up: matplotlib's modules only when the figures are drawn
    from tools.report.plots_calibration import plot_fig7, plot_fig8

    note("Figs. 7 and 8: the target lines from the engine maps")
    params, _, _ = vehicle_choice(vehicle)
    engine = Engine(params.engine)
    lines = derive_vehicle_lines(vehicle)
    pedal = [x / 10.0 for x in lines.pedal_raw]

    def line_rows() -> Any:
        for name, power, raw, feasible in (
                ("sporty", lines.sporty_power_kw, lines.sporty_raw_rpm, lines.sporty_rpm),
                ("economy", lines.power_kw, lines.economy_raw_rpm, lines.economy_rpm)):
            for source, speeds in (("raw", raw), ("feasible", feasible)):
                for x, p_kw, n in zip(pedal, power, speeds, strict=True):
                    n = float(n)
                    torque = p_kw * 1000.0 / omega(n)
                    full = engine.full_load_torque_nm(n)
                    bsfc = engine.bsfc_g_per_kwh(n, torque) if torque > 0 else float("nan")
                    yield (name, source, x, float(p_kw), n, torque, float(bsfc), float(full))

    write_csv(out.path(FIG7_CSV), FIG7_COLUMNS, line_rows())
    write_csv(out.path(FIG8_CSV), FIG8_COLUMNS, (
        (x, float(sr), float(sf), float(er), float(ef), lines.idle_speed_rpm,
         lines.governor_speed_rpm)
        for x, sr, sf, er, ef in zip(pedal, lines.sporty_raw_rpm, lines.sporty_rpm,
                                     lines.economy_raw_rpm, lines.economy_rpm, strict=True)))
    stem = vehicle_name(vehicle)
    plot_fig7(lines, engine, out.path("fig7_engine_map.png"), stem, command="paper")
    plot_fig8(lines, out.path("fig8_lines.png"), stem, command="paper")
    moved = {name: float(np.max(np.abs(np.subtract(raw, feasible, dtype=float))))
             for name, raw, feasible in (("sporty", lines.sporty_raw_rpm, lines.sporty_rpm),
                                         ("economy", lines.economy_raw_rpm, lines.economy_rpm))}
    return {
        "pedal_breakpoints": len(pedal),
        "max_power_kw": lines.max_power_kw, "max_power_speed_rpm": lines.max_power_speed_rpm,
        "sporty_feasible_rpm": [min(lines.sporty_rpm), max(lines.sporty_rpm)],
        "economy_feasible_rpm": [min(lines.economy_rpm), max(lines.economy_rpm)],
        "sporty_largest_move_rpm": moved["sporty"],
        "economy_largest_move_rpm": moved["economy"],
    }


def _fig9(out: OutputDir, vehicle: Any, duration: float, note: Callable[[str], None],
          control: str | None = None) -> dict[str, Any]:
    # start-up: matplotlib's modules and the runner (tools.sim.simulate) only when
    # the figures are drawn, not for `cvtbench --help`
    from tools.report.plots_style import RunInfo
    from tools.report.plots_sweep import plot_fig9
    from tools.sim.simulate import simulate

    traces: dict[float, dict[str, np.ndarray]] = {}
    figures: dict[str, Any] = {"cycle": FIG9_CYCLE, "duration_s": duration}
    for p in FIG9_PROBABILITIES:
        note(f"Fig. 9: p = {p:g} fixed on {FIG9_CYCLE}, {duration:g} s")
        run = simulate(cycle=FIG9_CYCLE, probability=p, vehicle=vehicle, duration=duration,
                       control=control)
        traces[p] = dict(run.signals)  # (short runs: in memory)
        s = run.summary
        figures[f"p{p:g}"] = {key: s.get(key) for key in (
            "engine_line_error_rpm_median_all", "engine_line_error_rpm_p95_all",
            "engine_line_error_rpm_median_masked_off_limits",
            "engine_line_error_rpm_p95_masked_off_limits", "ratio_at_min_share",
            "ratio_at_max_share", "speed_max_error_followable_kmh", "speed_pearson_r",
            "fuel_g")}
    write_csv(out.path(FIG9_CSV), FIG9_COLUMNS, (
        row for p, cols in traces.items() for row in _columns_rows(cols, FIG9_COLUMNS[1:], (p,))))
    params, _, _ = vehicle_choice(vehicle)
    cal = load_tcu_calibration(params, None)
    limits = (cal.ratio.min_raw / 1000.0, cal.ratio.max_raw / 1000.0)
    info = RunInfo(command="paper", cycle=FIG9_CYCLE, vehicle=vehicle_name(vehicle), mode="",
                   probability="1, 0, 0.5 (one run each)", extra=f"control {control}"
                   if control else None)
    plot_fig9(out.path("fig9_tracking.png"), traces, info, limits)
    return figures


def _fig10(out: OutputDir, vehicle: Any, duration: float, note: Callable[[str], None],
           control: str | None = None) -> dict[str, Any]:
    # start-up: matplotlib's modules and the runner only when the figures are drawn
    from tools.report.plots_sim import plot_run
    from tools.report.plots_style import RunInfo
    from tools.sim.simulate import simulate

    note(f"Fig. 10: p free, the classifier on a scripted driver, {duration:g} s")
    run = simulate(pedal=points_trace(driver_points(), duration), vehicle=vehicle,
                   duration=duration, control=control)
    cols = dict(run.signals)
    write_csv(out.path(FIG10_CSV), FIG10_COLUMNS, _columns_rows(cols, FIG10_COLUMNS))
    info = RunInfo.from_summary(run.summary, "paper")
    info.pedal = "fig10 driver"
    params, _, _ = vehicle_choice(vehicle)
    cal = load_tcu_calibration(params, None)
    plot_run(out.path("fig10_driver.png"), cols, True, info,
             (cal.ratio.min_raw / 1000.0, cal.ratio.max_raw / 1000.0))
    mode = np.asarray(cols["drive_mode"])
    p = np.asarray(cols["target_probability"])
    t = np.asarray(cols["time_s"])
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    return {
        "duration_s": duration,
        "control": control_name(run.calibration),
        "sporty_mode_s": float(np.count_nonzero(mode == 2) * dt),
        "economy_mode_s": float(np.count_nonzero(mode == 1) * dt),
        "mode_changes": int(np.count_nonzero(np.diff(mode) != 0)),
        "p_start": float(p[0]), "p_min": float(p.min()), "p_max": float(p.max()),
        "p_end": float(p[-1]),
        # p where the sporty stops begin and end (the route's S letters)
        **{f"p_at_{name}_s": float(np.interp(at, t, p)) for name, at in sporty_span().items()
           if at <= t[-1]},
        "engine_line_error_rpm_median_all": run.summary.get("engine_line_error_rpm_median_all"),
    }


def paper(out: str | Path, vehicle: Any = None, quick: bool = False,
          note: Callable[[str], None] = lambda text: None,
          control: str | None = None) -> PaperResult:
    """Write the paper's figures into ``out`` (complete or absent): per figure a PNG
    and its CSV (docs/OUTPUTS.md), and ``paper.json``.  ``vehicle``: a built-in name or
    a YAML path (None: Table I); ``quick``: short runs; ``note``: progress lines;
    ``control``: the TCU's control mode in Figs. 9 and 10 (``coordinated``,
    ``ratio-only``: the paper's; None: the calibration's).
    Needs matplotlib; a bad vehicle or folder is an InputError."""
    try:
        import matplotlib  # noqa: F401 - optional: the [plot] extra
    except ImportError:
        raise InputError("paper draws figures: it needs matplotlib "
                         "(pip install 'cvtbench[plot]')") from None
    vehicle_choice(vehicle)  # a bad vehicle: its one line before any work
    check_control(control)
    which = 1 if quick else 0
    start = time.perf_counter()
    figures: dict[str, Any] = {"vehicle": vehicle_name(vehicle), "quick": quick,
                               "paper_at_max_error_kmh": PAPER_AT_MAX_ERROR_KMH,
                               "paper_at_correlation_pct": PAPER_AT_CORRELATION_PCT}
    with OutputDir(out, [vehicle] if vehicle and Path(str(vehicle)).exists() else []) as folder:
        figures["fig5"] = _fig5(folder, vehicle, DURATIONS_S["fig5"][which], note)
        figures["fig7_fig8"] = _lines(folder, vehicle, note)
        figures["fig9"] = _fig9(folder, vehicle, DURATIONS_S["fig9"][which], note, control)
        figures["fig10"] = _fig10(folder, vehicle, DURATIONS_S["fig10"][which], note,
                                  control)
        figures["control"] = figures["fig10"]["control"]
        figures["wall_time_s"] = time.perf_counter() - start
        write_json(folder.path("paper.json"), json_clean(figures))
    return PaperResult(Path(out), folder.written, figures)

