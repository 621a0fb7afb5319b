"""The TCU step: one pure, fixed-rate, integer-only call every 10 ms.

Written once, as for a controller, in the subset of Python that numba
compiles (integers and arrays of them): :func:`tcu_step` runs compiled through
:func:`cvtbase.jit.jit` and, the same source, as plain Python without numba
or with ``NUMBA_DISABLE_JIT=1``.  No bus, clock, file, print, float or
allocation inside; time is the number of steps (10 ms each).  Scalings of
every quantity: ``docs/FIXED_POINT.md``.

One step, in RUN:

1. classifier (:mod:`ecu.classifier`) on the pedal -> drive mode (dwell 3 s);
2. target probability ``p`` (Q16): first-order approach, per step
   ``p += round(alpha * (p_goal - p))`` with ``alpha = 10 ms / tau`` (Q16),
   ``p_goal = 1`` in SPORTY, ``0`` in ECONOMY, ``p`` held in NONE; a zero
   rounded step is replaced by one LSB so ``p`` reaches its goal exactly;
3. target engine speed ``economy + p * (sporty - economy)`` from the two
   calibrated lines at the pedal;
4. target ratio ``target_rpm / (0.25 * output_speed_raw)`` (raw: ``rpm * 4000 /
   output_speed_raw``); below the launch output speed the launch ratio;
   limited to the ratio range and the set-point rate limit (below the
   command's, so the feedback keeps headroom);
5. PI on ``e = target - actual`` with the target (plus a lead over the
   actuator lag) as feed-forward: ``u = target + lead + Kp e + Ki sum(e)``;
   the integral is clamped so ``u`` stays in the ratio range, and does not
   integrate in a step where the rate limit cuts ``u`` (clamping
   anti-windup); bumpless on entering RUN (the integral is set so that ``u``
   equals the last command);
6. command rate-limited against the last command.

States: INIT (command = initial ratio) -> RUN once inputs are valid ->
DEGRADED in the same step the inputs turn invalid (hold the last command for
``degraded_hold_ms``, then ramp to ``safe_ratio_raw``) -> RUN after the inputs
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

# -- outputs (raw DBC units, then the PI terms for logging) --------------------------
(OUT_RATIO_COMMAND, OUT_TARGET_RATIO, OUT_TARGET_RPM, OUT_SPORTY_RPM, OUT_ECONOMY_RPM,
 OUT_PROBABILITY, OUT_DRIVE_MODE, OUT_TCU_STATE, OUT_P_TERM, OUT_I_TERM) = range(10)
N_OUT = 10
#: the DBC signals of the outputs OUT_RATIO_COMMAND .. OUT_TCU_STATE, in that order
OUTPUT_SIGNALS = (
    "TCU_Command.RatioCommand", "TCU_Command.TargetRatio", "TCU_Target.TargetEngineSpeed",
    "TCU_Target.SportyEngineSpeed", "TCU_Target.EconomyEngineSpeed",
    "TCU_Target.TargetProbability", "TCU_Command.DriveMode", "TCU_Command.TcuState",
)

# -- scalar state ----------------------------------------------------------------------
(ST_TCU_STATE, ST_LAST_COMMAND, ST_TARGET_RATIO, ST_INTEGRAL, ST_PROBABILITY, ST_DRIVE_MODE,
 ST_VALID_STEPS, ST_DEGRADED_STEPS, ST_SPORTY_RPM, ST_ECONOMY_RPM, ST_TARGET_RPM,
 ST_HISTORY_INDEX, ST_LEAD) = range(13)
N_ST = 13

# -- offsets in ``mem`` ---------------------------------------------------------------
M_ST = 0                          # scalar state, ST_*
M_CS = M_ST + N_ST                # classifier state, ecu.classifier C_*
M_IN = M_CS + N_C                 # inputs, IN_*
M_OUT = M_IN + N_IN               # outputs, OUT_*
M_HIST = M_OUT + N_OUT            # the last LEAD_HISTORY target ratios (ring)
M_QUEUES = M_HIST + LEAD_HISTORY  # classifier queues: steps then values, N_Q x K_QCAP each

# -- calibration ``calv`` -------------------------------------------------------------
(K_RATIO_MIN, K_RATIO_MAX, K_RATE, K_TARGET_RATE, K_INITIAL, K_LAUNCH, K_LAUNCH_OUTPUT,
 K_PROBABILITY_INITIAL, K_ALPHA, K_KP, K_KI, K_INTEGRAL_LIMIT, K_LEAD_STEPS, K_HOLD,
 K_RECOVERY, K_SAFE, K_QCAP, K_N_POINTS) = range(18)
N_K = 18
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
    k[K_PROBABILITY_INITIAL], k[K_ALPHA] = pr.initial_raw, pr.alpha_q16
    k[K_KP], k[K_KI], k[K_INTEGRAL_LIMIT] = pi.kp_q8, pi.ki_q16_per_step, pi.integral_limit_raw
    k[K_LEAD_STEPS] = pi.lead_steps
    k[K_HOLD], k[K_RECOVERY], k[K_SAFE] = (s.degraded_hold_steps, s.recovery_steps,
                                           s.safe_ratio_raw)
    k[K_QCAP] = queue_columns(cal.classifier)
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
    mem[M_HIST:M_QUEUES] = calv[K_INITIAL]
    classifier_init(mem[M_CS:M_IN], calv[K_CLASSIFIER:K_TABLES])


# -- the parts of the step ------------------------------------------------------------
@jit
def _next_state(st: Any, inp: Any, cs: Any, calv: Any) -> int:
    """The state of this step; resets timers and the classifier on a transition."""
    valid = inp[IN_VALID] != 0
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
    """Target probability: the override, or the first-order approach in RUN."""
    override = inp[IN_PROBABILITY_OVERRIDE]
    if override >= 0:
        override = sat(override, 0, PROBABILITY_RAW_ONE)
        st[ST_PROBABILITY] = div_round(override * Q16_ONE, PROBABILITY_RAW_ONE)
        return
    mode = st[ST_DRIVE_MODE]
    if mode == MODE_NONE or st[ST_TCU_STATE] != RUN:
        return
    p = st[ST_PROBABILITY]
    diff = (Q16_ONE if mode == MODE_SPORTY else 0) - p
    delta = shift_round(diff * calv[K_ALPHA], 16)
    if delta == 0 and diff != 0:
        delta = 1 if diff > 0 else -1
    st[ST_PROBABILITY] = sat(p + delta, 0, Q16_ONE)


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
def _target_ratio(st: Any, target_q4: int, output_speed_raw: int, calv: Any) -> int:
    """The engine speed target as a ratio; launch ratio, range and set-point rate."""
    output_speed_raw = sat(output_speed_raw, 0, OUTPUT_SPEED_RAW_MAX)
    if output_speed_raw < calv[K_LAUNCH_OUTPUT]:
        ratio_raw = calv[K_LAUNCH]
    else:
        ratio_raw = div_round(target_q4 * (RATIO_PER_RPM_PER_OUTPUT_RAW >> 4), output_speed_raw)
    ratio_raw = sat(ratio_raw, calv[K_RATIO_MIN], calv[K_RATIO_MAX])
    rate = calv[K_TARGET_RATE]
    last = st[ST_TARGET_RATIO]
    ratio_raw = sat(ratio_raw, last - rate, last + rate)
    st[ST_TARGET_RATIO] = ratio_raw
    return ratio_raw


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
    """PI with feed-forward, anti-windup and bumpless start; returns the command."""
    last = st[ST_LAST_COMMAND]
    limit = calv[K_INTEGRAL_LIMIT]
    ratio_min = calv[K_RATIO_MIN]
    ratio_max = calv[K_RATIO_MAX]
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
    hist = mem[M_HIST:M_QUEUES]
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
    target_raw = _target_ratio(st, target_q4, inp[IN_OUTPUT_SPEED], calv)
    _lead(st, hist, target_raw, calv)
    if entering:  # bumpless: no lead from the history before RUN
        hist[:] = target_raw
        st[ST_LEAD] = 0
    return _pi(st, target_raw, inp[IN_ACTUAL_RATIO], entering, calv, mem[M_OUT:M_HIST])


@jit
def _fallback(st: Any, out: Any, state: int, calv: Any) -> int:
    """INIT: hold; DEGRADED: hold, then ramp to the safe ratio; LIMP_HOME: ramp."""
    last = st[ST_LAST_COMMAND]
    rate = calv[K_RATE]
    if state == INIT:
        command = last
    elif state == DEGRADED and st[ST_DEGRADED_STEPS] < calv[K_HOLD]:
        st[ST_DEGRADED_STEPS] += 1
        command = last
    else:
        command = sat(calv[K_SAFE], last - rate, last + rate)
    st[ST_TARGET_RATIO] = command
    st[ST_INTEGRAL] = 0
    out[OUT_P_TERM] = 0
    out[OUT_I_TERM] = 0
    return command


@jit
def tcu_step(mem: Any, calv: Any) -> None:
    """One 10 ms step on ``mem`` (state, inputs -> outputs) with calibration ``calv``."""
    st = mem[M_ST:M_CS]
    inp = mem[M_IN:M_OUT]
    out = mem[M_OUT:M_HIST]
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
    out[OUT_RATIO_COMMAND] = command
    out[OUT_TARGET_RATIO] = target_raw
    out[OUT_TARGET_RPM] = st[ST_TARGET_RPM]
    out[OUT_SPORTY_RPM] = st[ST_SPORTY_RPM]
    out[OUT_ECONOMY_RPM] = st[ST_ECONOMY_RPM]
    out[OUT_PROBABILITY] = shift_round(st[ST_PROBABILITY] * PROBABILITY_RAW_ONE, 16)
    out[OUT_DRIVE_MODE] = st[ST_DRIVE_MODE]
    out[OUT_TCU_STATE] = new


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
    p_term_raw: int = 0
    i_term_raw: int = 0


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
