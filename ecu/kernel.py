"""The TCU step of :mod:`ecu.core`, compiled with numba: the same integer code.

:func:`ecu.core.step` is the TCU as written for a controller (pure integer
arithmetic on raw signal units, preallocated state, no allocation); this
module is that step transcribed operation for operation onto flat ``int64``
arrays so numba compiles it, for the SIL's speed (``docs/BENCHMARKS.md``).
:mod:`ecu.core` stays the definition: ``tests/test_tcu_kernel.py`` runs both
on long random input sequences (every state, override, limp-home and fault
pattern) and requires every output and every state variable to be equal at
every step; the SIL's bus.log is byte-identical with either.

Why it is exact: every quantity of the step is an integer proven to stay in
int32 (``tests/test_tcu_int32.py``), so int64 arithmetic cannot overflow;
numba's ``//`` and ``>>`` on signed integers have Python's semantics; the
binary search of :func:`ecu.fixed.table_segment` is written out.

Layout (all ``int64``):

* ``st``: scalar state, ``ST_*`` (the fields of :class:`ecu.core.TcuState`,
  the classifier's counters and the three rolling queues' head and size);
* ``hist``: the lead's ring of :data:`ecu.core.LEAD_HISTORY` target ratios;
* ``q_steps``, ``q_values``: the three rolling queues' ring buffers, one row
  each (window minimum, window maximum, rise minimum), ``QCAP`` columns used
  per row as that queue's capacity;
* ``cal``: the calibration's integers, ``K_*``; ``xs``, ``sporty``,
  ``economy``: the target lines;
* ``inp``: the inputs, ``IN_*``; ``out``: the outputs, ``OUT_*``.

Without numba :data:`AVAILABLE` is False and :class:`ecu.node.EcuNode` runs
:func:`ecu.core.step` itself.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cvtbase.jit import AVAILABLE as AVAILABLE  # numba is installed
from cvtbase.jit import jit as _jit
from dbc import kernel as dbc_kernel
from dbc.kernel import pack_physical
from ecu.calibration import Calibration
from ecu.classifier import ClassifierState
from ecu.core import LEAD_HISTORY, TcuInputs, TcuOutputs, TcuState
from ecu.rolling import RollingExtreme

# -- scalar state ----------------------------------------------------------------
(ST_TCU_STATE, ST_LAST_COMMAND, ST_TARGET_RATIO, ST_INTEGRAL, ST_PROBABILITY, ST_DRIVE_MODE,
 ST_VALID_STEPS, ST_DEGRADED_STEPS, ST_SPORTY_RPM, ST_ECONOMY_RPM, ST_TARGET_RPM,
 ST_HISTORY_INDEX, ST_LEAD,
 # classifier
 ST_SAMPLE_COUNTER, ST_WINDOW_FILL, ST_RISE_AGE, ST_DWELL_AGE,
 # rolling queues: head and size of rows Q_WINDOW_MIN, Q_WINDOW_MAX, Q_RISE_MIN
 ST_Q_HEAD, ST_Q_HEAD1, ST_Q_HEAD2, ST_Q_SIZE, ST_Q_SIZE1, ST_Q_SIZE2) = range(23)
N_ST = 23
Q_WINDOW_MIN, Q_WINDOW_MAX, Q_RISE_MIN = 0, 1, 2

# -- calibration -----------------------------------------------------------------
(K_WINDOW, K_RISE_STEPS, K_DWELL, K_RISE_THRESHOLD, K_SPORTY_ABOVE, K_ECO_MIN, K_ECO_MAX,
 K_ECO_CHANGE, K_ALPHA, K_RATIO_MIN, K_RATIO_MAX, K_RATE, K_TARGET_RATE, K_LAUNCH,
 K_LAUNCH_OUTPUT, K_KP, K_KI, K_INTEGRAL_LIMIT, K_LEAD_STEPS, K_HOLD, K_RECOVERY,
 K_SAFE, K_QCAP0, K_QCAP1, K_QCAP2, K_QCAP, K_N_POINTS) = range(27)
N_K = 27

# -- inputs and outputs ----------------------------------------------------------
(IN_PEDAL, IN_BRAKE, IN_VEHICLE_SPEED, IN_ENGINE_SPEED, IN_ACTUAL_RATIO, IN_OUTPUT_SPEED,
 IN_VALID, IN_FORCE_MODE, IN_PROBABILITY_OVERRIDE, IN_LIMP_HOME) = range(10)
N_IN = 10
(OUT_RATIO_COMMAND, OUT_TARGET_RATIO, OUT_TARGET_RPM, OUT_SPORTY_RPM, OUT_ECONOMY_RPM,
 OUT_PROBABILITY, OUT_DRIVE_MODE, OUT_TCU_STATE, OUT_P_TERM, OUT_I_TERM) = range(10)
N_OUT = 10

# constants of ecu.core / ecu.fixed / ecu.classifier, repeated for the compiler
# (a test checks they equal the originals)
INIT, RUN, DEGRADED, LIMP_HOME = 0, 1, 2, 3
MODE_NONE, MODE_ECONOMY, MODE_SPORTY = 0, 1, 2
Q16_ONE = 65536
COUNTER_MASK = (1 << 30) - 1
RATIO_PER_RPM_PER_OUTPUT_RAW = 4000
RATIO_RAW_MAX = 5000
OUTPUT_SPEED_RAW_MAX = 40000
PEDAL_RAW_MAX = 1000
PROBABILITY_RAW_ONE = 1000
N_HISTORY = LEAD_HISTORY




# -- ecu.fixed ---------------------------------------------------------------------
@_jit
def _sat(x: int, lo: int, hi: int) -> int:
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@_jit
def _div_round(num: int, den: int) -> int:
    if num >= 0:
        return (num + (den >> 1)) // den
    return -((-num + (den >> 1)) // den)


@_jit
def _shift_round(num: int, bits: int) -> int:
    half = 1 << (bits - 1)
    if num >= 0:
        return (num + half) >> bits
    return -((-num + half) >> bits)


@_jit
def _segment(x: int, xs: np.ndarray) -> int:
    """:func:`ecu.fixed.table_segment`: ``bisect_right(xs, x) - 1``, clamped."""
    lo = 0
    hi = xs.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if x < xs[mid]:
            hi = mid
        else:
            lo = mid + 1
    i = lo - 1
    last = xs.shape[0] - 2
    if i < 0:
        return 0
    if i > last:
        return last
    return i


@_jit
def _interp_scaled(x: int, xs: np.ndarray, ys: np.ndarray, i: int, bits: int) -> int:
    x0 = xs[i]
    x1 = xs[i + 1]
    if x <= x0:
        return ys[i] << bits
    if x >= x1:
        return ys[i + 1] << bits
    y0 = ys[i]
    return (y0 << bits) + _div_round(((ys[i + 1] - y0) << bits) * (x - x0), x1 - x0)


# -- ecu.rolling ---------------------------------------------------------------------
@_jit
def _rolling_update(st: np.ndarray, q_steps: np.ndarray, q_values: np.ndarray, q: int,
                    cap: int, is_max: bool, now: int, value: int, span: int) -> int:
    steps = q_steps[q]
    values = q_values[q]
    head = st[ST_Q_HEAD + q]
    size = st[ST_Q_SIZE + q]
    if is_max:
        while size and values[(head + size - 1) % cap] <= value:
            size -= 1
    else:
        while size and values[(head + size - 1) % cap] >= value:
            size -= 1
    while size and ((now - steps[head]) & COUNTER_MASK) > span:
        head = (head + 1) % cap
        size -= 1
    if size == cap:
        head = (head + 1) % cap
        size -= 1
    tail = (head + size) % cap
    steps[tail] = now
    values[tail] = value
    st[ST_Q_HEAD + q] = head
    st[ST_Q_SIZE + q] = size + 1
    return values[head]


# -- ecu.classifier ------------------------------------------------------------------
@_jit
def _classifier_reset(st: np.ndarray, cal: np.ndarray) -> None:
    for q in range(3):
        st[ST_Q_HEAD + q] = 0
        st[ST_Q_SIZE + q] = 0
    st[ST_WINDOW_FILL] = 0
    st[ST_RISE_AGE] = cal[K_WINDOW] + 1


@_jit
def _classify(st: np.ndarray, q_steps: np.ndarray, q_values: np.ndarray, pedal_raw: int,
              force_mode: int, mode: int, cal: np.ndarray) -> int:
    window = cal[K_WINDOW]
    now = (st[ST_SAMPLE_COUNTER] + 1) & COUNTER_MASK
    st[ST_SAMPLE_COUNTER] = now
    if st[ST_WINDOW_FILL] <= window:
        st[ST_WINDOW_FILL] += 1
    low = _rolling_update(st, q_steps, q_values, Q_WINDOW_MIN, cal[K_QCAP0], False, now,
                          pedal_raw, window)
    high = _rolling_update(st, q_steps, q_values, Q_WINDOW_MAX, cal[K_QCAP1], True, now,
                           pedal_raw, window)
    rise_low = _rolling_update(st, q_steps, q_values, Q_RISE_MIN, cal[K_QCAP2], False, now,
                               pedal_raw, cal[K_RISE_STEPS])
    if st[ST_RISE_AGE] <= window:
        st[ST_RISE_AGE] += 1
    if pedal_raw - rise_low > cal[K_RISE_THRESHOLD]:
        start_age = (now - q_steps[Q_RISE_MIN, st[ST_Q_HEAD + Q_RISE_MIN]]) & COUNTER_MASK
        if start_age < st[ST_RISE_AGE]:
            st[ST_RISE_AGE] = start_age
    if st[ST_RISE_AGE] <= window or high > cal[K_SPORTY_ABOVE]:
        candidate = MODE_SPORTY
    elif (st[ST_WINDOW_FILL] > window
          and high - low <= cal[K_ECO_CHANGE]
          and low >= cal[K_ECO_MIN]
          and high <= cal[K_ECO_MAX]):
        candidate = MODE_ECONOMY
    else:
        candidate = MODE_NONE
    dwell_age = st[ST_DWELL_AGE]
    if dwell_age < cal[K_DWELL]:
        dwell_age += 1
    if force_mode == MODE_ECONOMY or force_mode == MODE_SPORTY:
        new_mode = force_mode
    elif candidate != MODE_NONE and dwell_age >= cal[K_DWELL]:
        new_mode = candidate
    else:
        new_mode = mode
    if new_mode != mode:
        dwell_age = 0
    st[ST_DWELL_AGE] = dwell_age
    return new_mode


# -- ecu.core --------------------------------------------------------------------------
@_jit
def _next_state(st: np.ndarray, inp: np.ndarray, cal: np.ndarray) -> int:
    valid = inp[IN_VALID] != 0
    recovery = cal[K_RECOVERY]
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
    else:
        new = RUN if qualified else DEGRADED
    if new != old:
        if new == DEGRADED:
            st[ST_DEGRADED_STEPS] = 0 if old == RUN else cal[K_HOLD]
        elif new == RUN:
            _classifier_reset(st, cal)
    return new


@_jit
def _update_probability(st: np.ndarray, inp: np.ndarray, cal: np.ndarray) -> None:
    override = inp[IN_PROBABILITY_OVERRIDE]
    if override >= 0:
        override = _sat(override, 0, PROBABILITY_RAW_ONE)
        st[ST_PROBABILITY] = _div_round(override * Q16_ONE, PROBABILITY_RAW_ONE)
        return
    mode = st[ST_DRIVE_MODE]
    if mode == MODE_NONE or st[ST_TCU_STATE] != RUN:
        return
    p = st[ST_PROBABILITY]
    diff = (Q16_ONE if mode == MODE_SPORTY else 0) - p
    delta = _shift_round(diff * cal[K_ALPHA], 16)
    if delta == 0 and diff != 0:
        delta = 1 if diff > 0 else -1
    st[ST_PROBABILITY] = _sat(p + delta, 0, Q16_ONE)


@_jit
def _target_ratio(st: np.ndarray, hist: np.ndarray, pedal_raw: int, inp: np.ndarray,
                  cal: np.ndarray, xs: np.ndarray, sporty: np.ndarray,
                  economy: np.ndarray) -> int:
    seg = _segment(pedal_raw, xs)
    sporty_q4 = _interp_scaled(pedal_raw, xs, sporty, seg, 4)
    economy_q4 = _interp_scaled(pedal_raw, xs, economy, seg, 4)
    p_q12 = _shift_round(st[ST_PROBABILITY], 4)
    target_q4 = economy_q4 + _shift_round(p_q12 * (sporty_q4 - economy_q4), 12)
    st[ST_SPORTY_RPM] = _shift_round(sporty_q4, 4)
    st[ST_ECONOMY_RPM] = _shift_round(economy_q4, 4)
    st[ST_TARGET_RPM] = _shift_round(target_q4, 4)
    output_speed_raw = _sat(inp[IN_OUTPUT_SPEED], 0, OUTPUT_SPEED_RAW_MAX)
    if output_speed_raw < cal[K_LAUNCH_OUTPUT]:
        ratio_raw = cal[K_LAUNCH]
    else:
        ratio_raw = _div_round(target_q4 * (RATIO_PER_RPM_PER_OUTPUT_RAW >> 4),
                               output_speed_raw)
    ratio_raw = _sat(ratio_raw, cal[K_RATIO_MIN], cal[K_RATIO_MAX])
    rate = cal[K_TARGET_RATE]
    last = st[ST_TARGET_RATIO]
    ratio_raw = _sat(ratio_raw, last - rate, last + rate)
    st[ST_TARGET_RATIO] = ratio_raw
    i = st[ST_HISTORY_INDEX] + 1
    if i == N_HISTORY:
        i = 0
    st[ST_HISTORY_INDEX] = i
    hist[i] = ratio_raw
    j = i - cal[K_LEAD_STEPS]
    if j < 0:
        j += N_HISTORY
    st[ST_LEAD] = ratio_raw - hist[j]
    return ratio_raw


@_jit
def _pi(st: np.ndarray, target_raw: int, actual_raw: int, entering: bool, cal: np.ndarray,
        out: np.ndarray) -> int:
    last = st[ST_LAST_COMMAND]
    limit = cal[K_INTEGRAL_LIMIT]
    error = target_raw - _sat(actual_raw, 0, RATIO_RAW_MAX)
    p_term = _shift_round(cal[K_KP] * error, 8)
    feed = target_raw + st[ST_LEAD]
    held = st[ST_INTEGRAL]
    if entering:
        i_term = _sat(last - feed - p_term, -limit, limit)
        integral = i_term * Q16_ONE
        held = integral
    else:
        integral = _sat(held + cal[K_KI] * error, -limit * Q16_ONE, limit * Q16_ONE)
        i_term = _shift_round(integral, 16)
    i_lo = cal[K_RATIO_MIN] - feed - p_term
    i_hi = cal[K_RATIO_MAX] - feed - p_term
    if i_term < i_lo or i_term > i_hi:
        i_term = _sat(_sat(i_term, i_lo, i_hi), -limit, limit)
        integral = i_term * Q16_ONE
    u = _sat(feed + p_term + i_term, cal[K_RATIO_MIN], cal[K_RATIO_MAX])
    rate = cal[K_RATE]
    command = _sat(u, last - rate, last + rate)
    if command != u:
        integral = held
        i_term = _shift_round(integral, 16)
    st[ST_INTEGRAL] = integral
    out[OUT_P_TERM] = p_term
    out[OUT_I_TERM] = i_term
    return command


#: offsets in the one memory vector (``mem``): st, inputs, outputs, history, queues
M_ST = 0
M_IN = M_ST + N_ST
M_OUT = M_IN + N_IN
M_HIST = M_OUT + N_OUT
M_QUEUES = M_HIST + N_HISTORY


@_jit
def step(mem: np.ndarray, calv: np.ndarray) -> None:
    """:func:`ecu.core.step` on ``mem`` (state, inputs, outputs) and ``calv``.

    Two arrays only: numba checks the type of every argument on each call
    (~0.1 us per array), so the parts are views into one vector each.
    """
    cap = calv[K_QCAP]
    n = calv[K_N_POINTS]
    _step(mem[M_ST:M_IN], mem[M_HIST:M_QUEUES],
          mem[M_QUEUES:M_QUEUES + 3 * cap].reshape((3, cap)),
          mem[M_QUEUES + 3 * cap:M_QUEUES + 6 * cap].reshape((3, cap)),
          mem[M_IN:M_OUT], calv[:N_K], calv[N_K:N_K + n], calv[N_K + n:N_K + 2 * n],
          calv[N_K + 2 * n:N_K + 3 * n], mem[M_OUT:M_HIST])


@_jit
def step_pack(mem: np.ndarray, calv: np.ndarray, tx_i: np.ndarray, tx_f: np.ndarray,
              out: np.ndarray, counter: int) -> None:
    """:func:`step`, then TCU_Command and TCU_Target packed from its outputs into
    ``out`` (8 bytes each) with the alive counter ``counter``: the node's
    generated packers' bytes (:func:`dbc.kernel.pack_physical`, here on raw
    values: a layout of scale 1 and offset 0, see :meth:`CompiledStep.attach_frames`)."""
    step(mem, calv)
    pack_physical(tx_i, tx_f, 0, mem, counter, out[0:8])
    pack_physical(tx_i, tx_f, 1, mem, counter, out[8:16])


@_jit
def _step(st: np.ndarray, hist: np.ndarray, q_steps: np.ndarray, q_values: np.ndarray,
          inp: np.ndarray, cal: np.ndarray, xs: np.ndarray, sporty: np.ndarray,
          economy: np.ndarray, out: np.ndarray) -> None:
    old_state = st[ST_TCU_STATE]
    new = _next_state(st, inp, cal)
    st[ST_TCU_STATE] = new
    last = st[ST_LAST_COMMAND]
    rate = cal[K_RATE]
    if new == RUN:
        entering = old_state != RUN
        if entering:
            st[ST_TARGET_RATIO] = last
        pedal_raw = _sat(inp[IN_PEDAL], 0, PEDAL_RAW_MAX)
        st[ST_DRIVE_MODE] = _classify(st, q_steps, q_values, pedal_raw, inp[IN_FORCE_MODE],
                                      st[ST_DRIVE_MODE], cal)
        _update_probability(st, inp, cal)
        target_raw = _target_ratio(st, hist, pedal_raw, inp, cal, xs, sporty, economy)
        if entering:
            for k in range(N_HISTORY):
                hist[k] = target_raw
            st[ST_LEAD] = 0
        command = _pi(st, target_raw, inp[IN_ACTUAL_RATIO], entering, cal, out)
    else:
        _update_probability(st, inp, cal)
        if new == INIT:
            command = last
        elif new == DEGRADED and st[ST_DEGRADED_STEPS] < cal[K_HOLD]:
            st[ST_DEGRADED_STEPS] += 1
            command = last
        else:
            command = _sat(cal[K_SAFE], last - rate, last + rate)
        st[ST_TARGET_RATIO] = command
        st[ST_INTEGRAL] = 0
        target_raw = command
        out[OUT_P_TERM] = 0
        out[OUT_I_TERM] = 0
    command = _sat(command, cal[K_RATIO_MIN], cal[K_RATIO_MAX])
    st[ST_LAST_COMMAND] = command
    out[OUT_RATIO_COMMAND] = command
    out[OUT_TARGET_RATIO] = target_raw
    out[OUT_TARGET_RPM] = st[ST_TARGET_RPM]
    out[OUT_SPORTY_RPM] = st[ST_SPORTY_RPM]
    out[OUT_ECONOMY_RPM] = st[ST_ECONOMY_RPM]
    out[OUT_PROBABILITY] = _shift_round(st[ST_PROBABILITY] * PROBABILITY_RAW_ONE, 16)
    out[OUT_DRIVE_MODE] = st[ST_DRIVE_MODE]
    out[OUT_TCU_STATE] = new


def _calibration_vector(cal: Calibration) -> np.ndarray:
    c, pr, r, pi, s = cal.classifier, cal.probability, cal.ratio, cal.pi, cal.states
    k = np.zeros(N_K, dtype=np.int64)
    k[[K_WINDOW, K_RISE_STEPS, K_DWELL, K_RISE_THRESHOLD, K_SPORTY_ABOVE, K_ECO_MIN,
       K_ECO_MAX, K_ECO_CHANGE]] = (
        c.window_steps, c.rise_steps, c.dwell_steps, c.rise_threshold_raw,
        c.sporty_pedal_above_raw, c.economy_pedal_min_raw, c.economy_pedal_max_raw,
        c.economy_max_change_raw)
    k[K_ALPHA] = pr.alpha_q16
    k[[K_RATIO_MIN, K_RATIO_MAX, K_RATE, K_TARGET_RATE, K_LAUNCH, K_LAUNCH_OUTPUT]] = (
        r.min_raw, r.max_raw, r.rate_limit_raw_per_step, r.target_rate_limit_raw_per_step,
        r.launch_raw, r.launch_output_speed_raw)
    k[[K_KP, K_KI, K_INTEGRAL_LIMIT, K_LEAD_STEPS]] = (
        pi.kp_q8, pi.ki_q16_per_step, pi.integral_limit_raw, pi.lead_steps)
    k[[K_HOLD, K_RECOVERY, K_SAFE]] = (s.degraded_hold_steps, s.recovery_steps,
                                      s.safe_ratio_raw)
    k[[K_QCAP0, K_QCAP1, K_QCAP2]] = (c.window_steps + 1, c.window_steps + 1, c.rise_steps + 1)
    k[K_QCAP] = max(c.window_steps, c.rise_steps) + 1
    lines = cal.lines
    k[K_N_POINTS] = len(lines.pedal_breakpoints_raw)
    return np.concatenate((k, np.array(lines.pedal_breakpoints_raw + lines.sporty_engine_speed_rpm
                                       + lines.economy_engine_speed_rpm, dtype=np.int64)))


class CompiledStep:
    """:func:`ecu.core.step` for one calibration, with its state in arrays.

    ``load(state)`` takes a :class:`ecu.core.TcuState`; :meth:`run` does one
    step on :class:`~ecu.core.TcuInputs` into :class:`~ecu.core.TcuOutputs`;
    :meth:`state` gives the state back as a new ``TcuState`` (for tests and
    inspection).
    """

    def __init__(self, cal: Calibration, state: TcuState) -> None:
        self.cal = cal
        self.calv = _calibration_vector(cal)
        cap = int(self.calv[K_QCAP])
        self.mem = np.zeros(M_QUEUES + 6 * cap, dtype=np.int64)
        # views into mem
        self.st = self.mem[M_ST:M_IN]
        self.inp = self.mem[M_IN:M_OUT]
        self.out = self.mem[M_OUT:M_HIST]
        self.hist = self.mem[M_HIST:M_QUEUES]
        self.q_steps = self.mem[M_QUEUES:M_QUEUES + 3 * cap].reshape((3, cap))
        self.q_values = self.mem[M_QUEUES + 3 * cap:].reshape((3, cap))
        self.load(state)
        # compile (or load from numba's cache) now, on a scratch copy, not in the
        # first real-time cycle
        step(self.mem.copy(), self.calv)

    def load(self, state: TcuState) -> None:
        """Take ``state`` (a :class:`ecu.core.TcuState`) as the current state."""
        st = self.st
        cs = state.classifier
        st[:ST_Q_HEAD] = (
            state.tcu_state, state.last_command_raw, state.target_ratio_raw,
            state.integral_q16, state.probability_q16, state.drive_mode, state.valid_steps,
            state.degraded_steps, state.sporty_engine_speed_rpm,
            state.economy_engine_speed_rpm, state.target_engine_speed_rpm,
            state.target_history_index, state.target_lead_raw,
            cs.sample_counter, cs.window_fill, cs.rise_age, cs.dwell_age)
        self.hist[:] = state.target_history
        for q, queue in enumerate((cs.window_min, cs.window_max, cs.rise_min)):
            st[ST_Q_HEAD + q] = queue.head
            st[ST_Q_SIZE + q] = queue.size
            self.q_steps[q, :queue.capacity] = queue.steps
            self.q_values[q, :queue.capacity] = queue.values

    def state(self) -> TcuState:
        """The current state as a :class:`ecu.core.TcuState` (a new object)."""
        st = self.st.tolist()
        cs = ClassifierState(self.cal.classifier)
        cs.sample_counter, cs.window_fill, cs.rise_age, cs.dwell_age = \
            st[ST_SAMPLE_COUNTER:ST_Q_HEAD]
        for q, queue in enumerate((cs.window_min, cs.window_max, cs.rise_min)):
            _load_queue(queue, st[ST_Q_HEAD + q], st[ST_Q_SIZE + q],
                        self.q_steps[q].tolist(), self.q_values[q].tolist())
        return TcuState(
            tcu_state=st[ST_TCU_STATE], last_command_raw=st[ST_LAST_COMMAND],
            target_ratio_raw=st[ST_TARGET_RATIO], integral_q16=st[ST_INTEGRAL],
            probability_q16=st[ST_PROBABILITY], drive_mode=st[ST_DRIVE_MODE],
            classifier=cs, valid_steps=st[ST_VALID_STEPS],
            degraded_steps=st[ST_DEGRADED_STEPS],
            sporty_engine_speed_rpm=st[ST_SPORTY_RPM],
            economy_engine_speed_rpm=st[ST_ECONOMY_RPM],
            target_engine_speed_rpm=st[ST_TARGET_RPM],
            target_history=self.hist.tolist(), target_history_index=st[ST_HISTORY_INDEX],
            target_lead_raw=st[ST_LEAD])

    def attach_frames(self, codec: Any, command: str, target: str) -> None:
        """Pack ``command`` and ``target`` (TCU_Command, TCU_Target) in the step's
        call (:meth:`run_pack`): their signals from the outputs, in DBC order
        (ratio command, target ratio, state, mode; target engine speed,
        probability, sporty and economy speeds), as raw values."""

        def raw_layout(name: str, outputs: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
            tx_i, tx_f = dbc_kernel.tx_layout(codec, (name,), (tuple(M_OUT + o for o in outputs),))
            tx_f[0, dbc_kernel.TF_SCALE::dbc_kernel.N_TF] = 1.0  # raw values in, raw out
            tx_f[0, dbc_kernel.TF_OFFSET::dbc_kernel.N_TF] = 0.0
            return tx_i, tx_f

        ci, cf = raw_layout(command, (OUT_RATIO_COMMAND, OUT_TARGET_RATIO, OUT_TCU_STATE,
                                      OUT_DRIVE_MODE))
        ti, tf = raw_layout(target, (OUT_TARGET_RPM, OUT_PROBABILITY, OUT_SPORTY_RPM,
                                     OUT_ECONOMY_RPM))
        width = max(ci.shape[1], ti.shape[1])
        self.tx_i = np.zeros((3, width), dtype=np.int64)
        self.tx_i[0, :ci.shape[1]] = ci[0]
        self.tx_i[1, :ti.shape[1]] = ti[0]
        self.tx_i[2, :ci.shape[1]] = ci[1]  # the CRC table row
        self.tx_f = np.zeros((2, max(cf.shape[1], tf.shape[1])))
        self.tx_f[0, :cf.shape[1]] = cf[0]
        self.tx_f[1, :tf.shape[1]] = tf[0]
        self.frames_out = np.zeros(16, dtype=np.uint8)
        self.frames_view = self.frames_out.data
        step_pack(self.mem.copy(), self.calv, self.tx_i, self.tx_f, self.frames_out.copy(), 0)

    def run_pack(self, values: tuple[int, ...], outputs: TcuOutputs,
                 counter: int) -> list[int]:
        """:meth:`run_values`, and the two frames packed into ``frames_out``."""
        self.inp[:] = values
        step_pack(self.mem, self.calv, self.tx_i, self.tx_f, self.frames_out, counter)
        return self._store_outputs(outputs)

    def run(self, inputs: TcuInputs, outputs: TcuOutputs) -> TcuOutputs:
        """One step (as :func:`ecu.core.step`), outputs written into ``outputs``."""
        i = inputs
        self.run_values((i.pedal_raw, i.brake_raw, i.vehicle_speed_raw, i.engine_speed_raw,
                         i.actual_ratio_raw, i.output_speed_raw, i.inputs_valid, i.force_mode,
                         i.probability_override_raw, i.limp_home_request), outputs)
        return outputs

    def run_values(self, values: tuple[int, ...], outputs: TcuOutputs) -> list[int]:
        """:meth:`run` with the inputs as a tuple in ``IN_*`` order; returns the
        outputs in ``OUT_*`` order too (also written into ``outputs``)."""
        self.inp[:] = values
        step(self.mem, self.calv)
        return self._store_outputs(outputs)

    def _store_outputs(self, outputs: TcuOutputs) -> list[int]:
        """The step's outputs into ``outputs``; also returned in ``OUT_*`` order."""
        out = self.out.tolist()
        o = outputs
        (o.ratio_command_raw, o.target_ratio_raw, o.target_engine_speed_raw,
         o.sporty_engine_speed_raw, o.economy_engine_speed_raw, o.target_probability_raw,
         o.drive_mode, o.tcu_state, o.p_term_raw, o.i_term_raw) = out
        return out


def _load_queue(queue: RollingExtreme, head: int, size: int, steps: list[int],
                values: list[int]) -> None:
    queue.head = head
    queue.size = size
    queue.steps[:] = steps[:queue.capacity]
    queue.values[:] = values[:queue.capacity]
