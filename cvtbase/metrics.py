"""Trace metrics shared by the plant, the compare command and the analysers.

``pearson_r`` is eq. (3) of the paper; ``max_abs_error`` its companion.  The
shift-shock helpers work on sampled traces (numpy arrays, uniform or not).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike


def pearson_r(x: ArrayLike, y: ArrayLike) -> float:
    """Pearson's product-moment correlation (eq. 3); NaN if either is constant."""
    a = np.asarray(x, dtype=float)
    b = np.asarray(y, dtype=float)
    if a.shape != b.shape or a.size < 2:
        raise ValueError(f"pearson_r needs two equal-length series of >= 2 values, got {a.shape} and {b.shape}")
    da = a - a.mean()
    db = b - b.mean()
    den = math.sqrt(float(np.sum(da * da)) * float(np.sum(db * db)))
    return float(np.sum(da * db) / den) if den > 0.0 else math.nan


def max_abs_error(x: ArrayLike, y: ArrayLike) -> float:
    """Largest |x - y| over equal-length series."""
    a = np.asarray(x, dtype=float)
    b = np.asarray(y, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"max_abs_error needs equal-length series, got {a.shape} and {b.shape}")
    return float(np.max(np.abs(a - b))) if a.size else 0.0


def peak_jerk_mps3(time_s: ArrayLike, accel_mps2: ArrayLike, smooth_s: float = 0.05) -> float:
    """Largest |d(accel)/dt| after a moving average over ``smooth_s`` (rejects step noise)."""
    t = np.asarray(time_s, dtype=float)
    a = np.asarray(accel_mps2, dtype=float)
    if t.size < 3:
        return 0.0
    dt = float(np.median(np.diff(t)))
    n = max(1, int(round(smooth_s / dt)))
    if n > 1:
        a = np.convolve(a, np.ones(n) / n, mode="valid")
        t = t[n - 1:]
    return float(np.max(np.abs(np.diff(a) / np.diff(t))))


def shift_times(time_s: ArrayLike, gear: ArrayLike) -> np.ndarray:
    """Times at which the (integer) gear signal changes."""
    t = np.asarray(time_s, dtype=float)
    g = np.asarray(gear, dtype=float)
    idx = np.nonzero(np.diff(g) != 0)[0] + 1
    return t[idx]


def ratio_steps(ratio: ArrayLike, threshold: float) -> int:
    """Number of sample-to-sample ratio changes larger than ``threshold``."""
    r = np.asarray(ratio, dtype=float)
    return int(np.count_nonzero(np.abs(np.diff(r)) > threshold))


def _windows(t: np.ndarray, events: np.ndarray, before_s: float, after_s: float) -> list[np.ndarray]:
    return [np.nonzero((t >= e - before_s) & (t <= e + after_s))[0] for e in events]


#: shift windows: a gear signal changes when the shift ends, so look back further
SHIFT_BEFORE_S = 0.7
SHIFT_AFTER_S = 0.3


def engine_speed_drops_rpm(time_s: ArrayLike, engine_speed_rpm: ArrayLike, events_s: ArrayLike,
                           before_s: float = SHIFT_BEFORE_S, after_s: float = SHIFT_AFTER_S) -> list[float]:
    """Per shift event: the largest fall of engine speed (peak before -> later minimum)."""
    t = np.asarray(time_s, dtype=float)
    n = np.asarray(engine_speed_rpm, dtype=float)
    drops = []
    for w in _windows(t, np.asarray(events_s, dtype=float), before_s, after_s):
        if w.size < 2:
            drops.append(0.0)
            continue
        seg = n[w]
        running_max = np.maximum.accumulate(seg)
        drops.append(float(np.max(running_max - seg)))
    return drops


def valley_depth(values: ArrayLike) -> float:
    """Deepest dip of a signal that recovers: max over t of min(highest before t,
    highest after t) - value(t).  A monotonic signal has depth 0."""
    q = np.asarray(values, dtype=float)
    if q.size < 3:
        return 0.0
    left = np.maximum.accumulate(q)
    right = np.maximum.accumulate(q[::-1])[::-1]
    return float(np.max(np.minimum(left, right) - q))


def torque_dips_nm(time_s: ArrayLike, torque_nm: ArrayLike, events_s: ArrayLike,
                   before_s: float = SHIFT_BEFORE_S, after_s: float = SHIFT_AFTER_S) -> list[float]:
    """Per shift event: depth of the torque hole around it (see :func:`valley_depth`)."""
    t = np.asarray(time_s, dtype=float)
    q = np.asarray(torque_nm, dtype=float)
    return [valley_depth(q[w]) for w in _windows(t, np.asarray(events_s, dtype=float), before_s, after_s)]


def peak_jerk_in_windows_mps3(time_s: ArrayLike, accel_mps2: ArrayLike, events_s: ArrayLike,
                              before_s: float = SHIFT_BEFORE_S, after_s: float = SHIFT_AFTER_S) -> float:
    """Largest :func:`peak_jerk_mps3` inside the shift windows (0 without events)."""
    t = np.asarray(time_s, dtype=float)
    a = np.asarray(accel_mps2, dtype=float)
    jerks = [peak_jerk_mps3(t[w], a[w]) for w in _windows(t, np.asarray(events_s, dtype=float), before_s, after_s)
             if w.size >= 3]
    return max(jerks, default=0.0)
