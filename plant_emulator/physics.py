"""The plant's physics, written once: engine, torque converter, CVT / 3-speed AT,
vehicle dynamics, fuel.

Everything here is in the subset of Python numba compiles (numbers, numpy
arrays and tuples, no objects); :func:`cvtbase.jit.jit` compiles it where numba
is installed and leaves it plain Python where it is not (or with
``NUMBA_DISABLE_JIT=1``): one source, run both ways; the tests compare them.
The Python-facing classes (:class:`plant_emulator.plant.Plant`,
:class:`plant_emulator.engine.Engine`,
:class:`plant_emulator.torque_converter.TorqueConverter`) only pack their
parameters with :func:`pack_plant` / :func:`pack_engine` /
:func:`pack_converter` (the one place where parameters become arrays) and
call these functions.

State: a flat float64 vector, inputs included (held over one :func:`advance`
call), parameters and the resampled tables a second one; both laid out by
:mod:`plant_emulator.layout` (``s[S.speed_mps]``, ``k[P.tyre_radius_m]``), the one
declaration of every cell.  Within a call the step works on small records
(named tuples, values in registers once compiled): what the call holds
(:class:`Held`), the parameters it uses (:class:`Constants` and its parts), the
state carried from step to step (:class:`Carried`: speeds, ratio, the AT's
:class:`Shift`, the :class:`Lockup`, the :class:`Totals`) and the last step's
:class:`Outputs`; :func:`load_state` and :func:`store_state` move the state
between the vector and the record once per call.  The step's largest parts without
an array argument (:func:`gearbox`, :func:`at_schedule`, :func:`drive_torques`) are
inlined into :func:`advance` when compiled (``@jit(inline=True)``): as calls, once
per step, they would pass every record by value; a part that reads the tables is
not (an inlined array argument costs a reference count per step).
"""

from __future__ import annotations

import math
from collections import namedtuple
from collections.abc import Sequence

import numpy as np

from cvtbase.jit import jit
from plant_emulator.layout import (
    EP,
    N_ENGINE_PARAMS,
    N_PARAMS,
    SH,
    TC,
    E,
    P,
    S,
)
from plant_emulator.params import EngineParams, TorqueConverterParams, VehicleParams

RPM_PER_RAD_S = 30.0 / math.pi
KMH_PER_MPS = 3.6
SHIFT_NONE, SHIFT_UP_TORQUE, SHIFT_INERTIA, SHIFT_DOWN_TORQUE = 0, 1, 2, 3
SHIFT_TIMEOUT_FACTOR = 3.0
MIN_ENGINE_SPEED_RAD_S = 300.0 / RPM_PER_RAD_S  # the idle governor keeps it far above
MIN_MAP_SPEED_RPM = 100.0
ENGINE_GRID_STEP_RPM = 10.0
SR_GRID_STEP = 0.0025
RAD_S_PER_RPM = math.pi / 30.0

# -- the records a call works on ---------------------------------------------------------
#: the AT's ratios and efficiencies (1st..3rd gear) and shift timing
AtConstants = namedtuple("AtConstants", (
    "ratios", "efficiencies", "min_time_in_gear_s", "torque_phase_s", "inertia_phase_s"))
#: the CVT: the AT's ratios its own map follows, its range, actuator and efficiency
CvtConstants = namedtuple("CvtConstants", (
    "map_ratio_1", "map_ratio_2", "map_ratio_3", "ratio_min", "ratio_max",
    "inv_time_constant", "max_rate", "efficiency"))
#: final drive, inertias (kg m^2), tyre radius, lock-up clutch, oil pump
Drivetrain = namedtuple("Drivetrain", (
    "final_drive_ratio", "final_drive_efficiency", "engine_inertia", "input_inertia",
    "output_inertia", "tyre_radius", "rotating_output_inertia", "lockup_rate",
    "lockup_capacity_max", "lockup_min_gear", "pump_loss"))
#: the converter's tables in the parameter vector
Converter = namedtuple("Converter", ("offset", "points", "inv_step", "overrun_scale"))
#: every parameter a step uses; ``engine``: where the engine's block starts
Constants = namedtuple("Constants", (
    "is_cvt", "engine", "converter", "aero", "clutch_fill_s", "at", "cvt", "drivetrain"))
#: the inputs held over a call and what depends on them only (pedal ratio and its power,
#: the AT's shift speeds and the lock-up speeds at the pedal); a torque request below 0:
#: none (the throttle map)
Held = namedtuple("Held", (
    "dt_s", "friction_force_n", "pedal_ratio", "pedal_ratio_gamma", "up12_kmh", "up23_kmh",
    "down21_kmh", "down32_kmh", "lockup_on_kmh", "lockup_off_kmh", "has_ratio_command",
    "ratio_command", "neutral", "neutral_request", "grade_force_n", "torque_request_nm"))
#: the AT's shift: gear, phase (``SHIFT_*``), target gear, time in the phase, the input's
#: slip rate in the inertia phase, time since the last shift
Shift = namedtuple("Shift", ("gear", "phase", "to", "phase_s", "slip_rate", "time_in_gear_s"))
#: the converter's lock-up clutch: commanded, its ramping capacity (Nm), locked
Lockup = namedtuple("Lockup", ("commanded", "capacity_nm", "locked"))
#: time and the run's totals
Totals = namedtuple("Totals", ("time_s", "distance_m", "fuel_g", "wheel_energy_j"))
#: the state one step hands the next: vehicle, engine and input speeds, the kinematic
#: ratio, the shift, the lock-up, the forward clutch's time left released, the totals
Carried = namedtuple("Carried", (
    "v", "w_e", "w_in", "r", "shift", "lockup", "clutch_open_s", "totals"))
#: the speeds at the start of a step (the input's after the AT's schedule)
Speeds = namedtuple("Speeds", ("v", "w_w", "w_out", "w_e", "w_in"))
#: the step's ratios: kinematic (input over output speed), torque (the torque phases
#: blend it), after the step, its rate, the efficiency; ``free_input``: the AT's inertia
#: phase (the input shaft its own state)
Ratios = namedtuple("Ratios", ("kinematic", "torque", "next", "rate", "efficiency",
                               "free_input"))
#: the step's torques: the engine's net of the oil pump, at the wheel from the
#: transmission, the CVT's ratio-change inertia torque at the wheel, the inertia at the
#: wheel, the engine's and the free input's accelerations, the source torque at the
#: input (coupled) and the transmission output torque (inertia phase)
Torques = namedtuple("Torques", (
    "engine_net", "drive_wheel", "ratio_term", "inertia", "alpha_e", "alpha_in", "source",
    "trans_output"))
#: the wheel over the step: net torque, the speed-dependent road forces, the wheel's
#: acceleration, the new vehicle and transmission output speeds
WheelStep = namedtuple("WheelStep", ("net_torque", "fixed_force", "alpha_w", "v_new",
                                     "w_out_new"))
#: the last step's outputs
Outputs = namedtuple("Outputs", (
    "v", "w_e", "w_in", "w_out", "ratio", "engine_torque", "trans_torque", "fuel_rate",
    "wheel_force", "accel"))


# -- packing: the one place where parameters become arrays ------------------------
def pack_engine(e: EngineParams) -> np.ndarray:
    """The engine's parameters (:data:`~plant_emulator.layout.EP`), then its tables
    (rows :data:`~plant_emulator.layout.E`, one grid)."""
    speeds = e.map_speed_rpm
    n_grid = int(math.ceil(speeds[-1] / ENGINE_GRID_STEP_RPM)) + 2
    pe = np.zeros(N_ENGINE_PARAMS)
    k = e.throttle_transition_exponent
    pe[EP.idle_rpm] = e.idle_speed_rpm
    pe[EP.governor_rpm] = e.governor_speed_rpm
    pe[EP.droop_start_rpm] = e.governor_droop_start_rpm
    pe[EP.throttle_k] = k
    pe[EP.throttle_inv_k] = 1.0 / k
    pe[EP.throttle_gamma] = e.throttle_progression_exponent
    pe[EP.throttle_x_scale] = e.throttle_flow_margin * e.governor_speed_rpm
    pe[EP.inv_idle_band] = 1.0 / e.idle_governor_band_rpm
    pe[EP.inv_droop] = 1.0 / (e.governor_speed_rpm - e.governor_droop_start_rpm)
    pe[EP.inv_grid_step] = 1.0 / ENGINE_GRID_STEP_RPM
    pe[EP.grid_start_rpm] = 0.0
    pe[EP.grid_points] = n_grid
    grid = [k_ * ENGINE_GRID_STEP_RPM for k_ in range(n_grid)]
    drag = [-(f + p) for f, p in zip(e.friction_torque_nm, e.closed_throttle_pumping_torque_nm,
                                     strict=True)]
    joule_per_g = e.fuel_lower_heating_value_mj_per_kg * 1000.0
    fuel = [1.0 / (eta * joule_per_g) for eta in e.indicated_efficiency]
    full = [smooth_min(pe[EP.throttle_x_scale] / max(n, MIN_MAP_SPEED_RPM), k,
                       pe[EP.throttle_inv_k]) for n in grid]
    tables = {"full_load_torque": uniform_table(grid, speeds, e.full_load_torque_nm),
              "drag_torque": uniform_table(grid, speeds, drag),
              "friction_torque": uniform_table(grid, speeds, e.friction_torque_nm),
              "fuel_per_joule": uniform_table(grid, speeds, fuel),
              "throttle_flow_at_full_pedal": np.array(full)}
    rows = []
    for name in E._fields:
        values = tables[name]
        rows += [values, np.append(np.diff(values), 0.0)]
    return np.concatenate([pe] + rows)


def pack_converter(tc: TorqueConverterParams) -> tuple[np.ndarray, int, float, float]:
    """The converter's tables (rows :data:`~plant_emulator.layout.TC` on a uniform
    speed-ratio grid, the capacity in Nm/(rad/s)^2 with its zero at SR = 1,
    concatenated), the row length, the grid's inverse step and the overrun scale."""
    capacity = [1.0 / (k * RAD_S_PER_RPM) ** 2 for k in tc.k_factor_rpm_per_sqrt_nm] + [0.0]
    xs = list(tc.speed_ratio) + [1.0]
    n = int(round(1.0 / SR_GRID_STEP)) + 1
    grid = [k * SR_GRID_STEP for k in range(n)]
    cap = uniform_table(grid, xs, capacity)
    tr = uniform_table(grid, xs, list(tc.torque_ratio) + [tc.torque_ratio[-1]])
    tables = {"capacity": cap, "torque_ratio": tr}
    rows = []
    for name in TC._fields:
        rows += [tables[name], np.append(np.diff(tables[name]), 0.0)]
    return np.concatenate(rows), n, 1.0 / SR_GRID_STEP, tc.overrun_capacity_scale


def _pack_scalars(params: VehicleParams, is_cvt: bool) -> dict[str, float]:
    """The parameter vector's scalars by name (:data:`~plant_emulator.layout.P`), the
    tables' offsets and lengths aside."""
    body, at, cvt, tc = params.vehicle, params.at, params.cvt, params.torque_converter
    r_w = body.tyre_radius_m
    n_f = body.final_drive_ratio
    j_out = body.mass_kg * r_w**2 + body.wheel_inertia_kgm2 \
        + body.differential_inertia_kgm2 * n_f**2
    return {
        "is_cvt": 1.0 if is_cvt else 0.0, "tyre_radius_m": r_w, "final_drive_ratio": n_f,
        "final_drive_efficiency": body.final_drive_efficiency, "output_inertia_kgm2": j_out,
        "rotating_output_inertia_kgm2": j_out - body.mass_kg * r_w**2,
        "aero_n_per_mps2": 0.5 * body.air_density_kg_per_m3 * body.drag_coefficient
        * body.frontal_area_m2,
        "brake_n_per_pct": body.max_brake_force_n * 0.01,
        "engine_inertia_kgm2": params.engine.inertia_kgm2,
        "input_inertia_kgm2": cvt.input_inertia_kgm2 if is_cvt else at.input_inertia_kgm2,
        "oil_pump_torque_nm": cvt.oil_pump_torque_nm if is_cvt else at.oil_pump_torque_nm,
        "lockup_capacity_nm": tc.lockup_capacity_nm,
        "lockup_rate_nm_per_s": tc.lockup_capacity_nm / tc.lockup_engage_time_s,
        "cvt_ratio_min": cvt.ratio_min, "cvt_ratio_max": cvt.ratio_max,
        "cvt_inv_time_constant": 1.0 / cvt.time_constant_s,
        "cvt_max_ratio_rate": cvt.max_ratio_rate_per_s, "cvt_efficiency": cvt.efficiency,
        **{f"gear_ratio_{g}": r for g, r in enumerate(at.gear_ratios, 1)},
        **{f"gear_efficiency_{g}": eta for g, eta in enumerate(at.gear_efficiency, 1)},
        "min_time_in_gear_s": at.min_time_in_gear_s, "torque_phase_s": at.torque_phase_s,
        "inertia_phase_s": at.inertia_phase_s, "lockup_min_gear": at.lockup_min_gear,
        "cvt_lockup_on_kmh": cvt.lockup_on_kmh, "cvt_lockup_off_kmh": cvt.lockup_off_kmh,
        "forward_clutch_fill_s": cvt.forward_clutch_fill_s,
    }


def pack_plant(params: VehicleParams, is_cvt: bool) -> np.ndarray:
    """A plant's (derived) parameters and tables in one float64 vector: the scalars
    (:data:`~plant_emulator.layout.P`), then the engine's block (:func:`pack_engine`),
    the converter's and the shift tables, row after row (their offsets and row
    lengths among the scalars)."""
    at = params.at
    engine = pack_engine(params.engine)
    converter, n_converter, inv_step, overrun = pack_converter(params.torque_converter)
    shift_rows = {"pedal": at.shift_pedal_pct, "up12": at.upshift_12_kmh,
                  "up23": at.upshift_23_kmh, "down21": at.downshift_21_kmh,
                  "down32": at.downshift_32_kmh, "lockup_on": at.lockup_on_kmh,
                  "lockup_off": at.lockup_off_kmh}
    shift = np.array([shift_rows[name] for name in SH._fields], dtype=float)
    scalars = _pack_scalars(params, is_cvt)
    scalars.update(converter_points=n_converter, converter_inv_step=inv_step,
                   converter_overrun_scale=overrun, shift_points=shift.shape[1],
                   engine_offset=N_PARAMS, converter_offset=N_PARAMS + len(engine),
                   shift_offset=N_PARAMS + len(engine) + len(converter))
    if set(scalars) != set(P._fields):
        raise AssertionError(f"pack_plant: {sorted(set(P._fields) ^ set(scalars))}")
    p = np.zeros(N_PARAMS)
    for name, value in scalars.items():
        p[getattr(P, name)] = value
    return np.concatenate((p, engine, converter, shift.ravel()))


# -- tables -----------------------------------------------------------------------
@jit
def interp(x: float, k: np.ndarray, xs: int, ys: int, n: int) -> float:
    """Linear interpolation in ``k[xs:xs + n]`` (ascending) -> ``k[ys:ys + n]``
    (bisect_right), held constant outside."""
    if x <= k[xs]:
        return k[ys]
    if x >= k[xs + n - 1]:
        return k[ys + n - 1]
    lo = 0
    hi = n
    while lo < hi:  # bisect_right
        mid = (lo + hi) // 2
        if x < k[xs + mid]:
            hi = mid
        else:
            lo = mid + 1
    i = lo - 1
    f = (x - k[xs + i]) / (k[xs + i + 1] - k[xs + i])
    return k[ys + i] + f * (k[ys + i + 1] - k[ys + i])


@jit
def uniform(q: float, x0: float, inv_step: float, k: np.ndarray, at: int, n: int) -> float:
    """A table on a uniform grid from ``x0``: ``n`` values at ``k[at]``, the slopes
    of the cells right after them; linear in between, clamped outside."""
    x = (q - x0) * inv_step
    if x <= 0.0:
        return k[at]
    i = int(x)
    if i >= n - 1:
        return k[at + n - 1]
    return k[at + i] + (x - i) * k[at + n + i]


def uniform_table(grid: list[float], xs: Sequence[float], ys: Sequence[float]) -> np.ndarray:
    """``(xs, ys)`` resampled at the ``grid`` points (:func:`interp`): exact when
    the grid contains the knots."""
    table = np.concatenate((np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)))
    return np.array([interp(x, table, 0, len(xs), len(xs)) for x in grid])


# -- engine -----------------------------------------------------------------------
@jit
def smooth_min(x: float, k: float, inv_k: float) -> float:
    """``x / (1 + x^k)^(1/k)``: the throttle's choked-flow transition."""
    return x / (1.0 + x ** k) ** inv_k


@jit
def engine_table(row: int, speed_rpm: float, k: np.ndarray, e: int) -> float:
    """Engine table ``row`` (:data:`plant_emulator.layout.E`) at this speed; ``k[e:]``:
    the engine's block."""
    n = int(k[e + EP.grid_points])
    return uniform(speed_rpm, k[e + EP.grid_start_rpm], k[e + EP.inv_grid_step], k,
                   e + N_ENGINE_PARAMS + row * n, n)


@jit
def pedal_ratio(pedal_pct: float, k: np.ndarray, e: int) -> tuple[float, float]:
    """(pedal / 100 clamped, its ``gamma`` power): constant while the pedal is held."""
    pr = (0.0 if pedal_pct < 0.0 else (100.0 if pedal_pct > 100.0 else pedal_pct)) * 0.01
    return pr, pr ** k[e + EP.throttle_gamma] if pr > 0.0 else 0.0


@jit
def engine_load(speed_rpm: float, pr: float, pr_gamma: float, k: np.ndarray, e: int) -> float:
    """Air charge 0..1 at this speed and pedal (:func:`pedal_ratio`), governors included."""
    n = speed_rpm if speed_rpm > MIN_MAP_SPEED_RPM else MIN_MAP_SPEED_RPM
    if pr > 0.0:
        load = smooth_min(pr_gamma * k[e + EP.throttle_x_scale] / n, k[e + EP.throttle_k],
                          k[e + EP.throttle_inv_k]) \
            / engine_table(E.throttle_flow_at_full_pedal, n, k, e)
    else:
        load = 0.0
    return governed_load(n, load, k, e)


@jit
def request_load(speed_rpm: float, torque_nm: float, k: np.ndarray, e: int) -> float:
    """Air charge 0..1 that delivers the requested brake torque at this speed (the
    engine controller of a torque request), within the full-load curve, governors
    included; a request of 0 Nm or less closes the throttle (fuel cut)."""
    n = speed_rpm if speed_rpm > MIN_MAP_SPEED_RPM else MIN_MAP_SPEED_RPM
    load = 0.0
    if torque_nm > 0.0:
        drag = engine_table(E.drag_torque, n, k, e)
        load = (torque_nm - drag) / (engine_table(E.full_load_torque, n, k, e) - drag)
        load = 1.0 if load > 1.0 else load
    return governed_load(n, load, k, e)


@jit
def governed_load(n: float, load: float, k: np.ndarray, e: int) -> float:
    """``load`` with the idle governor (at least what holds idle) and the top-speed
    governor's droop (at most what it allows) at speed ``n``."""
    idle = (k[e + EP.idle_rpm] - n) * k[e + EP.inv_idle_band]
    if idle > load:
        load = idle if idle < 1.0 else 1.0
    if n > k[e + EP.droop_start_rpm]:
        cap = (k[e + EP.governor_rpm] - n) * k[e + EP.inv_droop]
        cap = cap if cap > 0.0 else 0.0
        if load > cap:
            load = cap
    return load


@jit
def engine_fuel(speed_rpm: float, load: float, wot: float, k: np.ndarray, e: int) -> float:
    """Fuel flow g/s: indicated power / (indicated efficiency * LHV)."""
    indicated = load * (wot + engine_table(E.friction_torque, speed_rpm, k, e))
    return indicated * speed_rpm / RPM_PER_RAD_S * engine_table(E.fuel_per_joule, speed_rpm, k, e)


@jit
def steady_fuel(speed_rpm: float, torque_nm: float, full_pr: float, full_pr_gamma: float,
                k: np.ndarray, e: int) -> float:
    """Fuel flow g/s at (speed, brake torque) on the steady maps: 0 at or below the
    closed-throttle drag (fuel cut), NaN above the full-load curve (the load at full
    pedal, :func:`pedal_ratio` of 100 % given as ``full_pr``, ``full_pr_gamma``)."""
    drag = engine_table(E.drag_torque, speed_rpm, k, e)
    wot = engine_table(E.full_load_torque, speed_rpm, k, e)
    load = (torque_nm - drag) / (wot - drag)
    if load > engine_load(speed_rpm, full_pr, full_pr_gamma, k, e) + 1e-9:
        return math.nan
    if load <= 0.0:
        return 0.0
    return engine_fuel(speed_rpm, load, wot, k, e)


@jit
def steady_fuel_grid(speeds: np.ndarray, torques: np.ndarray, full_pr: float,
                     full_pr_gamma: float, k: np.ndarray, e: int, out: np.ndarray) -> None:
    """``out[i, j]``: :func:`steady_fuel` at ``speeds[i]``, ``torques[j]``."""
    for i in range(speeds.size):
        for j in range(torques.size):
            out[i, j] = steady_fuel(speeds[i], torques[j], full_pr, full_pr_gamma, k, e)


@jit
def engine_torque_fuel(speed_rpm: float, pr: float, pr_gamma: float, k: np.ndarray,
                       e: int) -> tuple[float, float]:
    """(brake torque Nm, fuel flow g/s) on the throttle map; no fuel at zero load
    (fuel cut)."""
    return load_torque_fuel(speed_rpm, engine_load(speed_rpm, pr, pr_gamma, k, e), k, e)


@jit
def load_torque_fuel(speed_rpm: float, load: float, k: np.ndarray,
                     e: int) -> tuple[float, float]:
    """(brake torque Nm, fuel flow g/s) at this air charge; no fuel at zero load."""
    drag = engine_table(E.drag_torque, speed_rpm, k, e)
    wot = engine_table(E.full_load_torque, speed_rpm, k, e)
    torque = drag + load * (wot - drag)
    if load <= 0.0:
        return torque, 0.0
    return torque, engine_fuel(speed_rpm, load, wot, k, e)


# -- torque converter ---------------------------------------------------------------
@jit
def converter_torques(pump: float, turbine: float, inv_step: float, overrun: float,
                      k: np.ndarray, c: int, n: int) -> tuple[float, float]:
    """(pump torque, turbine torque) in Nm at these speeds (rad/s); positive = the
    engine drives the vehicle; overrun: the mirror image on the turbine speed.
    ``k[c:]``: the rows :data:`plant_emulator.layout.TC`, ``n`` long."""
    cap = c + TC.capacity * n
    tr = c + TC.torque_ratio * n
    if pump <= 0.0:
        return 0.0, 0.0
    if turbine <= pump:
        x = (turbine / pump) * inv_step
        if x <= 0.0:
            x = 0.0
        i = int(x)
        f = x - i
        cc = k[cap + i] + f * k[cap + n + i]
        pt = cc * pump * pump
        return pt, pt * (k[tr + i] + f * k[tr + n + i])
    x = (pump / turbine) * inv_step
    i = int(x)
    cc = k[cap + i] + (x - i) * k[cap + n + i]
    pt = -overrun * cc * turbine * turbine
    return pt, pt


# -- transmission --------------------------------------------------------------------
@jit
def cvt_map_ratio(v_a: float, v_b: float, speed_kmh: float, cvt: CvtConstants) -> float:
    """The CVT's own target ratio: the engine held where the AT would upshift.
    ``v_a``, ``v_b``: the 1-2 and 2-3 upshift speeds at the pedal."""
    r1 = cvt.map_ratio_1
    r2 = cvt.map_ratio_2
    r3 = cvt.map_ratio_3
    in_a = v_a * r1  # input speed in units of (km/h x ratio)
    in_b = v_b * r2
    v_c = in_b / r3
    if speed_kmh <= v_a:
        r = r1
    elif speed_kmh < v_b:
        r = (in_a + (in_b - in_a) * (speed_kmh - v_a) / (v_b - v_a)) / speed_kmh
    elif speed_kmh < v_c:
        r = in_b / speed_kmh
    else:
        r = r3
    lo = cvt.ratio_min
    hi = cvt.ratio_max
    r = lo if lo > r else r  # min(max(r, lo), hi)
    return hi if hi < r else r


@jit
def cvt_kinematics(r: float, target: float, dt: float,
                   cvt: CvtConstants) -> tuple[float, float]:
    """(new ratio, ratio rate): first-order towards the clamped target, rate-limited."""
    r_min = cvt.ratio_min
    r_max = cvt.ratio_max
    target = r_min if target < r_min else (r_max if target > r_max else target)
    lim = cvt.max_rate
    rate = (target - r) * cvt.inv_time_constant
    rate = lim if rate > lim else (-lim if rate < -lim else rate)
    return r + rate * dt, rate


@jit
def at_constants(k: np.ndarray) -> AtConstants:
    """The AT's parameters, taken once per call: passed to the step's parts by value."""
    return AtConstants((k[P.gear_ratio_1], k[P.gear_ratio_2], k[P.gear_ratio_3]),
                       (k[P.gear_efficiency_1], k[P.gear_efficiency_2], k[P.gear_efficiency_3]),
                       k[P.min_time_in_gear_s], k[P.torque_phase_s], k[P.inertia_phase_s])


@jit
def cvt_constants(k: np.ndarray) -> CvtConstants:
    """The CVT's parameters, as :func:`at_constants`."""
    return CvtConstants(k[P.gear_ratio_1], k[P.gear_ratio_2], k[P.gear_ratio_3],
                        k[P.cvt_ratio_min], k[P.cvt_ratio_max], k[P.cvt_inv_time_constant],
                        k[P.cvt_max_ratio_rate], k[P.cvt_efficiency])


@jit
def drivetrain_constants(k: np.ndarray) -> Drivetrain:
    """Final drive, inertias, tyre, lock-up clutch and oil pump, as :func:`at_constants`."""
    return Drivetrain(k[P.final_drive_ratio], k[P.final_drive_efficiency],
                      k[P.engine_inertia_kgm2], k[P.input_inertia_kgm2],
                      k[P.output_inertia_kgm2], k[P.tyre_radius_m],
                      k[P.rotating_output_inertia_kgm2], k[P.lockup_rate_nm_per_s],
                      k[P.lockup_capacity_nm], k[P.lockup_min_gear], k[P.oil_pump_torque_nm])


@jit
def constants(k: np.ndarray) -> Constants:
    """Every parameter the step uses, taken from ``k`` once per call."""
    converter = Converter(int(k[P.converter_offset]), int(k[P.converter_points]),
                          k[P.converter_inv_step], k[P.converter_overrun_scale])
    return Constants(k[P.is_cvt] != 0.0, int(k[P.engine_offset]), converter,
                     k[P.aero_n_per_mps2], k[P.forward_clutch_fill_s], at_constants(k),
                     cvt_constants(k), drivetrain_constants(k))


@jit
def gear_ratio(g: int, at: AtConstants) -> float:
    """The ratio of AT gear ``g`` (1..3; 0 otherwise)."""
    return at.ratios[g - 1] if 1 <= g <= 3 else 0.0


@jit
def gear_eta(g: int, at: AtConstants) -> float:
    """The efficiency of AT gear ``g`` (1..3; 1 otherwise)."""
    return at.efficiencies[g - 1] if 1 <= g <= 3 else 1.0


@jit
def _inertia_phase_start(gear: int, shift_to: int, w_out: float,
                         at: AtConstants) -> tuple[float, float]:
    """(input speed, its slip rate) as the inertia phase starts."""
    w_in = w_out * gear_ratio(gear, at)
    delta = abs(w_in - w_out * gear_ratio(shift_to, at))
    return w_in, delta / at.inertia_phase_s


@jit
def at_desired_gear(gear: int, v_kmh: float, up: float, down: float) -> int:
    """The next gear, one step at a time; ``up``, ``down``: the shift speeds out of
    the current gear at the pedal."""
    if gear < 3 and v_kmh > up:
        return gear + 1
    if gear > 1 and v_kmh < down:
        return gear - 1
    return gear


@jit
def at_shift_start(gear: int, target: int, w_in: float, w_out: float, shift_rate: float,
                   at: AtConstants) -> tuple[int, float, float, float]:
    """A shift to ``target`` starts: (phase, phase time, input speed, slip rate).
    Upshift: torque phase first; downshift: inertia phase first."""
    if target > gear:
        return SHIFT_UP_TORQUE, 0.0, w_in, shift_rate
    w_in, shift_rate = _inertia_phase_start(gear, target, w_out, at)
    return SHIFT_INERTIA, 0.0, w_in, shift_rate


@jit
def at_shift_phase(sh: Shift, w_in: float, w_out: float, dt: float,
                   at: AtConstants) -> tuple[Shift, float]:
    """A shift in progress, one step on: (the shift, input speed); upshift = torque
    phase, inertia phase; downshift = inertia phase, torque phase; the inertia phase
    ends at the new gear's speed."""
    gear = sh.gear
    phase = sh.phase
    shift_t = sh.phase_s + dt
    shift_rate = sh.slip_rate
    time_in_gear = sh.time_in_gear_s
    if phase == SHIFT_UP_TORQUE:
        if shift_t >= at.torque_phase_s:
            phase = SHIFT_INERTIA
            shift_t = 0.0
            w_in, shift_rate = _inertia_phase_start(gear, sh.to, w_out, at)
    elif phase == SHIFT_INERTIA:
        sync = w_out * gear_ratio(sh.to, at)
        upshift = sh.to > gear
        done = (w_in <= sync) if upshift else (w_in >= sync)
        if done or shift_t > SHIFT_TIMEOUT_FACTOR * at.inertia_phase_s:
            w_in = sync
            if upshift:
                gear = sh.to
                phase = SHIFT_NONE
                time_in_gear = 0.0
            else:
                phase = SHIFT_DOWN_TORQUE
                shift_t = 0.0
    elif shift_t >= at.torque_phase_s:
        gear = sh.to
        phase = SHIFT_NONE
        time_in_gear = 0.0
    return Shift(gear, phase, sh.to, shift_t, shift_rate, time_in_gear), w_in


@jit(inline=True)
def at_schedule(sh: Shift, lu_cmd: bool, w_in: float, v_kmh: float, w_out: float, h: Held,
                neutral: bool, at: AtConstants) -> tuple[Shift, bool, float]:
    """Start, advance and finish AT shifts (no dynamics here): (the shift, lock-up
    commanded, input speed).  The shift speeds out of the current gear at the held
    pedal; the lock-up opens for every shift; no shift starts in neutral."""
    if sh.phase != SHIFT_NONE:
        sh, w_in = at_shift_phase(sh, w_in, w_out, h.dt_s, at)
        return sh, lu_cmd, w_in
    gear = sh.gear
    time_in_gear = sh.time_in_gear_s + h.dt_s
    if not (time_in_gear < at.min_time_in_gear_s or neutral):
        up = h.up12_kmh if gear == 1 else h.up23_kmh
        down = h.down21_kmh if gear == 2 else h.down32_kmh
        target = at_desired_gear(gear, v_kmh, up, down)
        if target != gear:
            phase, shift_t, w_in, shift_rate = at_shift_start(gear, target, w_in, w_out,
                                                              sh.slip_rate, at)
            return Shift(gear, phase, target, shift_t, shift_rate, time_in_gear), False, w_in
    return Shift(gear, sh.phase, sh.to, sh.phase_s, sh.slip_rate, time_in_gear), lu_cmd, w_in


@jit
def at_ratios(sh: Shift, at: AtConstants) -> tuple[float, float, float, bool]:
    """(kinematic ratio, torque ratio, efficiency, input shaft free): the torque
    phases blend the torque ratio, the inertia phase frees the input shaft."""
    r_kin = gear_ratio(sh.gear, at)
    r_torque = r_kin
    eta = gear_eta(sh.gear, at)
    free_input = False
    if sh.phase == SHIFT_UP_TORQUE or sh.phase == SHIFT_DOWN_TORQUE:
        x = sh.phase_s / at.torque_phase_s
        x = 1.0 if x > 1.0 else x
        r_to = gear_ratio(sh.to, at)
        r_torque = r_torque + (r_to - r_torque) * x
        if sh.phase == SHIFT_DOWN_TORQUE:
            r_kin = r_to
    elif sh.phase == SHIFT_INERTIA:
        free_input = True
    return r_kin, r_torque, eta, free_input


@jit(inline=True)
def gearbox(c: Carried, v_kmh: float, w_out: float, h: Held, neutral: bool,
            pc: Constants) -> tuple[Shift, bool, float, Ratios]:
    """The transmission's kinematics for a step: (the shift, lock-up commanded, input
    speed, the ratios).  CVT: toward the TCU's command (or its own map);
    AT: the shift schedule."""
    if pc.is_cvt:
        cvt = pc.cvt
        target = h.ratio_command if h.has_ratio_command else \
            cvt_map_ratio(h.up12_kmh, h.up23_kmh, v_kmh, cvt)
        r_new, r_dot = cvt_kinematics(c.r, target, h.dt_s, cvt)
        return c.shift, c.lockup.commanded, c.w_in, Ratios(c.r, c.r, r_new, r_dot,
                                                            cvt.efficiency, False)
    shift, lu_cmd, w_in = at_schedule(c.shift, c.lockup.commanded, c.w_in, v_kmh, w_out, h,
                                      neutral, pc.at)
    r_kin, r_torque, eta, free_input = at_ratios(shift, pc.at)
    return shift, lu_cmd, w_in, Ratios(r_kin, r_torque, r_kin, 0.0, eta, free_input)


@jit
def lockup_command(lu: Lockup, v_kmh: float, h: Held, neutral: bool, sh: Shift,
                   pc: Constants) -> Lockup:
    """The lock-up after this step's schedule: commanded above its closing speed (the
    AT's: not while shifting, from its lowest lock-up gear), open below its opening
    speed and in neutral; the capacity ramps while commanded."""
    dtc = pc.drivetrain
    lu_cmd = lu.commanded
    if lu_cmd:
        off = v_kmh < h.lockup_off_kmh or neutral
        if not pc.is_cvt:
            off = off or sh.phase != SHIFT_NONE or sh.gear < dtc.lockup_min_gear
        if off:
            lu_cmd = False
    else:
        on = v_kmh > h.lockup_on_kmh and not neutral
        if not pc.is_cvt:
            on = on and sh.phase == SHIFT_NONE and sh.gear >= dtc.lockup_min_gear
        lu_cmd = on
    if lu_cmd:
        cap = lu.capacity_nm + dtc.lockup_rate * h.dt_s
        return Lockup(True, cap if cap < dtc.lockup_capacity_max else dtc.lockup_capacity_max,
                      lu.locked)
    return Lockup(False, 0.0, False)


# -- torques --------------------------------------------------------------------------
@jit
def inertia_phase_torques(torque_src: float, pump_t: float, turb_t: float, sh: Shift,
                          eta: float, at: AtConstants,
                          dtc: Drivetrain) -> tuple[float, float, float, float]:
    """AT inertia phase, input shaft free, converter torques ``pump_t``, ``turb_t``:
    (wheel torque, transmission output torque, engine and input accelerations);
    the slipping clutch carries it."""
    i_in = dtc.input_inertia
    alpha_e = (torque_src - pump_t) / dtc.engine_inertia
    r_i = gear_ratio(sh.gear, at)
    r_j = gear_ratio(sh.to, at)
    if r_j < r_i:  # upshift: on-coming clutch drags the input down
        clutch = turb_t + i_in * sh.slip_rate
        clutch = clutch if clutch > 0.0 else 0.0
        r_cl = r_j
        alpha_in = -sh.slip_rate if clutch > 0.0 else turb_t / i_in
    else:  # downshift: off-going (or on-coming) clutch lets it run up
        clutch = turb_t - i_in * sh.slip_rate
        r_cl = r_i if clutch >= 0.0 else r_j
        alpha_in = sh.slip_rate
    trans_torque = clutch * r_cl * (eta if clutch > 0.0 else 1.0 / eta)
    eta_fd = dtc.final_drive_efficiency
    drive_wheel = trans_torque * dtc.final_drive_ratio \
        * (eta_fd if trans_torque > 0.0 else 1.0 / eta_fd)
    return drive_wheel, trans_torque, alpha_e, alpha_in


@jit
def coupled_torques(torque_src: float, pump_t: float, turb_t: float, sp: Speeds, rt: Ratios,
                    lu: Lockup, dtc: Drivetrain) -> tuple[float, float, float, float, float]:
    """Input shaft tied to the wheels: (wheel torque, ratio-change torque, inertia
    at the wheel, engine acceleration, source torque at the input); through the
    converter (torques ``pump_t``, ``turb_t``) and the slipping lock-up, or the
    locked engine's inertia."""
    n_f = dtc.final_drive_ratio
    i_in = dtc.input_inertia
    alpha_e = 0.0
    if lu.locked:
        src = torque_src
        i_tot = dtc.engine_inertia + i_in
    else:
        slip = sp.w_e - sp.w_out * rt.kinematic
        lu_t = lu.capacity_nm if slip > 0.0 else (-lu.capacity_nm if slip < 0.0 else 0.0)
        alpha_e = (torque_src - pump_t - lu_t) / dtc.engine_inertia
        src = turb_t + lu_t
        i_tot = i_in
    eta_total = rt.efficiency * dtc.final_drive_efficiency
    gain = rt.torque * n_f
    drive_wheel = src * gain * (eta_total if src > 0.0 else 1.0 / eta_total)
    k_in = i_tot * n_f * n_f * rt.kinematic
    j = dtc.output_inertia + k_in * rt.kinematic
    return drive_wheel, k_in * rt.rate * sp.w_w, j, alpha_e, src


@jit
def converter_step(sp: Speeds, rt: Ratios, lu: Lockup, neutral: bool, k: np.ndarray,
                   tc: Converter) -> tuple[float, float]:
    """The converter's (pump, turbine) torques this step: on the free input in the AT's
    inertia phase, on the output speed through the ratio otherwise; none in neutral or
    with the lock-up locked."""
    if neutral or (lu.locked and not rt.free_input):
        return 0.0, 0.0
    turbine = sp.w_in if rt.free_input else sp.w_out * rt.kinematic
    return converter_torques(sp.w_e, turbine, tc.inv_step, tc.overrun_scale, k, tc.offset,
                             tc.points)


@jit(inline=True)
def drive_torques(torque_src: float, converter: tuple[float, float], sp: Speeds, rt: Ratios,
                  lu: Lockup, neutral: bool, sh: Shift, pc: Constants) -> Torques:
    """The step's torques from the engine's net torque ``torque_src`` and the
    converter's (:func:`converter_step`): in neutral the engine spins the input alone;
    in the AT's inertia phase the input shaft is free (:func:`inertia_phase_torques`);
    otherwise it is tied to the wheels (:func:`coupled_torques`)."""
    dtc = pc.drivetrain
    if neutral:
        alpha_e = torque_src / (dtc.engine_inertia + dtc.input_inertia)
        return Torques(torque_src, 0.0, 0.0, dtc.output_inertia, alpha_e, 0.0, 0.0, 0.0)
    pump_t, turb_t = converter
    if rt.free_input:
        drive_wheel, trans_torque, alpha_e, alpha_in = inertia_phase_torques(
            torque_src, pump_t, turb_t, sh, rt.efficiency, pc.at, dtc)
        return Torques(torque_src, drive_wheel, 0.0, dtc.output_inertia, alpha_e, alpha_in,
                       0.0, trans_torque)
    drive_wheel, ratio_term, j, alpha_e, src = coupled_torques(torque_src, pump_t, turb_t, sp,
                                                               rt, lu, dtc)
    return Torques(torque_src, drive_wheel, ratio_term, j, alpha_e, 0.0, src, 0.0)


# -- vehicle and speeds -------------------------------------------------------------------
@jit
def wheel(v: float, net: float, resist: float, j: float, dt: float,
          r_w: float) -> tuple[float, float]:
    """(wheel acceleration, new speed); friction holds the vehicle at standstill."""
    if v <= 0.0:
        alpha_w = (net - resist) / j if net > resist else 0.0
    else:
        alpha_w = (net - resist) / j
    v_new = v + alpha_w * r_w * dt
    return alpha_w, 0.0 if v_new < 0.0 else v_new


@jit
def wheel_step(tq: Torques, v: float, h: Held, pc: Constants) -> WheelStep:
    """The vehicle over the step: the transmission's torque at the wheel against air
    drag, grade, rolling resistance and brakes."""
    dtc = pc.drivetrain
    r_w = dtc.tyre_radius
    f_fixed = pc.aero * v * v + h.grade_force_n
    net = tq.drive_wheel - tq.ratio_term - f_fixed * r_w
    alpha_w, v_new = wheel(v, net, h.friction_force_n * r_w, tq.inertia, h.dt_s, r_w)
    return WheelStep(net, f_fixed, alpha_w, v_new, v_new / r_w * dtc.final_drive_ratio)


@jit
def coupled_speeds(tq: Torques, sp: Speeds, rt: Ratios, lu: Lockup, w_in_new: float,
                   alpha_in: float, dt: float, dtc: Drivetrain) -> tuple[float, bool, float]:
    """(new engine speed, locked, transmission output torque) with the input shaft
    tied to the wheels; the lock-up locks when the slip changes sign and opens when
    the torque it must carry exceeds its capacity."""
    i_e = dtc.engine_inertia
    i_in = dtc.input_inertia
    torque_src = tq.engine_net
    locked = lu.locked
    if locked:
        w_e_new = w_in_new
        if abs(torque_src - i_e * alpha_in) > lu.capacity_nm:
            locked = False
        src_in = torque_src - (i_e + i_in) * alpha_in
    else:
        w_e_new = sp.w_e + tq.alpha_e * dt
        w_slip = sp.w_e - sp.w_out * rt.kinematic
        if lu.capacity_nm > 0.0 and w_slip * (w_e_new - w_in_new) <= 0.0:
            locked = True
            w_e_new = w_in_new
        src_in = tq.source - i_in * alpha_in
    eta = rt.efficiency
    return w_e_new, locked, src_in * rt.torque * (eta if src_in > 0.0 else 1.0 / eta)


@jit
def shaft_speeds(tq: Torques, sp: Speeds, rt: Ratios, lu: Lockup, neutral: bool,
                 ws: WheelStep, dt: float, dtc: Drivetrain) -> tuple[float, float, bool, float]:
    """(new engine speed, new input speed, locked, transmission output torque) after
    the step; the engine never below :data:`MIN_ENGINE_SPEED_RAD_S`."""
    locked = lu.locked
    trans_torque = tq.trans_output
    if neutral:
        w_e_new = sp.w_e + tq.alpha_e * dt
        w_in_new = w_e_new
    elif rt.free_input:
        w_e_new = sp.w_e + tq.alpha_e * dt
        w_in_new = sp.w_in + tq.alpha_in * dt
    else:
        w_in_new = ws.w_out_new * rt.next
        alpha_in = dtc.final_drive_ratio * (rt.kinematic * ws.alpha_w + rt.rate * sp.w_w)
        w_e_new, locked, trans_torque = coupled_speeds(tq, sp, rt, lu, w_in_new, alpha_in, dt,
                                                       dtc)
    w_e_new = MIN_ENGINE_SPEED_RAD_S if w_e_new < MIN_ENGINE_SPEED_RAD_S else w_e_new
    return w_e_new, w_in_new, locked, trans_torque


@jit
def wheel_force(v: float, ws: WheelStep, tq: Torques, dtc: Drivetrain) -> float:
    """The tractive force at the tyre, N (the drive torque alone at standstill)."""
    r_w = dtc.tyre_radius
    alpha_w = ws.alpha_w
    if v > 0.0 or alpha_w > 0.0:
        return (ws.net_torque + ws.fixed_force * r_w - dtc.rotating_output_inertia * alpha_w
                - (tq.inertia - dtc.output_inertia) * alpha_w) / r_w
    return tq.drive_wheel / r_w


@jit
def add_totals(t: Totals, v: float, v_new: float, fuel: float, f_x: float,
               dt: float) -> Totals:
    """Time, distance, fuel and positive wheel energy after a step."""
    power = f_x * v
    return Totals(t.time_s + dt, t.distance_m + 0.5 * (v + v_new) * dt, t.fuel_g + fuel * dt,
                  t.wheel_energy_j + power * dt if power > 0.0 else t.wheel_energy_j)


# -- n steps with the inputs held -------------------------------------------------------
@jit
def held_inputs(s: np.ndarray, k: np.ndarray) -> Held:
    """The inputs in ``s`` and what depends on them only: the friction force (rolling
    resistance and brakes), the pedal ratio and its power, the AT's shift and the
    lock-up speeds at the pedal."""
    pedal_in = s[S.pedal_pct]
    brake_in = s[S.brake_pct]
    pedal = 0.0 if pedal_in < 0.0 else (100.0 if pedal_in > 100.0 else pedal_in)
    brake = 0.0 if brake_in < 0.0 else (100.0 if brake_in > 100.0 else brake_in)
    n = int(k[P.shift_points])
    sh = int(k[P.shift_offset])
    is_cvt = k[P.is_cvt] != 0.0
    if is_cvt:
        lu_on = k[P.cvt_lockup_on_kmh]
        lu_off = k[P.cvt_lockup_off_kmh]
    else:
        lu_on = interp(pedal, k, sh, sh + SH.lockup_on * n, n)
        lu_off = interp(pedal, k, sh, sh + SH.lockup_off * n, n)
    pr = pedal * 0.01
    pr_gamma = pr ** k[int(k[P.engine_offset]) + EP.throttle_gamma] if pr > 0.0 else 0.0
    torque_request = s[S.torque_request_nm] if s[S.has_torque_request] != 0.0 else -1.0
    return Held(s[S.dt_s], s[S.rolling_force_n] + brake * k[P.brake_n_per_pct], pr, pr_gamma,
                interp(pedal, k, sh, sh + SH.up12 * n, n),
                interp(pedal, k, sh, sh + SH.up23 * n, n),
                interp(pedal, k, sh, sh + SH.down21 * n, n),
                interp(pedal, k, sh, sh + SH.down32 * n, n), lu_on, lu_off,
                s[S.has_ratio_command] != 0.0, s[S.ratio_command], s[S.neutral] != 0.0,
                is_cvt and s[S.neutral_request] != 0.0, s[S.grade_force_n], torque_request)


@jit
def forward_clutch(open_s: float, h: Held, fill_s: float) -> tuple[float, bool]:
    """(time left released, neutral): neutral at standstill (CVT, a TCU's request)
    releases the forward clutch while asked, driving again its fill time after."""
    if h.neutral_request:
        open_s = fill_s + h.dt_s  # open, and the whole fill still to come
    if open_s > 0.0:
        return open_s - h.dt_s, True
    return open_s, h.neutral


@jit
def advance(s: np.ndarray, k: np.ndarray, n_steps: int) -> None:
    """Advance state ``s`` by ``n_steps`` explicit-Euler steps of ``s[S.dt_s]`` with
    the inputs held in ``s``; ``k`` from :func:`pack_plant`.  A step: transmission
    kinematics, lock-up, engine, torques, the vehicle, the speeds after."""
    h = held_inputs(s, k)
    pc = constants(k)
    dt = h.dt_s
    dtc = pc.drivetrain
    c = load_state(s)
    # the last step's outputs, written to ``s`` after the loop (no stores in it)
    out = Outputs(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for _ in range(n_steps):
        clutch_open_s, neutral = forward_clutch(c.clutch_open_s, h, pc.clutch_fill_s)
        v = c.v
        v_kmh = v * KMH_PER_MPS
        w_w = v / dtc.tyre_radius
        w_out = w_w * dtc.final_drive_ratio
        shift, lu_cmd, w_in, rt = gearbox(c, v_kmh, w_out, h, neutral, pc)
        lu = lockup_command(Lockup(lu_cmd, c.lockup.capacity_nm, c.lockup.locked), v_kmh, h,
                            neutral, shift, pc)
        speed_rpm = c.w_e * RPM_PER_RAD_S
        if h.torque_request_nm >= 0.0:  # the TCU's torque request, within full load
            torque_e, fuel = load_torque_fuel(
                speed_rpm, request_load(speed_rpm, h.torque_request_nm, k, pc.engine), k,
                pc.engine)
        else:  # the throttle map from the pedal
            torque_e, fuel = engine_torque_fuel(speed_rpm, h.pedal_ratio, h.pedal_ratio_gamma,
                                                k, pc.engine)
        sp = Speeds(v, w_w, w_out, c.w_e, w_in)
        converter = converter_step(sp, rt, lu, neutral, k, pc.converter)
        tq = drive_torques(torque_e - dtc.pump_loss, converter, sp, rt, lu, neutral, shift, pc)
        ws = wheel_step(tq, v, h, pc)
        w_e_new, w_in_new, locked, trans_torque = shaft_speeds(tq, sp, rt, lu, neutral, ws,
                                                               dt, dtc)
        f_x = wheel_force(v, ws, tq, dtc)
        if pc.is_cvt or not (rt.free_input and ws.w_out_new > 1.0):
            ratio_out = rt.next
        else:  # the slipping input over the output speed
            ratio_out = w_in_new / ws.w_out_new
        c = Carried(ws.v_new, w_e_new, w_in_new, rt.next, shift,
                    Lockup(lu.commanded, lu.capacity_nm, locked), clutch_open_s,
                    add_totals(c.totals, v, ws.v_new, fuel, f_x, dt))
        out = Outputs(ws.v_new, w_e_new, w_in_new, ws.w_out_new, ratio_out, torque_e,
                      trans_torque, fuel, f_x, (ws.v_new - v) / dt)
    store_state(s, c, h)
    if n_steps > 0:
        store_outputs(s, out, c.shift.gear, pc.is_cvt)


@jit
def load_state(s: np.ndarray) -> Carried:
    """The state in ``s`` (speeds, ratio, AT shift, lock-up, forward clutch, time,
    totals)."""
    shift = Shift(int(s[S.gear]), int(s[S.shift_phase]), int(s[S.shift_to]),
                  s[S.shift_phase_s], s[S.shift_slip_rate], s[S.time_in_gear_s])
    lockup = Lockup(s[S.lockup_commanded] != 0.0, s[S.lockup_capacity_nm],
                    s[S.lockup_locked] != 0.0)
    totals = Totals(s[S.time_s], s[S.distance_m], s[S.fuel_g], s[S.wheel_energy_pos_j])
    return Carried(s[S.speed_mps], s[S.engine_rad_s], s[S.input_rad_s], s[S.ratio], shift,
                   lockup, s[S.clutch_open_s], totals)


@jit
def store_state(s: np.ndarray, c: Carried, h: Held) -> None:
    """:func:`load_state`'s values (and the lock-up speeds used) back into ``s``."""
    s[S.speed_mps] = c.v
    s[S.engine_rad_s] = c.w_e
    s[S.input_rad_s] = c.w_in
    s[S.ratio] = c.r
    s[S.gear] = c.shift.gear
    s[S.shift_phase] = c.shift.phase
    s[S.shift_to] = c.shift.to
    s[S.shift_phase_s] = c.shift.phase_s
    s[S.shift_slip_rate] = c.shift.slip_rate
    s[S.time_in_gear_s] = c.shift.time_in_gear_s
    s[S.lockup_commanded] = 1.0 if c.lockup.commanded else 0.0
    s[S.lockup_capacity_nm] = c.lockup.capacity_nm
    s[S.lockup_locked] = 1.0 if c.lockup.locked else 0.0
    s[S.lockup_on_kmh] = h.lockup_on_kmh
    s[S.lockup_off_kmh] = h.lockup_off_kmh
    s[S.clutch_open_s] = c.clutch_open_s
    s[S.time_s] = c.totals.time_s
    s[S.distance_m] = c.totals.distance_m
    s[S.fuel_g] = c.totals.fuel_g
    s[S.wheel_energy_pos_j] = c.totals.wheel_energy_j


@jit
def store_outputs(s: np.ndarray, out: Outputs, gear: int, is_cvt: bool) -> None:
    """The last step's outputs into ``s`` (the gear: the AT's)."""
    s[S.speed_kmh] = out.v * KMH_PER_MPS
    s[S.engine_rpm] = out.w_e * RPM_PER_RAD_S
    s[S.turbine_rpm] = out.w_in * RPM_PER_RAD_S
    s[S.output_rpm] = out.w_out * RPM_PER_RAD_S
    s[S.actual_ratio] = out.ratio
    s[S.engine_torque_nm] = out.engine_torque
    s[S.trans_output_torque_nm] = out.trans_torque
    s[S.fuel_rate_gps] = out.fuel_rate
    s[S.wheel_force_n] = out.wheel_force
    s[S.accel_mps2] = out.accel
    if not is_cvt:
        s[S.gear_out] = gear
