"""The TCU step: one pure, fixed-rate, integer-only call every 10 ms.

``step(state, inputs, cal, outputs)`` reads the raw inputs, updates the
preallocated ``state`` and writes ``outputs`` in place.  No bus, clock, file,
print, float or allocation inside; time is the number of steps (10 ms each).
Scalings of every quantity: :mod:`ecu.fixed` and ``docs/FIXED_POINT.md``.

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
5. PI on ``e = target - actual`` with the target as feed-forward:
   ``u = target + Kp e + Ki sum(e)``; the integral is clamped so ``u`` stays in
   the ratio range, and does not integrate in a step where the rate limit
   cuts ``u`` (clamping anti-windup); bumpless on entering RUN (the integral
   is set so that ``u`` equals the last command);
6. command rate-limited against the last command.

States: INIT (command = initial ratio) -> RUN once inputs are valid ->
DEGRADED in the same step the inputs turn invalid (hold the last command for
``degraded_hold_ms``, then ramp to ``safe_ratio_raw``) -> RUN after the inputs
were valid for ``recovery_qualification_ms`` without a break.  LIMP_HOME while
``limp_home_request``: ramp to the safe ratio; when released, RUN if the
inputs are qualified, else DEGRADED (hold time already spent).  In every state
the command stays in ``[ratio.min_raw, ratio.max_raw]`` and moves at most
``ratio.rate_limit_raw_per_step`` per step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ecu.calibration import Calibration
from ecu.classifier import (
    MODE_ECONOMY,
    MODE_NONE,
    MODE_SPORTY,
    ClassifierState,
    classifier_reset,
    classify,
)
from ecu.fixed import (
    Q16_ONE,
    div_round,
    sat,
    shift_round,
    table_interp_scaled,
    table_segment,
)

__all__ = [
    "DEGRADED", "INIT", "LIMP_HOME", "MODE_ECONOMY", "MODE_NONE", "MODE_SPORTY", "RUN",
    "TcuInputs", "TcuOutputs", "TcuState", "new_state", "step",
]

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


@dataclass(slots=True)
class TcuInputs:
    """Raw inputs of one step (DBC scalings), plus supervision and bench flags."""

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
    """Raw outputs of one step (DBC scalings) and the PI terms for logging."""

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


@dataclass(slots=True)
class TcuState:
    """Everything the step remembers; built once by :func:`new_state`."""

    tcu_state: int
    last_command_raw: int
    target_ratio_raw: int
    integral_q16: int
    probability_q16: int
    drive_mode: int
    classifier: ClassifierState
    valid_steps: int = 0
    degraded_steps: int = 0
    sporty_engine_speed_rpm: int = 0
    economy_engine_speed_rpm: int = 0
    target_engine_speed_rpm: int = 0
    #: the last LEAD_HISTORY target ratios (ring buffer, raw 0.001), for the lead
    target_history: list[int] = field(default_factory=list)
    target_history_index: int = 0
    #: target ratio now minus ``lead_steps`` steps ago (raw 0.001)
    target_lead_raw: int = 0


def new_state(cal: Calibration) -> TcuState:
    """A state in INIT, command at the initial ratio, p at its initial value."""
    return TcuState(
        tcu_state=INIT,
        last_command_raw=cal.ratio.initial_raw,
        target_ratio_raw=cal.ratio.initial_raw,
        integral_q16=0,
        probability_q16=div_round(cal.probability.initial_raw * Q16_ONE, PROBABILITY_RAW_ONE),
        drive_mode=MODE_NONE,
        classifier=ClassifierState(cal.classifier),
        target_history=[cal.ratio.initial_raw] * LEAD_HISTORY,
    )


def _next_state(state: TcuState, inputs: TcuInputs, cal: Calibration) -> int:
    """The state of this step; resets timers on a transition."""
    valid = inputs.inputs_valid
    recovery = cal.states.recovery_steps
    if valid:
        if state.valid_steps < recovery:
            state.valid_steps += 1
    else:
        state.valid_steps = 0
    qualified = valid and state.valid_steps >= recovery
    old = state.tcu_state
    if inputs.limp_home_request:
        new = LIMP_HOME
    elif old == INIT:
        new = RUN if valid else INIT
    elif old == RUN:
        new = RUN if valid else DEGRADED
    else:  # DEGRADED, or LIMP_HOME released
        new = RUN if qualified else DEGRADED
    if new != old:
        if new == DEGRADED:
            state.degraded_steps = 0 if old == RUN else cal.states.degraded_hold_steps
        elif new == RUN:
            classifier_reset(state.classifier, cal.classifier)
    return new


def _update_probability(state: TcuState, inputs: TcuInputs, cal: Calibration) -> None:
    override = inputs.probability_override_raw
    if override >= 0:
        override = sat(override, 0, PROBABILITY_RAW_ONE)
        state.probability_q16 = div_round(override * Q16_ONE, PROBABILITY_RAW_ONE)
        return
    mode = state.drive_mode
    if mode == MODE_NONE or state.tcu_state != RUN:
        return
    p = state.probability_q16
    diff = (Q16_ONE if mode == MODE_SPORTY else 0) - p
    delta = shift_round(diff * cal.probability.alpha_q16, 16)
    if delta == 0 and diff != 0:
        delta = 1 if diff > 0 else -1
    state.probability_q16 = sat(p + delta, 0, Q16_ONE)


def _target_ratio(state: TcuState, pedal_raw: int, inputs: TcuInputs, cal: Calibration) -> int:
    """Blend the lines at the pedal, convert to a ratio, limit range and rate."""
    lines = cal.lines
    xs = lines.pedal_breakpoints_raw
    seg = table_segment(pedal_raw, xs)
    # engine speeds in Q4 rpm (1/16 rpm) until the division: integer rpm would
    # put up to 0.5 rpm of rounding into the ratio (0.0014 at ratio 2.8)
    sporty_q4 = table_interp_scaled(pedal_raw, xs, lines.sporty_engine_speed_rpm, seg, 4)
    economy_q4 = table_interp_scaled(pedal_raw, xs, lines.economy_engine_speed_rpm, seg, 4)
    # p in Q12 here: p (<= 4096) x a Q4 speed difference (<= 128000) fits int32
    p_q12 = shift_round(state.probability_q16, 4)
    target_q4 = economy_q4 + shift_round(p_q12 * (sporty_q4 - economy_q4), 12)
    state.sporty_engine_speed_rpm = shift_round(sporty_q4, 4)
    state.economy_engine_speed_rpm = shift_round(economy_q4, 4)
    state.target_engine_speed_rpm = shift_round(target_q4, 4)
    rc = cal.ratio
    output_speed_raw = sat(inputs.output_speed_raw, 0, OUTPUT_SPEED_RAW_MAX)
    if output_speed_raw < rc.launch_output_speed_raw:
        ratio_raw = rc.launch_raw
    else:
        ratio_raw = div_round(target_q4 * (RATIO_PER_RPM_PER_OUTPUT_RAW >> 4), output_speed_raw)
    ratio_raw = sat(ratio_raw, rc.min_raw, rc.max_raw)
    rate = rc.target_rate_limit_raw_per_step
    last = state.target_ratio_raw
    ratio_raw = sat(ratio_raw, last - rate, last + rate)
    state.target_ratio_raw = ratio_raw
    # lead: the set-point's change over the actuator lag (lead_steps), from the ring
    hist = state.target_history
    i = state.target_history_index + 1
    if i == LEAD_HISTORY:
        i = 0
    state.target_history_index = i
    hist[i] = ratio_raw
    j = i - cal.pi.lead_steps
    if j < 0:
        j += LEAD_HISTORY
    state.target_lead_raw = ratio_raw - hist[j]
    return ratio_raw


def _pi(state: TcuState, target_raw: int, actual_raw: int, entering: bool,
        cal: Calibration, outputs: TcuOutputs) -> int:
    """PI with feed-forward, anti-windup and bumpless start; returns the command."""
    pc = cal.pi
    rc = cal.ratio
    last = state.last_command_raw
    limit = pc.integral_limit_raw
    error = target_raw - sat(actual_raw, 0, RATIO_RAW_MAX)
    p_term = shift_round(pc.kp_q8 * error, 8)
    # feed-forward: the target plus a lead for the actuator lag (|lead| <= 50 x rate)
    feed = target_raw + state.target_lead_raw
    held = state.integral_q16
    if entering:  # bumpless: the integral takes what makes u equal the last command
        i_term = sat(last - feed - p_term, -limit, limit)
        integral = i_term * Q16_ONE
        held = integral
    else:
        integral = sat(held + pc.ki_q16_per_step * error, -limit * Q16_ONE, limit * Q16_ONE)
        i_term = shift_round(integral, 16)
    # anti-windup: the integral may only take what keeps u within the ratio range
    i_lo = rc.min_raw - feed - p_term
    i_hi = rc.max_raw - feed - p_term
    if i_term < i_lo or i_term > i_hi:  # the integral limit wins over the range
        i_term = sat(sat(i_term, i_lo, i_hi), -limit, limit)
        integral = i_term * Q16_ONE
    u = sat(feed + p_term + i_term, rc.min_raw, rc.max_raw)
    rate = rc.rate_limit_raw_per_step
    command = sat(u, last - rate, last + rate)
    if command != u:  # rate limit active: no integration this step (clamping anti-windup)
        integral = held
        i_term = shift_round(integral, 16)
    state.integral_q16 = integral
    outputs.p_term_raw = p_term
    outputs.i_term_raw = i_term
    return command


def step(state: TcuState, inputs: TcuInputs, cal: Calibration, outputs: TcuOutputs) -> TcuOutputs:
    """One 10 ms step; mutates ``state`` and ``outputs``, returns ``outputs``."""
    old_state = state.tcu_state
    new = _next_state(state, inputs, cal)
    state.tcu_state = new
    rc = cal.ratio
    last = state.last_command_raw
    rate = rc.rate_limit_raw_per_step
    if new == RUN:
        entering = old_state != RUN
        if entering:
            state.target_ratio_raw = last
        pedal_raw = sat(inputs.pedal_raw, 0, PEDAL_RAW_MAX)
        state.drive_mode = classify(state.classifier, pedal_raw, inputs.force_mode,
                                    state.drive_mode, cal.classifier)
        _update_probability(state, inputs, cal)
        target_raw = _target_ratio(state, pedal_raw, inputs, cal)
        if entering:  # bumpless: no lead from the history before RUN
            hist = state.target_history
            for k in range(LEAD_HISTORY):
                hist[k] = target_raw
            state.target_lead_raw = 0
        command = _pi(state, target_raw, inputs.actual_ratio_raw, entering, cal, outputs)
    else:
        _update_probability(state, inputs, cal)
        if new == INIT:
            command = last
        elif new == DEGRADED and state.degraded_steps < cal.states.degraded_hold_steps:
            state.degraded_steps += 1
            command = last
        else:  # DEGRADED after the hold, LIMP_HOME: ramp to the safe ratio
            command = sat(cal.states.safe_ratio_raw, last - rate, last + rate)
        state.target_ratio_raw = command
        state.integral_q16 = 0
        target_raw = command
        outputs.p_term_raw = 0
        outputs.i_term_raw = 0
    command = sat(command, rc.min_raw, rc.max_raw)
    state.last_command_raw = command
    outputs.ratio_command_raw = command
    outputs.target_ratio_raw = target_raw
    outputs.target_engine_speed_raw = state.target_engine_speed_rpm
    outputs.sporty_engine_speed_raw = state.sporty_engine_speed_rpm
    outputs.economy_engine_speed_raw = state.economy_engine_speed_rpm
    outputs.target_probability_raw = shift_round(state.probability_q16 * PROBABILITY_RAW_ONE, 16)
    outputs.drive_mode = state.drive_mode
    outputs.tcu_state = new
    return outputs
