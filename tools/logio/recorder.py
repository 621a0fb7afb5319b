"""Recorders: ``can.Listener``s writing the bus log (``bus.log``, ``.asc``, ``.blf``, ``.mf4``).

The candump -L recorder (:class:`CandumpRecorder`) writes byte for byte what
``can.CanutilsLogWriter`` writes for a listener (tests compare them),
faster: standard-ID data frames are formatted here, buffered, and written in
batches.  The other formats go through python-can's own writers
(:class:`WriterRecorder`: ``can.ASCWriter``, ``can.BLFWriter``,
``can.MF4Writer``, the last needing asammdf, ``pip install 'cvtbench[mf4]'``).
In the formats with a direction (asc, blf, mf4) a frame of a message the
TCU sends (its DBC sender, :data:`TX_NODE`) is marked sent (``Tx``,
``is_rx=False``), every other frame received (``Rx``): a log of the TCU's
channel, as a bench tool beside the ECU shows it (:func:`tx_ids`,
:class:`DirectedWriter`).  The candump -L log marks every frame ``R``, as
``candump -L`` does on a listening socket (log2long, log2asc read it so).
The SIL taps the nodes' transmissions into a recorder
(:meth:`CandumpRecorder.write_sent`) instead of adding a third bus node; the
log readers are beside it in :mod:`tools.logio.logs`.

Time in a simulated run's log: simulated time plus :data:`SIM_EPOCH_S`
(2000-01-01T00:00:00Z), so the log reads as absolute time, as a recorded one
does (can-utils' ``log2asc`` and other converters take timestamps as
seconds since 1970: from 0 they write a date header per frame for the first
second).  ``signals.csv``'s ``time_s`` stays simulated time from 0.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path
from typing import Any

import can

from dbc.codec import default_codec

# the names a command's parser needs, without python-can (start-up)
from tools.logio.formats import LOG_CHANNEL as LOG_CHANNEL
from tools.logio.formats import LOG_FORMATS as LOG_FORMATS
from tools.logio.formats import SIM_EPOCH_S as SIM_EPOCH_S
from tools.logio.formats import check_log_format as check_log_format
from tools.logio.formats import log_name as log_name

#: the DBC node whose messages the logs with a direction mark as sent (Tx)
TX_NODE = "TCU"


def tx_ids(node: str = TX_NODE, codec: Any = None) -> frozenset[int]:
    """The (standard) IDs of the DBC's messages whose sender is ``node``."""
    if codec is None:
        codec = default_codec()
    return frozenset(spec.frame_id for spec in codec.by_id.values() if node in spec.senders)


def is_received(msg: can.Message, sent: frozenset[int]) -> bool:
    """The frame's direction in a log: False (Tx) for a message of ``sent``."""
    return bool(msg.is_extended_id) or msg.arbitration_id not in sent


def log_writer(path: Path) -> can.Listener:
    """python-can's writer for ``path``'s suffix (``can.Logger``), as ``can.logger`` uses."""
    check_log_format(path.suffix.lstrip(".").lower())
    return can.Logger(str(path))  # type: ignore[no-any-return]


class DirectedWriter(can.Listener):
    """A writer (:func:`log_writer`) whose frames get their direction
    (:func:`is_received`: the TCU's messages Tx, the others Rx) before they are
    written; the frames handed to it are changed so (a recorder's own)."""

    def __init__(self, writer: can.Listener, sent: frozenset[int] | None = None) -> None:
        self.writer = writer
        self.sent = tx_ids() if sent is None else sent

    def on_message_received(self, msg: can.Message) -> None:
        msg.is_rx = is_received(msg, self.sent)
        self.writer.on_message_received(msg)

    def stop(self) -> None:
        self.writer.stop()


def recording_writer(path: Path) -> can.Listener:
    """The writer of a recorder process (``cvtbench hil``'s): :func:`log_writer`,
    for a format with a direction (not candump -L) with the directions marked."""
    writer = log_writer(path)
    if path.suffix.lower() == ".log":
        return writer
    return DirectedWriter(writer)


def open_recorder(path: Path, time_offset_s: float = 0.0) -> CandumpRecorder | WriterRecorder:
    """The SIL's recorder for ``path``: candump -L for ``.log``, else python-can's writer."""
    if path.suffix.lower() == ".log":
        return CandumpRecorder(path, time_offset_s=time_offset_s)
    return WriterRecorder(path, time_offset_s=time_offset_s)


class _DatedAscWriter(can.ASCWriter):
    """``can.ASCWriter`` whose ``date`` header line is ``start_s`` (the simulated
    run's start), not the wall clock: the same run gives the same file."""

    def __init__(self, file: str, start_s: float) -> None:
        self._start_s: float | None = start_s
        super().__init__(file)

    def _format_header_datetime(self, dt: datetime) -> str:
        if self._start_s is not None:  # the first call: the header's date
            dt = datetime.fromtimestamp(self._start_s)
            self._start_s = None
        return super()._format_header_datetime(dt)  # type: ignore[no-any-return]


class WriterRecorder(can.Listener):
    """The SIL's recorder interface (:meth:`write_sent`, :meth:`end_tick`, :meth:`stop`)
    on a python-can writer: the TCU's frames marked sent (``is_rx=False``), the
    others received (:func:`is_received`), timestamps plus ``time_offset_s``."""

    def __init__(self, path: Path, time_offset_s: float = 0.0,
                 sent: frozenset[int] | None = None) -> None:
        self.writer: can.Listener
        if path.suffix.lower() == ".asc" and time_offset_s:
            self.writer = _DatedAscWriter(str(path), start_s=time_offset_s)
        else:
            self.writer = log_writer(path)
        self.offset = time_offset_s
        self.frames = 0
        self.sent = tx_ids() if sent is None else sent

    def on_message_received(self, msg: can.Message) -> None:
        self.write_sent(msg)

    def write_sent(self, msg: can.Message) -> None:
        self.frames += 1
        self.writer.on_message_received(can.Message(
            timestamp=(msg.timestamp or 0.0) + self.offset, arbitration_id=msg.arbitration_id,
            is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
            is_error_frame=msg.is_error_frame, dlc=msg.dlc, data=bytes(msg.data),
            is_fd=msg.is_fd, is_rx=is_received(msg, self.sent),
            bitrate_switch=msg.bitrate_switch,
            error_state_indicator=msg.error_state_indicator))

    def write_all(self, frames: list[can.Message]) -> None:
        """:meth:`write_sent` for each of ``frames``, in order."""
        for msg in frames:
            self.write_sent(msg)

    def end_tick(self) -> None:
        pass

    def flush(self) -> None:
        pass

    def stop(self) -> None:
        self.writer.stop()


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

    def __init__(self, path: Path, channel: str = LOG_CHANNEL, time_offset_s: float = 0.0) -> None:
        self.writer = can.CanutilsLogWriter(str(path), channel=channel)
        #: added to every timestamp (a simulated run's :data:`SIM_EPOCH_S`)
        self.offset = time_offset_s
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
        if self.offset and ts is not None:
            ts += self.offset
            msg = msg.__copy__()
            msg.timestamp = ts
        if self._first_ts is None:
            self._first_ts = ts or self.offset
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

    def write_all(self, frames: list[can.Message]) -> None:
        """:meth:`write_sent` for each of ``frames``, in order."""
        self._sent += frames

    def write_text(self, lines: str, frames: int) -> None:
        """``frames`` lines formatted elsewhere, as this class formats them (the
        lock-step lane's kernel, :mod:`tools.sim.lockstep_kernel`), after the frames
        kept so far."""
        if self._sent:
            self._format_sent()
        self._lines.append(lines)
        self.frames += frames
        self._prefix_ts = -1.0  # (its prefix is made again for the next line)
        self.flush()  # (a call's lines, up to thousands of ticks': to the file at once)

    def _format_sent(self) -> None:
        sent = self._sent
        self._sent = []
        lines = self._lines
        ids = self._ids
        offset = self.offset
        first = self._first_ts
        for msg in sent:
            if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame or msg.is_fd:
                heard = msg.__copy__()
                heard.is_rx = True
                heard.channel = self.channel
                self.write(heard)
                first = self._first_ts
                continue
            self.frames += 1
            ts = msg.timestamp
            if ts is not None:
                ts += offset
            if first is None:
                first = self._first_ts = ts or offset
                self.writer.last_timestamp = first
            if ts is None or ts < first:
                ts = first  # as the writer clamps it
            if ts != self._prefix_ts:
                self._prefix_ts = ts
                self._prefix = f"({ts:f}) {self.channel}"
            lines.append(f"{self._prefix}{ids[msg.arbitration_id]}{msg.data.hex().upper()} R\n")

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
