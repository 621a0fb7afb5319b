"""The candump recorder is a ``can.Listener``: fed by a ``can.Notifier`` it writes
what ``can.CanutilsLogWriter`` writes, byte for byte (the recorder labels every
line with its own channel, so the bus here is named after it)."""

from __future__ import annotations

import time
from pathlib import Path

import can

from tools.logio.recorder import LOG_CHANNEL, CandumpRecorder


def _frames() -> list[can.Message]:
    out = [can.Message(timestamp=1.0 + k * 0.01, arbitration_id=0x100 + k % 5,
                       is_extended_id=False, data=bytes((k * 3 + i) % 256 for i in range(k % 9)))
           for k in range(40)]
    out.append(can.Message(timestamp=2.0, arbitration_id=0x1ABCDE, is_extended_id=True,
                           data=b"\x01\x02"))
    return out


def _notified(listener: can.Listener) -> None:
    sender = can.Bus(interface="virtual", channel=LOG_CHANNEL, preserve_timestamps=True)
    bus = can.Bus(interface="virtual", channel=LOG_CHANNEL, preserve_timestamps=True)
    notifier = can.Notifier(bus, [listener], timeout=0.01)
    try:
        frames = _frames()
        for msg in frames:
            sender.send(msg)
        deadline = time.monotonic() + 5.0
        while bus.queue.qsize() and time.monotonic() < deadline:  # type: ignore[attr-defined]
            time.sleep(0.01)
        time.sleep(0.05)
    finally:
        notifier.stop()
        listener.stop()
        sender.shutdown()
        bus.shutdown()


def test_recorder_is_a_listener_writing_what_canutils_log_writer_writes(tmp_path: Path) -> None:
    ours = CandumpRecorder(tmp_path / "ours.log")
    assert isinstance(ours, can.Listener)
    _notified(ours)
    _notified(can.CanutilsLogWriter(str(tmp_path / "theirs.log"), channel=LOG_CHANNEL))
    text = (tmp_path / "ours.log").read_bytes()
    assert text == (tmp_path / "theirs.log").read_bytes()
    assert text.count(b"\n") == 41 and ours.frames == 41
