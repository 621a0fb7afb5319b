"""An XCP master in simulated time: command packets on a script, through real frames.

:class:`ScriptedMaster` is a :class:`tools.sim.sil.FrameFilter` with ``inject``: at
each tick it sends the packets its script holds for that tick as ``XCP_Command``
frames from a third node on the SIL's virtual bus (the TCU answers them at its next
tick) and keeps the ``XCP_Response`` frames the TCU sent.  The packet builders
below are the XCP 1.x command layouts (Intel byte order), written from the
standard, independent of :mod:`ecu.xcp`.
"""

from __future__ import annotations

import struct

import can

from dbc.codec import default_codec

_CODEC = default_codec()
COMMAND_ID = _CODEC.message("XCP_Command").frame_id
RESPONSE_ID = _CODEC.message("XCP_Response").frame_id


def connect() -> bytes:
    return bytes((0xFF, 0x00))


def disconnect() -> bytes:
    return bytes((0xFE,))


def set_mta(address: int) -> bytes:
    return bytes((0xF6, 0, 0, 0)) + struct.pack("<I", address)


def short_upload(n: int, address: int) -> bytes:
    return bytes((0xF4, n, 0, 0)) + struct.pack("<I", address)


def upload(n: int) -> bytes:
    return bytes((0xF5, n))


def download(data: bytes) -> bytes:
    return bytes((0xF0, len(data))) + data


def daq_list(entries: list[tuple[int, int]]) -> list[bytes]:
    """FREE_DAQ .. START_STOP_SYNCH: one DAQ list, one ODT of ``entries`` (address,
    size), on event 0, started."""
    return [
        bytes((0xD6,)),                                              # FREE_DAQ
        bytes((0xD5, 0)) + struct.pack("<H", 1),                     # ALLOC_DAQ 1
        bytes((0xD4, 0)) + struct.pack("<H", 0) + bytes((1,)),       # ALLOC_ODT list 0: 1
        bytes((0xD3, 0)) + struct.pack("<H", 0) + bytes((0, len(entries))),  # ALLOC_ODT_ENTRY
        bytes((0xE2, 0)) + struct.pack("<H", 0) + bytes((0, 0)),     # SET_DAQ_PTR 0/0/0
        *(bytes((0xE1, 0xFF, size, 0)) + struct.pack("<I", address)  # WRITE_DAQ
          for address, size in entries),
        bytes((0xE0, 0x00)) + struct.pack("<HH", 0, 0) + bytes((1, 0)),  # SET_DAQ_LIST_MODE
        bytes((0xDE, 0x02)) + struct.pack("<H", 0),                  # START_STOP_DAQ_LIST select
        bytes((0xDD, 0x01)),                                         # START_STOP_SYNCH start
    ]


class ScriptedMaster:
    """``script``: tick number (10 ms steps from 0) -> the packets to send then."""

    def __init__(self, script: dict[int, list[bytes]]) -> None:
        self.script = script
        #: (tick, packet) of every XCP_Response frame the TCU sent
        self.responses: list[tuple[int, bytes]] = []

    def process(self, frames: list[can.Message], now_s: float) -> list[can.Message]:
        return frames

    def inject(self, sent: list[can.Message], now_s: float) -> list[can.Message]:
        tick = round(now_s * 100)
        self.responses += [(tick, bytes(m.data)) for m in sent
                           if m.arbitration_id == RESPONSE_ID]
        return [can.Message(timestamp=now_s, arbitration_id=COMMAND_ID, is_extended_id=False,
                            data=packet) for packet in self.script.get(tick, [])]

    def at(self, tick: int) -> list[bytes]:
        """The responses sent at ``tick``."""
        return [p for t, p in self.responses if t == tick]
