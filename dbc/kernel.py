"""Packing of physical values into frames in compiled code (numba), for the SIL's plant.

:func:`pack_physical` writes the bytes :meth:`dbc.codec.Codec.physical_packer`
returns (round half to even as Python's ``round``, saturation to the DBC
range, alive counter, CRC8), from a vector of values that compiled code
already holds: the plant's kernel state.  :func:`tx_layout` builds the layout
arrays from the codec.  ``dbc.codec`` stays the definition;
``tests/test_codec_generated.py`` checks the bytes against the generated
packers for every message over in-range, edge, tie and out-of-range values.
Classic frames (up to 8 bytes) only.
"""

from __future__ import annotations

import numpy as np

from cvtbase.jit import AVAILABLE, jit  # noqa: F401  (re-exported for the kernels)
from dbc.codec import Codec, _crc_free
from dbc.e2e import COUNTER_MODULO, CRC_TABLE, id_seed

#: ``tx_i`` columns: per message a header, then ``N_TS`` per signal; the CRC
#: table follows the message rows (row ``n_messages``, 256 entries), then in
#: the same row ``N_COUNTERS`` alive counters for the caller's use
#: (:data:`COUNTERS` is their first column)
TM_FRAME_ID, TM_LENGTH, TM_N_SIGNALS, TM_SEED, TM_HAS_COUNTER, TM_HAS_CRC = range(6)
N_TM = 6
TS_START, TS_MASK, TS_LO, TS_HI, TS_SOURCE = range(5)
N_TS = 5
#: ``tx_f`` columns per signal: scale, offset, the constant used for source -1
TF_SCALE, TF_OFFSET, TF_CONST = range(3)
N_TF = 3
COUNTERS = 256
N_COUNTERS = 4


def tx_layout(codec: Codec, names: tuple[str, ...],
              sources: tuple[tuple[int | float, ...], ...]) -> tuple[np.ndarray, np.ndarray]:
    """``tx_i``, ``tx_f`` for :func:`pack_physical` of the messages ``names``.

    ``sources[m][i]``: for signal ``i`` of message ``m`` an ``int`` index into
    the value vector, or a ``float`` constant.
    """
    specs = [codec.message(name) for name in names]
    ms = max(len(spec.signals) for spec in specs)
    width = max(N_TM + ms * N_TS, COUNTERS + N_COUNTERS)
    tx_i = np.zeros((len(specs) + 1, width), dtype=np.int64)
    tx_f = np.zeros((len(specs), ms * N_TF))
    for m, (spec, source) in enumerate(zip(specs, sources, strict=True)):
        if spec.length > 8 or len(source) != len(spec.signals):
            raise ValueError(f"{spec.name}: classic frames only, one source per signal")
        if spec.crc is not None and not _crc_free(spec):
            raise ValueError(f"{spec.name}: a signal overlaps the CRC byte")
        tx_i[m, :N_TM] = (spec.frame_id, spec.length, len(spec.signals),
                          id_seed(spec.frame_id), spec.counter is not None, spec.crc is not None)
        for i, (sig, src) in enumerate(zip(spec.signals, source, strict=True)):
            o = N_TM + i * N_TS
            tx_i[m, o:o + N_TS] = (sig.start, sig.mask, sig.raw_min, sig.raw_max,
                                   src if isinstance(src, int) else -1)
            tx_f[m, i * N_TF:(i + 1) * N_TF] = (sig.scale, sig.offset,
                                                0.0 if isinstance(src, int) else float(src))
    tx_i[len(specs), :256] = CRC_TABLE
    return tx_i, tx_f





@jit
def pack_physical(tx_i: np.ndarray, tx_f: np.ndarray, m: int, values: np.ndarray,
                  counter: int, out: np.ndarray) -> None:
    """Message ``m`` of the layout packed from ``values`` into ``out[:length]``."""
    table = tx_i[tx_i.shape[0] - 1]
    word = np.uint64(0)
    for i in range(tx_i[m, TM_N_SIGNALS]):
        o = N_TM + i * N_TS
        src = tx_i[m, o + TS_SOURCE]
        value = values[src] if src >= 0 else tx_f[m, i * N_TF + TF_CONST]
        x = (value - tx_f[m, i * N_TF + TF_OFFSET]) / tx_f[m, i * N_TF + TF_SCALE]
        lo = tx_i[m, o + TS_LO]
        hi = tx_i[m, o + TS_HI]
        # clamp before converting: the same result as round() then saturate
        if x < lo - 1:
            x = float(lo - 1)
        elif x > hi + 1:
            x = float(hi + 1)
        raw = np.int64(np.rint(x))
        if raw < lo:
            raw = lo
        elif raw > hi:
            raw = hi
        word |= np.uint64(raw & tx_i[m, o + TS_MASK]) << np.uint64(tx_i[m, o + TS_START])
    if tx_i[m, TM_HAS_COUNTER]:
        word |= np.uint64(counter & (COUNTER_MODULO - 1)) << np.uint64(8)
    n = tx_i[m, TM_LENGTH]
    for i in range(n):
        out[i] = np.uint8((word >> np.uint64(8 * i)) & np.uint64(0xFF))
    if tx_i[m, TM_HAS_CRC]:
        crc = tx_i[m, TM_SEED]
        for i in range(1, n):
            crc = table[crc ^ out[i]]
        out[0] = np.uint8(crc ^ 0xFF)


def pack(tx_i: np.ndarray, tx_f: np.ndarray, m: int, values: np.ndarray,
         counter: int) -> bytes:
    """:func:`pack_physical` into new bytes (tests)."""
    out = np.zeros(8, dtype=np.uint8)
    pack_physical(tx_i, tx_f, m, values, counter, out)
    return bytes(out[:tx_i[m, TM_LENGTH]])
