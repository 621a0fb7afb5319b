"""summary.json and signals.csv of a simulation run (SPEC contract 3).

Keys (SI-ish units in the names): ``duration_s``, ``distance_km``,
``max_speed_kmh``, ``fuel_g``, ``fuel_Nm3``, ``wheel_energy_pos_kWh``
(integral of max(F_x v, 0) dt); with a cycle ``speed_max_error_kmh`` and
``speed_pearson_r`` (eq. 3, cycle vs achieved at the cycle's own time
points), ``speed_max_error_followable_kmh`` (outside full pedal), with
the TCU ``mode_share_sporty``, ``mode_share_economy``,
``ratio_tracking_rmse``, ``engine_speed_tracking_rmse_rpm`` (the engine against
the TCU's blended line over every driving sample; beside it the
``engine_line_error_rpm_*`` figures, over all of them and, named
``_masked_off_limits``, over those with the ratio command off its limits, and the
shares at each limit, :mod:`tools.metrics.tcu_metrics`), ``deadline_misses``, ``invalid_frames`` (frames rejected by the TCU's
receive checks, and ``invalid_frames_<reason>``), ``implausible_<check>``
(plausibility faults detected by the TCU), ``id_conflict_first_s`` /
``id_conflict_reported_s`` (a frame with a TCU ID from someone else: first
received, first reported in TCU_Status), ``plant_invalid_frames_<reason>``,
``engine_speed_max_rpm`` (against ``engine_max_speed_rpm``, the governor's)
and ``engine_overspeed_s`` (time above it).  See docs/OUTPUTS.md for every key.
"""

from __future__ import annotations

import csv
import functools
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dbc.receive import REJECT_REASONS
from plant_emulator.drivers import CycleFollower
from plant_emulator.engine import Engine
from plant_emulator.run import RECOVERY_S, Trace
from plant_emulator.run import summary as plant_summary
from tools.logio.column_file import BLOCK_ROWS, ColumnFile
from tools.logio.csv_kernel import CELL_BYTES, GENERAL, format_rows
from tools.metrics.optimum_kernel import least_fuel
from tools.metrics.tcu_metrics import tcu_metrics

CSV_FORMATS = {
    "time_s": "{:.3f}",
    "gear": "{:.0f}",
    "drive_mode": "{:.0f}",
    "tcu_state": "{:.0f}",
    "tcu_inputs_valid": "{:.0f}",
}


def write_signals_csv(path: Path, columns: Mapping[str, np.ndarray]) -> None:
    """One row per sample, ``CSV_FORMATS`` per column (``{:.6g}`` otherwise).

    The bytes of ``csv.writer`` with its defaults (``\\r\\n`` line ends; numbers
    need no quoting) writing ``str.format`` of each cell: formatted by the compiled
    :func:`tools.logio.csv_kernel.format_rows`, which leaves a row whose rounding it
    cannot be certain of to ``str.format`` here (rare: a cell within a millionth of
    a tie), so the bytes are Python's.  A block of :data:`BLOCK_ROWS` rows at a time
    (a :class:`ColumnFile`'s read from its file): the memory it takes does not grow
    with the run.
    """
    names = list(columns)
    formats = [CSV_FORMATS.get(name, "{:.6g}") for name in names]
    line = ",".join(formats) + "\r\n"
    kinds = np.array([_csv_kind(f) for f in formats], dtype=np.int64)
    if isinstance(columns, ColumnFile):
        blocks: Iterable[Mapping[str, np.ndarray]] = columns.blocks()
    else:
        n = len(columns[names[0]]) if names else 0
        blocks = ({name: columns[name][i:i + BLOCK_ROWS] for name in names}
                  for i in range(0, n, BLOCK_ROWS))
    with path.open("w", newline="", encoding="utf-8") as handle:
        csv.writer(handle).writerow(names)
        fmt = line.format
        if not names or (kinds == UNSUPPORTED).any():  # a format the kernel has not got
            for block in blocks:
                lists = [block[name].tolist() for name in names]
                handle.writelines(fmt(*row) for row in zip(*lists, strict=True))
            return
        out = np.empty(BLOCK_ROWS * (len(names) * CELL_BYTES + 2), dtype=np.uint8)
        for block in blocks:
            values = np.empty((len(block[names[0]]), len(names)))
            for j, name in enumerate(names):
                values[:, j] = block[name]
            start = 0
            while start < values.shape[0]:
                written, stop = format_rows(values, kinds, start, out)
                handle.write(out[:written].tobytes().decode("ascii"))
                if stop < values.shape[0]:  # a cell left to Python: its row here
                    handle.write(fmt(*values[stop].tolist()))
                    stop += 1
                start = stop


#: a ``CSV_FORMATS`` entry :func:`tools.logio.csv_kernel.format_rows` cannot write
UNSUPPORTED = -2


def _csv_kind(fmt: str) -> int:
    """The kernel's kind of a cell format: ``{:.6g}`` -> GENERAL, ``{:.Nf}`` -> N."""
    if fmt == "{:.6g}":
        return GENERAL
    if fmt.startswith("{:.") and fmt.endswith("f}") and fmt[3:-2].isdigit():
        return int(fmt[3:-2])
    return UNSUPPORTED


def sil_summary(result: Any, params: Any, cycle: Any = None) -> dict[str, Any]:
    """Contract-3 keys of a SIL run; the plant and cycle keys are computed by
    :func:`plant_emulator.run.summary`, the same as for a plant-only run."""
    cols = result.columns
    plant = result.plant
    trace = Trace(
        columns=cols,
        transmission=plant.transmission,
        dt_s=float(cols["time_s"][1] - cols["time_s"][0]) if cols["time_s"].size > 1 else 0.0,
        distance_m=plant.distance_m,
        fuel_g=plant.fuel_g,
        fuel_density_kg_per_nm3=params.engine.fuel_density_kg_per_nm3,
        wheel_energy_pos_j=plant.wheel_energy_pos_j,
        full_pedal_pct=params.driver.full_pedal_pct,
    )
    summary_out: dict[str, Any] = plant_summary(trace, cycle)
    summary_out["sample_dt_s"] = summary_out.pop("dt_s")
    summary_out["tcu"] = result.tcu is not None
    summary_out["frames_logged"] = result.frames_logged
    if summary_out["distance_km"] > 0:
        summary_out["fuel_g_per_km"] = summary_out["fuel_g"] / summary_out["distance_km"]
        summary_out["fuel_Nm3_per_100km"] = (summary_out["fuel_Nm3"] / summary_out["distance_km"]
                                             * 100.0)
    summary: dict[str, Any] = summary_out
    tcu = result.tcu
    if tcu is not None:
        summary.update(
            tcu_metrics(
                cols["drive_mode"],
                cols["tcu_state"],
                cols["target_ratio"],
                cols["tcu_actual_ratio"],
                cols["target_engine_speed_rpm"],
                cols["engine_speed_rpm"],
                cols["tcu_vehicle_speed_kmh"],
                pedal_pct=cols["pedal_pct"],
                ratio_range=(tcu.calibration.ratio.min_raw / 1000.0,
                             tcu.calibration.ratio.max_raw / 1000.0),
                command=cols["ratio_command"],
                limit_min=cols["ratio_limit_min"],
                limit_max=cols["ratio_limit_max"],
            )
        )
        counts = tcu.rx.counts
        summary["deadline_misses"] = tcu.deadline_misses
        summary["loop_overruns"] = tcu.overruns
        summary["invalid_frames"] = counts.rejected
        summary["rx_timeouts"] = counts.timeouts
        for reason in REJECT_REASONS:
            summary[f"invalid_frames_{reason}"] = getattr(counts, reason)
        summary["lost_frames"] = counts.lost_frames
        summary["degraded_share"] = float(np.mean(cols["tcu_state"] == 2))
        for reason, n in tcu.plausibility_counts.items():
            summary[f"implausible_{reason}"] = n
        summary["id_conflict_first_s"] = tcu.rx.own_id_first_s
        summary["id_conflict_reported_s"] = tcu.id_conflict_reported_s
    plant_counts = result.plant_node.rx.counts
    summary["plant_invalid_frames"] = plant_counts.rejected
    for reason in REJECT_REASONS:
        summary[f"plant_invalid_frames_{reason}"] = getattr(plant_counts, reason)
    engine = cols["engine_speed_rpm"]
    governor = params.engine.governor_speed_rpm
    summary["engine_speed_max_rpm"] = float(np.max(engine)) if engine.size else 0.0
    summary["engine_max_speed_rpm"] = governor
    summary["engine_overspeed_s"] = float(np.sum(engine > governor) * summary["sample_dt_s"])
    # how far the ratio schedule was from the least fuel on this drive (CVT)
    summary.update(static_optimum(cols, params, plant.transmission, summary["fuel_g"],
                                  summary.get("wheel_energy_pos_kWh")))
    return summary


def cannot_follow_intervals(
    cols: Mapping[str, np.ndarray], cycle: Any, full_pedal_pct: float
) -> list[tuple[float, float, float]]:
    """Where the vehicle could not follow the cycle: (start_s, end_s, max shortfall km/h).

    The same rule as ``cannot_follow_s``: the driver was at full pedal within
    the last ``RECOVERY_S`` (see :func:`plant_emulator.run.cannot_follow_mask`).
    """
    t = cols["time_s"]
    full = cols["pedal_pct"] >= full_pedal_pct
    counts = np.concatenate(([0], np.cumsum(full)))
    lo = np.searchsorted(t, t - RECOVERY_S, side="left")
    blocked = (counts[np.arange(1, t.size + 1)] - counts[lo]) > 0
    shortfall = np.interp(t, cycle.time_s, cycle.speed_kmh) - cols["vehicle_speed_kmh"]
    edges = np.diff(np.concatenate(([0], blocked.astype(np.int8), [0])))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    return [(float(t[a]), float(t[b - 1]), float(np.max(shortfall[a:b])))
            for a, b in zip(starts, ends, strict=True)]


def write_cannot_follow_csv(path: Path, intervals: list[tuple[float, float, float]]) -> None:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["start_s", "end_s", "max_shortfall_kmh"])
        for start, end, short in intervals:
            writer.writerow([f"{start:.2f}", f"{end:.2f}", f"{short:.2f}"])


#: launch figures: 0 to this speed, the pedal stepped at LAUNCH_STEP_S
LAUNCH_TARGET_KMH = 30.0
#: ... and the shorter launch, 0 to this speed (a bus pulling away at a junction)
LAUNCH_SHORT_KMH = 20.0
#: ... from a braked stop, as a bus leaves one: standing with LAUNCH_BRAKE_PCT brake (the
#: cycle follower's hold) until the step, then the brake released and the pedal pressed
#: at once; standing that long, the TCU has released the clutch where it would (neutral
#: at stop, 1 s), and the launch pays its fill
LAUNCH_STEP_S = 4.0
LAUNCH_BRAKE_PCT = 30.0


#: tip-in: the driver holds TIPIN_SPEED_KMH (the cycle follower, reached from standstill
#: by TIPIN_RAMP_S) until TIPIN_STEP_S, then steps the pedal to TIPIN_TO_PCT and holds
#: it: from the same speed in every mode, whatever part pedal each needed to hold it, to
#: a much larger one; what the engine's reserve at the line's speed and the demand map
#: give (the sporty line's purpose), where a launch from standstill shows little of it
TIPIN_SPEED_KMH = 20.0
TIPIN_RAMP_S = 12.0
TIPIN_STEP_S = 30.0
TIPIN_TO_PCT = 60.0
TIPIN_DURATION_S = 45.0
#: the speed gain timed after the step
TIPIN_GAIN_KMH = 5.0
#: the tip-in time as the plots' axes say it
TIPIN_LABEL = (f"tip-in at {TIPIN_SPEED_KMH:g} km/h to {TIPIN_TO_PCT:g} % pedal: "
               f"+{TIPIN_GAIN_KMH:g} km/h [s]")
TIPIN_KEYS = ("tipin_speed_kmh", "tipin_engine_speed_rpm", "tipin_pedal_pct",
              "tipin_time_5_kmh_s", "tipin_wheel_power_1s_kW")


def tipin_driver(params: Any) -> Any:
    """The tip-in run's driver: a cycle follower holding TIPIN_SPEED_KMH that hands
    over to TIPIN_TO_PCT pedal at TIPIN_STEP_S (:class:`plant_emulator.drivers.CycleFollower`
    ``takeover_s``)."""
    return CycleFollower(np.array([0.0, TIPIN_RAMP_S, TIPIN_DURATION_S]),
                         np.array([0.0, TIPIN_SPEED_KMH, TIPIN_SPEED_KMH]), params,
                         "tip-in", takeover_s=TIPIN_STEP_S, takeover_pedal_pct=TIPIN_TO_PCT)


def tipin_figures(columns: Mapping[str, np.ndarray]) -> dict[str, float]:
    """The tip-in run's figures: ``tipin_speed_kmh``, ``tipin_engine_speed_rpm`` and
    ``tipin_pedal_pct`` (the pedal that held the speed) at the step,
    ``tipin_time_5_kmh_s`` the time from the step to TIPIN_GAIN_KMH more (NaN: not
    reached), ``tipin_wheel_power_1s_kW`` the mean wheel power over the first second
    after it."""
    t, v = columns["time_s"], columns["vehicle_speed_kmh"]
    i = int(np.searchsorted(t, TIPIN_STEP_S))
    if i >= t.size or i == 0:
        return dict.fromkeys(TIPIN_KEYS, float("nan"))
    before = i - 1  # the last sample before the step
    gained = np.nonzero((t >= TIPIN_STEP_S) & (v >= v[before] + TIPIN_GAIN_KMH))[0]
    j = int(np.searchsorted(t, TIPIN_STEP_S + 1.0))
    power = columns["wheel_force_n"][i:j] * v[i:j] / 3.6
    return {"tipin_speed_kmh": float(v[before]),
            "tipin_engine_speed_rpm": float(columns["engine_speed_rpm"][before]),
            "tipin_pedal_pct": float(columns["pedal_pct"][before]),
            "tipin_time_5_kmh_s": float(t[gained[0]] - TIPIN_STEP_S) if gained.size
            else float("nan"),
            "tipin_wheel_power_1s_kW": float(np.mean(power)) / 1000.0 if power.size
            else float("nan")}


def launch_key(pedal_pct: float, target_kmh: float = LAUNCH_TARGET_KMH) -> str:
    """The results column of a launch at ``pedal_pct`` to ``target_kmh``:
    ``time_0_30_kmh_s_pedal_50``, ``time_0_20_kmh_s_pedal_50``."""
    return f"time_0_{target_kmh:g}_kmh_s_pedal_{pedal_pct:g}"


def time_to_speed_s(columns: Mapping[str, np.ndarray], target_kmh: float = LAUNCH_TARGET_KMH,
                    start_s: float = LAUNCH_STEP_S) -> float:
    """Seconds from ``start_s`` until the vehicle first reaches ``target_kmh`` (NaN: never)."""
    t, v = columns["time_s"], columns["vehicle_speed_kmh"]
    reached = np.nonzero((v >= target_kmh) & (t >= start_s))[0]
    return float(t[reached[0]] - start_s) if reached.size else float("nan")


def tradeoff_figures(summary: dict[str, Any], columns: Mapping[str, np.ndarray], params: Any,
                     launches: Mapping[float, Mapping[str, np.ndarray]]) -> dict[str, float]:
    """The fuel / performance figures of one run that ``summary`` has not got.

    * ``fuel_g_per_wheel_kWh``: fuel burnt per kWh of positive work at the
      wheels (``fuel_g / wheel_energy_pos_kWh``): how dearly the powertrain
      bought the traction the drive asked for, comparable across drives;
    * ``accel_reserve_mean_mps2``: over samples above 5 km/h with the pedal
      pressed, the extra acceleration the engine could give at its current
      speed and the current ratio, ``(T_full(n) - T_e) * ratio * i_final / r / m``,
      and ``reserve_power_mean_kW`` the same reserve as power, ``(T_full(n) - T_e)
      w_e`` (at the wheel less the driveline's losses);
    * ``engine_energy_pos_kWh``: the engine's positive brake work (integral of
      max(T_e w_e, 0) over the 10 ms samples) and ``engine_g_per_kWh`` the fuel
      per kWh of it (the engine-level BSFC over the drive);
    * ``traction_fuel_g_per_wheel_kWh``: only the fuel burnt while the wheels are
      driven (F_x v > 0) per kWh of wheel work: without the idle and creep fuel
      at stops, which does not scale with the wheel work and so favours the
      drive that does more of it;
    * ``actual_ratio_at_min_share`` / ``actual_ratio_at_max_share`` (CVT): share
      of the driving samples (above 5 km/h, pedal above 1 %) with the actual
      ratio within 0.005 of the CVT's bottom / top ratio, TCU or not;
    * where the fuel went, by phase of the drive (:data:`PHASES`: standing,
      coasting with the pedal released, part pedal, full pedal):
      ``phase_<name>_s``, ``phase_<name>_fuel_g``, ``phase_<name>_engine_kWh``
      (positive brake work) and ``phase_<name>_engine_g_per_kWh``;
      ``part_pedal_engine_load_median`` the median engine torque over its
      full-load torque at part pedal while the engine drives (where the target
      lines differ most);
    * the least fuel a ratio schedule could have burnt on the same drive
      (:func:`static_optimum`, :data:`OPTIMUM_KEYS`), unless ``summary`` has it
      already (:func:`sil_summary` does);
    * per launch run (pedal % -> its columns, from standstill with the pedal
      stepped at 1 s): the time from then to 30 km/h and to 20 km/h (:func:`launch_key`).
    """

    out: dict[str, float] = {}
    wheel_kwh = summary.get("wheel_energy_pos_kWh") or 0.0
    out["fuel_g_per_wheel_kWh"] = summary["fuel_g"] / wheel_kwh if wheel_kwh > 0 else float("nan")
    t = columns["time_s"]
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    nan = float("nan")
    out["engine_energy_pos_kWh"] = out["engine_g_per_kWh"] = nan
    out["traction_fuel_g_per_wheel_kWh"] = nan
    if "engine_torque_nm" in columns and "engine_speed_rpm" in columns:
        engine_w = columns["engine_torque_nm"] * columns["engine_speed_rpm"] * (np.pi / 30.0)
        engine_kwh = float(np.sum(np.maximum(engine_w, 0.0)) * dt / 3.6e6)
        out["engine_energy_pos_kWh"] = engine_kwh
        out["engine_g_per_kWh"] = summary["fuel_g"] / engine_kwh if engine_kwh > 0 else nan
    if "wheel_force_n" in columns and "fuel_rate_gps" in columns and wheel_kwh > 0:
        traction = columns["wheel_force_n"] * columns["vehicle_speed_kmh"] / 3.6 > 0.0
        out["traction_fuel_g_per_wheel_kWh"] = float(
            np.sum(columns["fuel_rate_gps"][traction]) * dt) / wheel_kwh
    mask = (columns["vehicle_speed_kmh"] > 5.0) & (columns["pedal_pct"] > 1.0)
    n = int(np.count_nonzero(mask))
    if summary.get("transmission", "cvt") == "cvt" and n:
        ratio = columns["ratio"][mask]
        out["actual_ratio_at_min_share"] = float(
            np.count_nonzero(ratio <= params.cvt.ratio_min + 0.005) / n)
        out["actual_ratio_at_max_share"] = float(
            np.count_nonzero(ratio >= params.cvt.ratio_max - 0.005) / n)
    else:
        out["actual_ratio_at_min_share"] = out["actual_ratio_at_max_share"] = float("nan")
    if mask.any():
        full = full_load_at(params, columns["engine_speed_rpm"][mask])
        body = params.vehicle
        reserve = ((full - columns["engine_torque_nm"][mask]) * columns["ratio"][mask]
                   * body.final_drive_ratio / body.tyre_radius_m / body.mass_kg)
        out["accel_reserve_mean_mps2"] = float(np.mean(reserve))
        # the same reserve as power: what the engine could add at once at its speed
        spare_w = ((full - columns["engine_torque_nm"][mask])
                   * columns["engine_speed_rpm"][mask] * (np.pi / 30.0))
        out["reserve_power_mean_kW"] = float(np.mean(spare_w)) / 1000.0
    else:
        out["accel_reserve_mean_mps2"] = out["reserve_power_mean_kW"] = float("nan")
    out.update(phase_budget(columns, params))
    if "optimum_fuel_g" not in summary:  # sil_summary has it
        out.update(static_optimum(columns, params, summary.get("transmission", "cvt"),
                                  summary["fuel_g"], wheel_kwh))
    for pedal, launch in launches.items():
        out[launch_key(pedal)] = time_to_speed_s(launch)
        out[launch_key(pedal, LAUNCH_SHORT_KMH)] = time_to_speed_s(launch, LAUNCH_SHORT_KMH)
    return out


def full_load_at(params: Any, speeds_rpm: np.ndarray) -> np.ndarray:
    """The engine's full-load torque at ``speeds_rpm`` (non-empty): on a 5 rpm grid over
    the speeds seen, then interpolated."""
    engine = Engine(params.engine)
    grid = np.arange(np.floor(speeds_rpm.min() / 5.0) * 5.0, speeds_rpm.max() + 10.0, 5.0)
    return np.interp(speeds_rpm, grid, [engine.full_load_torque_nm(float(n)) for n in grid])


#: engine-speed grid (rpm) and torque grid (Nm) of :func:`static_optimum`'s fuel table
OPTIMUM_SPEED_STEP_RPM = 10.0
OPTIMUM_TORQUE_STEP_NM = 1.0
#: engine within this of the turbine: the converter is locked (no slip to pay)
LOCKED_SLIP_RPM = 15.0
#: the figures of :func:`static_optimum`
OPTIMUM_KEYS = ("optimum_fuel_g", "optimum_fuel_g_per_wheel_kWh", "optimum_excess_pct",
                "optimum_speed_choice_pct", "optimum_covered_share")


@functools.lru_cache(maxsize=8)
def _fuel_table(engine_params: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(speeds rpm, fuel g/s over them and torques 0, 1, 2 .. Nm, full-load torque at
    each speed) of the plant's steady maps, idle .. governor (where it gives any
    torque); above full load a fuel row goes on as the straight line through its
    last two points (so a torque just below full load interpolates between real
    values; :func:`static_optimum` masks the rest)."""
    engine = Engine(engine_params)
    speeds = np.arange(engine_params.idle_speed_rpm, engine_params.governor_speed_rpm + 1e-9,
                       OPTIMUM_SPEED_STEP_RPM)
    full = np.array([engine.full_load_torque_nm(float(n)) for n in speeds])
    torques = np.arange(0.0, float(full.max()) + 2.0 * OPTIMUM_TORQUE_STEP_NM,
                        OPTIMUM_TORQUE_STEP_NM)
    table = engine.fuel_rate_grid(speeds, torques)  # fuel_rate_gps at each, compiled
    # at the governor's high idle the engine gives nothing: no row there
    keep = np.isfinite(table).any(axis=1)
    speeds, full, table = speeds[keep], full[keep], table[keep]
    for row in table:
        good = np.nonzero(np.isfinite(row))[0]
        last = good[-1]
        slope = row[last] - row[last - 1] if last > 0 else 0.0
        row[last + 1:] = row[last] + slope * np.arange(1, row.size - last)
    return speeds, table, full


def static_optimum(columns: Mapping[str, np.ndarray], params: Any, transmission: str = "cvt",
                   fuel_g: float | None = None,
                   wheel_energy_kwh: float | None = None) -> dict[str, float]:
    """The least fuel a ratio schedule could have burnt for the same drive.

    For every sample in which the CVT drives the wheels through the locked
    converter (engine within ``LOCKED_SLIP_RPM`` of the turbine, transmission
    output power ``P > 0``), the least steady fuel rate (the plant's maps,
    :meth:`plant_emulator.engine.Engine.fuel_rate_gps`) over the engine speeds
    ``n`` the ratio range reaches at that output speed (``ratio_min ..
    ratio_max`` times it, within idle .. governor) at which the engine can give
    ``T = P / (eta_cvt omega(n)) + T_pump`` within its full-load curve; every
    other sample (standing, launching through the converter, coasting, braking)
    and every sample no speed can serve keeps the fuel it burnt.  In those
    samples the engine's and the CVT input's inertia are nil: a speed change
    costs nothing (the torque the run's engine paid to spin up is not charged)
    and gives nothing back (a sample whose engine slowed and fed the wheels from
    its inertia is charged the whole power); no ratio rate either.  A ratio
    schedule that knew each sample's power ahead, with a massless engine: an
    optimistic reference (while driving, a real engine mostly spins up; it
    mostly slows after a lift-off, outside those samples), not a strict bound.

    * ``optimum_fuel_g``: the run's fuel (``fuel_g``, the plant's total; default
      the samples' sum) less what those samples would have saved at their least;
    * ``optimum_fuel_g_per_wheel_kWh``: the same per positive wheel energy (the
      run's own wheel work, ``wheel_energy_kwh``, default from the samples: the
      same drive);
    * ``optimum_excess_pct``: how much more the run burnt, ``100 x (fuel /
      optimum - 1)``; of it
    * ``optimum_speed_choice_pct``: the part the run's choice of engine speed
      accounts for: the steady fuel at the run's own speed less that at the
      best one, summed over those samples, over the optimum (the rest is
      mostly what the run's speed changes cost: the inertia torque its engine
      paid while driving, and the ratio's lag);
    * ``optimum_covered_share``: the share of the run's fuel in the samples it
      replaced.

    NaN for the AT (its ratios are its gears) and without the columns needed.
    """

    nan = float("nan")
    out = dict.fromkeys(OPTIMUM_KEYS, nan)
    needed = ("time_s", "fuel_rate_gps", "engine_speed_rpm", "turbine_speed_rpm",
              "output_speed_rpm", "trans_output_torque_nm", "wheel_force_n", "vehicle_speed_kmh")
    if transmission != "cvt" or any(k not in columns for k in needed) \
            or columns["time_s"].size < 2:
        return out
    t = columns["time_s"]
    dt = float(t[1] - t[0])
    cvt = params.cvt
    speeds, table, full = _fuel_table(params.engine)
    fuel = columns["fuel_rate_gps"].astype(float)
    n_out = columns["output_speed_rpm"].astype(float)
    n_e = columns["engine_speed_rpm"].astype(float)
    power_w = columns["trans_output_torque_nm"] * n_out * (np.pi / 30.0)
    locked = np.abs(n_e - columns["turbine_speed_rpm"]) < LOCKED_SLIP_RPM
    candidates = np.nonzero(locked & (power_w > 0.0) & (n_out > 0.0))[0]
    omega = speeds * (np.pi / 30.0)
    least = np.empty(candidates.size)
    own = np.empty(candidates.size)
    least_fuel(table, speeds, full, omega, power_w.astype(float), n_out, n_e,
               candidates.astype(np.int64), float(cvt.efficiency),
               float(cvt.oil_pump_torque_nm), float(cvt.ratio_min), float(cvt.ratio_max),
               OPTIMUM_TORQUE_STEP_NM, OPTIMUM_SPEED_STEP_RPM, least, own)
    served = np.isfinite(least)
    covered = candidates[served]
    best = least[served]
    total = float(np.sum(fuel) * dt) if fuel_g is None else float(fuel_g)
    optimum = total - float(np.sum(fuel[covered] - best) * dt)
    both = np.isfinite(own[served])
    choice = float(np.sum(np.maximum(own[served][both] - least[served][both], 0.0)) * dt)
    if wheel_energy_kwh is None:
        v = columns["vehicle_speed_kmh"] / 3.6
        wheel_kwh = float(np.sum(np.maximum(columns["wheel_force_n"] * v, 0.0)) * dt / 3.6e6)
    else:
        wheel_kwh = float(wheel_energy_kwh)
    out["optimum_fuel_g"] = optimum
    out["optimum_fuel_g_per_wheel_kWh"] = optimum / wheel_kwh if wheel_kwh > 0 else nan
    out["optimum_excess_pct"] = 100.0 * (total / optimum - 1.0) if optimum > 0 else nan
    out["optimum_speed_choice_pct"] = 100.0 * choice / optimum if optimum > 0 else nan
    out["optimum_covered_share"] = float(np.sum(fuel[covered]) * dt) / total if total > 0 else nan
    return out


#: the phases of :func:`phase_budget`; a sample is in the first that matches
PHASES = ("standing", "coasting", "part_pedal", "full_pedal")


def phase_budget(columns: Mapping[str, np.ndarray], params: Any) -> dict[str, float]:
    """Time, fuel and positive engine work by phase of the drive (see
    :func:`tradeoff_figures`): standing (below 1 km/h, pedal released), coasting
    (pedal released, moving), full pedal (at the driver model's full pedal) and
    part pedal (the rest)."""

    nan = float("nan")
    needed = ("time_s", "pedal_pct", "vehicle_speed_kmh", "fuel_rate_gps", "engine_torque_nm",
              "engine_speed_rpm")
    out: dict[str, float] = {}
    if any(k not in columns for k in needed) or columns["time_s"].size < 2:
        for name in PHASES:
            for suffix in ("s", "fuel_g", "engine_kWh", "engine_g_per_kWh"):
                out[f"phase_{name}_{suffix}"] = nan
        out["part_pedal_engine_load_median"] = nan
        return out
    t = columns["time_s"]
    dt = float(t[1] - t[0])
    pedal, speed = columns["pedal_pct"], columns["vehicle_speed_kmh"]
    released = pedal <= 1.0
    full = pedal >= params.driver.full_pedal_pct
    masks = {"standing": released & (speed < 1.0), "coasting": released & (speed >= 1.0),
             "full_pedal": full & ~released, "part_pedal": ~released & ~full}
    torque, n = columns["engine_torque_nm"], columns["engine_speed_rpm"]
    engine_w = np.maximum(torque * n * (np.pi / 30.0), 0.0)
    for name in PHASES:
        m = masks[name]
        fuel = float(np.sum(columns["fuel_rate_gps"][m]) * dt)
        kwh = float(np.sum(engine_w[m]) * dt / 3.6e6)
        out[f"phase_{name}_s"] = float(np.count_nonzero(m) * dt)
        out[f"phase_{name}_fuel_g"] = fuel
        out[f"phase_{name}_engine_kWh"] = kwh
        out[f"phase_{name}_engine_g_per_kWh"] = fuel / kwh if kwh > 0 else nan
    driving = masks["part_pedal"] & (torque > 0.0)
    if driving.any():
        full_load = full_load_at(params, n[driving])
        out["part_pedal_engine_load_median"] = float(np.median(torque[driving] / full_load))
    else:
        out["part_pedal_engine_load_median"] = nan
    return out
