"""Message timing from log timestamps, per DBC message.

For each message of the DBC seen in the log (reused by the HIL runner):

``count``                   frames with that ID
``cycle_time_ms``           the DBC's ``GenMsgCycleTime`` (None if not cyclic)
``median_period_ms``        median of the intervals between consecutive frames
``p99_jitter_ms``           99th percentile of ``|interval - cycle time|``
                            (None without a cycle time)
``max_gap_ms``              longest interval between consecutive frames

Intervals need two frames; with one frame the period figures are None.
"""

from __future__ import annotations

import numpy as np

from dbc.codec import Codec


def message_timing(
    timestamps: np.ndarray, ids: np.ndarray, codec: Codec
) -> dict[str, dict[str, float | int | None]]:
    """Timing figures per message name (see the module doc), for IDs in the DBC."""
    timestamps = np.asarray(timestamps, dtype=np.float64)
    ids = np.asarray(ids)
    out: dict[str, dict[str, float | int | None]] = {}
    for frame_id, spec in sorted(codec.by_id.items()):
        t = timestamps[ids == frame_id]
        if t.size == 0:
            continue
        cycle_ms = spec.cycle_time_ms or None
        entry: dict[str, float | int | None] = {
            "count": int(t.size),
            "cycle_time_ms": cycle_ms,
            "median_period_ms": None,
            "p99_jitter_ms": None,
            "max_gap_ms": None,
        }
        if t.size >= 2:
            period_ms = np.diff(t) * 1000.0
            entry["median_period_ms"] = float(np.median(period_ms))
            entry["max_gap_ms"] = float(np.max(period_ms))
            if cycle_ms:
                entry["p99_jitter_ms"] = float(np.percentile(np.abs(period_ms - cycle_ms), 99))
        out[spec.name] = entry
    return out
