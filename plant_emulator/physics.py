"""The plant's physics, written once: engine, torque converter, CVT / 3-speed AT,
vehicle dynamics, fuel.

Everything here is in the subset of Python numba compiles (numbers and numpy
arrays, no objects); :func:`cvtbase.jit.jit` compiles it where numba is
installed and leaves it plain Python where it is not (or with
``NUMBA_DISABLE_JIT=1``): one source, run both ways; the tests compare them.
The Python-facing classes (:class:`plant_emulator.plant.Plant`,
:class:`plant_emulator.engine.Engine`,
:class:`plant_emulator.torque_converter.TorqueConverter`) only pack their
parameters with :func:`pack_plant` / :func:`pack_engine` /
:func:`pack_converter` (the one place where parameters become arrays) and
call these functions.

State: a flat float64 vector (layout ``S_*``, integers stored exactly as
floats), inputs included (``S_IN_*``, held over one :func:`advance` call).
Parameters and the resampled tables: one float64 vector (``P_*``, then the
engine parameters ``EP_*`` and tables ``E_*``, the converter tables ``TC_*``,
the shift tables ``SH_*``), views of it from :func:`tables`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from cvtbase.jit import jit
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

# -- state vector layout --------------------------------------------------------
(S_V, S_W_E, S_W_IN, S_R, S_GEAR, S_SHIFT, S_SHIFT_TO, S_SHIFT_T, S_SHIFT_RATE,
 S_TIME_IN_GEAR, S_LU_CMD, S_LU_CAP, S_LOCKED, S_LU_ON, S_LU_OFF,
 S_TIME, S_SPEED_KMH, S_ENGINE_RPM, S_TURBINE_RPM, S_OUTPUT_RPM, S_RATIO, S_GEAR_OUT,
 S_ENGINE_TORQUE, S_TRANS_TORQUE, S_FUEL_RATE, S_WHEEL_FORCE, S_ACCEL,
 S_DISTANCE, S_FUEL_G, S_WHEEL_ENERGY,
 # inputs, held over one call
 S_IN_PEDAL, S_IN_BRAKE, S_IN_RATIO_COMMAND, S_IN_HAS_COMMAND, S_IN_NEUTRAL,
 S_IN_GRADE_FORCE, S_IN_ROLLING_FORCE, S_IN_DT, S_IN_TORQUE_REQUEST,
 S_IN_HAS_TORQUE_REQUEST, S_IN_NEUTRAL_REQUEST,
 # the forward clutch's fill time left (s): released while > 0 (neutral at standstill)
 S_CLUTCH_OPEN_T) = range(42)
N_STATE = 42

# -- parameter vector layout ----------------------------------------------------
(P_IS_CVT, P_R_W, P_N_F, P_ETA_FD, P_J_OUT, P_J_ROT_OUT, P_AERO, P_BRAKE_PER_PCT, P_I_E,
 P_I_IN, P_PUMP_LOSS, P_LU_CAP_MAX, P_LU_RATE, P_CVT_RMIN, P_CVT_RMAX, P_CVT_INV_TAU,
 P_CVT_LIM, P_CVT_ETA, P_R1, P_R2, P_R3, P_ETA1, P_ETA2, P_ETA3, P_MIN_TIME_IN_GEAR,
 P_TORQUE_PHASE, P_INERTIA_PHASE, P_LU_MIN_GEAR, P_CVT_LU_ON, P_CVT_LU_OFF,
 P_TC_INV_STEP, P_TC_OVERRUN, P_N_CONVERTER, P_N_SHIFT, P_OFF_ENGINE, P_OFF_CONVERTER,
 P_OFF_SHIFT, P_CVT_FILL) = range(38)
N_PARAMS = 38
#: engine parameters (their own vector for :class:`Engine`; after ``P_*`` in the plant's)
(EP_IDLE, EP_GOV, EP_DROOP, EP_K, EP_INV_K, EP_GAMMA, EP_X_SCALE, EP_INV_IDLE_BAND,
 EP_INV_DROOP, EP_INV_STEP, EP_X0, EP_N) = range(12)
N_ENGINE_PARAMS = 12
#: the AT's and the drivetrain's constants (:func:`at_constants`, :func:`drivetrain_constants`)
(AT_R1, AT_R2, AT_R3, AT_ETA1, AT_ETA2, AT_ETA3, AT_MIN_TIME_IN_GEAR, AT_TORQUE_PHASE,
 AT_INERTIA_PHASE, AT_LU_MIN_GEAR) = range(10)
(DT_N_F, DT_ETA_FD, DT_I_E, DT_I_IN, DT_J_OUT, DT_R_W, DT_J_ROT_OUT, DT_LU_RATE, DT_LU_CAP_MAX,
 DT_LU_MIN_GEAR, DT_PUMP_LOSS) = range(11)
CVT_R1, CVT_R2, CVT_R3, CVT_RMIN, CVT_RMAX, CVT_INV_TAU, CVT_LIM, CVT_ETA = range(8)
#: rows of the engine tables after the ``EP_*`` parameters: values and slopes of each
#: table, ``EP_N`` long
E_WOT, E_DRAG, E_FRICTION, E_FUEL, E_FULL = 0, 2, 4, 6, 8
N_ENGINE_ROWS = 10
#: rows of the converter tables (``P_N_CONVERTER`` long)
TC_CAP, TC_TR = 0, 2
#: rows of the shift tables (``P_N_SHIFT`` long; row 0 is the pedal axis)
SH_PEDAL, SH_UP12, SH_UP23, SH_DN21, SH_DN32, SH_LU_ON, SH_LU_OFF = range(7)


# -- packing: the one place where parameters become arrays ------------------------
def pack_engine(e: EngineParams) -> np.ndarray:
    """The engine's parameters (``EP_*``), then its tables (``E_*`` rows, one grid)."""
    speeds = e.map_speed_rpm
    n_grid = int(math.ceil(speeds[-1] / ENGINE_GRID_STEP_RPM)) + 2
    pe = np.zeros(N_ENGINE_PARAMS)
    k = e.throttle_transition_exponent
    pe[EP_IDLE] = e.idle_speed_rpm
    pe[EP_GOV] = e.governor_speed_rpm
    pe[EP_DROOP] = e.governor_droop_start_rpm
    pe[EP_K] = k
    pe[EP_INV_K] = 1.0 / k
    pe[EP_GAMMA] = e.throttle_progression_exponent
    pe[EP_X_SCALE] = e.throttle_flow_margin * e.governor_speed_rpm
    pe[EP_INV_IDLE_BAND] = 1.0 / e.idle_governor_band_rpm
    pe[EP_INV_DROOP] = 1.0 / (e.governor_speed_rpm - e.governor_droop_start_rpm)
    pe[EP_INV_STEP] = 1.0 / ENGINE_GRID_STEP_RPM
    pe[EP_X0] = 0.0
    pe[EP_N] = n_grid
    grid = [k_ * ENGINE_GRID_STEP_RPM for k_ in range(n_grid)]
    drag = [-(f + p) for f, p in zip(e.friction_torque_nm, e.closed_throttle_pumping_torque_nm,
                                     strict=True)]
    joule_per_g = e.fuel_lower_heating_value_mj_per_kg * 1000.0
    fuel = [1.0 / (eta * joule_per_g) for eta in e.indicated_efficiency]
    full = [smooth_min(pe[EP_X_SCALE] / max(n, MIN_MAP_SPEED_RPM), k, pe[EP_INV_K])
            for n in grid]
    rows = []
    for values in (uniform_table(grid, speeds, e.full_load_torque_nm),
                   uniform_table(grid, speeds, drag),
                   uniform_table(grid, speeds, e.friction_torque_nm),
                   uniform_table(grid, speeds, fuel),
                   np.array(full)):
        rows += [values, np.append(np.diff(values), 0.0)]
    return np.concatenate([pe] + rows)


def pack_converter(tc: TorqueConverterParams) -> tuple[np.ndarray, int, float, float]:
    """The converter's tables (``TC_*`` rows on a uniform speed-ratio grid, the
    capacity in Nm/(rad/s)^2 with its zero at SR = 1, concatenated), the row
    length, the grid's inverse step and the overrun scale."""
    capacity = [1.0 / (k * RAD_S_PER_RPM) ** 2 for k in tc.k_factor_rpm_per_sqrt_nm] + [0.0]
    xs = list(tc.speed_ratio) + [1.0]
    n = int(round(1.0 / SR_GRID_STEP)) + 1
    grid = [k * SR_GRID_STEP for k in range(n)]
    cap = uniform_table(grid, xs, capacity)
    tr = uniform_table(grid, xs, list(tc.torque_ratio) + [tc.torque_ratio[-1]])
    rows = [cap, np.append(np.diff(cap), 0.0), tr, np.append(np.diff(tr), 0.0)]
    return np.concatenate(rows), n, 1.0 / SR_GRID_STEP, tc.overrun_capacity_scale


def pack_plant(params: VehicleParams, is_cvt: bool) -> np.ndarray:
    """A plant's (derived) parameters and tables in one float64 vector: the ``P_*``
    parameters, then the engine's block (:func:`pack_engine`), the converter's and
    the shift tables, row after row (offsets ``P_OFF_*``, row lengths ``P_N_*``)."""
    p = np.zeros(N_PARAMS)
    body, at, cvt, tc = params.vehicle, params.at, params.cvt, params.torque_converter
    r_w = body.tyre_radius_m
    n_f = body.final_drive_ratio
    p[P_IS_CVT] = 1.0 if is_cvt else 0.0
    p[P_R_W] = r_w
    p[P_N_F] = n_f
    p[P_ETA_FD] = body.final_drive_efficiency
    j_out = body.mass_kg * r_w**2 + body.wheel_inertia_kgm2 \
        + body.differential_inertia_kgm2 * n_f**2
    p[P_J_OUT] = j_out
    p[P_J_ROT_OUT] = j_out - body.mass_kg * r_w**2
    p[P_AERO] = 0.5 * body.air_density_kg_per_m3 * body.drag_coefficient * body.frontal_area_m2
    p[P_BRAKE_PER_PCT] = body.max_brake_force_n * 0.01
    p[P_I_E] = params.engine.inertia_kgm2
    p[P_I_IN] = cvt.input_inertia_kgm2 if is_cvt else at.input_inertia_kgm2
    p[P_PUMP_LOSS] = cvt.oil_pump_torque_nm if is_cvt else at.oil_pump_torque_nm
    p[P_LU_CAP_MAX] = tc.lockup_capacity_nm
    p[P_LU_RATE] = tc.lockup_capacity_nm / tc.lockup_engage_time_s
    (p[P_CVT_RMIN], p[P_CVT_RMAX], p[P_CVT_INV_TAU], p[P_CVT_LIM], p[P_CVT_ETA]) = (
        cvt.ratio_min, cvt.ratio_max, 1.0 / cvt.time_constant_s, cvt.max_ratio_rate_per_s,
        cvt.efficiency)
    p[P_R1], p[P_R2], p[P_R3] = at.gear_ratios
    p[P_ETA1], p[P_ETA2], p[P_ETA3] = at.gear_efficiency
    p[P_MIN_TIME_IN_GEAR] = at.min_time_in_gear_s
    p[P_TORQUE_PHASE] = at.torque_phase_s
    p[P_INERTIA_PHASE] = at.inertia_phase_s
    p[P_LU_MIN_GEAR] = at.lockup_min_gear
    p[P_CVT_LU_ON] = cvt.lockup_on_kmh
    p[P_CVT_LU_OFF] = cvt.lockup_off_kmh
    p[P_CVT_FILL] = cvt.forward_clutch_fill_s
    engine = pack_engine(params.engine)
    converter, p[P_N_CONVERTER], p[P_TC_INV_STEP], p[P_TC_OVERRUN] = pack_converter(tc)
    shift = np.array([at.shift_pedal_pct, at.upshift_12_kmh, at.upshift_23_kmh,
                      at.downshift_21_kmh, at.downshift_32_kmh, at.lockup_on_kmh,
                      at.lockup_off_kmh], dtype=float)
    p[P_N_SHIFT] = shift.shape[1]
    p[P_OFF_ENGINE] = N_PARAMS
    p[P_OFF_CONVERTER] = N_PARAMS + len(engine)
    p[P_OFF_SHIFT] = p[P_OFF_CONVERTER] + len(converter)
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
    """Engine table ``row`` (``E_*``) at this speed; ``k[e:]``: the engine's block."""
    n = int(k[e + EP_N])
    return uniform(speed_rpm, k[e + EP_X0], k[e + EP_INV_STEP], k, e + N_ENGINE_PARAMS + row * n,
                   n)


@jit
def pedal_ratio(pedal_pct: float, k: np.ndarray, e: int) -> tuple[float, float]:
    """(pedal / 100 clamped, its ``gamma`` power): constant while the pedal is held."""
    pr = (0.0 if pedal_pct < 0.0 else (100.0 if pedal_pct > 100.0 else pedal_pct)) * 0.01
    return pr, pr ** k[e + EP_GAMMA] if pr > 0.0 else 0.0


@jit
def engine_load(speed_rpm: float, pr: float, pr_gamma: float, k: np.ndarray, e: int) -> float:
    """Air charge 0..1 at this speed and pedal (:func:`pedal_ratio`), governors included."""
    n = speed_rpm if speed_rpm > MIN_MAP_SPEED_RPM else MIN_MAP_SPEED_RPM
    if pr > 0.0:
        load = smooth_min(pr_gamma * k[e + EP_X_SCALE] / n, k[e + EP_K], k[e + EP_INV_K]) \
            / engine_table(E_FULL, n, k, e)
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
        drag = engine_table(E_DRAG, n, k, e)
        load = (torque_nm - drag) / (engine_table(E_WOT, n, k, e) - drag)
        load = 1.0 if load > 1.0 else load
    return governed_load(n, load, k, e)


@jit
def governed_load(n: float, load: float, k: np.ndarray, e: int) -> float:
    """``load`` with the idle governor (at least what holds idle) and the top-speed
    governor's droop (at most what it allows) at speed ``n``."""
    idle = (k[e + EP_IDLE] - n) * k[e + EP_INV_IDLE_BAND]
    if idle > load:
        load = idle if idle < 1.0 else 1.0
    if n > k[e + EP_DROOP]:
        cap = (k[e + EP_GOV] - n) * k[e + EP_INV_DROOP]
        cap = cap if cap > 0.0 else 0.0
        if load > cap:
            load = cap
    return load


@jit
def engine_fuel(speed_rpm: float, load: float, wot: float, k: np.ndarray, e: int) -> float:
    """Fuel flow g/s: indicated power / (indicated efficiency * LHV)."""
    indicated = load * (wot + engine_table(E_FRICTION, speed_rpm, k, e))
    return indicated * speed_rpm / RPM_PER_RAD_S * engine_table(E_FUEL, speed_rpm, k, e)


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
    drag = engine_table(E_DRAG, speed_rpm, k, e)
    wot = engine_table(E_WOT, speed_rpm, k, e)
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
    ``k[c:]``: the ``TC_*`` rows, ``n`` long."""
    cap = c + TC_CAP * n
    tr = c + TC_TR * n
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
def cvt_map_ratio(v_a: float, v_b: float, speed_kmh: float, cvt: tuple) -> float:
    """The CVT's own target ratio: the engine held where the AT would upshift.
    ``v_a``, ``v_b``: the 1-2 and 2-3 upshift speeds at the pedal."""
    r1 = cvt[CVT_R1]
    r2 = cvt[CVT_R2]
    r3 = cvt[CVT_R3]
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
    lo = cvt[CVT_RMIN]
    hi = cvt[CVT_RMAX]
    r = lo if lo > r else r  # min(max(r, lo), hi)
    return hi if hi < r else r


@jit
def cvt_kinematics(r: float, target: float, dt: float, cvt: tuple) -> tuple[float, float]:
    """(new ratio, ratio rate): first-order towards the clamped target, rate-limited."""
    r_min = cvt[CVT_RMIN]
    r_max = cvt[CVT_RMAX]
    target = r_min if target < r_min else (r_max if target > r_max else target)
    lim = cvt[CVT_LIM]
    rate = (target - r) * cvt[CVT_INV_TAU]
    rate = lim if rate > lim else (-lim if rate < -lim else rate)
    return r + rate * dt, rate


@jit
def at_constants(p: np.ndarray) -> tuple[float, float, float, float, float, float, float,
                                         float, float, float]:
    """The AT's parameters as a tuple (``AT_*``), taken once per call: passed to the
    step's parts by value."""
    return (p[P_R1], p[P_R2], p[P_R3], p[P_ETA1], p[P_ETA2], p[P_ETA3], p[P_MIN_TIME_IN_GEAR],
            p[P_TORQUE_PHASE], p[P_INERTIA_PHASE], p[P_LU_MIN_GEAR])


@jit
def cvt_constants(p: np.ndarray) -> tuple[float, float, float, float, float, float, float,
                                          float]:
    """The CVT's parameters (``CVT_*``), as :func:`at_constants`."""
    return (p[P_R1], p[P_R2], p[P_R3], p[P_CVT_RMIN], p[P_CVT_RMAX], p[P_CVT_INV_TAU],
            p[P_CVT_LIM], p[P_CVT_ETA])


@jit
def drivetrain_constants(p: np.ndarray) -> tuple[float, float, float, float, float, float,
                                                 float, float, float, float, float]:
    """Final drive ratio and efficiency, engine and input inertia, output inertia,
    tyre radius, rotating output inertia, lock-up rate and capacity (``DT_*``), as
    :func:`at_constants`."""
    return (p[P_N_F], p[P_ETA_FD], p[P_I_E], p[P_I_IN], p[P_J_OUT], p[P_R_W], p[P_J_ROT_OUT],
            p[P_LU_RATE], p[P_LU_CAP_MAX], p[P_LU_MIN_GEAR], p[P_PUMP_LOSS])


@jit
def gear_ratio(g: int, at: tuple) -> float:
    """The ratio of AT gear ``g`` (1..3; 0 otherwise)."""
    return at[AT_R1 + g - 1] if 1 <= g <= 3 else 0.0


@jit
def gear_eta(g: int, at: tuple) -> float:
    """The efficiency of AT gear ``g`` (1..3; 1 otherwise)."""
    return at[AT_ETA1 + g - 1] if 1 <= g <= 3 else 1.0


@jit
def _inertia_phase_start(gear: int, shift_to: int, w_out: float,
                         at: tuple) -> tuple[float, float]:
    """(input speed, its slip rate) as the inertia phase starts."""
    w_in = w_out * gear_ratio(gear, at)
    delta = abs(w_in - w_out * gear_ratio(shift_to, at))
    return w_in, delta / at[AT_INERTIA_PHASE]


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
                   at: tuple) -> tuple[int, float, float, float]:
    """A shift to ``target`` starts: (phase, phase time, input speed, slip rate).
    Upshift: torque phase first; downshift: inertia phase first."""
    if target > gear:
        return SHIFT_UP_TORQUE, 0.0, w_in, shift_rate
    w_in, shift_rate = _inertia_phase_start(gear, target, w_out, at)
    return SHIFT_INERTIA, 0.0, w_in, shift_rate


@jit
def at_shift_phase(gear: int, shift: int, shift_to: int, shift_t: float, shift_rate: float,
                   time_in_gear: float, w_in: float, w_out: float, dt: float,
                   at: tuple) -> tuple[int, int, float, float, float, float]:
    """A shift in progress, one step on: (gear, phase, phase time, slip rate, time in
    gear, input speed); upshift = torque phase, inertia phase; downshift = inertia
    phase, torque phase; the inertia phase ends at the new gear's speed."""
    shift_t += dt
    if shift == SHIFT_UP_TORQUE:
        if shift_t >= at[AT_TORQUE_PHASE]:
            shift = SHIFT_INERTIA
            shift_t = 0.0
            w_in, shift_rate = _inertia_phase_start(gear, shift_to, w_out, at)
    elif shift == SHIFT_INERTIA:
        sync = w_out * gear_ratio(shift_to, at)
        upshift = shift_to > gear
        done = (w_in <= sync) if upshift else (w_in >= sync)
        if done or shift_t > SHIFT_TIMEOUT_FACTOR * at[AT_INERTIA_PHASE]:
            w_in = sync
            if upshift:
                gear = shift_to
                shift = SHIFT_NONE
                time_in_gear = 0.0
            else:
                shift = SHIFT_DOWN_TORQUE
                shift_t = 0.0
    elif shift_t >= at[AT_TORQUE_PHASE]:
        gear = shift_to
        shift = SHIFT_NONE
        time_in_gear = 0.0
    return gear, shift, shift_t, shift_rate, time_in_gear, w_in


@jit
def at_schedule(gear: int, shift: int, shift_to: int, shift_t: float, shift_rate: float,
                time_in_gear: float, lu_cmd: bool, w_in: float, v_kmh: float, w_out: float,
                up: float, down: float, neutral: bool, dt: float,
                at: tuple) -> tuple[int, int, int, float, float, float, bool, float]:
    """Start, advance and finish AT shifts (no dynamics here): (gear, phase, target
    gear, phase time, slip rate, time in gear, lock-up commanded, input speed).
    ``up``, ``down``: the shift speeds out of the current gear at the pedal; the
    lock-up opens for every shift."""
    if shift != SHIFT_NONE:
        gear, shift, shift_t, shift_rate, time_in_gear, w_in = at_shift_phase(
            gear, shift, shift_to, shift_t, shift_rate, time_in_gear, w_in, w_out, dt, at)
        return gear, shift, shift_to, shift_t, shift_rate, time_in_gear, lu_cmd, w_in
    time_in_gear += dt
    if not (time_in_gear < at[AT_MIN_TIME_IN_GEAR] or neutral):
        target = at_desired_gear(gear, v_kmh, up, down)
        if target != gear:
            shift_to = target
            lu_cmd = False
            shift, shift_t, w_in, shift_rate = at_shift_start(gear, target, w_in, w_out,
                                                              shift_rate, at)
    return gear, shift, shift_to, shift_t, shift_rate, time_in_gear, lu_cmd, w_in


@jit
def at_ratios(gear: int, shift: int, shift_to: int, shift_t: float,
              at: tuple) -> tuple[float, float, float, bool]:
    """(kinematic ratio, torque ratio, efficiency, input shaft free): the torque
    phases blend the torque ratio, the inertia phase frees the input shaft."""
    r_kin = gear_ratio(gear, at)
    r_torque = r_kin
    eta = gear_eta(gear, at)
    free_input = False
    if shift == SHIFT_UP_TORQUE or shift == SHIFT_DOWN_TORQUE:
        x = shift_t / at[AT_TORQUE_PHASE]
        x = 1.0 if x > 1.0 else x
        r_to = gear_ratio(shift_to, at)
        r_torque = r_torque + (r_to - r_torque) * x
        if shift == SHIFT_DOWN_TORQUE:
            r_kin = r_to
    elif shift == SHIFT_INERTIA:
        free_input = True
    return r_kin, r_torque, eta, free_input


@jit
def lockup_command(lu_cmd: bool, lu_cap: float, locked: bool, v_kmh: float, lu_on: float,
                   lu_off: float, neutral: bool, is_cvt: bool, shift: int, gear: int,
                   dt: float, dtc: tuple) -> tuple[bool, float, bool]:
    """(lock-up commanded, its ramping capacity, locked) after this step's schedule."""
    if lu_cmd:
        off = v_kmh < lu_off or neutral
        if not is_cvt:
            off = off or shift != SHIFT_NONE or gear < dtc[DT_LU_MIN_GEAR]
        if off:
            lu_cmd = False
    else:
        on = v_kmh > lu_on and not neutral
        if not is_cvt:
            on = on and shift == SHIFT_NONE and gear >= dtc[DT_LU_MIN_GEAR]
        lu_cmd = on
    if lu_cmd:
        cap = lu_cap + dtc[DT_LU_RATE] * dt
        lu_cap = cap if cap < dtc[DT_LU_CAP_MAX] else dtc[DT_LU_CAP_MAX]
    else:
        lu_cap = 0.0
        locked = False
    return lu_cmd, lu_cap, locked


@jit
def inertia_phase_torques(torque_src: float, pump_t: float, turb_t: float, gear: int,
                          shift_to: int, shift_rate: float, eta: float, at: tuple,
                          dtc: tuple) -> tuple[float, float, float, float]:
    """AT inertia phase, input shaft free, converter torques ``pump_t``, ``turb_t``:
    (wheel torque, transmission output torque, engine and input accelerations);
    the slipping clutch carries it."""
    i_in = dtc[DT_I_IN]
    alpha_e = (torque_src - pump_t) / dtc[DT_I_E]
    r_i = gear_ratio(gear, at)
    r_j = gear_ratio(shift_to, at)
    if r_j < r_i:  # upshift: on-coming clutch drags the input down
        clutch = turb_t + i_in * shift_rate
        clutch = clutch if clutch > 0.0 else 0.0
        r_cl = r_j
        alpha_in = -shift_rate if clutch > 0.0 else turb_t / i_in
    else:  # downshift: off-going (or on-coming) clutch lets it run up
        clutch = turb_t - i_in * shift_rate
        r_cl = r_i if clutch >= 0.0 else r_j
        alpha_in = shift_rate
    trans_torque = clutch * r_cl * (eta if clutch > 0.0 else 1.0 / eta)
    eta_fd = dtc[DT_ETA_FD]
    drive_wheel = trans_torque * dtc[DT_N_F] * (eta_fd if trans_torque > 0.0 else 1.0 / eta_fd)
    return drive_wheel, trans_torque, alpha_e, alpha_in


@jit
def coupled_torques(torque_src: float, pump_t: float, turb_t: float, w_e: float, w_w: float,
                    w_out: float, r_kin: float, r_torque: float, r_dot: float, eta: float,
                    lu_cap: float, locked: bool,
                    dtc: tuple) -> tuple[float, float, float, float, float]:
    """Input shaft tied to the wheels: (wheel torque, ratio-change torque, inertia
    at the wheel, engine acceleration, source torque at the input); through the
    converter (torques ``pump_t``, ``turb_t``) and the slipping lock-up, or the
    locked engine's inertia."""
    n_f = dtc[DT_N_F]
    i_in = dtc[DT_I_IN]
    alpha_e = 0.0
    if locked:
        src = torque_src
        i_tot = dtc[DT_I_E] + i_in
    else:
        slip = w_e - w_out * r_kin
        lu = lu_cap if slip > 0.0 else (-lu_cap if slip < 0.0 else 0.0)
        alpha_e = (torque_src - pump_t - lu) / dtc[DT_I_E]
        src = turb_t + lu
        i_tot = i_in
    eta_total = eta * dtc[DT_ETA_FD]
    gain = r_torque * n_f
    drive_wheel = src * gain * (eta_total if src > 0.0 else 1.0 / eta_total)
    k_in = i_tot * n_f * n_f * r_kin
    j = dtc[DT_J_OUT] + k_in * r_kin
    return drive_wheel, k_in * r_dot * w_w, j, alpha_e, src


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
def coupled_speeds(torque_src: float, src: float, w_e: float, alpha_e: float,
                   w_slip: float, w_in_new: float, alpha_in: float, r_torque: float,
                   eta: float, lu_cap: float, locked: bool, dt: float,
                   dtc: tuple) -> tuple[float, bool, float]:
    """(new engine speed, locked, transmission output torque) with the input shaft
    tied to the wheels; the lock-up locks when the slip ``w_slip`` changes sign and
    opens when the torque it must carry exceeds its capacity."""
    i_e = dtc[DT_I_E]
    i_in = dtc[DT_I_IN]
    if locked:
        w_e_new = w_in_new
        if abs(torque_src - i_e * alpha_in) > lu_cap:
            locked = False
        src_in = torque_src - (i_e + i_in) * alpha_in
    else:
        w_e_new = w_e + alpha_e * dt
        if lu_cap > 0.0 and w_slip * (w_e_new - w_in_new) <= 0.0:
            locked = True
            w_e_new = w_in_new
        src_in = src - i_in * alpha_in
    return w_e_new, locked, src_in * r_torque * (eta if src_in > 0.0 else 1.0 / eta)


# -- n steps with the inputs held -------------------------------------------------------
@jit
def held_inputs(s: np.ndarray, k: np.ndarray) -> tuple[float, float, float, float, float,
                                                       float, float, float, float]:
    """What depends on the held pedal and brake only: (friction force, pedal ratio and
    its power, the AT's 1-2, 2-3 upshift and 2-1, 3-2 downshift speeds, the lock-up
    on and off speeds)."""
    pedal_in = s[S_IN_PEDAL]
    brake_in = s[S_IN_BRAKE]
    pedal = 0.0 if pedal_in < 0.0 else (100.0 if pedal_in > 100.0 else pedal_in)
    brake = 0.0 if brake_in < 0.0 else (100.0 if brake_in > 100.0 else brake_in)
    n = int(k[P_N_SHIFT])
    sh = int(k[P_OFF_SHIFT])
    if k[P_IS_CVT] != 0.0:
        lu_on = k[P_CVT_LU_ON]
        lu_off = k[P_CVT_LU_OFF]
    else:
        lu_on = interp(pedal, k, sh, sh + SH_LU_ON * n, n)
        lu_off = interp(pedal, k, sh, sh + SH_LU_OFF * n, n)
    pr = pedal * 0.01
    pr_gamma = pr ** k[int(k[P_OFF_ENGINE]) + EP_GAMMA] if pr > 0.0 else 0.0
    return (s[S_IN_ROLLING_FORCE] + brake * k[P_BRAKE_PER_PCT], pr, pr_gamma,
            interp(pedal, k, sh, sh + SH_UP12 * n, n), interp(pedal, k, sh, sh + SH_UP23 * n, n),
            interp(pedal, k, sh, sh + SH_DN21 * n, n), interp(pedal, k, sh, sh + SH_DN32 * n, n),
            lu_on, lu_off)


@jit
def advance(s: np.ndarray, k: np.ndarray, n_steps: int) -> None:
    """Advance state ``s`` by ``n_steps`` explicit-Euler steps of ``s[S_IN_DT]`` with
    the inputs held in ``s``; ``k`` from :func:`pack_plant`."""
    f_friction, pr, pr_gamma, up12, up23, dn21, dn32, lu_on, lu_off = held_inputs(s, k)
    engine = int(k[P_OFF_ENGINE])
    converter = int(k[P_OFF_CONVERTER])
    n_tc = int(k[P_N_CONVERTER])
    at = at_constants(k)
    cvt = cvt_constants(k)
    dtc = drivetrain_constants(k)
    aero = k[P_AERO]
    tc_inv_step = k[P_TC_INV_STEP]
    tc_overrun = k[P_TC_OVERRUN]
    is_cvt = k[P_IS_CVT] != 0.0
    has_command = s[S_IN_HAS_COMMAND] != 0.0
    neutral_in = s[S_IN_NEUTRAL] != 0.0
    # neutral at standstill (CVT, a TCU's request): the forward clutch released while
    # asked, driving again its fill time after
    neutral_request = is_cvt and s[S_IN_NEUTRAL_REQUEST] != 0.0
    clutch_fill = k[P_CVT_FILL]
    clutch_open_t = s[S_CLUTCH_OPEN_T]
    neutral = neutral_in
    dt = s[S_IN_DT]
    r_w = dtc[DT_R_W]
    n_f = dtc[DT_N_F]
    ratio_command = s[S_IN_RATIO_COMMAND]
    grade_force = s[S_IN_GRADE_FORCE]
    torque_request = s[S_IN_TORQUE_REQUEST] if s[S_IN_HAS_TORQUE_REQUEST] != 0.0 else -1.0
    (v, w_e, w_in, r, gear, shift, shift_to, shift_t, shift_rate, time_in_gear, lu_cmd, lu_cap,
     locked, time_s, distance, fuel_g, wheel_energy) = load_state(s)
    # the last step's outputs (written to ``s`` after the loop: no stores in it)
    v_new = w_e_new = w_in_new = w_out_new = ratio_out = 0.0
    torque_e = trans_torque = fuel = f_x = 0.0
    for _ in range(n_steps):
        if neutral_request:
            clutch_open_t = clutch_fill + dt  # open, and the whole fill still to come
        if clutch_open_t > 0.0:
            clutch_open_t -= dt
            neutral = True
        else:
            neutral = neutral_in
        v_kmh = v * KMH_PER_MPS
        w_w = v / r_w
        w_out = w_w * n_f
        # -- transmission kinematics ------------------------------------------------
        free_input = False
        r_dot = 0.0
        if is_cvt:
            eta = cvt[CVT_ETA]
            target = ratio_command if has_command else cvt_map_ratio(up12, up23, v_kmh, cvt)
            r_new, r_dot = cvt_kinematics(r, target, dt, cvt)
            r_kin = r
            r_torque = r
        else:
            gear, shift, shift_to, shift_t, shift_rate, time_in_gear, lu_cmd, w_in = at_schedule(
                gear, shift, shift_to, shift_t, shift_rate, time_in_gear, lu_cmd, w_in, v_kmh,
                w_out, up12 if gear == 1 else up23, dn21 if gear == 2 else dn32, neutral, dt, at)
            r_kin, r_torque, eta, free_input = at_ratios(gear, shift, shift_to, shift_t, at)
            r_new = r_kin
        lu_cmd, lu_cap, locked = lockup_command(lu_cmd, lu_cap, locked, v_kmh, lu_on, lu_off,
                                                neutral, is_cvt, shift, gear, dt, dtc)
        # -- engine, converter and transmission torques --------------------------------
        if torque_request >= 0.0:  # the TCU's torque request, within full load
            torque_e, fuel = load_torque_fuel(
                w_e * RPM_PER_RAD_S, request_load(w_e * RPM_PER_RAD_S, torque_request, k,
                                                  engine), k, engine)
        else:  # the throttle map from the pedal
            torque_e, fuel = engine_torque_fuel(w_e * RPM_PER_RAD_S, pr, pr_gamma, k, engine)
        torque_src = torque_e - dtc[DT_PUMP_LOSS]
        f_fixed = aero * v * v + grade_force
        j = dtc[DT_J_OUT]
        drive_wheel = 0.0   # torque at the wheels from the transmission, Nm
        ratio_term = 0.0    # CVT ratio-change inertia torque at the wheel
        alpha_e = 0.0
        alpha_in = 0.0
        src = 0.0
        trans_torque = 0.0  # coupled: set below, needs the acceleration
        if neutral:
            alpha_e = torque_src / (dtc[DT_I_E] + dtc[DT_I_IN])
        elif free_input:
            pump_t, turb_t = converter_torques(w_e, w_in, tc_inv_step, tc_overrun, k, converter,
                                               n_tc)
            drive_wheel, trans_torque, alpha_e, alpha_in = inertia_phase_torques(
                torque_src, pump_t, turb_t, gear, shift_to, shift_rate, eta, at, dtc)
        else:
            pump_t, turb_t = (0.0, 0.0) if locked else converter_torques(
                w_e, w_out * r_kin, tc_inv_step, tc_overrun, k, converter, n_tc)
            drive_wheel, ratio_term, j, alpha_e, src = coupled_torques(
                torque_src, pump_t, turb_t, w_e, w_w, w_out, r_kin, r_torque, r_dot, eta,
                lu_cap, locked, dtc)
        # -- vehicle ------------------------------------------------------------------
        net = drive_wheel - ratio_term - f_fixed * r_w
        alpha_w, v_new = wheel(v, net, f_friction * r_w, j, dt, r_w)
        w_out_new = v_new / r_w * n_f
        # -- speeds after the step ------------------------------------------------------
        if neutral:
            w_e_new = w_e + alpha_e * dt
            w_in_new = w_e_new
        elif free_input:
            w_e_new = w_e + alpha_e * dt
            w_in_new = w_in + alpha_in * dt
        else:
            w_in_new = w_out_new * r_new
            w_e_new, locked, trans_torque = coupled_speeds(
                torque_src, src, w_e, alpha_e, w_e - w_out * r_kin, w_in_new,
                n_f * (r_kin * alpha_w + r_dot * w_w), r_torque, eta, lu_cap, locked, dt, dtc)
        w_e_new = MIN_ENGINE_SPEED_RAD_S if w_e_new < MIN_ENGINE_SPEED_RAD_S else w_e_new
        # -- outputs and totals ---------------------------------------------------------
        f_x = wheel_force(v, net, f_fixed, alpha_w, j, drive_wheel, dtc)
        if is_cvt or not (free_input and w_out_new > 1.0):
            ratio_out = r_new
        else:  # the slipping input over the output speed
            ratio_out = w_in_new / w_out_new
        time_s, distance, fuel_g, wheel_energy = totals(time_s, distance, fuel_g, wheel_energy,
                                                        v, v_new, fuel, f_x, dt)
        accel = (v_new - v) / dt
        v = v_new
        w_e = w_e_new
        w_in = w_in_new
        r = r_new
    store_state(s, v, w_e, w_in, r, gear, shift, shift_to, shift_t, shift_rate, time_in_gear,
                lu_cmd, lu_cap, locked, lu_on, lu_off, time_s, distance, fuel_g, wheel_energy)
    s[S_CLUTCH_OPEN_T] = clutch_open_t
    if n_steps > 0:
        store_outputs(s, v_new, w_e_new, w_in_new, w_out_new, ratio_out, torque_e, trans_torque,
                      fuel, f_x, accel, gear, is_cvt)


@jit
def load_state(s: np.ndarray) -> tuple:
    """The state in ``s`` (speeds, ratio, AT shift, lock-up, time, totals)."""
    return (s[S_V], s[S_W_E], s[S_W_IN], s[S_R], int(s[S_GEAR]), int(s[S_SHIFT]),
            int(s[S_SHIFT_TO]), s[S_SHIFT_T], s[S_SHIFT_RATE], s[S_TIME_IN_GEAR],
            s[S_LU_CMD] != 0.0, s[S_LU_CAP], s[S_LOCKED] != 0.0, s[S_TIME], s[S_DISTANCE],
            s[S_FUEL_G], s[S_WHEEL_ENERGY])


@jit
def store_state(s: np.ndarray, v: float, w_e: float, w_in: float, r: float, gear: int,
                shift: int, shift_to: int, shift_t: float, shift_rate: float,
                time_in_gear: float, lu_cmd: bool, lu_cap: float, locked: bool, lu_on: float,
                lu_off: float, time_s: float, distance: float, fuel_g: float,
                wheel_energy: float) -> None:
    """:func:`load_state`'s values (and the lock-up speeds used) back into ``s``."""
    s[S_V] = v
    s[S_W_E] = w_e
    s[S_W_IN] = w_in
    s[S_R] = r
    s[S_GEAR] = gear
    s[S_SHIFT] = shift
    s[S_SHIFT_TO] = shift_to
    s[S_SHIFT_T] = shift_t
    s[S_SHIFT_RATE] = shift_rate
    s[S_TIME_IN_GEAR] = time_in_gear
    s[S_LU_CMD] = 1.0 if lu_cmd else 0.0
    s[S_LU_CAP] = lu_cap
    s[S_LOCKED] = 1.0 if locked else 0.0
    s[S_LU_ON] = lu_on
    s[S_LU_OFF] = lu_off
    s[S_TIME] = time_s
    s[S_DISTANCE] = distance
    s[S_FUEL_G] = fuel_g
    s[S_WHEEL_ENERGY] = wheel_energy


@jit
def store_outputs(s: np.ndarray, v: float, w_e: float, w_in: float, w_out: float,
                  ratio: float, torque_e: float, trans_torque: float, fuel: float, f_x: float,
                  accel: float, gear: int, is_cvt: bool) -> None:
    """The last step's outputs into ``s``."""
    s[S_SPEED_KMH] = v * KMH_PER_MPS
    s[S_ENGINE_RPM] = w_e * RPM_PER_RAD_S
    s[S_TURBINE_RPM] = w_in * RPM_PER_RAD_S
    s[S_OUTPUT_RPM] = w_out * RPM_PER_RAD_S
    s[S_RATIO] = ratio
    s[S_ENGINE_TORQUE] = torque_e
    s[S_TRANS_TORQUE] = trans_torque
    s[S_FUEL_RATE] = fuel
    s[S_WHEEL_FORCE] = f_x
    s[S_ACCEL] = accel
    if not is_cvt:
        s[S_GEAR_OUT] = gear


@jit
def totals(time_s: float, distance: float, fuel_g: float, wheel_energy: float, v: float,
           v_new: float, fuel: float, f_x: float, dt: float) -> tuple[float, float, float, float]:
    """Time, distance, fuel and positive wheel energy after a step."""
    power = f_x * v
    return (time_s + dt, distance + 0.5 * (v + v_new) * dt, fuel_g + fuel * dt,
            wheel_energy + power * dt if power > 0.0 else wheel_energy)


@jit
def wheel_force(v: float, net: float, f_fixed: float, alpha_w: float, j: float,
                drive_wheel: float, dtc: tuple) -> float:
    """The tractive force at the tyre, N (the drive torque alone at standstill)."""
    r_w = dtc[DT_R_W]
    if v > 0.0 or alpha_w > 0.0:
        return (net + f_fixed * r_w - dtc[DT_J_ROT_OUT] * alpha_w
                - (j - dtc[DT_J_OUT]) * alpha_w) / r_w
    return drive_wheel / r_w
