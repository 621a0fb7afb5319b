"""The TCU step: one pure, fixed-rate, integer-only call every 10 ms.

Written once, as for a controller, in the subset of Python that numba
compiles (integers and arrays of them): :func:`tcu_step` runs compiled through
:func:`cvtbase.jit.jit` and, the same source, as plain Python without numba
or with ``NUMBA_DISABLE_JIT=1``.  No bus, clock, file, print, float or
allocation inside; time is the number of steps (10 ms each).  Scalings of
every quantity: ``docs/FIXED_POINT.md``.

One step, in RUN:

1. classifier (:mod:`ecu.classifier`) on the pedal -> drive mode (dwell 3 s);
2. target probability ``p`` (Q16): the share of SPORTY in the driver's
   classified driving, an exponential moving average updated once per block
   (``block_steps``): ``x`` = the block's SPORTY steps / its classified steps,
   ``p += round((x - p) * alpha * classified / block)`` with ``alpha = block /
   horizon`` (Q16); a block without a classified step leaves ``p`` alone; a
   selection counts from when its evidence began (the steps since then move to
   the new mode: the window's 3 s of calm are not sporty time);
3. target engine speed ``economy + p * (sporty - economy)`` from the two
   calibrated lines at the pedal;
4. target ratio ``target_rpm / (0.25 * output_speed_raw)`` (raw: ``rpm * 4000 /
   output_speed_raw``); below the launch output speed the launch ratio;
   its engine speed moving toward the line's at most ``target_engine_rate``
   (what the engine's torque reserve pays in inertia torque; with the pedal
   released falling at most ``tipout_engine_rate``, what the engine's own drag
   gives), then limited to
   the ratio range and the set-point rate limit (the actuator's);
5. PI on ``e = target - actual`` with the target (plus a lead over the
   actuator lag) as feed-forward: ``u = target + lead + Kp e + Ki sum(e)``;
   the integral is clamped so ``u`` stays in the ratio range, and does not
   integrate in a step where the rate limit cuts ``u`` (clamping
   anti-windup); bumpless on entering RUN (the integral is set so that ``u``
   equals the last command);
6. command rate-limited against the last command;
7. engine torque request (``TCU_EngineRequest``, active in RUN only): the
   pedal as a power demand ``P_dem = pedal x power_max`` (10 W), the torque
   ``P_dem / engine speed`` (0.1 Nm) plus ``J x`` the engine-speed change the
   set-point commands (through the actuator's lag: the inertia torque the ratio
   change costs is paid by the engine, not taken from the wheels), saturated
   to the signal's range; the engine delivers it within its full-load curve;
8. neutral at standstill (:func:`_neutral_at_stop`): standing braked with the pedal
   released for ``neutral_at_stop.delay_ms``, the forward clutch is released
   (``TCU_Command.NeutralRequest``) and the engine request holds the engine at idle
   until the clutch has filled again.

Supervision first (:func:`supervise`): plausibility of the inputs whose frames
passed every receive check (output vs vehicle speed, engine speed vs ratio x
output speed, actual ratio vs the commands through a model of the actuator, and each
speed against what the vehicle can physically do since its last plausible value:
:func:`_dynamics`), each debounced; a fault counts as invalid inputs.  Then the engine-protection window
(:func:`_protection`): in every state the command keeps the turbine speed at
most ``engine.limit_rpm`` and (above crawl speed) at least
``engine.min_speed_rpm`` at the last plausible output speed.

States: INIT (command = initial ratio) -> RUN once inputs are valid ->
DEGRADED in the same step the inputs turn invalid (hold the last command for
``degraded_hold_ms``, then ramp to ``safe_ratio_raw``, both taken into the
protection window) -> RUN after the inputs
were valid for ``recovery_qualification_ms`` without a break.  ``id_conflict`` (a
stranger on the bus, :mod:`ecu.node`) counts as invalid inputs for the states
only: DEGRADED, so the engine request is off, while supervision and the
protection window still run on the inputs.  LIMP_HOME while
``limp_home_request``: ramp to the safe ratio; when released, RUN if the
inputs are qualified, else DEGRADED (hold time already spent).  In every state
the command stays in ``[ratio.min_raw, ratio.max_raw]`` and moves at most
``ratio.rate_limit_raw_per_step`` per step.

Memory: everything the step reads and writes is one ``int64`` vector ``mem``
(:func:`new_memory`), the calibration a second one, ``cal``
(:func:`ecu.layout.calibration_vector`), both laid out by :mod:`ecu.layout` (the
one declaration of every cell: its name, unit, scaling, limits, DBC signal or
YAML key): ``state[ST.last_command]``, ``inputs[IN.pedal_raw]``,
``cal[CAL.ratio_min]``.  Two arguments only: numba checks each argument's type
on every call.  :class:`TcuState` (memory and calibration vector),
:func:`new_state` and :func:`step` with :class:`TcuInputs` / :class:`TcuOutputs`
are the same step for Python callers.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, fields
from operator import attrgetter
from typing import Any

import numpy as np

from cvtbase.jit import jit
from ecu.calibration import Calibration
from ecu.classifier import (
    MODE_ECONOMY,
    MODE_NONE,
    MODE_SPORTY,
    classifier_init,
    classifier_reset,
    classify,
)
from ecu.fixed import Q16_ONE, div_round, sat, shift_round, table_interp_scaled, table_segment
from ecu.layout import (
    CAL,
    CAL_VECTOR,
    CLS,
    CLS_CAL,
    HISTORY,
    IN,
    INPUT_SIGNALS,
    INPUTS,
    MEM,
    N_INPUTS,
    N_QUEUES,
    OUT,
    OUTPUT_SIGNALS,
    OUTPUTS,
    ST,
    calibration_vector,
    memory_size,
)

__all__ = [
    "DEGRADED", "INIT", "INPUT_SIGNALS", "LIMP_HOME", "MODE_ECONOMY", "MODE_NONE",
    "MODE_SPORTY", "OUTPUT_SIGNALS", "RUN", "TcuInputs", "TcuOutputs", "TcuState",
    "calibration_vector", "new_state", "step", "tcu_step",
]

# -- TCU states --------------------------------------------------------------------
INIT = 0
RUN = 1
DEGRADED = 2
LIMP_HOME = 3

# -- control modes (TCU_Command.ControlMode, engine_request.control_mode) ----------
#: the engine follows TCU_EngineRequest, the ratio places its speed
COORDINATED = 0
#: the paper's set-up: no engine request, the engine follows the pedal, the ratio only
RATIO_ONLY = 1

#: raw ratio (0.001) = rpm / (output_speed_raw * 0.25 rpm) * 1000
RATIO_PER_RPM_PER_OUTPUT_RAW = 4000
#: the inputs' and outputs' raw ranges, as declared (each input is saturated to its own)
RATIO_RAW_MAX = INPUTS[IN.actual_ratio_raw].max
OUTPUT_SPEED_RAW_MAX = INPUTS[IN.output_speed_raw].max
VEHICLE_SPEED_RAW_MAX = INPUTS[IN.vehicle_speed_raw].max
ENGINE_SPEED_RPM_MAX = INPUTS[IN.engine_speed_raw].max
PEDAL_RAW_MAX = INPUTS[IN.pedal_raw].max
#: engine torque request, raw 0.1 Nm (the DBC signal's range 0 .. 800 Nm)
TORQUE_REQUEST_RAW_MAX = OUTPUTS[OUT.engine_torque_request_raw].max
#: demanded power, raw 0.1 kW (the DBC signal's range 0 .. 400 kW)
POWER_RAW_MAX = OUTPUTS[OUT.demanded_power_raw].max
#: torque (0.1 Nm) x rpm per 10 W, Q4: 10 W x 10 / (2 pi / 60) = 954.93 -> 15279 / 16
TORQUE_PER_POWER_Q4 = 15279
PROBABILITY_RAW_ONE = 1000
#: ring length for the lead and the command history
LEAD_HISTORY = HISTORY

# -- plausibility checks (bits of outputs[OUT.implausible]: each debounced) -----------
#: output speed vs vehicle speed
PLAUSIBILITY_SPEED = 1
#: engine speed vs actual ratio x output speed
PLAUSIBILITY_ENGINE = 2
#: actual ratio vs the commands through the actuator model (:func:`_actuator_band`)
PLAUSIBILITY_RATIO = 4
#: a speed moved faster than the vehicle can (:func:`_dynamics`)
PLAUSIBILITY_DYNAMICS = 8
PLAUSIBILITY_NAMES = ("output_vs_vehicle_speed", "engine_vs_ratio_speed",
                      "ratio_vs_command", "speed_dynamics")
#: state[ST.protect_output_*] before the first plausible inputs: no speed known yet
PROTECT_UNKNOWN = -1
#: the actuator model's ratios (ST.actuator_model_*) carry 8 fractional bits: raw x 256
MODEL_Q = 8


def new_memory(cal: np.ndarray) -> np.ndarray:
    """The step's memory for the calibration vector ``cal``, in its start-up state."""
    mem = np.zeros(memory_size(cal), dtype=np.int64)
    init(mem, cal)
    return mem


@jit
def init(mem: Any, cal: Any) -> None:
    """Start-up state: INIT, command and set-point at the initial ratio, p at its
    initial value, the classifier empty."""
    state = mem[MEM.state:MEM.classifier]
    state[:] = 0
    state[ST.tcu_state] = INIT
    state[ST.last_command] = cal[CAL.initial_ratio]
    state[ST.target_ratio] = cal[CAL.initial_ratio]
    state[ST.probability_q16] = div_round(cal[CAL.probability_initial] * Q16_ONE,
                                          PROBABILITY_RAW_ONE)
    state[ST.drive_mode] = MODE_NONE
    state[ST.window_ratio_min] = cal[CAL.ratio_min]
    state[ST.window_ratio_max] = cal[CAL.ratio_max]
    state[ST.protect_output_high] = PROTECT_UNKNOWN
    state[ST.protect_output_low] = PROTECT_UNKNOWN
    state[ST.dynamics_output_raw] = PROTECT_UNKNOWN
    state[ST.dynamics_vehicle_raw] = PROTECT_UNKNOWN
    state[ST.dynamics_engine_rpm] = PROTECT_UNKNOWN
    mem[MEM.target_history:MEM.queues] = cal[CAL.initial_ratio]
    classifier_init(mem[MEM.classifier:MEM.inputs], cal[CAL_VECTOR.classifier:CAL_VECTOR.tables])


# -- the parts of the step ------------------------------------------------------------
@jit
def _next_state(state: Any, inputs: Any, classifier_state: Any, cal: Any) -> int:
    """The TCU state of this step; resets timers and the classifier on a transition."""
    valid = inputs[IN.inputs_valid] != 0 and state[ST.faults] == 0
    recovery = cal[CAL.recovery_steps]
    if valid:
        if state[ST.valid_steps] < recovery:
            state[ST.valid_steps] += 1
    else:
        state[ST.valid_steps] = 0
    # a stranger on the bus: the link cannot be trusted (DEGRADED, no engine request);
    # the inputs' qualification, supervision and protection run on
    valid = valid and inputs[IN.id_conflict] == 0
    qualified = valid and state[ST.valid_steps] >= recovery
    old = state[ST.tcu_state]
    if inputs[IN.limp_home_request] != 0:
        new = LIMP_HOME
    elif old == INIT:
        new = RUN if valid else INIT
    elif old == RUN:
        new = RUN if valid else DEGRADED
    else:  # DEGRADED, or LIMP_HOME released
        new = RUN if qualified else DEGRADED
    if new != old:
        if new == DEGRADED:
            state[ST.degraded_steps] = 0 if old == RUN else cal[CAL.degraded_hold_steps]
        elif new == RUN:
            classifier_reset(classifier_state, cal[CAL_VECTOR.classifier:CAL_VECTOR.tables])
    return new


@jit
def _update_probability(state: Any, inputs: Any, cal: Any, old_mode: int,
                        evidence_age: int) -> None:
    """Target probability: the override, or in RUN the share of SPORTY in the
    driver's classified steps, a moving average updated once per block.

    Per block of ``block`` RUN steps with ``n`` classified (SPORTY or ECONOMY),
    ``s`` of them SPORTY: ``x = s / n`` (Q16), ``p += (x - p) * alpha * n /
    block``; ``alpha = block / horizon`` (Q16, <= 6554), so ``alpha * n <= 6554
    x 6000`` and ``(x - p) * alpha_n <= 65536 x 6554`` fit int32.

    A selection counts from when its evidence began (``probability.backdate``): when
    the classifier changes the mode from one classified mode to the other
    (``old_mode``, not forced), the steps since its evidence began (``evidence_age``,
    :func:`ecu.classifier._track_evidence`; at most the steps counted in the old mode
    since its own selection) were the new mode's, not the old one's.  The block moves them, ``b`` steps to SPORTY (+) or
    from it (-): ``p += alpha * b / block`` on top (``alpha * b <= 6554 x 13000``).
    Without it every sporty episode would count the 3 s the window needs to be calm
    again as sporty (docs/ARCHITECTURE.md).
    """
    override = inputs[IN.probability_override_raw]
    if override >= 0:
        override = sat(override, 0, PROBABILITY_RAW_ONE)
        state[ST.probability_q16] = div_round(override * Q16_ONE, PROBABILITY_RAW_ONE)
        return
    if state[ST.tcu_state] != RUN:
        return
    kc = cal[CAL_VECTOR.classifier:CAL_VECTOR.tables]
    most = kc[CLS_CAL.window_steps] + kc[CLS_CAL.dwell_steps]
    block = cal[CAL.probability_block_steps]
    mode = state[ST.drive_mode]
    if mode != old_mode:
        force = inputs[IN.force_mode]
        if (cal[CAL.probability_backdate] != 0 and old_mode != MODE_NONE
                and mode != MODE_NONE and force != MODE_ECONOMY and force != MODE_SPORTY):
            moved = min(evidence_age, state[ST.p_mode_steps])
            if mode != MODE_SPORTY:
                moved = -moved
            state[ST.p_block_backdated] = sat(state[ST.p_block_backdated] + moved,
                                              -(block + most), block + most)
        state[ST.p_mode_steps] = 0
    if mode != MODE_NONE:
        state[ST.p_block_classified] += 1
        if mode == MODE_SPORTY:
            state[ST.p_block_sporty] += 1
        if state[ST.p_mode_steps] < most:
            state[ST.p_mode_steps] += 1
    state[ST.p_block_steps] += 1
    if state[ST.p_block_steps] < block:
        return
    n = state[ST.p_block_classified]
    p = state[ST.probability_q16]
    if n > 0:
        x = div_round(state[ST.p_block_sporty] * Q16_ONE, n)
        alpha_n = div_round(cal[CAL.probability_alpha_q16] * n, block)
        p += shift_round((x - p) * alpha_n, 16)
    p += div_round(cal[CAL.probability_alpha_q16] * state[ST.p_block_backdated], block)
    state[ST.probability_q16] = sat(p, 0, Q16_ONE)
    state[ST.p_block_steps] = 0
    state[ST.p_block_sporty] = 0
    state[ST.p_block_classified] = 0
    state[ST.p_block_backdated] = 0


@jit
def _line_blend(state: Any, pedal_raw: int, cal: Any) -> int:
    """Both lines at the pedal and their blend by ``p``; the target in Q4 rpm.

    Q4 (1/16 rpm) until the ratio division: integer rpm would put up to 0.5 rpm
    of rounding into the ratio (0.0014 at ratio 2.8).
    """
    n = cal[CAL.line_points]
    xs = cal[CAL_VECTOR.tables:CAL_VECTOR.tables + n]
    # the control mode's pair (layout.TABLES): coordinated's over the power the pedal
    # asks, ratio-only's over the pedal as the engine's throttle
    first = CAL_VECTOR.tables + (n if cal[CAL.control_mode] == COORDINATED else 3 * n)
    sporty = cal[first:first + n]
    economy = cal[first + n:first + 2 * n]
    seg = table_segment(pedal_raw, xs)
    sporty_q4 = table_interp_scaled(pedal_raw, xs, sporty, seg, 4)
    economy_q4 = table_interp_scaled(pedal_raw, xs, economy, seg, 4)
    # p in Q12 here: p (<= 4096) x a Q4 speed difference (<= 128000) fits int32
    p_q12 = shift_round(state[ST.probability_q16], 4)
    target_q4 = economy_q4 + shift_round(p_q12 * (sporty_q4 - economy_q4), 12)
    state[ST.sporty_rpm] = shift_round(sporty_q4, 4)
    state[ST.economy_rpm] = shift_round(economy_q4, 4)
    state[ST.target_rpm] = shift_round(target_q4, 4)
    return target_q4


@jit
def _setpoint_engine_rate_q4(state: Any, cal: Any) -> int:
    """The set-point's engine-speed rate this step (Q4 rpm per step): economy's blended
    toward sporty's by p, in Q16; its fraction below Q4 is carried to the next step
    (``ST.setpoint_rate_remainder_q12``), so over rate-limited steps the set-point moves
    at the exact blended rate, as the float reference's does (rounding it each step
    would drift by up to 1/32 rpm per step).  ``p_q12 x 16000 <= 6.6e7``."""
    economy = cal[CAL.economy_setpoint_engine_rate_q4]
    p_q12 = shift_round(state[ST.probability_q16], 4)
    total = (economy << 12) + p_q12 * (cal[CAL.setpoint_engine_rate_q4] - economy) \
        + state[ST.setpoint_rate_remainder_q12]
    state[ST.setpoint_rate_remainder_q12] = total & 4095
    return total >> 12


@jit
def _target_ratio(state: Any, target_q4: int, output_speed_raw: int, pedal_raw: int,
                  entering: bool, cal: Any) -> int:
    """The engine speed target as a ratio; launch ratio, engine-speed rate, range and
    set-point rate.

    The engine-speed rate: the set-point's engine speed ``ST.setpoint_engine_speed_q4`` (Q4 rpm)
    moves toward the line's at most ``target_engine_rate`` per step, from the last
    one taken into what the ratio range reaches at this output speed
    (``ratio_min .. ratio_max x output``; seeded on entering RUN with the last
    command's): a line that jumps with the pedal is followed as fast as the engine
    can pay the inertia torque, a ratio at its limit does not hold it back, and
    at a steady line the ratio follows the output speed freely.  With the pedal
    released (``pedal_raw <= tipout_pedal``) it falls at most ``tipout_rate``: no
    faster than the engine's own drag slows it, so at a lift-off the engine's
    inertia does not drive the vehicle on against the driver.  The change this
    step commands, what the ratio range lets of it (``sat(n, n_lo, n_hi) - base``,
    at most the rate: zero at a ratio limit, where the vehicle moves the engine,
    not the TCU), is ``ST.inertia_speed_change_q4`` for the engine request's inertia feed-forward
    (:func:`_engine_request`).  ``ratio x output <= 5000 x 40000 = 2e8``; ``n x
    250 <= 8.2e5 x 250 = 2.1e8``."""
    output_speed_raw = sat(output_speed_raw, 0, OUTPUT_SPEED_RAW_MAX)
    per_rpm = RATIO_PER_RPM_PER_OUTPUT_RAW >> 4
    if entering:
        state[ST.setpoint_engine_speed_q4] = div_round(state[ST.target_ratio] * output_speed_raw,
                                                       per_rpm)
    if output_speed_raw < cal[CAL.launch_output_speed]:
        ratio_raw = cal[CAL.launch_ratio]
        state[ST.setpoint_engine_speed_q4] = div_round(ratio_raw * output_speed_raw, per_rpm)
        state[ST.inertia_speed_change_q4] = 0
    else:
        n_lo = div_round(cal[CAL.ratio_min] * output_speed_raw, per_rpm)
        n_hi = div_round(cal[CAL.ratio_max] * output_speed_raw, per_rpm)
        base = sat(state[ST.setpoint_engine_speed_q4], n_lo, n_hi)
        rate_n = _setpoint_engine_rate_q4(state, cal)
        fall = cal[CAL.tipout_engine_rate_q4] if pedal_raw <= cal[CAL.tipout_pedal_max] else rate_n
        n_q4 = sat(target_q4, base - fall, base + rate_n)
        state[ST.setpoint_engine_speed_q4] = n_q4
        # the engine-speed change this step commands (what the ratio range lets it)
        state[ST.inertia_speed_change_q4] = sat(n_q4, n_lo, n_hi) - base
        ratio_raw = div_round(n_q4 * per_rpm, output_speed_raw)
    ratio_raw = sat(ratio_raw, cal[CAL.ratio_min], cal[CAL.ratio_max])
    rate = cal[CAL.setpoint_rate]
    last = state[ST.target_ratio]
    ratio_raw = sat(ratio_raw, last - rate, last + rate)
    state[ST.target_ratio] = ratio_raw
    return ratio_raw


@jit
def _neutral_at_stop(state: Any, inputs: Any, outputs: Any, tcu_state: int, cal: Any) -> None:
    """Neutral at standstill (``OUT.neutral_request``, DBC ``TCU_Command.NeutralRequest``): in
    RUN, with the pedal at most ``pedal_max``, the brake at least ``brake_min`` and
    the output speed at most ``output_speed_max`` for ``delay`` steps in a row, the
    forward clutch is released if the target probability (``OUT.target_probability_raw``,
    set before this) is at most ``probability_max`` (a sporty driver's stops stay in
    drive), and stays released while standing; the step either stops, it is engaged
    again.
    ``ST.neutral_hold_steps`` is ``fill + 1`` while released and counts down after: while it is
    above 0 (released, and the ``fill`` steps after) the engine request asks 0 Nm
    (:func:`_engine_request`), the engine at idle until the clutch has filled and
    bites.  Outside RUN: engaged, no hold (the engine follows its own throttle map
    there anyway)."""
    pedal = sat(inputs[IN.pedal_raw], 0, PEDAL_RAW_MAX)
    brake = sat(inputs[IN.brake_raw], 0, PEDAL_RAW_MAX)
    output = sat(inputs[IN.output_speed_raw], 0, OUTPUT_SPEED_RAW_MAX)
    standing = (tcu_state == RUN and cal[CAL.neutral_enabled] != 0
                and pedal <= cal[CAL.neutral_pedal_max] and brake >= cal[CAL.neutral_brake_min]
                and output <= cal[CAL.neutral_output_speed_max])
    steps = state[ST.standing_steps] + 1 if standing else 0
    state[ST.standing_steps] = min(steps, cal[CAL.neutral_delay_steps])
    # released the step before (the hold at its top): it stays so while standing
    released = state[ST.neutral_hold_steps] == cal[CAL.neutral_fill_steps] + 1
    neutral = standing and steps >= cal[CAL.neutral_delay_steps] and (
        released or outputs[OUT.target_probability_raw] <= cal[CAL.neutral_probability_max])
    if neutral:  # the fill steps after the release still to come, counted from this one
        state[ST.neutral_hold_steps] = cal[CAL.neutral_fill_steps] + 1
    elif state[ST.neutral_hold_steps] > 0:
        state[ST.neutral_hold_steps] -= 1
    if tcu_state != RUN:
        state[ST.neutral_hold_steps] = 0
    outputs[OUT.neutral_request] = 1 if neutral else 0


@jit
def _demanded_power_10w(state: Any, pedal_raw: int, cal: Any) -> int:
    """The demand map: ``P_dem = x (1 + k (1 - x)) x power_max`` (10 W), ``x`` the
    pedal, ``k`` the economy map's progression blended toward the sporty's by p
    (Q12: ``k_q12 <= 100 x 4096``; ``k_q12 x (1000 - pedal) <= 4.1e8``; the
    factor ``<= 8192`` (Q12) times ``pedal x power_max / 1000 <= 20000``: int32)."""
    p_q12 = shift_round(state[ST.probability_q16], 4)
    economy = cal[CAL.economy_progression_pct]
    k_q12 = (economy << 12) + p_q12 * (cal[CAL.sporty_progression_pct] - economy)
    factor_q12 = 4096 + div_round(k_q12 * (PEDAL_RAW_MAX - pedal_raw), 100 * PEDAL_RAW_MAX)
    linear_10w = div_round(pedal_raw * cal[CAL.power_max_10w], PEDAL_RAW_MAX)
    return shift_round(linear_10w * factor_q12, 12)


@jit
def _engine_request(state: Any, inputs: Any, outputs: Any, tcu_state: int, cal: Any) -> None:
    """The engine torque request: ``P_dem = pedal x power_max`` (10 W), the torque
    ``P_dem x 954.93 / n`` (0.1 Nm; ``n`` the engine speed, at least
    ``min_speed``) plus the inertia torque of the engine-speed change the
    set-point commands (``J x dn/dt``, :func:`_target_ratio` ``ST.inertia_speed_change_q4``), taken
    through the actuator's first-order lag (``actuator_alpha``, the plant's
    documented 0.1 s: the engine follows the set-point that late) in
    ``ST.inertia_speed_change_lag_q8``
    (Q8 rpm per step), times ``J`` (``CAL.inertia_q8``, 0.1 Nm per Q4 rpm per step,
    Q8); both saturated to their signals' ranges (the plant's engine clamps
    further to its full-load curve, idle and governor); active in RUN only and
    only in the coordinated control mode (``CAL.control_mode``; else the engine
    follows its own throttle map from the pedal, the paper's ratio-only set-up).  ``pedal x power_max <= 1000 x
    20000``, ``P_dem x 15279 <= 2e4 x 15279``; ``|dn| <= 16000`` (Q4, the rate's
    bound): ``(dn << 4 - lag) x alpha <= 512000 x 1024 = 5.2e8``, ``dn x J_q8 <=
    16000 x 8378 = 1.3e8``: all fit int32."""
    pedal_raw = sat(inputs[IN.pedal_raw], 0, PEDAL_RAW_MAX)
    power_10w = _demanded_power_10w(state, pedal_raw, cal)
    speed = sat(inputs[IN.engine_speed_raw], cal[CAL.request_min_engine_speed],
                ENGINE_SPEED_RPM_MAX)
    torque = div_round(power_10w * TORQUE_PER_POWER_Q4, speed << 4)
    if tcu_state == RUN:
        f = state[ST.inertia_speed_change_lag_q8]
        change = state[ST.inertia_speed_change_q4] << 4
        f = f + shift_round((change - f) * cal[CAL.actuator_alpha_q10], 10)
        state[ST.inertia_speed_change_lag_q8] = f
        torque += shift_round(shift_round(f, 4) * cal[CAL.inertia_q8], 8)
        if state[ST.neutral_hold_steps] > 0:  # the forward clutch released or filling: idle
            torque = 0
    active = tcu_state == RUN and cal[CAL.control_mode] == COORDINATED
    outputs[OUT.control_mode] = cal[CAL.control_mode]
    outputs[OUT.engine_torque_request_raw] = sat(torque, 0, TORQUE_REQUEST_RAW_MAX) if active else 0
    power = sat(div_round(power_10w, 10), 0, POWER_RAW_MAX)
    outputs[OUT.demanded_power_raw] = power if active else 0
    outputs[OUT.engine_request_active] = 1 if active else 0


@jit
def _lead(state: Any, targets: Any, ratio_raw: int, cal: Any) -> None:
    """The set-point's change over the actuator lag (``lead_steps``), from the ring."""
    i = state[ST.target_history_index] + 1
    if i == LEAD_HISTORY:
        i = 0
    state[ST.target_history_index] = i
    targets[i] = ratio_raw
    j = i - cal[CAL.lead_steps]
    if j < 0:
        j += LEAD_HISTORY
    state[ST.lead] = ratio_raw - targets[j]


@jit
def _pi(state: Any, target_raw: int, actual_raw: int, entering: bool, cal: Any,
        outputs: Any) -> int:
    """PI with feed-forward, anti-windup and bumpless start; returns the command.
    ``u`` stays within the engine-protection window (:func:`_protection`), which
    lies within the ratio range."""
    last = state[ST.last_command]
    limit = cal[CAL.integral_limit]
    ratio_min = state[ST.window_ratio_min]
    ratio_max = state[ST.window_ratio_max]
    error = target_raw - sat(actual_raw, 0, RATIO_RAW_MAX)
    p_term = shift_round(cal[CAL.kp_q8] * error, 8)
    # feed-forward: the target plus a lead for the actuator lag (|lead| <= 50 x rate)
    feed = target_raw + state[ST.lead]
    held = state[ST.integral]
    if entering:  # bumpless: the integral takes what makes u equal the last command
        i_term = sat(last - feed - p_term, -limit, limit)
        integral = i_term * Q16_ONE
        held = integral
    else:
        integral = sat(held + cal[CAL.ki_q16] * error, -limit * Q16_ONE, limit * Q16_ONE)
        i_term = shift_round(integral, 16)
    # anti-windup: the integral may only take what keeps u within the ratio range
    i_lo = ratio_min - feed - p_term
    i_hi = ratio_max - feed - p_term
    if i_term < i_lo or i_term > i_hi:  # the integral limit wins over the range
        i_term = sat(sat(i_term, i_lo, i_hi), -limit, limit)
        integral = i_term * Q16_ONE
    u = sat(feed + p_term + i_term, ratio_min, ratio_max)
    rate = cal[CAL.command_rate]
    command = sat(u, last - rate, last + rate)
    if command != u:  # rate limit active: no integration this step (clamping anti-windup)
        integral = held
        i_term = shift_round(integral, 16)
    state[ST.integral] = integral
    outputs[OUT.p_term_raw] = p_term
    outputs[OUT.i_term_raw] = i_term
    return command


@jit
def _run(mem: Any, cal: Any, entering: bool) -> int:
    """The RUN step: classifier, probability, lines, target ratio, lead, PI."""
    state = mem[MEM.state:MEM.classifier]
    inputs = mem[MEM.inputs:MEM.outputs]
    targets = mem[MEM.target_history:MEM.command_history]
    cap = cal[CAL_VECTOR.classifier + CLS_CAL.queue_capacity]
    q_steps = mem[MEM.queues:MEM.queues + N_QUEUES * cap].reshape((N_QUEUES, cap))
    values_at = MEM.queues + N_QUEUES * cap
    q_values = mem[values_at:values_at + N_QUEUES * cap].reshape((N_QUEUES, cap))
    if entering:
        state[ST.target_ratio] = state[ST.last_command]
    pedal_raw = sat(inputs[IN.pedal_raw], 0, PEDAL_RAW_MAX)
    classifier = mem[MEM.classifier:MEM.inputs]
    old_mode = state[ST.drive_mode]
    state[ST.drive_mode] = classify(classifier, cal[CAL_VECTOR.classifier:CAL_VECTOR.tables],
                                    q_steps, q_values, pedal_raw, inputs[IN.force_mode], old_mode)
    _update_probability(state, inputs, cal, old_mode, classifier[CLS.evidence_age])
    target_q4 = _line_blend(state, pedal_raw, cal)
    target_raw = _target_ratio(state, target_q4, inputs[IN.output_speed_raw], pedal_raw,
                               entering, cal)
    _lead(state, targets, target_raw, cal)
    if entering:  # bumpless: no lead from the history before RUN
        targets[:] = target_raw
        state[ST.lead] = 0
    return _pi(state, target_raw, inputs[IN.actual_ratio_raw], entering, cal,
               mem[MEM.outputs:MEM.target_history])


@jit
def _fallback(state: Any, inputs: Any, outputs: Any, tcu_state: int, cal: Any) -> int:
    """INIT: hold; DEGRADED: hold (as long as a stranger is on the bus with the inputs
    valid), then ramp to the safe ratio; LIMP_HOME: ramp.
    What is held and the safe ratio are taken into the engine-protection window
    first (:func:`_protection`): the nearest ratio to them that neither
    over-speeds nor lugs the engine at the last plausible output speed."""
    last = state[ST.last_command]
    rate = cal[CAL.command_rate]
    lo = state[ST.window_ratio_min]
    hi = state[ST.window_ratio_max]
    if tcu_state == INIT:
        goal = last
    elif tcu_state == DEGRADED and state[ST.degraded_steps] < cal[CAL.degraded_hold_steps]:
        # a stranger on the bus with valid inputs: the hold lasts while it does (the
        # safe ratio is for lost inputs; at a creep it would move the bus)
        if inputs[IN.id_conflict] == 0 or inputs[IN.inputs_valid] == 0:
            state[ST.degraded_steps] += 1
        goal = last
    else:
        goal = cal[CAL.safe_ratio]
    command = sat(sat(goal, lo, hi), last - rate, last + rate)
    state[ST.target_ratio] = command
    state[ST.inertia_speed_change_q4] = 0
    state[ST.inertia_speed_change_lag_q8] = 0
    state[ST.integral] = 0
    outputs[OUT.p_term_raw] = 0
    outputs[OUT.i_term_raw] = 0
    return command


@jit
def _check(state: Any, cell: int, failing: bool, steps: int) -> bool:
    """Debounce of one check: True once it failed ``steps`` steps in a row."""
    if failing:
        if state[cell] < steps:
            state[cell] += 1
    else:
        state[cell] = 0
    return state[cell] >= steps


@jit
def _command_envelope(state: Any, commands: Any, cal: Any) -> tuple[int, int]:
    """(min, max) of the last ``ratio_delay + 1`` ratio commands (ring): what the
    actuator may be receiving now, for any transport delay of 0 .. ``ratio_delay``
    steps (the last command is the one of the step before)."""
    i = state[ST.command_history_index]
    lo = commands[i]
    hi = lo
    for _ in range(cal[CAL.ratio_delay_steps]):
        i -= 1
        if i < 0:
            i += LEAD_HISTORY
        c = commands[i]
        if c < lo:
            lo = c
        if c > hi:
            hi = c
    return lo, hi


@jit
def _actuator(model_q8: int, goal_raw: int, cal: Any) -> int:
    """One 10 ms step of the CVT actuator's documented dynamics (Q8 raw ratio):
    the first-order lag (``actuator_alpha``), then the rate limit."""
    # |goal - model| <= 5000 x 256, alpha <= 1024: the product fits int32
    delta = shift_round((goal_raw * (1 << MODEL_Q) - model_q8) * cal[CAL.actuator_alpha_q10], 10)
    rate = cal[CAL.actuator_rate] * (1 << MODEL_Q)
    return sat(model_q8 + sat(delta, -rate, rate), 0, RATIO_RAW_MAX * (1 << MODEL_Q))


@jit
def _actuator_band(state: Any, commands: Any, actual_raw: int, cal: Any) -> tuple[int, int]:
    """The band ``[lo, hi]`` (raw) the actual ratio must lie in, tolerance included.

    Two runs of the actuator model (:func:`_actuator`): one driven by the lowest,
    one by the highest of the commands it may be receiving (:func:`_command_envelope`).
    The model is monotone (a higher input never gives a lower output), so for any
    transport delay within ``ratio_delay`` -- even one that varies from step to
    step -- the modelled ratio lies between the two.  The band reaches on to the
    command on its side (an actuator may be faster than modelled: a late TCU step
    gives it more time), not beyond: an actuator slower than its dynamics (stuck,
    frozen, a wrong value held) or one overshooting leaves it.  Seeded with the
    actual ratio on the first step of valid inputs (``ST.actuator_model_seeded``)."""
    env_lo, env_hi = _command_envelope(state, commands, cal)
    if state[ST.actuator_model_seeded] == 0:
        state[ST.actuator_model_seeded] = 1
        state[ST.actuator_model_low_q8] = actual_raw * (1 << MODEL_Q)
        state[ST.actuator_model_high_q8] = actual_raw * (1 << MODEL_Q)
    else:
        state[ST.actuator_model_low_q8] = _actuator(state[ST.actuator_model_low_q8], env_lo, cal)
        state[ST.actuator_model_high_q8] = _actuator(state[ST.actuator_model_high_q8], env_hi, cal)
    lo = shift_round(state[ST.actuator_model_low_q8], MODEL_Q)
    hi = shift_round(state[ST.actuator_model_high_q8], MODEL_Q)
    if env_lo < lo:
        lo = env_lo
    if env_hi > hi:
        hi = env_hi
    tol = cal[CAL.ratio_tolerance]
    return lo - tol, hi + tol


@jit
def _within_physics(state: Any, value: int, anchor_cell: int, fall_cell: int, rise_cell: int,
                    same_cell: int, fall: int, rise: int, tolerance: int, limit: int,
                    accept: bool, hold: int) -> bool:
    """One signal against what the vehicle can do since its last plausible value: its
    allowances grow by this step's ``fall`` and ``rise`` (saturating at ``limit``), the
    value must lie in ``[anchor - fallen - tolerance, anchor + risen + tolerance]``; a value
    inside becomes the new anchor (allowances 0) if ``accept`` (the speeds' cross-checks
    pass too), one outside leaves the anchor where it was, so a lie stays outside until
    the vehicle could really have got there, and a lie the cross-checks see through
    never becomes the anchor the truth is measured against when it returns.  A value
    equal to the anchor for up to ``hold`` steps in a row (every speed of its frame equal:
    ``hold`` 0 otherwise) keeps the allowances growing
    (``same_cell`` counts them): a frame lost or late repeats its values until the
    receive timeout, and the next one has moved that many steps' worth.
    ``value < 0``: no sample this step (only the allowances grow)."""
    anchor = state[anchor_cell]
    if anchor < 0:
        if value >= 0:
            state[anchor_cell] = value
        return True
    fallen = sat(state[fall_cell] + fall, 0, limit)
    risen = sat(state[rise_cell] + rise, 0, limit)
    state[fall_cell] = fallen
    state[rise_cell] = risen
    if value < 0:
        return True
    if value < anchor - fallen - tolerance or value > anchor + risen + tolerance:
        return False
    if not accept:
        return True
    if value == anchor and state[same_cell] < hold:
        state[same_cell] += 1
        return True
    state[anchor_cell] = value
    state[fall_cell] = 0
    state[rise_cell] = 0
    state[same_cell] = 0
    return True


@jit
def _dynamics(state: Any, output_raw: int, expected_raw: int, engine_rpm: int, brake_raw: int,
              accept: bool, cal: Any) -> bool:
    """Physics: each speed signal moves from its last plausible value (``ST.dynamics_*``)
    at most as fast as the vehicle can (output speed raw per step: ``dynamics_rise``
    up, ``dynamics_coast_fall`` plus ``dynamics_brake_fall`` x the brake down, the
    brake the higher of this and the last step's; the engine ``dynamics_engine_rate``
    either way).  True when all three do.  The output speed and the vehicle speed's
    (``expected_raw``, in output speed raw) have one bound each, as one axle.
    ``output_raw < 0``: the inputs are invalid this step; the allowances grow as at
    full brake.  ``brake (<= 1000) x brake_fall (<= 1000)`` fits int32."""
    if output_raw < 0:
        brake = PEDAL_RAW_MAX
    else:
        brake = brake_raw if brake_raw > state[ST.dynamics_last_brake] else state[ST.dynamics_last_brake]
        state[ST.dynamics_last_brake] = brake_raw
    fall = cal[CAL.dynamics_coast_fall] + div_round(brake * cal[CAL.dynamics_brake_fall],
                                                    PEDAL_RAW_MAX)
    rise = cal[CAL.dynamics_rise]
    tol = cal[CAL.dynamics_speed_tolerance]
    state[ST.dynamics_fall_step] = fall + tol
    hold = cal[CAL.dynamics_hold_steps]
    # output and engine speed come in one frame (PLANT_Powertrain): held, both repeat
    hold_powertrain = hold
    if output_raw != state[ST.dynamics_output_raw] or engine_rpm != state[ST.dynamics_engine_rpm]:
        hold_powertrain = 0
    ok = _within_physics(state, output_raw, ST.dynamics_output_raw, ST.dynamics_output_fall,
                         ST.dynamics_output_rise, ST.dynamics_output_same, fall, rise, tol,
                         OUTPUT_SPEED_RAW_MAX, accept, hold_powertrain)
    ok_vehicle = _within_physics(state, expected_raw, ST.dynamics_vehicle_raw,
                                 ST.dynamics_vehicle_fall, ST.dynamics_vehicle_rise,
                                 ST.dynamics_vehicle_same, fall, rise, tol,
                                 OUTPUT_SPEED_RAW_MAX, accept, hold)
    rate = cal[CAL.dynamics_engine_rate]
    ok_engine = _within_physics(state, engine_rpm, ST.dynamics_engine_rpm,
                                ST.dynamics_engine_move, ST.dynamics_engine_move,
                                ST.dynamics_engine_same, rate, rate,
                                cal[CAL.dynamics_engine_tolerance], ENGINE_SPEED_RPM_MAX, accept,
                                hold_powertrain)
    return ok and ok_vehicle and ok_engine


@jit
def supervise(state: Any, inputs: Any, commands: Any, cal: Any) -> int:
    """Plausibility of inputs whose frames passed every receive check; returns the
    checks failing in this step (``PLAUSIBILITY_*`` bits, not debounced) and keeps
    the debounced ones in ``ST.faults`` (any of them: the inputs count as invalid).

    * output speed vs vehicle speed: ``|output - vehicle x K| <= tolerance``;
    * engine speed vs turbine speed ``ratio x output``: at most ``below`` under it
      (overrun slip), ``above`` over it (converter slip up to stall);
    * actual ratio vs the commands through the actuator's dynamics and a bounded
      transport delay (:func:`_actuator_band`), debounced ``ratio_debounce``;
      stale, replayed, delayed or frozen frames and a stuck actuator fail it
      once the command has moved away from them.

    * physics (:func:`_dynamics`): output, vehicle and engine speed each move from
      their last plausible values no faster than the vehicle can accelerate and
      brake; a jump (to 0, a fraction or a multiple, a replay) fails at once and
      stays failing until the vehicle could really have got there.

    With invalid inputs nothing is checked (their frames are missing anyway),
    and the actuator model is seeded again when they return; the physics'
    allowances grow meanwhile (the vehicle moves on).
    """
    if inputs[IN.inputs_valid] == 0:
        state[ST.debounce_speed] = 0
        state[ST.debounce_engine] = 0
        state[ST.debounce_ratio] = 0
        state[ST.debounce_dynamics] = 0
        state[ST.faults] = 0
        state[ST.actuator_model_seeded] = 0
        _dynamics(state, -1, -1, -1, 0, False, cal)
        return 0
    output_raw = sat(inputs[IN.output_speed_raw], 0, OUTPUT_SPEED_RAW_MAX)
    vehicle_raw = sat(inputs[IN.vehicle_speed_raw], 0, VEHICLE_SPEED_RAW_MAX)
    engine_rpm = sat(inputs[IN.engine_speed_raw], 0, ENGINE_SPEED_RPM_MAX)
    actual_raw = sat(inputs[IN.actual_ratio_raw], 0, RATIO_RAW_MAX)
    expected_raw = shift_round(vehicle_raw * cal[CAL.output_per_vehicle_speed_q12], 12)
    # actual ratio (0.001) x output speed (0.25 rpm): turbine rpm
    turbine_rpm = div_round(actual_raw * output_raw, RATIO_PER_RPM_PER_OUTPUT_RAW)
    lo, hi = _actuator_band(state, commands, actual_raw, cal)
    failing = 0
    if abs(output_raw - expected_raw) > cal[CAL.output_speed_tolerance]:
        failing |= PLAUSIBILITY_SPEED
    if (engine_rpm < turbine_rpm - cal[CAL.engine_below_turbine_rpm]
            or engine_rpm > turbine_rpm + cal[CAL.engine_above_turbine_rpm]):
        failing |= PLAUSIBILITY_ENGINE
    if actual_raw < lo or actual_raw > hi:
        failing |= PLAUSIBILITY_RATIO
    brake_raw = sat(inputs[IN.brake_raw], 0, PEDAL_RAW_MAX)
    accept = (failing & (PLAUSIBILITY_SPEED | PLAUSIBILITY_ENGINE)) == 0
    if not _dynamics(state, output_raw, sat(expected_raw, 0, OUTPUT_SPEED_RAW_MAX), engine_rpm,
                     brake_raw, accept, cal):
        failing |= PLAUSIBILITY_DYNAMICS
    faults = 0
    debounce = cal[CAL.debounce_steps]
    if _check(state, ST.debounce_speed, (failing & PLAUSIBILITY_SPEED) != 0, debounce):
        faults |= PLAUSIBILITY_SPEED
    if _check(state, ST.debounce_engine, (failing & PLAUSIBILITY_ENGINE) != 0, debounce):
        faults |= PLAUSIBILITY_ENGINE
    if _check(state, ST.debounce_ratio, (failing & PLAUSIBILITY_RATIO) != 0,
              cal[CAL.ratio_debounce_steps]):
        faults |= PLAUSIBILITY_RATIO
    if _check(state, ST.debounce_dynamics, (failing & PLAUSIBILITY_DYNAMICS) != 0, debounce):
        faults |= PLAUSIBILITY_DYNAMICS
    state[ST.faults] = faults
    return failing


@jit
def _protection(state: Any, inputs: Any, failing: int, cal: Any) -> None:
    """The engine-protection window ``[ST.window_ratio_min, ST.window_ratio_max]`` for this step.

    The output speed it is computed for: with inputs that have passed every
    check for the recovery time (``ST.valid_steps``, as the state machine
    counts them), the higher (for the over-speed limit) and the lower (for the
    lug limit) of the output speed and the vehicle speed's; with valid inputs
    that fail a check or are not qualified again yet, the last plausible ones
    widened by the new values (the higher only rises, the lower only falls:
    whichever signal lies, stale or replayed, the engine is protected); with
    invalid inputs the last ones, held.  Whenever the speed is not known, the
    higher one rises by what the vehicle can gain in a step
    (``max_output_speed_rise``): the vehicle may be accelerating meanwhile.
    Before the first valid inputs since start-up (``PROTECT_UNKNOWN``) there is no
    estimate and nothing rises: the vehicle starts at rest, and an estimate
    growing from power-on would narrow the window to the bottom of the range
    after a few seconds without a plant; the first valid inputs set it.
    Trusted again, the higher one falls at most by what the vehicle can brake in a
    step (``ST.dynamics_fall_step``, :func:`_dynamics`): whatever the signals then
    agree on, the over-speed limit opens only as fast as the vehicle could slow down.

    ``hi = limit_rpm / output``, ``lo = min_rpm / output`` as raw ratios, in the
    ratio range (``lo`` only above ``min_speed_above_output``); where both cannot
    hold, the over-speed limit wins.
    """
    _protection_speeds(state, inputs, failing, cal)
    _protection_window(state, cal)


@jit
def _protection_speeds(state: Any, inputs: Any, failing: int, cal: Any) -> None:
    """The output speeds the window is computed for (:func:`_protection`):
    ``ST.protect_output_high`` / ``ST.protect_output_low``."""
    trusted = False
    known = state[ST.protect_output_high] != PROTECT_UNKNOWN
    if inputs[IN.inputs_valid] != 0:
        output_raw = sat(inputs[IN.output_speed_raw], 0, OUTPUT_SPEED_RAW_MAX)
        vehicle_raw = sat(inputs[IN.vehicle_speed_raw], 0, VEHICLE_SPEED_RAW_MAX)
        expected_raw = sat(shift_round(vehicle_raw * cal[CAL.output_per_vehicle_speed_q12], 12), 0,
                           OUTPUT_SPEED_RAW_MAX)
        high = output_raw if output_raw > expected_raw else expected_raw
        low = output_raw if output_raw < expected_raw else expected_raw
        qualified = state[ST.valid_steps] >= cal[CAL.recovery_steps]
        if failing == 0 and state[ST.faults] == 0 and qualified:
            trusted = True
            if known:
                # the vehicle cannot lose more speed in a step than it can brake: the
                # over-speed bound (and with it the window) opens no faster, whatever
                # the signals now agree on
                floor = state[ST.protect_output_high] - state[ST.dynamics_fall_step]
                if high < floor:
                    high = floor
            state[ST.protect_output_high] = high
            state[ST.protect_output_low] = low
        elif not known:  # the first valid inputs: the estimate (both signals' extremes)
            state[ST.protect_output_high] = high
            state[ST.protect_output_low] = low
        else:
            if high > state[ST.protect_output_high]:
                state[ST.protect_output_high] = high
            if low < state[ST.protect_output_low]:
                state[ST.protect_output_low] = low
    if not trusted and known:
        # unknown speed: it may have risen at most as fast as the vehicle accelerates
        risen = state[ST.protect_output_high] + cal[CAL.output_speed_rise_max]
        state[ST.protect_output_high] = sat(risen, 0, OUTPUT_SPEED_RAW_MAX)


@jit
def _protection_window(state: Any, cal: Any) -> None:
    """The ratio window those speeds allow (:func:`_protection`):
    ``ST.window_ratio_min`` .. ``ST.window_ratio_max``."""
    ratio_min = cal[CAL.ratio_min]
    ratio_max = cal[CAL.ratio_max]
    high = state[ST.protect_output_high]
    low = state[ST.protect_output_low]
    hi = ratio_max
    if high > 0:
        hi = sat(div_round(cal[CAL.engine_limit_rpm] * RATIO_PER_RPM_PER_OUTPUT_RAW, high),
                 ratio_min, ratio_max)
    lo = ratio_min  # at crawl speed the converter is open: no lug limit
    if low >= cal[CAL.engine_min_above_output_speed]:
        lo = sat(div_round(cal[CAL.engine_min_rpm] * RATIO_PER_RPM_PER_OUTPUT_RAW, low),
                 ratio_min, ratio_max)
    if lo > hi:
        lo = hi
    state[ST.window_ratio_min] = lo
    state[ST.window_ratio_max] = hi


@jit
def tcu_step(mem: Any, cal: Any) -> None:
    """One 10 ms step on ``mem`` (state, inputs -> outputs) with calibration ``cal``."""
    state = mem[MEM.state:MEM.classifier]
    inputs = mem[MEM.inputs:MEM.outputs]
    outputs = mem[MEM.outputs:MEM.target_history]
    commands = mem[MEM.command_history:MEM.queues]
    failing = supervise(state, inputs, commands, cal)
    _protection(state, inputs, failing, cal)
    old_state = state[ST.tcu_state]
    new = _next_state(state, inputs, mem[MEM.classifier:MEM.inputs], cal)
    state[ST.tcu_state] = new
    if new == RUN:
        command = _run(mem, cal, old_state != RUN)
        target_raw = state[ST.target_ratio]
    else:
        _update_probability(state, inputs, cal, state[ST.drive_mode], 0)
        command = _fallback(state, inputs, outputs, new, cal)
        target_raw = command
    command = sat(command, cal[CAL.ratio_min], cal[CAL.ratio_max])
    state[ST.last_command] = command
    i = state[ST.command_history_index] + 1
    if i == LEAD_HISTORY:
        i = 0
    state[ST.command_history_index] = i
    commands[i] = command
    outputs[OUT.ratio_command_raw] = command
    outputs[OUT.target_ratio_raw] = target_raw
    outputs[OUT.target_engine_speed_raw] = state[ST.target_rpm]
    outputs[OUT.sporty_engine_speed_raw] = state[ST.sporty_rpm]
    outputs[OUT.economy_engine_speed_raw] = state[ST.economy_rpm]
    outputs[OUT.target_probability_raw] = shift_round(
        state[ST.probability_q16] * PROBABILITY_RAW_ONE, 16)
    outputs[OUT.drive_mode] = state[ST.drive_mode]
    outputs[OUT.tcu_state] = new
    outputs[OUT.implausible] = state[ST.faults]
    outputs[OUT.ratio_limit_min_raw] = state[ST.window_ratio_min]
    outputs[OUT.ratio_limit_max_raw] = state[ST.window_ratio_max]
    _neutral_at_stop(state, inputs, outputs, new, cal)
    _engine_request(state, inputs, outputs, new, cal)


# -- the same step for Python callers -------------------------------------------------
@dataclass(slots=True)
class TcuInputs:
    """Raw inputs of one step (DBC scalings), plus supervision and bench flags;
    the fields as declared in :data:`ecu.layout.INPUTS`."""

    pedal_raw: int = 0
    brake_raw: int = 0
    vehicle_speed_raw: int = 0
    engine_speed_raw: int = 0
    actual_ratio_raw: int = 0
    output_speed_raw: int = 0
    inputs_valid: bool = False
    #: 0 = classifier, 1 = economy, 2 = sporty
    force_mode: int = 0
    #: -1 = none, else p fixed at this value (0.001)
    probability_override_raw: int = -1
    limp_home_request: bool = False
    #: a stranger on the bus (the TCU's own IDs from someone else, a second sender of a
    #: plant frame) within the last second: DEGRADED, the engine request off
    id_conflict: bool = False


@dataclass(slots=True)
class TcuOutputs:
    """Raw outputs of one step (DBC scalings) and the PI terms for logging; the
    fields as declared in :data:`ecu.layout.OUTPUTS`."""

    ratio_command_raw: int = 0
    target_ratio_raw: int = 0
    target_engine_speed_raw: int = 0
    sporty_engine_speed_raw: int = 0
    economy_engine_speed_raw: int = 0
    target_probability_raw: int = 0
    drive_mode: int = MODE_NONE
    tcu_state: int = INIT
    #: the engine torque request (0.1 Nm), the demanded power (0.1 kW), active (0/1)
    engine_torque_request_raw: int = 0
    demanded_power_raw: int = 0
    engine_request_active: int = 0
    #: neutral at standstill: the forward clutch released (0/1)
    neutral_request: int = 0
    #: how the engine is led: COORDINATED 0, RATIO_ONLY 1
    control_mode: int = 0
    p_term_raw: int = 0
    i_term_raw: int = 0
    #: the plausibility checks failing (debounced), ``PLAUSIBILITY_*`` bits
    implausible: int = 0
    #: the engine-protection window the command was kept in (raw 0.001)
    ratio_limit_min_raw: int = 0
    ratio_limit_max_raw: int = 0


INPUT_FIELDS = tuple(f.name for f in fields(TcuInputs))
OUTPUT_FIELDS = tuple(f.name for f in fields(TcuOutputs))
# the fields are the declared cells, in their order (ecu.layout)
assert INPUT_FIELDS == IN._fields and OUTPUT_FIELDS == OUT._fields
_input_values = attrgetter(*INPUT_FIELDS)
_set_outputs = TcuOutputs.__init__
#: the inputs' cells in ``mem`` as C ``int64_t[N_INPUTS]``: writing a tuple of ints there
#: with ``struct`` costs half of a numpy slice assignment
_INPUTS = struct.Struct(f"@{N_INPUTS}q")
_pack_inputs = _INPUTS.pack_into


class TcuState:
    """The step's memory and calibration vector for one :class:`Calibration`."""

    __slots__ = ("cal", "calv", "mem", "inp", "out", "buffer")

    def __init__(self, cal: Calibration) -> None:
        self.cal = cal
        self.calv = calibration_vector(cal)
        self.mem = new_memory(self.calv)
        #: views into mem
        self.inp = self.mem[MEM.inputs:MEM.outputs]
        self.out = self.mem[MEM.outputs:MEM.target_history]
        self.buffer = self.mem.data

    def write_inputs(self, values: Sequence[int]) -> None:
        """The inputs of the next step, in the declared order (ints or bools)."""
        _pack_inputs(self.buffer, MEM.inputs * 8, *values)

    def inputs(self) -> TcuInputs:
        """The inputs of the last step (a new object)."""
        inputs = TcuInputs(*self.inp.tolist())
        inputs.inputs_valid = bool(inputs.inputs_valid)
        inputs.limp_home_request = bool(inputs.limp_home_request)
        inputs.id_conflict = bool(inputs.id_conflict)
        return inputs

    def outputs(self) -> TcuOutputs:
        """The outputs of the last step (a new object)."""
        return TcuOutputs(*self.out.tolist())


def new_state(cal: Calibration) -> TcuState:
    """A state in INIT, command at the initial ratio, p at its initial value."""
    return TcuState(cal)


def step(state: TcuState, inputs: TcuInputs, cal: Calibration,
         outputs: TcuOutputs) -> TcuOutputs:
    """:func:`tcu_step` on ``state`` (made for ``cal``) from ``inputs``; the outputs
    written into ``outputs``, which is returned."""
    if cal is not state.cal:
        raise ValueError("the state was made for another calibration")
    _pack_inputs(state.buffer, MEM.inputs * 8, *_input_values(inputs))
    tcu_step(state.mem, state.calv)
    _set_outputs(outputs, *state.out.tolist())
    return outputs
