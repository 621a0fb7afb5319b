"""The candump -L recorder: a ``can.Listener`` writing ``bus.log``.

Byte for byte what ``can.CanutilsLogWriter`` writes for a listener (tests
compare them), faster: standard-ID data frames are formatted here, buffered,
and written in batches.  The SIL taps the nodes' transmissions into it
(:meth:`CandumpRecorder.write_sent`) instead of adding a third bus node; the
log readers are beside it in :mod:`tools.logio.logs`.
"""

from __future__ import annotations

from pathlib import Path

import can

#: the channel label written in every line
LOG_CHANNEL = "vcan0"


class CandumpRecorder(can.Listener):
    """Writes received frames as candump -L lines, exactly as ``CanutilsLogWriter``.

    Standard-ID data frames (the SIL's traffic) are formatted here; anything
    else (extended, remote, error, FD, frames not marked received) and any
    timestamp the writer would replace go through the writer itself.

    A ``can.Listener``: a ``can.Notifier`` (or a bus loop) feeds it received
    frames through :meth:`on_message_received`; the SIL instead taps each
    transmission with :meth:`write_sent` and calls :meth:`end_tick` once per
    tick (no third copy of every frame), the same lines byte for byte.
    """

    def __init__(self, path: Path, channel: str = LOG_CHANNEL) -> None:
        self.writer = can.CanutilsLogWriter(str(path), channel=channel)
        self.file = self.writer.file
        self.channel = channel
        self.frames = 0
        self._lines: list[str] = []
        self._sent: list[can.Message] = []
        self._first_ts: float | None = None
        self._prefix_ts = -1.0
        self._prefix = ""
        self._ids = {i: f" {i:03X}#" for i in range(0x800)}

    def on_message_received(self, msg: can.Message) -> None:
        """A received frame (the ``can.Listener`` entry point): :meth:`write`."""
        self.write(msg)

    def write(self, msg: can.Message) -> None:
        if self._sent:  # keep the order with tapped frames not formatted yet
            self._format_sent()
        self.frames += 1
        ts = msg.timestamp
        if self._first_ts is None:
            self._first_ts = ts or 0.0
            self.writer.last_timestamp = self._first_ts  # what the writer would keep
        if (msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame or msg.is_fd
                or not msg.is_rx or ts is None or ts < self._first_ts or msg.channel is None):
            self.flush()
            msg.channel = self.channel
            self.writer.on_message_received(msg)
            return
        if ts != self._prefix_ts:
            self._prefix_ts = ts
            self._prefix = f"({ts:f}) {self.channel}"
        self._lines.append(f"{self._prefix}{self._ids[msg.arbitration_id]}"
                           f"{msg.data.hex().upper()} R\n")

    def write_sent(self, msg: can.Message) -> None:
        """A frame as a passive listener on the bus logs it (``R``, channel label).

        The SIL's recorder taps the nodes' transmissions instead of being a
        third bus node: the virtual bus delivers every frame synchronously, in
        send order, so this is line for line what a listener would receive,
        without a third copy of every frame.  Kept until :meth:`flush` (once
        per tick), which formats them in order.
        """
        self._sent.append(msg)

    def _format_sent(self) -> None:
        sent = self._sent
        self._sent = []
        lines = self._lines
        ids = self._ids
        # the payloads of the tick in hex at once, then one slice per frame
        hexes = b"".join([msg.data for msg in sent]).hex().upper()
        end = 0
        for msg in sent:
            start = end
            end += 2 * len(msg.data)
            if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame or msg.is_fd:
                heard = msg.__copy__()
                heard.is_rx = True
                heard.channel = self.channel
                self.write(heard)
                continue
            self.frames += 1
            ts = msg.timestamp
            if self._first_ts is None:
                self._first_ts = ts or 0.0
                self.writer.last_timestamp = self._first_ts
            if ts is None or ts < self._first_ts:
                ts = self._first_ts  # as the writer clamps it
            if ts != self._prefix_ts:
                self._prefix_ts = ts
                self._prefix = f"({ts:f}) {self.channel}"
            lines.append(f"{self._prefix}{ids[msg.arbitration_id]}{hexes[start:end]} R\n")

    #: formatted lines kept before one write to the file (the SIL's ticks)
    BATCH_LINES = 2048

    def end_tick(self) -> None:
        """Format the frames tapped this tick; write to the file every
        :attr:`BATCH_LINES` lines (and at :meth:`flush` / :meth:`stop`)."""
        if self._sent:
            self._format_sent()
        if len(self._lines) >= self.BATCH_LINES:
            self.flush()

    def flush(self) -> None:
        if self._sent:
            self._format_sent()
        if self._lines:
            self.file.write("".join(self._lines))
            self._lines.clear()

    def stop(self) -> None:
        self.flush()
        self.writer.stop()
