"""Frame packing and checking, written once, compiled and interpreted alike.

Every path that packs or unpacks a frame (:class:`dbc.codec.Codec`'s methods,
the receiver, the TCU and plant kernels through :func:`pack_physical` /
:func:`tx_layout`) runs the functions here, in the subset of Python numba
compiles: compiled by :func:`cvtbase.jit.jit`, or as plain Python without
numba or with ``NUMBA_DISABLE_JIT=1``.  Intel signals of up to 62 bits, moved
byte by byte; the CRC is :func:`dbc.e2e.crc_run` from the ID's seed.

Layout (``tx_i``, int64): one row per message, a header of ``N_TM``
columns, then ``N_TS`` per signal; the last row holds the CRC table
(256 entries) and after it ``N_COUNTERS`` alive counters for a kernel's own
use (:data:`COUNTERS` is the first).  ``tx_f`` (float64): per signal the
scale, the offset and the constant used where the signal's source is -1.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from cvtbase.jit import AVAILABLE, jit  # noqa: F401  (AVAILABLE: re-exported)
from dbc.e2e import COUNTER_MODULO, CRC_TABLE_ARRAY, CRC_XOR_OUT, crc_run, id_seed

TM_FRAME_ID, TM_LENGTH, TM_N_SIGNALS, TM_SEED, TM_HAS_COUNTER, TM_HAS_CRC = range(6)
N_TM = 6
TS_START, TS_MASK, TS_LO, TS_HI, TS_SOURCE, TS_LENGTH, TS_SIGNED = range(7)
N_TS = 7
TF_SCALE, TF_OFFSET, TF_CONST = range(3)
N_TF = 3
COUNTERS = 256
N_COUNTERS = 4
#: the alive counter's place (bits 8..11, see :mod:`dbc.e2e`)
COUNTER_START, COUNTER_LENGTH = 8, 4
#: :func:`pack_frame` results: packed, or not packed because a value is NaN / infinite
PACK_OK, PACK_NAN, PACK_INF = 0, 1, 2
#: :func:`check_frame` results
CHECK_OK, CHECK_LENGTH, CHECK_CRC, CHECK_RANGE = 0, 1, 2, 3


def layout(specs: Sequence[Any],
           sources: Sequence[Sequence[int | float]]) -> tuple[np.ndarray, np.ndarray]:
    """``tx_i``, ``tx_f`` for the messages ``specs`` (:class:`dbc.codec.MessageSpec`).

    ``sources[m][i]``: for signal ``i`` of message ``m`` an ``int`` index into
    the value vector given to :func:`pack_frame`, or a ``float`` constant.
    """
    ms = max((len(spec.signals) for spec in specs), default=0)
    width = max(N_TM + ms * N_TS, COUNTERS + N_COUNTERS)
    tx_i = np.zeros((len(specs) + 1, width), dtype=np.int64)
    tx_f = np.zeros((len(specs), max(ms, 1) * N_TF))
    for m, (spec, source) in enumerate(zip(specs, sources, strict=True)):
        if len(source) != len(spec.signals):
            raise ValueError(f"{spec.name}: one source per signal")
        tx_i[m, :N_TM] = (spec.frame_id, spec.length, len(spec.signals), id_seed(spec.frame_id),
                          spec.counter is not None, spec.crc is not None)
        for i, (sig, src) in enumerate(zip(spec.signals, source, strict=True)):
            if sig.length > 62:
                raise ValueError(f"{spec.name}.{sig.name}: signals of up to 62 bits only")
            o = N_TM + i * N_TS
            tx_i[m, o:o + N_TS] = (sig.start, sig.mask, sig.raw_min, sig.raw_max,
                                   src if isinstance(src, int) else -1, sig.length, sig.signed)
            tx_f[m, i * N_TF:(i + 1) * N_TF] = (sig.scale, sig.offset,
                                                0.0 if isinstance(src, int) else float(src))
    tx_i[len(specs), :256] = CRC_TABLE_ARRAY
    return tx_i, tx_f


def tx_layout(codec: Any, names: tuple[str, ...],
              sources: tuple[tuple[int | float, ...], ...]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`layout` of the messages ``names`` of ``codec`` (a :class:`dbc.codec.Codec`):
    classic frames only (the kernels pack into 8-byte slices)."""
    specs = [codec.message(name) for name in names]
    if any(spec.length > 8 for spec in specs):
        raise ValueError(f"{', '.join(names)}: classic frames (up to 8 bytes) only")
    return layout(specs, sources)


@jit
def to_raw(x: float, lo: int, hi: int) -> int:
    """``x`` (already ``(value - offset) / scale``) rounded half to even, as Python's
    ``round``, and saturated to ``lo..hi``; NaN gives ``lo``."""
    # clamp before converting: the same result as round() then saturate
    if not x >= lo - 1:
        x = float(lo - 1)
    elif x > hi + 1:
        x = float(hi + 1)
    raw = np.int64(np.rint(x))
    if raw < lo:
        return lo
    if raw > hi:
        return hi
    return int(raw)


@jit
def put_bits(out: np.ndarray, start: int, length: int, value: int) -> None:
    """Set bits ``start..start+length-1`` (Intel order) of ``out`` to ``value``'s low bits."""
    mask = (np.int64(1) << length) - 1
    bits = np.int64(value) & mask
    for k in range(start >> 3, ((start + length - 1) >> 3) + 1):
        shift = 8 * k - start
        if shift >= 0:
            field = (mask >> shift) & 0xFF
            part = (bits >> shift) & 0xFF
        else:
            field = (mask << -shift) & 0xFF
            part = (bits << -shift) & 0xFF
        out[k] = (out[k] & ~field & 0xFF) | part


@jit
def get_bits(data: np.ndarray, start: int, length: int) -> int:
    """Bits ``start..start+length-1`` (Intel order) of ``data``, unsigned; bytes past
    the end of ``data`` read as 0."""
    value = np.int64(0)
    for k in range(start >> 3, min(((start + length - 1) >> 3) + 1, len(data))):
        shift = 8 * k - start
        if shift >= 0:
            value |= np.int64(data[k]) << shift
        else:
            value |= np.int64(data[k]) >> -shift
    return int(value & ((np.int64(1) << length) - 1))


@jit
def pack_frame(tx_i: np.ndarray, tx_f: np.ndarray, m: int, values: np.ndarray,
               counter: int, out: np.ndarray, physical: bool) -> int:
    """Message ``m`` packed from ``values`` into ``out[:length]``: counter, CRC.

    Physical values (``physical``) are scaled and rounded half to even
    (:func:`to_raw`); raw values are truncated toward zero, as ``int()``;
    both are saturated to the DBC range.  Returns :data:`PACK_OK`, or
    :data:`PACK_NAN` / :data:`PACK_INF` when a value is not finite (the frame
    is packed anyway, with such a value saturated).
    """
    code = PACK_OK
    n = tx_i[m, TM_LENGTH]
    for i in range(n):
        out[i] = 0
    for i in range(tx_i[m, TM_N_SIGNALS]):
        o = N_TM + i * N_TS
        src = tx_i[m, o + TS_SOURCE]
        value = values[src] if src >= 0 else tx_f[m, i * N_TF + TF_CONST]
        if value != value:
            code = PACK_NAN
        elif np.isinf(value):
            code = PACK_INF
        lo = tx_i[m, o + TS_LO]
        hi = tx_i[m, o + TS_HI]
        if physical:
            raw = to_raw((value - tx_f[m, i * N_TF + TF_OFFSET]) / tx_f[m, i * N_TF + TF_SCALE],
                         lo, hi)
        else:
            raw = to_raw(np.trunc(value), lo, hi)
        put_bits(out, tx_i[m, o + TS_START], tx_i[m, o + TS_LENGTH], raw)
    if tx_i[m, TM_HAS_COUNTER]:
        put_bits(out, COUNTER_START, COUNTER_LENGTH, counter & (COUNTER_MODULO - 1))
    if tx_i[m, TM_HAS_CRC]:
        out[0] = crc_run(tx_i[tx_i.shape[0] - 1], tx_i[m, TM_SEED], out, 1, n) ^ CRC_XOR_OUT
    return code


@jit
def check_frame(tx_i: np.ndarray, m: int, data: np.ndarray, out: np.ndarray,
                checks: bool) -> int:
    """Message ``m``'s raw values from ``data`` into ``out``, with ``checks``: length,
    CRC and range, in that order.

    Returns :data:`CHECK_OK`, else :data:`CHECK_LENGTH`, :data:`CHECK_CRC` or
    :data:`CHECK_RANGE` (``out`` then partly written).  Without ``checks``
    the values are only unpacked (missing bytes read as 0).  The alive counter
    is left to :class:`dbc.receive.Receiver`.
    """
    n = len(data)
    if checks:
        if n != tx_i[m, TM_LENGTH]:
            return CHECK_LENGTH
        if tx_i[m, TM_HAS_CRC]:
            crc = crc_run(tx_i[tx_i.shape[0] - 1], tx_i[m, TM_SEED], data, 1, n) ^ CRC_XOR_OUT
            if data[0] != crc:
                return CHECK_CRC
    for i in range(tx_i[m, TM_N_SIGNALS]):
        o = N_TM + i * N_TS
        raw = signal_raw(tx_i, m, i, data)
        if checks and (raw < tx_i[m, o + TS_LO] or raw > tx_i[m, o + TS_HI]):
            return CHECK_RANGE
        out[i] = raw
    return CHECK_OK


@jit
def crc_rows(table: np.ndarray, seed: int, length: int, data: np.ndarray,
             out: np.ndarray) -> None:
    """Per row of ``data`` (n, 8): ``out[r]`` is True where byte 0 is the frame CRC
    (from the ID's ``seed``) over bytes 1..length-1 (logs decoded as arrays)."""
    for r in range(data.shape[0]):
        out[r] = (crc_run(table, seed, data[r], 1, length) ^ CRC_XOR_OUT) == data[r, 0]


@jit
def pack_physical(tx_i: np.ndarray, tx_f: np.ndarray, m: int, values: np.ndarray,
                  counter: int, out: np.ndarray) -> None:
    """Message ``m`` of the layout packed from physical ``values`` into ``out[:length]``
    (for compiled callers: the TCU and plant kernels)."""
    pack_frame(tx_i, tx_f, m, values, counter, out, True)



# -- editing packed frames (fault injection, tests): the codec's and the fault filter's

@jit
def seal_frame(tx_i: np.ndarray, m: int, data: np.ndarray) -> None:
    """Message ``m``'s CRC byte of an edited frame ``data`` recomputed over its bytes
    (none without a CRC)."""
    if tx_i[m, TM_HAS_CRC]:
        data[0] = crc_run(tx_i[tx_i.shape[0] - 1], tx_i[m, TM_SEED], data, 1,
                          len(data)) ^ CRC_XOR_OUT


@jit
def corrupt_crc(tx_i: np.ndarray, m: int, data: np.ndarray) -> None:
    """Message ``m``'s CRC byte of ``data`` inverted: a frame that fails its check."""
    if tx_i[m, TM_HAS_CRC]:
        data[0] ^= 0xFF


@jit
def counter_of(tx_i: np.ndarray, m: int, data: np.ndarray) -> int:
    """The alive counter of message ``m``'s frame ``data`` (-1: it has none)."""
    if not tx_i[m, TM_HAS_COUNTER]:
        return -1
    return get_bits(data, COUNTER_START, COUNTER_LENGTH)


@jit
def set_counter(tx_i: np.ndarray, m: int, data: np.ndarray, counter: int) -> None:
    """Message ``m``'s frame ``data`` with the alive counter ``counter`` (mod 16), its CRC
    recomputed (unchanged without a counter)."""
    if tx_i[m, TM_HAS_COUNTER]:
        put_bits(data, COUNTER_START, COUNTER_LENGTH, counter % COUNTER_MODULO)
        seal_frame(tx_i, m, data)


@jit
def signal_raw(tx_i: np.ndarray, m: int, i: int, data: np.ndarray) -> int:
    """Signal ``i`` of message ``m``'s frame ``data``, raw, unchecked (as
    :func:`check_frame` unpacks it: missing bytes read as 0)."""
    o = N_TM + i * N_TS
    length = tx_i[m, o + TS_LENGTH]
    raw = get_bits(data, tx_i[m, o + TS_START], length)
    if tx_i[m, o + TS_SIGNED] and raw >> (length - 1):
        raw -= np.int64(1) << length
    return raw


@jit
def set_signal_raw(tx_i: np.ndarray, m: int, i: int, data: np.ndarray, raw: int) -> None:
    """Signal ``i`` of message ``m``'s frame ``data`` set to ``raw``'s low bits (no range
    check), its CRC recomputed."""
    o = N_TM + i * N_TS
    put_bits(data, tx_i[m, o + TS_START], tx_i[m, o + TS_LENGTH], raw)
    seal_frame(tx_i, m, data)
