"""tools.analysis.timing: per-message count, median period, p99 jitter, max gap."""

from __future__ import annotations

import numpy as np
import pytest

from dbc.codec import default_codec
from tools.analysis.timing import message_timing
from tools.logio.logs import read_log


def test_timing_of_a_regular_10ms_message_with_one_late_frame_and_one_gap() -> None:
    codec = default_codec()
    frame_id = codec.message("PLANT_Driver").frame_id
    t = np.arange(200) * 0.010
    t[50] += 0.002  # one frame 2 ms late: two intervals off by 2 ms
    t = np.delete(t, [120, 121, 122])  # a 40 ms gap
    timing = message_timing(t, np.full(t.size, frame_id), codec)["PLANT_Driver"]
    assert timing["count"] == 197
    assert timing["cycle_time_ms"] == 10
    assert timing["median_period_ms"] == pytest.approx(10.0)
    assert timing["max_gap_ms"] == pytest.approx(40.0)
    # 196 intervals: 1 of 30 ms off, 2 of 2 ms off -> the 99th percentile sits between
    assert 2.0 - 1e-9 <= timing["p99_jitter_ms"] <= 30.0


def test_single_frame_has_no_period_and_unknown_ids_are_left_out() -> None:
    codec = default_codec()
    ids = np.array([codec.message("TCU_Status").frame_id, 0x7FF])
    timing = message_timing(np.array([0.0, 0.1]), ids, codec)
    assert list(timing) == ["TCU_Status"]
    assert timing["TCU_Status"]["count"] == 1 and timing["TCU_Status"]["median_period_ms"] is None


def test_sim_log_timing_is_exactly_periodic(sim_run) -> None:  # type: ignore[no-untyped-def]
    out, _ = sim_run("--duration", "20")
    frames, _ = read_log(out / "bus.log")
    timing = message_timing(frames.timestamp_s, frames.arbitration_id, default_codec())
    for name in ("PLANT_Driver", "PLANT_Powertrain", "TCU_Command", "TCU_Target"):
        assert timing[name]["count"] == 2001
        # 0 within the resolution of the timestamps (µs, and a double at 2000-01-01)
        assert timing[name]["p99_jitter_ms"] == pytest.approx(0.0, abs=1e-3)
    assert timing["PLANT_Status"]["median_period_ms"] == pytest.approx(100.0)
