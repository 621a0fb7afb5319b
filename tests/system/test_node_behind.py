"""A real-time node that cannot keep up: it keeps its frames going at the best rate
it can on its schedule, says so on stderr, and does not end as a success.

The node is slowed on purpose (each cycle's work takes 25 ms of a 10 ms period) and
runs on python-can's real ``virtual`` bus in real time, a listener counting what
it sends.
"""

from __future__ import annotations

import argparse
import time

import can
import pytest

from tools.rt.realtime import BEHIND_EXIT_CODE, node_exit_code, run_node

pytestmark = pytest.mark.realtime

WORK_S = 0.025
RUN_S = 2.0


def _args(channel: str) -> argparse.Namespace:
    return argparse.Namespace(interface="virtual", channel=channel, bitrate=None, fd=False,
                              data_bitrate=None, timing=None, bus_kwargs=None, canrc=False,
                              can_config=None, can_context=None, rt_priority=0,
                              stats_json=None)


def _run(channel: str, work_s: float, capsys: pytest.CaptureFixture[str]
         ) -> tuple[int, int, dict[str, object], str]:
    listener = can.Bus(interface="virtual", channel=channel)
    try:
        def on_tick(now_s: float, cycle: int) -> list[can.Message]:
            time.sleep(work_s)
            return [can.Message(arbitration_id=0x110, data=[cycle & 0xFF],
                                is_extended_id=False)]

        stats: dict[str, object] = {}

        def keep(loop, interrupted):  # type: ignore[no-untyped-def]
            from tools.rt.realtime import loop_stats

            stats.update(loop_stats(loop, "slow", interrupted))
            return stats

        loop = run_node(_args(channel), "slow", on_tick, lambda msg, now: None, RUN_S, keep)
        received = 0
        while listener.recv(0.05) is not None:
            received += 1
    finally:
        listener.shutdown()
    return node_exit_code(loop), received, stats, capsys.readouterr().err


def test_a_node_behind_its_schedule_keeps_sending_and_fails(
        capsys: pytest.CaptureFixture[str]) -> None:
    code, received, stats, err = _run("behind", WORK_S, capsys)
    # one frame per cycle it could run: about RUN_S / 30 ms (3 periods a cycle), not a few
    assert received >= 0.5 * RUN_S / (3 * 0.010), received
    assert stats["deadline_misses"] and stats["fell_behind"] is True
    assert code == BEHIND_EXIT_CODE
    assert "behind schedule" in err and "fell behind its schedule" in err
    assert "Traceback" not in err


def test_a_node_on_time_succeeds(capsys: pytest.CaptureFixture[str]) -> None:
    code, received, stats, err = _run("on-time", 0.0, capsys)
    assert code == 0 and stats["fell_behind"] is False
    assert "fell behind" not in err
    assert received >= 0.5 * RUN_S / 0.010
