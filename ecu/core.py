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
   horizon`` (Q16); a block without a classified step leaves ``p`` alone;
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
output speed, actual ratio vs the commands through a model of the actuator), each debounced; a fault
counts as invalid inputs.  Then the engine-protection window
(:func:`_protection`): in every state the command keeps the turbine speed at
most ``engine.limit_rpm`` and (above crawl speed) at least
``engine.min_speed_rpm`` at the last plausible output speed.

States: INIT (command = initial ratio) -> RUN once inputs are valid ->
DEGRADED in the same step the inputs turn invalid (hold the last command for
``degraded_hold_ms``, then ramp to ``safe_ratio_raw``, both taken into the
protection window) -> RUN after the inputs
were valid for ``recovery_qualification_ms`` without a break.  LIMP_HOME while
``limp_home_request``: ramp to the safe ratio; when released, RUN if the
inputs are qualified, else DEGRADED (hold time already spent).  In every state
the command stays in ``[ratio.min_raw, ratio.max_raw]`` and moves at most
``ratio.rate_limit_raw_per_step`` per step.

Memory: everything the step reads and writes is one ``int64`` vector ``mem``
(:func:`new_memory`): the scalar state (``ST_*``), the classifier's state
(:mod:`ecu.classifier` ``C_*``), the inputs (``IN_*``), the outputs
(``OUT_*``), the lead's ring and the classifier's queues, at the offsets
``M_*``; the calibration is a second vector ``calv``
(:func:`calibration_vector`: ``K_*``, the classifier's ``KC_*``, the target
lines).  Two arguments only: numba checks each argument's type on every
call.  :class:`TcuState` (memory and calibration vector), :func:`new_state`
and :func:`step` with :class:`TcuInputs` / :class:`TcuOutputs` are the same
step for Python callers.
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
    N_C,
    N_KC,
    N_Q,
    classifier_calibration,
    classifier_init,
    classifier_reset,
    classify,
    queue_columns,
)
from ecu.fixed import Q16_ONE, div_round, sat, shift_round, table_interp_scaled, table_segment

__all__ = [
    "DEGRADED", "INIT", "LIMP_HOME", "MODE_ECONOMY", "MODE_NONE", "MODE_SPORTY", "RUN",
    "TcuInputs", "TcuOutputs", "TcuState", "new_state", "step", "tcu_step",
]

# -- TCU states --------------------------------------------------------------------
INIT = 0
RUN = 1
DEGRADED = 2
LIMP_HOME = 3

#: raw ratio (0.001) = rpm / (output_speed_raw * 0.25 rpm) * 1000
RATIO_PER_RPM_PER_OUTPUT_RAW = 4000
RATIO_RAW_MAX = 5000
OUTPUT_SPEED_RAW_MAX = 40000
VEHICLE_SPEED_RAW_MAX = 25000
ENGINE_SPEED_RPM_MAX = 10000
#: engine torque request, raw 0.1 Nm (the DBC signal's range 0 .. 800 Nm)
TORQUE_REQUEST_RAW_MAX = 8000
#: demanded power, raw 0.1 kW (the DBC signal's range 0 .. 400 kW)
POWER_RAW_MAX = 4000
#: torque (0.1 Nm) x rpm per 10 W, Q4: 10 W x 10 / (2 pi / 60) = 954.93 -> 15279 / 16
TORQUE_PER_POWER_Q4 = 15279
PEDAL_RAW_MAX = 1000
PROBABILITY_RAW_ONE = 1000
#: ring length for the lead: lead_steps <= 50 (calibration bound)
LEAD_HISTORY = 51

# -- inputs (raw DBC units, then supervision and bench) ------------------------------
(IN_PEDAL, IN_BRAKE, IN_VEHICLE_SPEED, IN_ENGINE_SPEED, IN_ACTUAL_RATIO, IN_OUTPUT_SPEED,
 IN_VALID, IN_FORCE_MODE, IN_PROBABILITY_OVERRIDE, IN_LIMP_HOME) = range(10)
N_IN = 10
#: the DBC signals of the inputs IN_PEDAL .. IN_OUTPUT_SPEED, in that order
#: (bound by name in :mod:`ecu.node`)
INPUT_SIGNALS = (
    "PLANT_Driver.PedalPosition", "PLANT_Driver.BrakePosition", "PLANT_Driver.VehicleSpeed",
    "PLANT_Powertrain.EngineSpeed", "PLANT_Powertrain.ActualRatio",
    "PLANT_Powertrain.OutputSpeed",
)

# -- outputs (raw DBC units, then the PI terms, supervision and limits for logging) --
(OUT_RATIO_COMMAND, OUT_TARGET_RATIO, OUT_TARGET_RPM, OUT_SPORTY_RPM, OUT_ECONOMY_RPM,
 OUT_PROBABILITY, OUT_DRIVE_MODE, OUT_TCU_STATE, OUT_TORQUE_REQUEST, OUT_DEMANDED_POWER,
 OUT_REQUEST_ACTIVE, OUT_NEUTRAL, OUT_P_TERM, OUT_I_TERM, OUT_IMPLAUSIBLE, OUT_RATIO_LIMIT_MIN,
 OUT_RATIO_LIMIT_MAX) = range(17)
N_OUT = 17

# -- plausibility checks (bits of OUT_IMPLAUSIBLE: each debounced) --------------------
#: output speed vs vehicle speed
PLAUSIBILITY_SPEED = 1
#: engine speed vs actual ratio x output speed
PLAUSIBILITY_ENGINE = 2
#: actual ratio vs the commands through the actuator model (:func:`_actuator_band`)
PLAUSIBILITY_RATIO = 4
PLAUSIBILITY_NAMES = ("output_vs_vehicle_speed", "engine_vs_ratio_speed",
                      "ratio_vs_command")
#: the DBC signals of the outputs OUT_RATIO_COMMAND .. OUT_NEUTRAL, in that order
OUTPUT_SIGNALS = (
    "TCU_Command.RatioCommand", "TCU_Command.TargetRatio", "TCU_Target.TargetEngineSpeed",
    "TCU_Target.SportyEngineSpeed", "TCU_Target.EconomyEngineSpeed",
    "TCU_Target.TargetProbability", "TCU_Command.DriveMode", "TCU_Command.TcuState",
    "TCU_EngineRequest.EngineTorqueRequest", "TCU_EngineRequest.DemandedPower",
    "TCU_EngineRequest.EngineRequestActive", "TCU_Command.NeutralRequest",
)

# -- scalar state ----------------------------------------------------------------------
(ST_TCU_STATE, ST_LAST_COMMAND, ST_TARGET_RATIO, ST_INTEGRAL, ST_PROBABILITY, ST_DRIVE_MODE,
 ST_VALID_STEPS, ST_DEGRADED_STEPS, ST_SPORTY_RPM, ST_ECONOMY_RPM, ST_TARGET_RPM,
 ST_HISTORY_INDEX, ST_LEAD, ST_FAULTS, ST_DEBOUNCE_SPEED, ST_DEBOUNCE_ENGINE,
 ST_DEBOUNCE_RATIO, ST_PROTECT_HIGH, ST_PROTECT_LOW, ST_COMMAND_INDEX, ST_RATIO_LO,
 ST_RATIO_HI, ST_MODEL_LO, ST_MODEL_HI, ST_MODEL_SEEDED, ST_P_BLOCK, ST_P_SPORTY,
 ST_P_CLASSIFIED, ST_TARGET_N, ST_FF_DN, ST_FF_LAG, ST_NAS_STEPS, ST_NAS_HOLD) = range(33)
N_ST = 33
#: ST_PROTECT_HIGH / ST_PROTECT_LOW before the first plausible inputs: no speed known yet
PROTECT_UNKNOWN = -1
#: the actuator model's ratios (ST_MODEL_*) carry 8 fractional bits: raw 0.001 x 256
MODEL_Q = 8

# -- offsets in ``mem`` ---------------------------------------------------------------
M_ST = 0                          # scalar state, ST_*
M_CS = M_ST + N_ST                # classifier state, ecu.classifier C_*
M_IN = M_CS + N_C                 # inputs, IN_*
M_OUT = M_IN + N_IN               # outputs, OUT_*
M_HIST = M_OUT + N_OUT            # the last LEAD_HISTORY target ratios (ring)
M_CMD = M_HIST + LEAD_HISTORY     # the last LEAD_HISTORY ratio commands (ring)
M_QUEUES = M_CMD + LEAD_HISTORY   # classifier queues: steps then values, N_Q x K_QCAP each

# -- calibration ``calv`` -------------------------------------------------------------
(K_RATIO_MIN, K_RATIO_MAX, K_RATE, K_TARGET_RATE, K_INITIAL, K_LAUNCH, K_LAUNCH_OUTPUT,
 K_PROBABILITY_INITIAL, K_ALPHA, K_KP, K_KI, K_INTEGRAL_LIMIT, K_LEAD_STEPS, K_HOLD,
 K_RECOVERY, K_SAFE, K_QCAP, K_N_POINTS, K_ENGINE_LIMIT, K_ENGINE_MIN, K_OUT_PER_VS,
 K_SPEED_TOL, K_ENGINE_BELOW, K_ENGINE_ABOVE, K_RATIO_TOL, K_RATIO_DELAY, K_DEBOUNCE,
 K_ENGINE_MIN_OUTPUT, K_OUTPUT_RISE, K_ACT_ALPHA, K_ACT_RATE, K_RATIO_DEBOUNCE, K_P_BLOCK,
 K_POWER_MAX, K_REQUEST_MIN_SPEED, K_INERTIA, K_TARGET_ENGINE_RATE, K_TIPOUT_RATE,
 K_TIPOUT_PEDAL, K_NAS_ENABLED, K_NAS_BRAKE, K_NAS_PEDAL, K_NAS_OUTPUT, K_NAS_DELAY,
 K_NAS_FILL) = range(45)
N_K = 45
#: the classifier's calibration (ecu.classifier KC_*), then the lines' three tables
K_CLASSIFIER = N_K
K_TABLES = K_CLASSIFIER + N_KC


def calibration_vector(cal: Calibration) -> np.ndarray:
    """``cal`` as the step's calibration vector (set-up, not in the step)."""
    r, pr, pi, s, lines = cal.ratio, cal.probability, cal.pi, cal.states, cal.lines
    k = np.zeros(N_K, dtype=np.int64)
    k[K_RATIO_MIN], k[K_RATIO_MAX] = r.min_raw, r.max_raw
    k[K_RATE], k[K_TARGET_RATE] = r.rate_limit_raw_per_step, r.target_rate_limit_raw_per_step
    k[K_INITIAL], k[K_LAUNCH], k[K_LAUNCH_OUTPUT] = (r.initial_raw, r.launch_raw,
                                                     r.launch_output_speed_raw)
    k[K_PROBABILITY_INITIAL], k[K_ALPHA], k[K_P_BLOCK] = (pr.initial_raw, pr.alpha_q16,
                                                          pr.block_steps)
    k[K_POWER_MAX] = cal.engine_request.power_max_10w
    k[K_REQUEST_MIN_SPEED] = cal.engine_request.min_speed_rpm
    k[K_INERTIA] = cal.engine_request.inertia_q8
    k[K_TARGET_ENGINE_RATE] = r.target_engine_rate_q4_per_step
    # never faster than a pedal move's rate: taken here, not in the step
    k[K_TIPOUT_RATE] = min(r.tipout_engine_rate_q4_per_step, r.target_engine_rate_q4_per_step)
    k[K_TIPOUT_PEDAL] = r.tipout_pedal_max_raw
    nas = cal.neutral_at_stop
    k[K_NAS_ENABLED], k[K_NAS_BRAKE], k[K_NAS_PEDAL] = (nas.enabled, nas.brake_min_raw,
                                                       nas.pedal_max_raw)
    k[K_NAS_OUTPUT], k[K_NAS_DELAY], k[K_NAS_FILL] = (nas.output_speed_max_raw,
                                                     nas.delay_steps, nas.fill_steps)
    k[K_KP], k[K_KI], k[K_INTEGRAL_LIMIT] = pi.kp_q8, pi.ki_q16_per_step, pi.integral_limit_raw
    k[K_LEAD_STEPS] = pi.lead_steps
    k[K_HOLD], k[K_RECOVERY], k[K_SAFE] = (s.degraded_hold_steps, s.recovery_steps,
                                           s.safe_ratio_raw)
    k[K_QCAP] = queue_columns(cal.classifier)
    e, pl = cal.engine, cal.plausibility
    k[K_ENGINE_LIMIT], k[K_ENGINE_MIN] = e.limit_rpm, e.min_speed_rpm
    k[K_ENGINE_MIN_OUTPUT] = e.min_speed_above_output_raw
    k[K_OUT_PER_VS], k[K_SPEED_TOL] = (pl.output_per_vehicle_speed_q12,
                                       pl.output_speed_tolerance_raw)
    k[K_ENGINE_BELOW], k[K_ENGINE_ABOVE] = pl.engine_speed_below_rpm, pl.engine_speed_above_rpm
    k[K_RATIO_TOL], k[K_RATIO_DELAY] = pl.ratio_tolerance_raw, pl.ratio_delay_steps
    k[K_DEBOUNCE], k[K_RATIO_DEBOUNCE] = pl.debounce_steps, pl.ratio_debounce_steps
    k[K_ACT_ALPHA], k[K_ACT_RATE] = (pl.actuator_alpha_q10,
                                     pl.actuator_rate_limit_raw_per_step)
    k[K_OUTPUT_RISE] = pl.max_output_speed_rise_raw_per_step
    k[K_N_POINTS] = len(lines.pedal_breakpoints_raw)
    return np.concatenate((k, np.array(
        classifier_calibration(cal.classifier) + lines.pedal_breakpoints_raw
        + lines.sporty_engine_speed_rpm + lines.economy_engine_speed_rpm, dtype=np.int64)))


def memory_size(calv: Any) -> int:
    return M_QUEUES + 2 * N_Q * int(calv[K_QCAP])


def new_memory(calv: np.ndarray) -> np.ndarray:
    """The step's memory for ``calv``, in its start-up state."""
    mem = np.zeros(memory_size(calv), dtype=np.int64)
    init(mem, calv)
    return mem


@jit
def init(mem: Any, calv: Any) -> None:
    """Start-up state: INIT, command and set-point at the initial ratio, p at its
    initial value, the classifier empty."""
    st = mem[M_ST:M_CS]
    st[:] = 0
    st[ST_TCU_STATE] = INIT
    st[ST_LAST_COMMAND] = calv[K_INITIAL]
    st[ST_TARGET_RATIO] = calv[K_INITIAL]
    st[ST_PROBABILITY] = div_round(calv[K_PROBABILITY_INITIAL] * Q16_ONE, PROBABILITY_RAW_ONE)
    st[ST_DRIVE_MODE] = MODE_NONE
    st[ST_RATIO_LO] = calv[K_RATIO_MIN]
    st[ST_RATIO_HI] = calv[K_RATIO_MAX]
    st[ST_PROTECT_HIGH] = PROTECT_UNKNOWN
    st[ST_PROTECT_LOW] = PROTECT_UNKNOWN
    mem[M_HIST:M_QUEUES] = calv[K_INITIAL]
    classifier_init(mem[M_CS:M_IN], calv[K_CLASSIFIER:K_TABLES])


# -- the parts of the step ------------------------------------------------------------
@jit
def _next_state(st: Any, inp: Any, cs: Any, calv: Any) -> int:
    """The state of this step; resets timers and the classifier on a transition."""
    valid = inp[IN_VALID] != 0 and st[ST_FAULTS] == 0
    recovery = calv[K_RECOVERY]
    if valid:
        if st[ST_VALID_STEPS] < recovery:
            st[ST_VALID_STEPS] += 1
    else:
        st[ST_VALID_STEPS] = 0
    qualified = valid and st[ST_VALID_STEPS] >= recovery
    old = st[ST_TCU_STATE]
    if inp[IN_LIMP_HOME] != 0:
        new = LIMP_HOME
    elif old == INIT:
        new = RUN if valid else INIT
    elif old == RUN:
        new = RUN if valid else DEGRADED
    else:  # DEGRADED, or LIMP_HOME released
        new = RUN if qualified else DEGRADED
    if new != old:
        if new == DEGRADED:
            st[ST_DEGRADED_STEPS] = 0 if old == RUN else calv[K_HOLD]
        elif new == RUN:
            classifier_reset(cs, calv[K_CLASSIFIER:K_TABLES])
    return new


@jit
def _update_probability(st: Any, inp: Any, calv: Any) -> None:
    """Target probability: the override, or in RUN the share of SPORTY in the
    driver's classified steps, a moving average updated once per block.

    Per block of ``block`` RUN steps with ``n`` classified (SPORTY or ECONOMY),
    ``s`` of them SPORTY: ``x = s / n`` (Q16), ``p += (x - p) * alpha * n /
    block``; ``alpha = block / horizon`` (Q16, <= 6554), so ``alpha * n <= 6554
    x 6000`` and ``(x - p) * alpha_n <= 65536 x 6554`` fit int32.
    """
    override = inp[IN_PROBABILITY_OVERRIDE]
    if override >= 0:
        override = sat(override, 0, PROBABILITY_RAW_ONE)
        st[ST_PROBABILITY] = div_round(override * Q16_ONE, PROBABILITY_RAW_ONE)
        return
    if st[ST_TCU_STATE] != RUN:
        return
    mode = st[ST_DRIVE_MODE]
    if mode != MODE_NONE:
        st[ST_P_CLASSIFIED] += 1
        if mode == MODE_SPORTY:
            st[ST_P_SPORTY] += 1
    block = calv[K_P_BLOCK]
    st[ST_P_BLOCK] += 1
    if st[ST_P_BLOCK] < block:
        return
    n = st[ST_P_CLASSIFIED]
    if n > 0:
        p = st[ST_PROBABILITY]
        x = div_round(st[ST_P_SPORTY] * Q16_ONE, n)
        alpha_n = div_round(calv[K_ALPHA] * n, block)
        st[ST_PROBABILITY] = sat(p + shift_round((x - p) * alpha_n, 16), 0, Q16_ONE)
    st[ST_P_BLOCK] = 0
    st[ST_P_SPORTY] = 0
    st[ST_P_CLASSIFIED] = 0


@jit
def _line_blend(st: Any, pedal_raw: int, calv: Any) -> int:
    """Both lines at the pedal and their blend by ``p``; the target in Q4 rpm.

    Q4 (1/16 rpm) until the ratio division: integer rpm would put up to 0.5 rpm
    of rounding into the ratio (0.0014 at ratio 2.8).
    """
    n = calv[K_N_POINTS]
    xs = calv[K_TABLES:K_TABLES + n]
    sporty = calv[K_TABLES + n:K_TABLES + 2 * n]
    economy = calv[K_TABLES + 2 * n:K_TABLES + 3 * n]
    seg = table_segment(pedal_raw, xs)
    sporty_q4 = table_interp_scaled(pedal_raw, xs, sporty, seg, 4)
    economy_q4 = table_interp_scaled(pedal_raw, xs, economy, seg, 4)
    # p in Q12 here: p (<= 4096) x a Q4 speed difference (<= 128000) fits int32
    p_q12 = shift_round(st[ST_PROBABILITY], 4)
    target_q4 = economy_q4 + shift_round(p_q12 * (sporty_q4 - economy_q4), 12)
    st[ST_SPORTY_RPM] = shift_round(sporty_q4, 4)
    st[ST_ECONOMY_RPM] = shift_round(economy_q4, 4)
    st[ST_TARGET_RPM] = shift_round(target_q4, 4)
    return target_q4


@jit
def _target_ratio(st: Any, target_q4: int, output_speed_raw: int, pedal_raw: int,
                  entering: bool, calv: Any) -> int:
    """The engine speed target as a ratio; launch ratio, engine-speed rate, range and
    set-point rate.

    The engine-speed rate: the set-point's engine speed ``ST_TARGET_N`` (Q4 rpm)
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
    not the TCU), is ``ST_FF_DN`` for the engine request's inertia feed-forward
    (:func:`_engine_request`).  ``ratio x output <= 5000 x 40000 = 2e8``; ``n x
    250 <= 8.2e5 x 250 = 2.1e8``."""
    output_speed_raw = sat(output_speed_raw, 0, OUTPUT_SPEED_RAW_MAX)
    per_rpm = RATIO_PER_RPM_PER_OUTPUT_RAW >> 4
    if entering:
        st[ST_TARGET_N] = div_round(st[ST_TARGET_RATIO] * output_speed_raw, per_rpm)
    if output_speed_raw < calv[K_LAUNCH_OUTPUT]:
        ratio_raw = calv[K_LAUNCH]
        st[ST_TARGET_N] = div_round(ratio_raw * output_speed_raw, per_rpm)
        st[ST_FF_DN] = 0
    else:
        n_lo = div_round(calv[K_RATIO_MIN] * output_speed_raw, per_rpm)
        n_hi = div_round(calv[K_RATIO_MAX] * output_speed_raw, per_rpm)
        base = sat(st[ST_TARGET_N], n_lo, n_hi)
        rate_n = calv[K_TARGET_ENGINE_RATE]
        fall = calv[K_TIPOUT_RATE] if pedal_raw <= calv[K_TIPOUT_PEDAL] else rate_n
        n_q4 = sat(target_q4, base - fall, base + rate_n)
        st[ST_TARGET_N] = n_q4
        # the engine-speed change this step commands (what the ratio range lets it)
        st[ST_FF_DN] = sat(n_q4, n_lo, n_hi) - base
        ratio_raw = div_round(n_q4 * per_rpm, output_speed_raw)
    ratio_raw = sat(ratio_raw, calv[K_RATIO_MIN], calv[K_RATIO_MAX])
    rate = calv[K_TARGET_RATE]
    last = st[ST_TARGET_RATIO]
    ratio_raw = sat(ratio_raw, last - rate, last + rate)
    st[ST_TARGET_RATIO] = ratio_raw
    return ratio_raw


@jit
def _neutral_at_stop(st: Any, inp: Any, out: Any, state: int, calv: Any) -> None:
    """Neutral at standstill (``OUT_NEUTRAL``, DBC ``TCU_Command.NeutralRequest``): in
    RUN, with the pedal at most ``pedal_max``, the brake at least ``brake_min`` and
    the output speed at most ``output_speed_max`` for ``delay`` steps in a row, the
    forward clutch is released; the step either stops, it is engaged again.
    ``ST_NAS_HOLD`` is ``fill + 1`` while released and counts down after: while it is
    above 0 (released, and the ``fill`` steps after) the engine request asks 0 Nm
    (:func:`_engine_request`), the engine at idle until the clutch has filled and
    bites.  Outside RUN: engaged, no hold (the engine follows its own throttle map
    there anyway)."""
    pedal = sat(inp[IN_PEDAL], 0, PEDAL_RAW_MAX)
    brake = sat(inp[IN_BRAKE], 0, PEDAL_RAW_MAX)
    output = sat(inp[IN_OUTPUT_SPEED], 0, OUTPUT_SPEED_RAW_MAX)
    standing = (state == RUN and calv[K_NAS_ENABLED] != 0 and pedal <= calv[K_NAS_PEDAL]
                and brake >= calv[K_NAS_BRAKE] and output <= calv[K_NAS_OUTPUT])
    steps = st[ST_NAS_STEPS] + 1 if standing else 0
    st[ST_NAS_STEPS] = min(steps, calv[K_NAS_DELAY])
    neutral = standing and steps >= calv[K_NAS_DELAY]
    if neutral:  # the fill steps after the release still to come, counted from this one
        st[ST_NAS_HOLD] = calv[K_NAS_FILL] + 1
    elif st[ST_NAS_HOLD] > 0:
        st[ST_NAS_HOLD] -= 1
    if state != RUN:
        st[ST_NAS_HOLD] = 0
    out[OUT_NEUTRAL] = 1 if neutral else 0


@jit
def _engine_request(st: Any, inp: Any, out: Any, state: int, calv: Any) -> None:
    """The engine torque request: ``P_dem = pedal x power_max`` (10 W), the torque
    ``P_dem x 954.93 / n`` (0.1 Nm; ``n`` the engine speed, at least
    ``min_speed``) plus the inertia torque of the engine-speed change the
    set-point commands (``J x dn/dt``, :func:`_target_ratio` ``ST_FF_DN``), taken
    through the actuator's first-order lag (``actuator_alpha``, the plant's
    documented 0.1 s: the engine follows the set-point that late) in ``ST_FF_LAG``
    (Q8 rpm per step), times ``J`` (``K_INERTIA``, 0.1 Nm per Q4 rpm per step,
    Q8); both saturated to their signals' ranges (the plant's engine clamps
    further to its full-load curve, idle and governor); active in RUN only (else
    the engine follows its own throttle map).  ``pedal x power_max <= 1000 x
    20000``, ``P_dem x 15279 <= 2e4 x 15279``; ``|dn| <= 16000`` (Q4, the rate's
    bound): ``(dn << 4 - lag) x alpha <= 512000 x 1024 = 5.2e8``, ``dn x J_q8 <=
    16000 x 8378 = 1.3e8``: all fit int32."""
    pedal_raw = sat(inp[IN_PEDAL], 0, PEDAL_RAW_MAX)
    power_10w = div_round(pedal_raw * calv[K_POWER_MAX], PEDAL_RAW_MAX)
    speed = sat(inp[IN_ENGINE_SPEED], calv[K_REQUEST_MIN_SPEED], ENGINE_SPEED_RPM_MAX)
    torque = div_round(power_10w * TORQUE_PER_POWER_Q4, speed << 4)
    if state == RUN:
        f = st[ST_FF_LAG]
        f = f + shift_round(((st[ST_FF_DN] << 4) - f) * calv[K_ACT_ALPHA], 10)
        st[ST_FF_LAG] = f
        torque += shift_round(shift_round(f, 4) * calv[K_INERTIA], 8)
        if st[ST_NAS_HOLD] > 0:  # the forward clutch released or filling: idle
            torque = 0
    active = state == RUN
    out[OUT_TORQUE_REQUEST] = sat(torque, 0, TORQUE_REQUEST_RAW_MAX) if active else 0
    out[OUT_DEMANDED_POWER] = sat(div_round(power_10w, 10), 0, POWER_RAW_MAX) if active else 0
    out[OUT_REQUEST_ACTIVE] = 1 if active else 0


@jit
def _lead(st: Any, hist: Any, ratio_raw: int, calv: Any) -> None:
    """The set-point's change over the actuator lag (``lead_steps``), from the ring."""
    i = st[ST_HISTORY_INDEX] + 1
    if i == LEAD_HISTORY:
        i = 0
    st[ST_HISTORY_INDEX] = i
    hist[i] = ratio_raw
    j = i - calv[K_LEAD_STEPS]
    if j < 0:
        j += LEAD_HISTORY
    st[ST_LEAD] = ratio_raw - hist[j]


@jit
def _pi(st: Any, target_raw: int, actual_raw: int, entering: bool, calv: Any,
        out: Any) -> int:
    """PI with feed-forward, anti-windup and bumpless start; returns the command.
    ``u`` stays within the engine-protection window (:func:`_protection`), which
    lies within the ratio range."""
    last = st[ST_LAST_COMMAND]
    limit = calv[K_INTEGRAL_LIMIT]
    ratio_min = st[ST_RATIO_LO]
    ratio_max = st[ST_RATIO_HI]
    error = target_raw - sat(actual_raw, 0, RATIO_RAW_MAX)
    p_term = shift_round(calv[K_KP] * error, 8)
    # feed-forward: the target plus a lead for the actuator lag (|lead| <= 50 x rate)
    feed = target_raw + st[ST_LEAD]
    held = st[ST_INTEGRAL]
    if entering:  # bumpless: the integral takes what makes u equal the last command
        i_term = sat(last - feed - p_term, -limit, limit)
        integral = i_term * Q16_ONE
        held = integral
    else:
        integral = sat(held + calv[K_KI] * error, -limit * Q16_ONE, limit * Q16_ONE)
        i_term = shift_round(integral, 16)
    # anti-windup: the integral may only take what keeps u within the ratio range
    i_lo = ratio_min - feed - p_term
    i_hi = ratio_max - feed - p_term
    if i_term < i_lo or i_term > i_hi:  # the integral limit wins over the range
        i_term = sat(sat(i_term, i_lo, i_hi), -limit, limit)
        integral = i_term * Q16_ONE
    u = sat(feed + p_term + i_term, ratio_min, ratio_max)
    rate = calv[K_RATE]
    command = sat(u, last - rate, last + rate)
    if command != u:  # rate limit active: no integration this step (clamping anti-windup)
        integral = held
        i_term = shift_round(integral, 16)
    st[ST_INTEGRAL] = integral
    out[OUT_P_TERM] = p_term
    out[OUT_I_TERM] = i_term
    return command


@jit
def _run(mem: Any, calv: Any, entering: bool) -> int:
    """The RUN step: classifier, probability, lines, target ratio, lead, PI."""
    st = mem[M_ST:M_CS]
    inp = mem[M_IN:M_OUT]
    hist = mem[M_HIST:M_CMD]
    cap = calv[K_QCAP]
    q_steps = mem[M_QUEUES:M_QUEUES + N_Q * cap].reshape((N_Q, cap))
    q_values = mem[M_QUEUES + N_Q * cap:M_QUEUES + 2 * N_Q * cap].reshape((N_Q, cap))
    if entering:
        st[ST_TARGET_RATIO] = st[ST_LAST_COMMAND]
    pedal_raw = sat(inp[IN_PEDAL], 0, PEDAL_RAW_MAX)
    st[ST_DRIVE_MODE] = classify(mem[M_CS:M_IN], calv[K_CLASSIFIER:K_TABLES], q_steps,
                                 q_values, pedal_raw, inp[IN_FORCE_MODE], st[ST_DRIVE_MODE])
    _update_probability(st, inp, calv)
    target_q4 = _line_blend(st, pedal_raw, calv)
    target_raw = _target_ratio(st, target_q4, inp[IN_OUTPUT_SPEED], pedal_raw, entering, calv)
    _lead(st, hist, target_raw, calv)
    if entering:  # bumpless: no lead from the history before RUN
        hist[:] = target_raw
        st[ST_LEAD] = 0
    return _pi(st, target_raw, inp[IN_ACTUAL_RATIO], entering, calv, mem[M_OUT:M_HIST])


@jit
def _fallback(st: Any, out: Any, state: int, calv: Any) -> int:
    """INIT: hold; DEGRADED: hold, then ramp to the safe ratio; LIMP_HOME: ramp.
    What is held and the safe ratio are taken into the engine-protection window
    first (:func:`_protection`): the nearest ratio to them that neither
    over-speeds nor lugs the engine at the last plausible output speed."""
    last = st[ST_LAST_COMMAND]
    rate = calv[K_RATE]
    lo = st[ST_RATIO_LO]
    hi = st[ST_RATIO_HI]
    if state == INIT:
        goal = last
    elif state == DEGRADED and st[ST_DEGRADED_STEPS] < calv[K_HOLD]:
        st[ST_DEGRADED_STEPS] += 1
        goal = last
    else:
        goal = calv[K_SAFE]
    command = sat(sat(goal, lo, hi), last - rate, last + rate)
    st[ST_TARGET_RATIO] = command
    st[ST_FF_DN] = 0
    st[ST_FF_LAG] = 0
    st[ST_INTEGRAL] = 0
    out[OUT_P_TERM] = 0
    out[OUT_I_TERM] = 0
    return command


@jit
def _check(st: Any, cell: int, failing: bool, steps: int) -> bool:
    """Debounce of one check: True once it failed ``steps`` steps in a row."""
    if failing:
        if st[cell] < steps:
            st[cell] += 1
    else:
        st[cell] = 0
    return st[cell] >= steps


@jit
def _command_envelope(st: Any, cmd: Any, calv: Any) -> tuple[int, int]:
    """(min, max) of the last ``ratio_delay + 1`` ratio commands (ring): what the
    actuator may be receiving now, for any transport delay of 0 .. ``ratio_delay``
    steps (the last command is the one of the step before)."""
    i = st[ST_COMMAND_INDEX]
    lo = cmd[i]
    hi = lo
    for _ in range(calv[K_RATIO_DELAY]):
        i -= 1
        if i < 0:
            i += LEAD_HISTORY
        c = cmd[i]
        if c < lo:
            lo = c
        if c > hi:
            hi = c
    return lo, hi


@jit
def _actuator(model_q8: int, goal_raw: int, calv: Any) -> int:
    """One 10 ms step of the CVT actuator's documented dynamics (Q8 raw ratio):
    the first-order lag (``actuator_alpha``), then the rate limit."""
    # |goal - model| <= 5000 x 256, alpha <= 1024: the product fits int32
    delta = shift_round((goal_raw * (1 << MODEL_Q) - model_q8) * calv[K_ACT_ALPHA], 10)
    rate = calv[K_ACT_RATE] * (1 << MODEL_Q)
    return sat(model_q8 + sat(delta, -rate, rate), 0, RATIO_RAW_MAX * (1 << MODEL_Q))


@jit
def _actuator_band(st: Any, cmd: Any, actual_raw: int, calv: Any) -> tuple[int, int]:
    """The band ``[lo, hi]`` (raw) the actual ratio must lie in, tolerance included.

    Two runs of the actuator model (:func:`_actuator`): one driven by the lowest,
    one by the highest of the commands it may be receiving (:func:`_command_envelope`).
    The model is monotone (a higher input never gives a lower output), so for any
    transport delay within ``ratio_delay`` -- even one that varies from step to
    step -- the modelled ratio lies between the two.  The band reaches on to the
    command on its side (an actuator may be faster than modelled: a late TCU step
    gives it more time), not beyond: an actuator slower than its dynamics (stuck,
    frozen, a wrong value held) or one overshooting leaves it.  Seeded with the
    actual ratio on the first step of valid inputs (``ST_MODEL_SEEDED``)."""
    env_lo, env_hi = _command_envelope(st, cmd, calv)
    if st[ST_MODEL_SEEDED] == 0:
        st[ST_MODEL_SEEDED] = 1
        st[ST_MODEL_LO] = actual_raw * (1 << MODEL_Q)
        st[ST_MODEL_HI] = actual_raw * (1 << MODEL_Q)
    else:
        st[ST_MODEL_LO] = _actuator(st[ST_MODEL_LO], env_lo, calv)
        st[ST_MODEL_HI] = _actuator(st[ST_MODEL_HI], env_hi, calv)
    lo = shift_round(st[ST_MODEL_LO], MODEL_Q)
    hi = shift_round(st[ST_MODEL_HI], MODEL_Q)
    if env_lo < lo:
        lo = env_lo
    if env_hi > hi:
        hi = env_hi
    tol = calv[K_RATIO_TOL]
    return lo - tol, hi + tol


@jit
def supervise(st: Any, inp: Any, cmd: Any, calv: Any) -> int:
    """Plausibility of inputs whose frames passed every receive check; returns the
    checks failing in this step (``PLAUSIBILITY_*`` bits, not debounced) and keeps
    the debounced ones in ``ST_FAULTS`` (any of them: the inputs count as invalid).

    * output speed vs vehicle speed: ``|output - vehicle x K| <= tolerance``;
    * engine speed vs turbine speed ``ratio x output``: at most ``below`` under it
      (overrun slip), ``above`` over it (converter slip up to stall);
    * actual ratio vs the commands through the actuator's dynamics and a bounded
      transport delay (:func:`_actuator_band`), debounced ``ratio_debounce``;
      stale, replayed, delayed or frozen frames and a stuck actuator fail it
      once the command has moved away from them.

    With invalid inputs nothing is checked (their frames are missing anyway),
    and the actuator model is seeded again when they return.
    """
    if inp[IN_VALID] == 0:
        st[ST_DEBOUNCE_SPEED] = 0
        st[ST_DEBOUNCE_ENGINE] = 0
        st[ST_DEBOUNCE_RATIO] = 0
        st[ST_FAULTS] = 0
        st[ST_MODEL_SEEDED] = 0
        return 0
    output_raw = sat(inp[IN_OUTPUT_SPEED], 0, OUTPUT_SPEED_RAW_MAX)
    vehicle_raw = sat(inp[IN_VEHICLE_SPEED], 0, VEHICLE_SPEED_RAW_MAX)
    engine_rpm = sat(inp[IN_ENGINE_SPEED], 0, ENGINE_SPEED_RPM_MAX)
    actual_raw = sat(inp[IN_ACTUAL_RATIO], 0, RATIO_RAW_MAX)
    expected_raw = shift_round(vehicle_raw * calv[K_OUT_PER_VS], 12)
    # actual ratio (0.001) x output speed (0.25 rpm): turbine rpm
    turbine_rpm = div_round(actual_raw * output_raw, RATIO_PER_RPM_PER_OUTPUT_RAW)
    lo, hi = _actuator_band(st, cmd, actual_raw, calv)
    failing = 0
    if abs(output_raw - expected_raw) > calv[K_SPEED_TOL]:
        failing |= PLAUSIBILITY_SPEED
    if (engine_rpm < turbine_rpm - calv[K_ENGINE_BELOW]
            or engine_rpm > turbine_rpm + calv[K_ENGINE_ABOVE]):
        failing |= PLAUSIBILITY_ENGINE
    if actual_raw < lo or actual_raw > hi:
        failing |= PLAUSIBILITY_RATIO
    faults = 0
    debounce = calv[K_DEBOUNCE]
    if _check(st, ST_DEBOUNCE_SPEED, (failing & PLAUSIBILITY_SPEED) != 0, debounce):
        faults |= PLAUSIBILITY_SPEED
    if _check(st, ST_DEBOUNCE_ENGINE, (failing & PLAUSIBILITY_ENGINE) != 0, debounce):
        faults |= PLAUSIBILITY_ENGINE
    if _check(st, ST_DEBOUNCE_RATIO, (failing & PLAUSIBILITY_RATIO) != 0,
              calv[K_RATIO_DEBOUNCE]):
        faults |= PLAUSIBILITY_RATIO
    st[ST_FAULTS] = faults
    return failing


@jit
def _protection(st: Any, inp: Any, failing: int, calv: Any) -> None:
    """The engine-protection window ``[ST_RATIO_LO, ST_RATIO_HI]`` for this step.

    The output speed it is computed for: with inputs that have passed every
    check for the recovery time (``ST_VALID_STEPS``, as the state machine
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

    ``hi = limit_rpm / output``, ``lo = min_rpm / output`` as raw ratios, in the
    ratio range (``lo`` only above ``min_speed_above_output``); where both cannot
    hold, the over-speed limit wins.
    """
    trusted = False
    known = st[ST_PROTECT_HIGH] != PROTECT_UNKNOWN
    if inp[IN_VALID] != 0:
        output_raw = sat(inp[IN_OUTPUT_SPEED], 0, OUTPUT_SPEED_RAW_MAX)
        vehicle_raw = sat(inp[IN_VEHICLE_SPEED], 0, VEHICLE_SPEED_RAW_MAX)
        expected_raw = sat(shift_round(vehicle_raw * calv[K_OUT_PER_VS], 12), 0,
                           OUTPUT_SPEED_RAW_MAX)
        high = output_raw if output_raw > expected_raw else expected_raw
        low = output_raw if output_raw < expected_raw else expected_raw
        if failing == 0 and st[ST_FAULTS] == 0 and st[ST_VALID_STEPS] >= calv[K_RECOVERY]:
            trusted = True
            st[ST_PROTECT_HIGH] = high
            st[ST_PROTECT_LOW] = low
        elif not known:  # the first valid inputs: the estimate (both signals' extremes)
            st[ST_PROTECT_HIGH] = high
            st[ST_PROTECT_LOW] = low
        else:
            if high > st[ST_PROTECT_HIGH]:
                st[ST_PROTECT_HIGH] = high
            if low < st[ST_PROTECT_LOW]:
                st[ST_PROTECT_LOW] = low
    if not trusted and known:
        # unknown speed: it may have risen at most as fast as the vehicle accelerates
        st[ST_PROTECT_HIGH] = sat(st[ST_PROTECT_HIGH] + calv[K_OUTPUT_RISE], 0,
                                  OUTPUT_SPEED_RAW_MAX)
    ratio_min = calv[K_RATIO_MIN]
    ratio_max = calv[K_RATIO_MAX]
    high = st[ST_PROTECT_HIGH]
    low = st[ST_PROTECT_LOW]
    hi = ratio_max
    if high > 0:
        hi = sat(div_round(calv[K_ENGINE_LIMIT] * RATIO_PER_RPM_PER_OUTPUT_RAW, high),
                 ratio_min, ratio_max)
    lo = ratio_min  # at crawl speed the converter is open: no lug limit
    if low >= calv[K_ENGINE_MIN_OUTPUT]:
        lo = sat(div_round(calv[K_ENGINE_MIN] * RATIO_PER_RPM_PER_OUTPUT_RAW, low),
                 ratio_min, ratio_max)
    if lo > hi:
        lo = hi
    st[ST_RATIO_LO] = lo
    st[ST_RATIO_HI] = hi


@jit
def tcu_step(mem: Any, calv: Any) -> None:
    """One 10 ms step on ``mem`` (state, inputs -> outputs) with calibration ``calv``."""
    st = mem[M_ST:M_CS]
    inp = mem[M_IN:M_OUT]
    out = mem[M_OUT:M_HIST]
    cmd = mem[M_CMD:M_QUEUES]
    failing = supervise(st, inp, cmd, calv)
    _protection(st, inp, failing, calv)
    old_state = st[ST_TCU_STATE]
    new = _next_state(st, inp, mem[M_CS:M_IN], calv)
    st[ST_TCU_STATE] = new
    if new == RUN:
        command = _run(mem, calv, old_state != RUN)
        target_raw = st[ST_TARGET_RATIO]
    else:
        _update_probability(st, inp, calv)
        command = _fallback(st, out, new, calv)
        target_raw = command
    command = sat(command, calv[K_RATIO_MIN], calv[K_RATIO_MAX])
    st[ST_LAST_COMMAND] = command
    i = st[ST_COMMAND_INDEX] + 1
    if i == LEAD_HISTORY:
        i = 0
    st[ST_COMMAND_INDEX] = i
    cmd[i] = command
    out[OUT_RATIO_COMMAND] = command
    out[OUT_TARGET_RATIO] = target_raw
    out[OUT_TARGET_RPM] = st[ST_TARGET_RPM]
    out[OUT_SPORTY_RPM] = st[ST_SPORTY_RPM]
    out[OUT_ECONOMY_RPM] = st[ST_ECONOMY_RPM]
    out[OUT_PROBABILITY] = shift_round(st[ST_PROBABILITY] * PROBABILITY_RAW_ONE, 16)
    out[OUT_DRIVE_MODE] = st[ST_DRIVE_MODE]
    out[OUT_TCU_STATE] = new
    out[OUT_IMPLAUSIBLE] = st[ST_FAULTS]
    out[OUT_RATIO_LIMIT_MIN] = st[ST_RATIO_LO]
    out[OUT_RATIO_LIMIT_MAX] = st[ST_RATIO_HI]
    _neutral_at_stop(st, inp, out, new, calv)
    _engine_request(st, inp, out, new, calv)


# -- the same step for Python callers -------------------------------------------------
@dataclass(slots=True)
class TcuInputs:
    """Raw inputs of one step (DBC scalings), plus supervision and bench flags;
    the fields in ``IN_*`` order."""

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


@dataclass(slots=True)
class TcuOutputs:
    """Raw outputs of one step (DBC scalings) and the PI terms for logging; the
    fields in ``OUT_*`` order."""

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
    p_term_raw: int = 0
    i_term_raw: int = 0
    #: the plausibility checks failing (debounced), ``PLAUSIBILITY_*`` bits
    implausible: int = 0
    #: the engine-protection window the command was kept in (raw 0.001)
    ratio_limit_min_raw: int = 0
    ratio_limit_max_raw: int = 0


INPUT_FIELDS = tuple(f.name for f in fields(TcuInputs))
OUTPUT_FIELDS = tuple(f.name for f in fields(TcuOutputs))
assert len(INPUT_FIELDS) == N_IN and len(OUTPUT_FIELDS) == N_OUT
_input_values = attrgetter(*INPUT_FIELDS)
_set_outputs = TcuOutputs.__init__
#: the inputs' cells in ``mem`` as C ``int64_t[N_IN]``: writing a tuple of ints there
#: with ``struct`` costs half of a numpy slice assignment
_INPUTS = struct.Struct(f"@{N_IN}q")
_pack_inputs = _INPUTS.pack_into


class TcuState:
    """The step's memory and calibration vector for one :class:`Calibration`."""

    __slots__ = ("cal", "calv", "mem", "inp", "out", "buffer")

    def __init__(self, cal: Calibration) -> None:
        self.cal = cal
        self.calv = calibration_vector(cal)
        self.mem = new_memory(self.calv)
        #: views into mem
        self.inp = self.mem[M_IN:M_OUT]
        self.out = self.mem[M_OUT:M_HIST]
        self.buffer = self.mem.data

    def write_inputs(self, values: Sequence[int]) -> None:
        """The inputs of the next step, in ``IN_*`` order (ints or bools)."""
        _pack_inputs(self.buffer, M_IN * 8, *values)

    def inputs(self) -> TcuInputs:
        """The inputs of the last step (a new object)."""
        inputs = TcuInputs(*self.inp.tolist())
        inputs.inputs_valid = bool(inputs.inputs_valid)
        inputs.limp_home_request = bool(inputs.limp_home_request)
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
    _pack_inputs(state.buffer, M_IN * 8, *_input_values(inputs))
    tcu_step(state.mem, state.calv)
    _set_outputs(outputs, *state.out.tolist())
    return outputs
