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
"""

from __future__ import annotations

from ecu.calibration import ClassifierCal
from ecu.fixed import COUNTER_MASK, counter_age
from ecu.rolling import RollingExtreme

MODE_NONE = 0
MODE_ECONOMY = 1
MODE_SPORTY = 2


class ClassifierState:
    """Preallocated classifier memory."""

    __slots__ = ("sample_counter", "window_fill", "rise_age", "dwell_age",
                 "window_min", "window_max", "rise_min")

    def __init__(self, cal: ClassifierCal) -> None:
        self.sample_counter = 0
        self.window_min = RollingExtreme(cal.window_steps, is_max=False)
        self.window_max = RollingExtreme(cal.window_steps, is_max=True)
        self.rise_min = RollingExtreme(cal.rise_steps, is_max=False)
        #: samples in the window so far, saturating at window_steps + 1 (full)
        self.window_fill = 0
        #: steps since the start of the latest rise; window_steps + 1 = none
        self.rise_age = cal.window_steps + 1
        #: steps since the last mode change, saturating at dwell_steps
        self.dwell_age = cal.dwell_steps


def classifier_reset(cs: ClassifierState, cal: ClassifierCal) -> None:
    """Forget the pedal history (the dwell timer keeps its count)."""
    cs.window_min.clear()
    cs.window_max.clear()
    cs.rise_min.clear()
    cs.window_fill = 0
    cs.rise_age = cal.window_steps + 1


def classify(cs: ClassifierState, pedal_raw: int, force_mode: int, mode: int,
             cal: ClassifierCal) -> int:
    """Take one pedal sample; return the drive mode for this step."""
    window = cal.window_steps
    now = (cs.sample_counter + 1) & COUNTER_MASK
    cs.sample_counter = now
    if cs.window_fill <= window:
        cs.window_fill += 1
    low = cs.window_min.update(now, pedal_raw, window)
    high = cs.window_max.update(now, pedal_raw, window)
    rise_low = cs.rise_min.update(now, pedal_raw, cal.rise_steps)
    if cs.rise_age <= window:
        cs.rise_age += 1
    if pedal_raw - rise_low > cal.rise_threshold_raw:
        start_age = counter_age(now, cs.rise_min.front_step)
        if start_age < cs.rise_age:
            cs.rise_age = start_age
    if cs.rise_age <= window or high > cal.sporty_pedal_above_raw:
        candidate = MODE_SPORTY
    elif (cs.window_fill > window
          and high - low <= cal.economy_max_change_raw
          and low >= cal.economy_pedal_min_raw
          and high <= cal.economy_pedal_max_raw):
        candidate = MODE_ECONOMY
    else:
        candidate = MODE_NONE

    dwell_age = cs.dwell_age
    if dwell_age < cal.dwell_steps:
        dwell_age += 1
    if force_mode == MODE_ECONOMY or force_mode == MODE_SPORTY:
        new_mode = force_mode
    elif candidate != MODE_NONE and dwell_age >= cal.dwell_steps:
        new_mode = candidate
    else:
        new_mode = mode
    if new_mode != mode:
        dwell_age = 0
    cs.dwell_age = dwell_age
    return new_mode
