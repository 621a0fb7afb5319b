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


def engine_speed_drops_rpm(time_s: ArrayLike, engine_speed_rpm: ArrayLike, events_s: ArrayLike,
                           before_s: float = 1.0, after_s: float = 0.5) -> list[float]:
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


def torque_dips_nm(time_s: ArrayLike, torque_nm: ArrayLike, events_s: ArrayLike,
                   before_s: float = 1.0, after_s: float = 0.5, baseline_s: float = 0.2) -> list[float]:
    """Per shift event: how far the torque fell below its level just before the shift window."""
    t = np.asarray(time_s, dtype=float)
    q = np.asarray(torque_nm, dtype=float)
    dips = []
    for e in np.asarray(events_s, dtype=float):
        w = np.nonzero((t >= e - before_s) & (t <= e + after_s))[0]
        base = np.nonzero((t >= e - before_s - baseline_s) & (t < e - before_s))[0]
        if w.size == 0:
            dips.append(0.0)
            continue
        level = float(np.mean(q[base])) if base.size else float(q[w[0]])
        dips.append(max(0.0, level - float(np.min(q[w]))))
    return dips


def largest_dip_nm(torque_nm: ArrayLike, window: int) -> float:
    """Largest fall of a signal below its running maximum over the last ``window`` samples
    (how deep the worst short torque hole is, without needing shift events)."""
    q = np.asarray(torque_nm, dtype=float)
    if q.size < 2:
        return 0.0
    from numpy.lib.stride_tricks import sliding_window_view

    w = max(2, min(window, q.size))
    view = sliding_window_view(q, w)
    # dip = max over windows of (max before the minimum) - minimum
    running = np.maximum.accumulate(view, axis=1)
    return float(np.max(running - view))
