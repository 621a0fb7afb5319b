"""Compiled plant kernel: :meth:`Plant.step` n times in one call (numba).

The pure-Python :meth:`plant_emulator.plant.Plant.step` is the reference;
this module is the same arithmetic, operation for operation, compiled with
numba (``cache=True``: compiled once per machine, then loaded from
``__pycache__``).  ``tests/test_plant_kernel.py`` checks that the two give
bit-identical traces on drive cycles for the CVT (with and without a ratio
command) and the AT.

Over one call the inputs (pedal, brake, ratio command, grade, neutral) are
held: that is how the SIL and the real-time runner drive the plant (the
driver and the TCU update every 10 ms).  The state lives in a flat float64
vector (layout ``S_*`` below, integers stored exactly as floats); the
parameters and the resampled tables in arrays built once per plant by
:func:`kernel_data`.

:func:`run_driven` is :func:`plant_emulator.run.simulate`'s whole loop in
compiled code: the cycle follower's (or the pedal trace's) ``command`` every
driver update, the plant advanced between events, the sample rows written
into a preallocated array; bit-identical to the Python loop (same tests).

Without numba (``import numba`` fails) :data:`AVAILABLE` is False and
:meth:`Plant.advance` steps the Python reference instead: same results,
only slower.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from cvtbase.jit import AVAILABLE as AVAILABLE  # numba is installed
from cvtbase.jit import jit as _jit
from dbc.kernel import COUNTERS, pack_physical

if TYPE_CHECKING:
    from plant_emulator.plant import Plant


# -- state vector layout --------------------------------------------------------
(S_V, S_W_E, S_W_IN, S_R, S_GEAR, S_SHIFT, S_SHIFT_TO, S_SHIFT_T, S_SHIFT_RATE,
 S_TIME_IN_GEAR, S_LU_CMD, S_LU_CAP, S_LOCKED, S_LU_ON, S_LU_OFF,
 S_TIME, S_SPEED_KMH, S_ENGINE_RPM, S_TURBINE_RPM, S_OUTPUT_RPM, S_RATIO, S_GEAR_OUT,
 S_ENGINE_TORQUE, S_TRANS_TORQUE, S_FUEL_RATE, S_WHEEL_FORCE, S_ACCEL,
 S_DISTANCE, S_FUEL_G, S_WHEEL_ENERGY,
 # inputs, held over one call
 S_IN_PEDAL, S_IN_BRAKE, S_IN_RATIO_COMMAND, S_IN_HAS_COMMAND, S_IN_NEUTRAL,
 S_IN_GRADE_FORCE, S_IN_ROLLING_FORCE, S_IN_DT, S_IN_STEPS) = range(39)
N_STATE = 39

# -- parameter vector layout ----------------------------------------------------
(P_IS_CVT, P_R_W, P_N_F, P_ETA_FD, P_J_OUT, P_J_ROT_OUT, P_AERO, P_BRAKE_PER_PCT, P_I_E,
 P_I_IN, P_PUMP_LOSS, P_LU_CAP_MAX, P_LU_RATE, P_CVT_RMIN, P_CVT_RMAX, P_CVT_INV_TAU,
 P_CVT_LIM, P_CVT_ETA, P_R1, P_R2, P_R3, P_ETA1, P_ETA2, P_ETA3, P_MIN_TIME_IN_GEAR,
 P_TORQUE_PHASE, P_INERTIA_PHASE, P_LU_MIN_GEAR, P_CVT_LU_ON, P_CVT_LU_OFF,
 P_E_IDLE, P_E_GOV, P_E_DROOP, P_E_K, P_E_INV_K, P_E_GAMMA, P_E_X_SCALE,
 P_E_INV_IDLE_BAND, P_E_INV_DROOP, P_E_INV_STEP, P_E_X0, P_TC_INV_STEP, P_TC_OVERRUN,
 P_SHIFT_TIMEOUT, P_MIN_W_E, P_N_ENGINE, P_N_CONVERTER, P_N_SHIFT) = range(48)
N_PARAMS = 48

#: rows of the engine table array: values and slopes of each UniformTable
E_WOT, E_DRAG, E_FRICTION, E_FUEL, E_FULL = 0, 2, 4, 6, 8
#: rows of the converter table array
TC_CAP, TC_TR = 0, 2
#: rows of the shift table array (row 0 is the pedal axis)
SH_PEDAL, SH_UP12, SH_UP23, SH_DN21, SH_DN32, SH_LU_ON, SH_LU_OFF = range(7)


def kernel_data(plant: Plant) -> np.ndarray:
    """A plant's (derived) parameters and tables in one float64 vector, exactly.

    Layout: the ``P_*`` parameters, then the engine tables (``E_*`` rows),
    the converter tables (``TC_*`` rows) and the shift tables (``SH_*`` rows),
    each row-major with its row length in ``P_N_*``.
    """
    from plant_emulator.plant import MIN_ENGINE_SPEED_RAD_S, SHIFT_TIMEOUT_FACTOR

    p = np.zeros(N_PARAMS)
    at = plant.params.at
    cvt = plant.params.cvt
    eng = plant.engine
    p[P_IS_CVT] = 1.0 if plant.is_cvt else 0.0
    p[P_R_W] = plant._r_w
    p[P_N_F] = plant._n_f
    p[P_ETA_FD] = plant._eta_fd
    p[P_J_OUT] = plant._j_out
    p[P_J_ROT_OUT] = plant._j_rot_out
    p[P_AERO] = plant._aero
    p[P_BRAKE_PER_PCT] = plant._brake_per_pct
    p[P_I_E] = plant._i_e
    p[P_I_IN] = plant._i_in
    p[P_PUMP_LOSS] = plant._pump_loss
    p[P_LU_CAP_MAX] = plant._lockup_cap_max
    p[P_LU_RATE] = plant._lockup_rate
    (p[P_CVT_RMIN], p[P_CVT_RMAX], p[P_CVT_INV_TAU], p[P_CVT_LIM],
     p[P_CVT_ETA]) = plant._cvt_limits
    p[P_R1], p[P_R2], p[P_R3] = at.gear_ratios
    p[P_ETA1], p[P_ETA2], p[P_ETA3] = at.gear_efficiency
    p[P_MIN_TIME_IN_GEAR] = at.min_time_in_gear_s
    p[P_TORQUE_PHASE] = at.torque_phase_s
    p[P_INERTIA_PHASE] = at.inertia_phase_s
    p[P_LU_MIN_GEAR] = at.lockup_min_gear
    p[P_CVT_LU_ON] = cvt.lockup_on_kmh
    p[P_CVT_LU_OFF] = cvt.lockup_off_kmh
    p[P_E_IDLE] = eng.idle_speed_rpm
    p[P_E_GOV] = eng.governor_speed_rpm
    p[P_E_DROOP] = eng.governor_droop_start_rpm
    p[P_E_K] = eng._k
    p[P_E_INV_K] = eng._inv_k
    p[P_E_GAMMA] = eng._gamma
    p[P_E_X_SCALE] = eng._x_scale
    p[P_E_INV_IDLE_BAND] = eng._inv_idle_band
    p[P_E_INV_DROOP] = eng._inv_droop
    p[P_E_INV_STEP] = eng.wot_torque.inv_step
    p[P_E_X0] = eng.wot_torque.x0
    p[P_TC_INV_STEP] = plant.converter.capacity.inv_step
    p[P_TC_OVERRUN] = plant.converter.overrun_scale
    p[P_SHIFT_TIMEOUT] = SHIFT_TIMEOUT_FACTOR
    p[P_MIN_W_E] = MIN_ENGINE_SPEED_RAD_S
    tables = (eng.wot_torque, eng.drag_torque, eng.friction_torque,
              eng.fuel_per_indicated_joule, eng.full_pedal_flow)
    for t in tables:
        if t.x0 != eng.wot_torque.x0 or t.inv_step != eng.wot_torque.inv_step \
                or t.last != eng.wot_torque.last:
            raise ValueError("engine tables must share one grid")
    engine_tables = np.array([row for t in tables for row in (t.values, t.slopes)])
    cap, tr = plant.converter.capacity, plant.converter.torque_ratio
    converter_tables = np.array([cap.values, cap.slopes, tr.values, tr.slopes])
    shift_tables = np.array([at.shift_pedal_pct, at.upshift_12_kmh, at.upshift_23_kmh,
                             at.downshift_21_kmh, at.downshift_32_kmh, at.lockup_on_kmh,
                             at.lockup_off_kmh], dtype=float)
    p[P_N_ENGINE] = engine_tables.shape[1]
    p[P_N_CONVERTER] = converter_tables.shape[1]
    p[P_N_SHIFT] = shift_tables.shape[1]
    return np.concatenate((p, engine_tables.ravel(), converter_tables.ravel(),
                           shift_tables.ravel()))




@_jit
def _interp(x: float, xs: np.ndarray, ys: np.ndarray) -> float:
    """:func:`plant_emulator.tables.interp` (bisect_right), same arithmetic."""
    n = xs.shape[0]
    if x <= xs[0]:
        return ys[0]
    if x >= xs[n - 1]:
        return ys[n - 1]
    lo = 0
    hi = n
    while lo < hi:  # bisect_right
        mid = (lo + hi) // 2
        if x < xs[mid]:
            hi = mid
        else:
            lo = mid + 1
    i = lo - 1
    f = (x - xs[i]) / (xs[i + 1] - xs[i])
    return ys[i] + f * (ys[i + 1] - ys[i])


@_jit
def _uniform(q: float, x0: float, inv_step: float, values: np.ndarray, slopes: np.ndarray) -> float:
    """:meth:`plant_emulator.tables.UniformTable.__call__`."""
    x = (q - x0) * inv_step
    if x <= 0.0:
        return values[0]
    i = int(x)
    last = values.shape[0] - 1
    if i >= last:
        return values[last]
    return values[i] + (x - i) * slopes[i]


@_jit
def _engine(speed_rpm: float, pr: float, pr_gamma: float, p: np.ndarray,
            et: np.ndarray) -> tuple[float, float]:
    """:meth:`plant_emulator.engine.Engine.torque_and_fuel`; ``pr`` = clamped pedal
    / 100 and ``pr_gamma`` = ``pr ** gamma`` (constant while the pedal is held)."""
    x0 = p[P_E_X0]
    inv = p[P_E_INV_STEP]
    n = speed_rpm if speed_rpm > 100.0 else 100.0  # max(speed, MIN_MAP_SPEED_RPM)
    if pr > 0.0:
        x = pr_gamma * p[P_E_X_SCALE] / n
        load = x / (1.0 + x ** p[P_E_K]) ** p[P_E_INV_K] \
            / _uniform(n, x0, inv, et[E_FULL], et[E_FULL + 1])
    else:
        load = 0.0
    idle = (p[P_E_IDLE] - n) * p[P_E_INV_IDLE_BAND]
    if idle > load:
        load = idle if idle < 1.0 else 1.0
    if n > p[P_E_DROOP]:
        cap = (p[P_E_GOV] - n) * p[P_E_INV_DROOP]
        cap = cap if cap > 0.0 else 0.0
        if load > cap:
            load = cap
    drag = _uniform(speed_rpm, x0, inv, et[E_DRAG], et[E_DRAG + 1])
    wot = _uniform(speed_rpm, x0, inv, et[E_WOT], et[E_WOT + 1])
    torque = drag + load * (wot - drag)
    if load <= 0.0:
        return torque, 0.0
    indicated = load * (wot + _uniform(speed_rpm, x0, inv, et[E_FRICTION], et[E_FRICTION + 1]))
    fuel = indicated * speed_rpm / (30.0 / math.pi) \
        * _uniform(speed_rpm, x0, inv, et[E_FUEL], et[E_FUEL + 1])
    return torque, fuel


@_jit
def _converter(pump: float, turbine: float, p: np.ndarray, tt: np.ndarray) -> tuple[float, float]:
    """:meth:`plant_emulator.torque_converter.TorqueConverter.torques`."""
    if pump <= 0.0:
        return 0.0, 0.0
    inv = p[P_TC_INV_STEP]
    if turbine <= pump:
        x = (turbine / pump) * inv
        if x <= 0.0:
            x = 0.0
        i = int(x)
        f = x - i
        c = tt[TC_CAP, i] + f * tt[TC_CAP + 1, i]
        pt = c * pump * pump
        return pt, pt * (tt[TC_TR, i] + f * tt[TC_TR + 1, i])
    x = (pump / turbine) * inv
    i = int(x)
    c = tt[TC_CAP, i] + (x - i) * tt[TC_CAP + 1, i]
    pt = -p[P_TC_OVERRUN] * c * turbine * turbine
    return pt, pt


@_jit
def _cvt_map_ratio(v_a: float, v_b: float, speed_kmh: float, p: np.ndarray) -> float:
    """:meth:`plant_emulator.shift_maps.CvtShiftMap.ratio`; ``v_a``, ``v_b``: the
    1-2 and 2-3 upshift speeds at the (held) pedal."""
    r1 = p[P_R1]
    r2 = p[P_R2]
    r3 = p[P_R3]
    in_a = v_a * r1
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
    lo = p[P_CVT_RMIN]
    hi = p[P_CVT_RMAX]
    r = lo if lo > r else r  # min(max(r, lo), hi) as Python evaluates it
    return hi if hi < r else r


@_jit
def _gear_ratio(g: int, p: np.ndarray) -> float:
    if g == 1:
        return p[P_R1]
    if g == 2:
        return p[P_R2]
    if g == 3:
        return p[P_R3]
    return 0.0


@_jit
def _gear_eta(g: int, p: np.ndarray) -> float:
    if g == 1:
        return p[P_ETA1]
    if g == 2:
        return p[P_ETA2]
    if g == 3:
        return p[P_ETA3]
    return 1.0


@_jit
def _tables(k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Views of the parameter vector and the tables in ``k`` (see :func:`kernel_data`)."""
    p = k[:N_PARAMS]
    n_e = int(p[P_N_ENGINE])
    n_tc = int(p[P_N_CONVERTER])
    n_sh = int(p[P_N_SHIFT])
    a = N_PARAMS
    et = k[a:a + 10 * n_e].reshape((10, n_e))
    a += 10 * n_e
    tt = k[a:a + 4 * n_tc].reshape((4, n_tc))
    a += 4 * n_tc
    sh = k[a:a + 7 * n_sh].reshape((7, n_sh))
    return p, et, tt, sh


@_jit
def advance(s: np.ndarray, k: np.ndarray) -> None:
    """Advance state ``s`` by ``s[S_IN_STEPS]`` steps with the inputs held in ``s``.

    ``k`` from :func:`kernel_data`.  The arithmetic is :meth:`Plant.step`'s.
    """
    p, et, tt, sh = _tables(k)
    _advance(s, p, et, tt, sh, s[S_IN_PEDAL], s[S_IN_BRAKE], s[S_IN_RATIO_COMMAND],
             s[S_IN_HAS_COMMAND] != 0.0, s[S_IN_NEUTRAL] != 0.0, s[S_IN_GRADE_FORCE],
             s[S_IN_ROLLING_FORCE], s[S_IN_DT], int(s[S_IN_STEPS]))


@_jit
def _advance(s: np.ndarray, p: np.ndarray, et: np.ndarray, tt: np.ndarray, sh: np.ndarray,
             pedal_in: float, brake_in: float, ratio_command: float, has_command: bool,
             neutral: bool, grade_force: float, rolling_force: float, dt: float,
             n_steps: int) -> None:
    is_cvt = p[P_IS_CVT] != 0.0
    pedal = 0.0 if pedal_in < 0.0 else (100.0 if pedal_in > 100.0 else pedal_in)
    brake = 0.0 if brake_in < 0.0 else (100.0 if brake_in > 100.0 else brake_in)
    r_w = p[P_R_W]
    n_f = p[P_N_F]
    eta_fd = p[P_ETA_FD]
    i_e = p[P_I_E]
    i_in = p[P_I_IN]
    lu_cap_max = p[P_LU_CAP_MAX]
    torque_phase = p[P_TORQUE_PHASE]
    inertia_phase = p[P_INERTIA_PHASE]
    lu_min_gear = p[P_LU_MIN_GEAR]
    rpm = 30.0 / math.pi
    # pedal-only functions, constant over the call (the Python caches them per pedal)
    up12 = _interp(pedal, sh[SH_PEDAL], sh[SH_UP12])
    up23 = _interp(pedal, sh[SH_PEDAL], sh[SH_UP23])
    dn21 = _interp(pedal, sh[SH_PEDAL], sh[SH_DN21])
    dn32 = _interp(pedal, sh[SH_PEDAL], sh[SH_DN32])
    if is_cvt:
        lu_on_kmh = p[P_CVT_LU_ON]
        lu_off_kmh = p[P_CVT_LU_OFF]
    else:
        lu_on_kmh = _interp(pedal, sh[SH_PEDAL], sh[SH_LU_ON])
        lu_off_kmh = _interp(pedal, sh[SH_PEDAL], sh[SH_LU_OFF])
    f_friction = rolling_force + brake * p[P_BRAKE_PER_PCT]
    pr = pedal * 0.01  # Engine.load: min(max(pedal, 0), 100) * 0.01 of a clamped pedal
    pr_gamma = pr ** p[P_E_GAMMA] if pr > 0.0 else 0.0

    v = s[S_V]
    w_e = s[S_W_E]
    w_in = s[S_W_IN]
    r = s[S_R]
    gear = int(s[S_GEAR])
    shift = int(s[S_SHIFT])
    shift_to = int(s[S_SHIFT_TO])
    shift_t = s[S_SHIFT_T]
    shift_rate = s[S_SHIFT_RATE]
    time_in_gear = s[S_TIME_IN_GEAR]
    lu_cmd = s[S_LU_CMD] != 0.0
    lu_cap = s[S_LU_CAP]
    locked = s[S_LOCKED] != 0.0
    time_s = s[S_TIME]
    distance = s[S_DISTANCE]
    fuel_g = s[S_FUEL_G]
    wheel_energy = s[S_WHEEL_ENERGY]
    ratio_out = s[S_RATIO]
    torque_e = s[S_ENGINE_TORQUE]
    trans_torque = s[S_TRANS_TORQUE]
    fuel = s[S_FUEL_RATE]
    f_x = s[S_WHEEL_FORCE]
    accel = s[S_ACCEL]
    v_new = v
    w_e_new = w_e
    w_in_new = w_in
    w_out_new = v / r_w * n_f

    for _ in range(n_steps):
        v_kmh = v * 3.6
        w_w = v / r_w
        w_out = w_w * n_f

        # -- transmission kinematics ----------------------------------------
        free_input = False
        r_dot = 0.0
        alpha_in = 0.0
        if is_cvt:
            eta = p[P_CVT_ETA]
            if has_command:
                target = ratio_command
            else:
                target = _cvt_map_ratio(up12, up23, v_kmh, p)
            r_min = p[P_CVT_RMIN]
            r_max = p[P_CVT_RMAX]
            target = r_min if target < r_min else (r_max if target > r_max else target)
            lim = p[P_CVT_LIM]
            rate = (target - r) * p[P_CVT_INV_TAU]
            rate = lim if rate > lim else (-lim if rate < -lim else rate)
            r_new = r + rate * dt
            r_dot = rate
            r_kin = r
            r_torque = r
        else:
            # _at_schedule
            if shift == 0:
                time_in_gear += dt
                if not (time_in_gear < p[P_MIN_TIME_IN_GEAR] or neutral):
                    target_gear = gear
                    if gear < 3 and v_kmh > (up12 if gear == 1 else up23):
                        target_gear = gear + 1
                    elif gear > 1 and v_kmh < (dn21 if gear == 2 else dn32):
                        target_gear = gear - 1
                    if target_gear != gear:
                        shift_to = target_gear
                        shift_t = 0.0
                        lu_cmd = False
                        if target_gear > gear:
                            shift = 1
                        else:
                            shift = 2
                            shift_t = 0.0
                            w_in = w_out * _gear_ratio(gear, p)
                            delta = abs(w_in - w_out * _gear_ratio(shift_to, p))
                            shift_rate = delta / inertia_phase
            else:
                shift_t += dt
                if shift == 1:
                    if shift_t >= torque_phase:
                        shift = 2
                        shift_t = 0.0
                        w_in = w_out * _gear_ratio(gear, p)
                        delta = abs(w_in - w_out * _gear_ratio(shift_to, p))
                        shift_rate = delta / inertia_phase
                elif shift == 2:
                    sync = w_out * _gear_ratio(shift_to, p)
                    up = shift_to > gear
                    done = (w_in <= sync) if up else (w_in >= sync)
                    if done or shift_t > p[P_SHIFT_TIMEOUT] * inertia_phase:
                        w_in = sync
                        if up:
                            gear = shift_to
                            shift = 0
                            time_in_gear = 0.0
                        else:
                            shift = 3
                            shift_t = 0.0
                elif shift_t >= torque_phase:
                    gear = shift_to
                    shift = 0
                    time_in_gear = 0.0
            r_kin = _gear_ratio(gear, p)
            r_torque = r_kin
            eta = _gear_eta(gear, p)
            if shift == 1 or shift == 3:
                x = shift_t / torque_phase
                x = 1.0 if x > 1.0 else x
                r_to = _gear_ratio(shift_to, p)
                r_torque = r_torque + (r_to - r_torque) * x
                if shift == 3:
                    r_kin = r_to
            elif shift == 2:
                free_input = True
            r_new = r_kin
        # _lockup_command
        if lu_cmd:
            off = v_kmh < lu_off_kmh or neutral
            if not is_cvt:
                off = off or shift != 0 or gear < lu_min_gear
            if off:
                lu_cmd = False
        else:
            on = v_kmh > lu_on_kmh and not neutral
            if not is_cvt:
                on = on and shift == 0 and gear >= lu_min_gear
            lu_cmd = on
        if lu_cmd:
            cap = lu_cap + p[P_LU_RATE] * dt
            lu_cap = cap if cap < lu_cap_max else lu_cap_max
        else:
            lu_cap = 0.0
            locked = False

        # -- engine ---------------------------------------------------------
        torque_e, fuel = _engine(w_e * rpm, pr, pr_gamma, p, et)
        torque_src = torque_e - p[P_PUMP_LOSS]
        eta_total = eta * eta_fd

        # -- road loads -----------------------------------------------------
        f_fixed = p[P_AERO] * v * v + grade_force

        j = p[P_J_OUT]
        drive_wheel = 0.0
        ratio_term = 0.0
        alpha_e = 0.0
        src = 0.0
        if neutral:
            alpha_e = torque_src / (i_e + i_in)
            trans_torque = 0.0
        elif free_input:
            pump_t, turb_t = _converter(w_e, w_in, p, tt)
            alpha_e = (torque_src - pump_t) / i_e
            r_i = _gear_ratio(gear, p)
            r_j = _gear_ratio(shift_to, p)
            rate = shift_rate
            if r_j < r_i:
                clutch = turb_t + i_in * rate
                clutch = clutch if clutch > 0.0 else 0.0
                r_cl = r_j
                alpha_in = -rate if clutch > 0.0 else turb_t / i_in
            else:
                clutch = turb_t - i_in * rate
                r_cl = r_i if clutch >= 0.0 else r_j
                alpha_in = rate
            trans_torque = clutch * r_cl * (eta if clutch > 0.0 else 1.0 / eta)
            drive_wheel = trans_torque * n_f * (eta_fd if trans_torque > 0.0 else 1.0 / eta_fd)
        else:
            if locked:
                src = torque_src
                i_tot = i_e + i_in
            else:
                pump_t, turb_t = _converter(w_e, w_out * r_kin, p, tt)
                cap = lu_cap
                slip = w_e - w_out * r_kin
                lu = cap if slip > 0.0 else (-cap if slip < 0.0 else 0.0)
                alpha_e = (torque_src - pump_t - lu) / i_e
                src = turb_t + lu
                i_tot = i_in
            gain = r_torque * n_f
            drive_wheel = src * gain * (eta_total if src > 0.0 else 1.0 / eta_total)
            k_in = i_tot * n_f * n_f * r_kin
            j += k_in * r_kin
            ratio_term = k_in * r_dot * w_w
            trans_torque = 0.0

        # -- wheel ----------------------------------------------------------
        net = drive_wheel - ratio_term - f_fixed * r_w
        resist = f_friction * r_w
        if v <= 0.0:
            alpha_w = (net - resist) / j if net > resist else 0.0
        else:
            alpha_w = (net - resist) / j
        v_new = v + alpha_w * r_w * dt
        if v_new < 0.0:
            v_new = 0.0
        w_out_new = v_new / r_w * n_f

        # -- speeds after the step ------------------------------------------
        if neutral:
            w_e_new = w_e + alpha_e * dt
            w_in_new = w_e_new
        elif free_input:
            w_e_new = w_e + alpha_e * dt
            w_in_new = w_in + alpha_in * dt
        else:
            w_in_new = w_out_new * r_new
            alpha_in = n_f * (r_kin * alpha_w + r_dot * w_w)
            if locked:
                w_e_new = w_in_new
                clutch_torque = torque_src - i_e * alpha_in
                if abs(clutch_torque) > lu_cap:
                    locked = False
                src_in = torque_src - (i_e + i_in) * alpha_in
            else:
                w_e_new = w_e + alpha_e * dt
                if lu_cap > 0.0 and (w_e - w_out * r_kin) * (w_e_new - w_in_new) <= 0.0:
                    locked = True
                    w_e_new = w_in_new
                src_in = src - i_in * alpha_in
            trans_torque = src_in * r_torque * (eta if src_in > 0.0 else 1.0 / eta)
        if w_e_new < p[P_MIN_W_E]:
            w_e_new = p[P_MIN_W_E]

        # -- commit ---------------------------------------------------------
        j_out = p[P_J_OUT]
        if v > 0.0 or alpha_w > 0.0:
            f_x = (net + f_fixed * r_w - p[P_J_ROT_OUT] * alpha_w
                   - (j - j_out) * alpha_w) / r_w
        else:
            f_x = drive_wheel / r_w
        time_s += dt
        if is_cvt:
            ratio_out = r_new
        else:
            ratio_out = w_in_new / w_out_new if (free_input and w_out_new > 1.0) else r_new
        accel = (v_new - v) / dt
        distance += 0.5 * (v + v_new) * dt
        fuel_g += fuel * dt
        power = f_x * v
        if power > 0.0:
            wheel_energy += power * dt
        v = v_new
        w_e = w_e_new
        w_in = w_in_new
        r = r_new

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
    s[S_LU_ON] = lu_on_kmh
    s[S_LU_OFF] = lu_off_kmh
    s[S_TIME] = time_s
    if n_steps > 0:
        s[S_SPEED_KMH] = v_new * 3.6
        s[S_ENGINE_RPM] = w_e_new * rpm
        s[S_TURBINE_RPM] = w_in_new * rpm
        s[S_OUTPUT_RPM] = w_out_new * rpm
        s[S_RATIO] = ratio_out
        if not is_cvt:
            s[S_GEAR_OUT] = gear
        s[S_ENGINE_TORQUE] = torque_e
        s[S_TRANS_TORQUE] = trans_torque
        s[S_FUEL_RATE] = fuel
        s[S_WHEEL_FORCE] = f_x
        s[S_ACCEL] = accel
    s[S_DISTANCE] = distance
    s[S_FUEL_G] = fuel_g
    s[S_WHEEL_ENERGY] = wheel_energy


# -- whole run: driver + plant + samples (plant_emulator.run.simulate) ----------
#: driver kinds of :func:`run_driven`
DRIVER_CYCLE, DRIVER_PEDAL = 1, 2
#: cycle-follower constants (``c``): CycleFollower's derived attributes
(C_LOOKAHEAD, C_PERIOD, C_KP, C_KI, C_HOLD_BRAKE, C_FULL_PEDAL, C_MASS, C_AERO, C_ROLL,
 C_BRAKE_MAX, C_FORCE_LOW, C_POWER, C_INV_PROGRESSION) = range(13)
N_DRIVER_CONST = 13
#: driver state (``d``): hints (indices stored exactly as floats), PI integral,
#: next update time, last update time (and whether there is one), held output,
#: number of full-pedal times written, the sample's lockup flag and row count
(D_HINT, D_HINT_AHEAD, D_INTEGRAL, D_NEXT_UPDATE, D_HAS_LAST, D_LAST_TIME, D_OUT_PEDAL,
 D_OUT_BRAKE, D_N_FULL, D_LOCKUP, D_N_ROWS) = range(11)
N_DRIVER_STATE = 11
#: columns of the sample rows written by :func:`run_driven`
N_ROW = 15


@_jit
def _hint_interp(t: float, ts: np.ndarray, ys: np.ndarray, d: np.ndarray, h: int) -> float:
    """:func:`plant_emulator.drivers._interp` with the hint in ``d[h]``."""
    n = ts.shape[0]
    if t <= ts[0]:
        return ys[0]
    if t >= ts[n - 1]:
        return ys[n - 1]
    i = int(d[h])
    if i >= n - 1 or ts[i] > t:
        i = 0
    while ts[i + 1] < t:
        i += 1
    d[h] = i
    return ys[i] + (ys[i + 1] - ys[i]) * (t - ts[i]) / (ts[i + 1] - ts[i])


@_jit
def _cycle_command(time_s: float, vehicle_speed_kmh: float, c: np.ndarray, d: np.ndarray,
                   ts: np.ndarray, vs: np.ndarray, full_times: np.ndarray) -> None:
    """:meth:`plant_emulator.drivers.CycleFollower.command`, same arithmetic; the
    output in ``d[D_OUT_*]``, full-pedal times appended to ``full_times``."""
    if time_s < d[D_NEXT_UPDATE]:
        return
    dt = c[C_PERIOD] if d[D_HAS_LAST] == 0.0 else time_s - d[D_LAST_TIME]
    d[D_HAS_LAST] = 1.0
    d[D_LAST_TIME] = time_s
    d[D_NEXT_UPDATE] = time_s + c[C_PERIOD] - 1e-9
    v = vehicle_speed_kmh / 3.6
    v_now = _hint_interp(time_s, ts, vs, d, D_HINT)
    la = c[C_LOOKAHEAD]
    v_ahead = _hint_interp(time_s + la, ts, vs, d, D_HINT_AHEAD)
    if v_now <= 0.0 and v_ahead <= 0.0:
        d[D_INTEGRAL] = 0.0
        d[D_OUT_PEDAL] = 0.0
        d[D_OUT_BRAKE] = c[C_HOLD_BRAKE] if v < 0.5 else 2.0 * c[C_HOLD_BRAKE]
        return
    accel = (v_ahead - v_now) / la if la > 0.0 else 0.0
    v_ref = 0.5 * (v_now + v_ahead) if la > 0.0 else v_now
    force_ff = c[C_MASS] * accel + c[C_AERO] * v_ref * v_ref + c[C_ROLL]
    error = v_now - v
    force = force_ff + c[C_KP] * error + c[C_KI] * d[D_INTEGRAL]
    v_min = 0.5 if 0.5 > v else v                     # max(v, 0.5)
    p_avail = c[C_POWER] / v_min
    available = p_avail if p_avail < c[C_FORCE_LOW] else c[C_FORCE_LOW]  # min(low, p)
    if force >= 0.0:
        x = force / available
        x = 1.01 if 1.01 < x else x                   # min(x, 1.01)
        pedal = 100.0 * x ** c[C_INV_PROGRESSION]
        brake = 0.0
    else:
        pedal = 0.0
        brake = -100.0 * force / c[C_BRAKE_MAX]
    saturated = pedal >= 100.0 or brake >= 100.0
    pedal = 100.0 if 100.0 < pedal else pedal
    brake = 100.0 if 100.0 < brake else brake
    if not (saturated and error * force > 0.0):
        d[D_INTEGRAL] += error * dt
    if pedal >= c[C_FULL_PEDAL]:
        n = int(d[D_N_FULL])
        full_times[n] = time_s
        d[D_N_FULL] = n + 1
    d[D_OUT_PEDAL] = pedal
    d[D_OUT_BRAKE] = brake


@_jit
def run_driven(s: np.ndarray, k: np.ndarray, kind: int, c: np.ndarray, d: np.ndarray,
               ts: np.ndarray, ys: np.ndarray, zs: np.ndarray, full_times: np.ndarray,
               rows: np.ndarray, k_start: int, k_stop: int, n_steps: int, drive_every: int,
               sample_every: int) -> int:
    """:func:`plant_emulator.run.simulate`'s loop from step ``k_start``, driver included.

    ``s``: the packed plant state (:meth:`Plant.advance` with 0 steps leaves it
    in ``Plant._kernel_state``); ``kind``: :data:`DRIVER_CYCLE` (``ts``, ``ys``:
    the cycle's time and speed in m/s, ``c``: its constants) or
    :data:`DRIVER_PEDAL` (``ts``, ``ys``, ``zs``: time, pedal, brake); ``d``:
    the driver state and counters (``D_*``).  Asks the driver every
    ``drive_every`` steps, writes a sample row every ``sample_every`` steps into
    ``rows`` and advances the plant in between, exactly as the Python loop does.
    Returns the step it stopped at: the first event step at or after
    ``k_stop`` (its driver update and sample not done yet: resume from it), or
    ``n_steps`` when the run is complete.
    """
    p, et, tt, sh = _tables(k)
    dt = s[S_IN_DT]
    has_command = s[S_IN_HAS_COMMAND] != 0.0
    neutral = s[S_IN_NEUTRAL] != 0.0
    step = k_start
    while True:
        if step >= k_stop and step < n_steps:
            return step
        if step % drive_every == 0:
            if kind == DRIVER_CYCLE:
                _cycle_command(s[S_TIME], s[S_SPEED_KMH], c, d, ts, ys, full_times)
                s[S_IN_PEDAL] = d[D_OUT_PEDAL]
                s[S_IN_BRAKE] = d[D_OUT_BRAKE]
            else:
                t = s[S_TIME]
                s[S_IN_PEDAL] = _hint_interp(t, ts, ys, d, D_HINT)
                s[S_IN_BRAKE] = _hint_interp(t, ts, zs, d, D_HINT)
        if step % sample_every == 0:
            row = int(d[D_N_ROWS])
            out = rows[row]
            out[0] = step * dt
            out[1] = s[S_IN_PEDAL]
            out[2] = s[S_IN_BRAKE]
            out[3] = s[S_SPEED_KMH]
            out[4] = s[S_ENGINE_RPM]
            out[5] = s[S_TURBINE_RPM]
            out[6] = s[S_RATIO]
            out[7] = s[S_GEAR_OUT]
            out[8] = s[S_ENGINE_TORQUE]
            out[9] = s[S_TRANS_TORQUE]
            out[10] = s[S_FUEL_RATE]
            out[11] = s[S_WHEEL_FORCE]
            out[12] = s[S_ACCEL]
            out[13] = s[S_DISTANCE]
            out[14] = d[D_LOCKUP]
            d[D_N_ROWS] = row + 1
        if step == n_steps:
            return step
        nxt = (step // drive_every + 1) * drive_every
        nxt_sample = (step // sample_every + 1) * sample_every
        if nxt_sample < nxt:
            nxt = nxt_sample
        if n_steps < nxt:
            nxt = n_steps
        _advance(s, p, et, tt, sh, s[S_IN_PEDAL], s[S_IN_BRAKE], s[S_IN_RATIO_COMMAND],
                 has_command, neutral, s[S_IN_GRADE_FORCE], s[S_IN_ROLLING_FORCE], dt,
                 nxt - step)
        d[D_LOCKUP] = s[S_LOCKED]
        step = nxt


# -- the SIL: driver command + plant advance per tick (tools.sim.sil) ----------------
@_jit
def drive_advance(s: np.ndarray, k: np.ndarray, c: np.ndarray, d: np.ndarray,
                  ts: np.ndarray, ys: np.ndarray, full_times: np.ndarray, time_s: float,
                  n_steps: int) -> None:
    """The cycle follower's command at ``time_s``, then ``n_steps`` plant steps.

    What the SIL's Python loop does per tick (``plant.pedal_pct, plant.brake_pct
    = driver.command(time_s, plant.vehicle_speed_kmh)``, then
    :meth:`~plant_emulator.plant.HeldRun.advance`) in one call; the other
    inputs are held in ``s`` as :meth:`HeldRun.advance` leaves them.
    """
    p, et, tt, sh = _tables(k)
    _cycle_command(time_s, s[S_SPEED_KMH], c, d, ts, ys, full_times)
    s[S_IN_PEDAL] = d[D_OUT_PEDAL]
    s[S_IN_BRAKE] = d[D_OUT_BRAKE]
    _advance(s, p, et, tt, sh, s[S_IN_PEDAL], s[S_IN_BRAKE], s[S_IN_RATIO_COMMAND],
             s[S_IN_HAS_COMMAND] != 0.0, s[S_IN_NEUTRAL] != 0.0, s[S_IN_GRADE_FORCE],
             s[S_IN_ROLLING_FORCE], s[S_IN_DT], n_steps)


def cycle_driver_arrays(driver: Any, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A :class:`~plant_emulator.drivers.CycleFollower`'s constants ``c`` and its
    cycle (time, m/s) as arrays; its state into ``d`` (``D_*``)."""
    c = np.zeros(N_DRIVER_CONST)
    (c[C_LOOKAHEAD], c[C_PERIOD], c[C_KP], c[C_KI], c[C_HOLD_BRAKE], c[C_FULL_PEDAL],
     c[C_MASS], c[C_AERO], c[C_ROLL], c[C_BRAKE_MAX], c[C_FORCE_LOW], c[C_POWER],
     c[C_INV_PROGRESSION]) = (
        driver._lookahead, driver._period, driver._kp, driver._ki, driver._hold_brake,
        driver._full_pedal, driver._mass, driver._aero, driver._roll, driver._brake_max,
        driver._force_low, driver._power, driver._inv_progression)
    d[D_HINT] = driver._hint[0]
    d[D_HINT_AHEAD] = driver._hint_ahead[0]
    d[D_INTEGRAL] = driver._integral
    d[D_NEXT_UPDATE] = driver._next_update
    d[D_HAS_LAST] = driver._last_time is not None
    d[D_LAST_TIME] = 0.0 if driver._last_time is None else driver._last_time
    d[D_OUT_PEDAL], d[D_OUT_BRAKE] = driver._out
    return c, np.array(driver._t), np.array(driver._v)


def cycle_driver_write_back(driver: Any, d: np.ndarray, full_times: np.ndarray) -> None:
    """The driver's state as its own ``command()`` calls would have left it."""
    driver._hint[0] = int(d[D_HINT])
    driver._hint_ahead[0] = int(d[D_HINT_AHEAD])
    driver._integral = float(d[D_INTEGRAL])
    driver._next_update = float(d[D_NEXT_UPDATE])
    driver._last_time = float(d[D_LAST_TIME]) if d[D_HAS_LAST] else None
    driver._out = (float(d[D_OUT_PEDAL]), float(d[D_OUT_BRAKE]))
    driver.full_pedal_time_s.extend(full_times[:int(d[D_N_FULL])].tolist())


#: rows of the SIL plant's frame layout (``plant_emulator.node.CompiledFrames``), in send order
TX_DRIVER, TX_POWERTRAIN, TX_STATUS = 0, 1, 2


@_jit
def drive_pack(s: np.ndarray, k: np.ndarray, c: np.ndarray, d: np.ndarray, ts: np.ndarray,
               ys: np.ndarray, full_times: np.ndarray, time_s: float, n_steps: int,
               tx_i: np.ndarray, tx_f: np.ndarray, out: np.ndarray, frames: int) -> None:
    """:func:`drive_advance`, then (``frames`` 1) PLANT_Driver and PLANT_Powertrain,
    (2) also PLANT_Status, packed from the new state into ``out`` (8 bytes each,
    :func:`dbc.kernel.pack_physical`): what ``PlantNode.frames_due`` packs at the
    next tick.  The fast frames share the alive counter in ``tx_i``'s counter
    column 0, PLANT_Status has column 1."""
    drive_advance(s, k, c, d, ts, ys, full_times, time_s, n_steps)
    if frames:
        row = tx_i.shape[0] - 1
        counter = tx_i[row, COUNTERS] + 1
        tx_i[row, COUNTERS] = counter
        pack_physical(tx_i, tx_f, TX_DRIVER, s, counter, out[0:8])
        pack_physical(tx_i, tx_f, TX_POWERTRAIN, s, counter, out[8:16])
        if frames == 2:
            counter = tx_i[row, COUNTERS + 1] + 1
            tx_i[row, COUNTERS + 1] = counter
            pack_physical(tx_i, tx_f, TX_STATUS, s, counter, out[16:24])
