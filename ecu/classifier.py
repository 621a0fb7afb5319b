"""Sporty / economy classifier on the pedal, after the paper (Sec. III).

Sliding window, evaluated every 10 ms step on the samples of the last
``window_ms`` (3 s: the ``window_steps + 1 = 301`` samples whose age is
``0 .. 300`` steps, so the window spans exactly 3.00 s).  With thresholds in
raw pedal units (0.1 %):

* SPORTY if within the window the pedal **rose by more than**
  ``rise_threshold_raw`` (20 %-points) **within** ``rise_time_ms`` (0.8 s):
  there are samples ``i`` before ``j``, at most ``rise_steps`` (80) steps
  apart, both in the window, with ``pedal[j] - pedal[i] > 200``; or if any
  sample of the window is **above** ``sporty_pedal_above_raw`` (80 %:
  exactly 800 is not sporty).  A rise is detected when it completes (``j`` is
  the newest sample, ``i`` the latest position of the minimum of the last
  0.8 s) and is remembered by the age of its start ``i``: it counts while ``i``
  is inside the window.
* ECONOMY if the window is full (3 s of samples since RUN began), its
  ``max - min`` is **no more than** ``economy_max_change_raw`` (10 %-points)
  and all samples lie **within** ``economy_pedal_min_raw .. economy_pedal_max_raw``
  (10 .. 80 %, both inclusive).  The two rules cannot hold together.
* Otherwise no selection: the mode holds.

Dwell: a *selection* is a change of the drive mode.  After one, the next
change comes at least ``dwell_ms`` (3 s) later; a candidate equal to the
current mode changes nothing and does not restart the dwell.  The first
selection after start may come at once.  ``force_mode`` (1 economy, 2 sporty)
replaces the classifier output, ignoring the dwell; the window keeps sampling.

The history is kept in three monotonic queues (:mod:`ecu.rolling`): window
minimum and maximum (3 s) and the 0.8 s minimum.  It is cleared each time the
TCU enters RUN, so the window only holds continuous, valid pedal data.

Memory (all integers, preallocated by the caller): the scalar state ``cs``
(``C_*``), the queues' ring buffers ``q_steps`` and ``q_values`` (one row per
queue, ``Q_*``, at least ``window_steps + 1`` columns) and the calibration
``kc`` (``KC_*``, built by :func:`classifier_calibration`).
"""
from __future__ import annotations

from typing import Any

from cvtbase.jit import jit
from ecu.calibration import ClassifierCal
from ecu.fixed import COUNTER_MASK, counter_age
from ecu.rolling import front_step, rolling_clear, rolling_update

MODE_NONE = 0
MODE_ECONOMY = 1
MODE_SPORTY = 2

# -- scalar state ``cs`` -----------------------------------------------------------
#: sample counter of the newest pedal sample (wraps at COUNTER_MASK)
C_SAMPLE_COUNTER = 0
#: samples in the window so far, saturating at window_steps + 1 (full)
C_WINDOW_FILL = 1
#: steps since the start of the latest rise; window_steps + 1 = none
C_RISE_AGE = 2
#: steps since the last mode change, saturating at dwell_steps
C_DWELL_AGE = 3
#: each queue's head and size (ecu.rolling.Q_HEAD, Q_SIZE)
C_WINDOW_MIN = 4
C_WINDOW_MAX = 6
C_RISE_MIN = 8
N_C = 10

# -- queue rows of ``q_steps`` / ``q_values`` ----------------------------------------
Q_WINDOW_MIN = 0
Q_WINDOW_MAX = 1
Q_RISE_MIN = 2
N_Q = 3

# -- calibration ``kc`` --------------------------------------------------------------
(KC_WINDOW, KC_RISE_STEPS, KC_DWELL, KC_RISE_THRESHOLD, KC_SPORTY_ABOVE, KC_ECONOMY_MIN,
 KC_ECONOMY_MAX, KC_ECONOMY_CHANGE) = range(8)
N_KC = 8


def classifier_calibration(cal: ClassifierCal) -> tuple[int, ...]:
    """The classifier's calibration in ``KC_*`` order (set-up, not in the step)."""
    return (cal.window_steps, cal.rise_steps, cal.dwell_steps, cal.rise_threshold_raw,
            cal.sporty_pedal_above_raw, cal.economy_pedal_min_raw, cal.economy_pedal_max_raw,
            cal.economy_max_change_raw)


def queue_columns(cal: ClassifierCal) -> int:
    """Columns the queues' buffers need (the longest span, plus one)."""
    return max(cal.window_steps, cal.rise_steps) + 1


@jit
def classifier_init(cs: Any, kc: Any) -> None:
    """The state at start-up: no history, no rise, the first selection free."""
    cs[C_SAMPLE_COUNTER] = 0
    classifier_reset(cs, kc)
    cs[C_DWELL_AGE] = kc[KC_DWELL]


@jit
def classifier_reset(cs: Any, kc: Any) -> None:
    """Forget the pedal history (the dwell timer keeps its count)."""
    rolling_clear(cs, C_WINDOW_MIN)
    rolling_clear(cs, C_WINDOW_MAX)
    rolling_clear(cs, C_RISE_MIN)
    cs[C_WINDOW_FILL] = 0
    cs[C_RISE_AGE] = kc[KC_WINDOW] + 1


@jit
def _candidate(cs: Any, kc: Any, q_steps: Any, q_values: Any, pedal_raw: int) -> int:
    """Take one pedal sample into the window; the mode the window asks for."""
    window = kc[KC_WINDOW]
    now = (cs[C_SAMPLE_COUNTER] + 1) & COUNTER_MASK
    cs[C_SAMPLE_COUNTER] = now
    if cs[C_WINDOW_FILL] <= window:
        cs[C_WINDOW_FILL] += 1
    low = rolling_update(cs, C_WINDOW_MIN, q_steps[Q_WINDOW_MIN], q_values[Q_WINDOW_MIN],
                         False, now, pedal_raw, window)
    high = rolling_update(cs, C_WINDOW_MAX, q_steps[Q_WINDOW_MAX], q_values[Q_WINDOW_MAX],
                          True, now, pedal_raw, window)
    rise_low = rolling_update(cs, C_RISE_MIN, q_steps[Q_RISE_MIN], q_values[Q_RISE_MIN],
                              False, now, pedal_raw, kc[KC_RISE_STEPS])
    if cs[C_RISE_AGE] <= window:
        cs[C_RISE_AGE] += 1
    if pedal_raw - rise_low > kc[KC_RISE_THRESHOLD]:
        start_age = counter_age(now, front_step(cs, C_RISE_MIN, q_steps[Q_RISE_MIN]))
        if start_age < cs[C_RISE_AGE]:
            cs[C_RISE_AGE] = start_age
    if cs[C_RISE_AGE] <= window or high > kc[KC_SPORTY_ABOVE]:
        return MODE_SPORTY
    if (cs[C_WINDOW_FILL] > window
            and high - low <= kc[KC_ECONOMY_CHANGE]
            and low >= kc[KC_ECONOMY_MIN]
            and high <= kc[KC_ECONOMY_MAX]):
        return MODE_ECONOMY
    return MODE_NONE


@jit
def classify(cs: Any, kc: Any, q_steps: Any, q_values: Any, pedal_raw: int, force_mode: int,
             mode: int) -> int:
    """Take one pedal sample; return the drive mode for this step (dwell, forcing)."""
    candidate = _candidate(cs, kc, q_steps, q_values, pedal_raw)
    dwell_age = cs[C_DWELL_AGE]
    if dwell_age < kc[KC_DWELL]:
        dwell_age += 1
    if force_mode == MODE_ECONOMY or force_mode == MODE_SPORTY:
        new_mode = force_mode
    elif candidate != MODE_NONE and dwell_age >= kc[KC_DWELL]:
        new_mode = candidate
    else:
        new_mode = mode
    if new_mode != mode:
        dwell_age = 0
    cs[C_DWELL_AGE] = dwell_age
    return new_mode
