"""End-to-end protection of periodic frames: CRC8 and alive counter.

Layout (every periodic frame of the DBC):

* byte 0: CRC8, SAE J1850 polynomial 0x1D, initial value 0xFF, final XOR 0xFF
  (``crccheck.crc.Crc8SaeJ1850``; check value of ASCII ``123456789`` is 0x4B).
  It covers the 16-bit *data ID* (the frame's arbitration ID, low byte first,
  then high byte) followed by payload bytes 1..DLC-1, so a frame that lands
  on the wrong ID fails its CRC.
* bits 8..11: alive counter, 0..15, +1 per transmitted frame, wrapping.

``crccheck`` is the source of truth; for speed every CRC in the project
runs :func:`crc_run` over a 256-entry table derived from it once at import
(a test checks both agree on random data).

Receiver rule for the counter (delta = (new - last) mod 16):

* delta 0: repeated frame, rejected (``counter``).
* delta 1: in sequence.
* delta 2..MAX_COUNTER_JUMP: accepted, ``delta - 1`` frames counted as lost.
  MAX_COUNTER_JUMP = 5 allows up to four lost frames, which is what fits in
  the receive timeout (4.5 cycle times) anyway.
* larger delta: rejected (``counter``); the receiver re-synchronises on it,
  so the next in-sequence frame is accepted.
* The first frame, and the first after a timeout, re-synchronise, except
  that a repeated counter (delta 0) is rejected even after a timeout: a
  sender whose counter is frozen never becomes valid again.
"""

from __future__ import annotations

import numpy as np
from crccheck.crc import Crc8SaeJ1850

from cvtbase.jit import jit

CRC_INIT = 0xFF
CRC_XOR_OUT = 0xFF
CRC_POLY = 0x1D
COUNTER_MODULO = 16
MAX_COUNTER_JUMP = 5


class _Crc8SaeJ1850Raw(Crc8SaeJ1850):
    """Same polynomial with no initial value and no final XOR: one table entry."""

    _initvalue = 0x00
    _xor_output = 0x00


#: CRC of each single byte value from a zero register, derived from crccheck.
CRC_TABLE: tuple[int, ...] = tuple(_Crc8SaeJ1850Raw.calc(bytes([i])) for i in range(256))
#: the same table as an array, for :func:`crc_run`
CRC_TABLE_ARRAY = np.array(CRC_TABLE, dtype=np.int64)


@jit
def crc_run(table: np.ndarray, reg: int, data: np.ndarray, start: int, stop: int) -> int:
    """The CRC register after feeding ``data[start:stop]`` to register ``reg``: the one
    CRC8 loop of the project (frames, checks, log decoding)."""
    for i in range(start, stop):
        reg = table[reg ^ data[i]]
    return reg


def crc8(data: bytes | bytearray) -> int:
    """CRC8 SAE J1850 of ``data`` via the table (equals ``Crc8SaeJ1850.calc``)."""
    return int(crc_run(CRC_TABLE_ARRAY, CRC_INIT, data, 0, len(data))) ^ CRC_XOR_OUT


def id_seed(frame_id: int) -> int:
    """The CRC register after the 16-bit data ID (the same for every frame of an ID):
    :func:`crc_run`'s source run as Python on two bytes (a codec's start-up makes one per
    message; the compiled kernel's first call would load it from numba's cache: 0.3 s)."""
    data = bytes([frame_id & 0xFF, (frame_id >> 8) & 0xFF])
    return int(getattr(crc_run, "py_func", crc_run)(CRC_TABLE, CRC_INIT, data, 0, 2))


def frame_crc(frame_id: int, payload: bytes | bytearray) -> int:
    """The CRC byte for a frame: data ID (LE, 16 bit) then bytes 1..end."""
    return int(crc_run(CRC_TABLE_ARRAY, id_seed(frame_id), payload, 1, len(payload))) ^ CRC_XOR_OUT


def frame_crc_reference(frame_id: int, payload: bytes | bytearray) -> int:
    """The same CRC computed by crccheck directly (slow; for tests)."""
    data = bytes([frame_id & 0xFF, (frame_id >> 8) & 0xFF]) + bytes(payload[1:])
    return int(Crc8SaeJ1850.calc(data))
