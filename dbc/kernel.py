"""Packing of physical values into frames in compiled code (numba), for the kernels.

The TCU and plant kernels (``ecu/kernel.py``, ``plant_emulator/kernel.py``)
pack their frames from a vector of values that compiled code already holds;
:func:`pack_physical` is :func:`dbc.frame.pack_frame` on physical values,
and :func:`tx_layout` the layout :func:`dbc.frame.layout` for the messages
named: the same single source as the codec's packers.
"""

from __future__ import annotations

import numpy as np

from cvtbase.jit import AVAILABLE, jit  # noqa: F401  (re-exported for the kernels)
from dbc.codec import Codec
from dbc.frame import (  # noqa: F401  (the layout's columns, re-exported)
    COUNTERS,
    N_COUNTERS,
    N_TF,
    N_TM,
    N_TS,
    TF_CONST,
    TF_OFFSET,
    TF_SCALE,
    TM_FRAME_ID,
    TM_HAS_COUNTER,
    TM_HAS_CRC,
    TM_LENGTH,
    TM_N_SIGNALS,
    TM_SEED,
    TS_HI,
    TS_LENGTH,
    TS_LO,
    TS_MASK,
    TS_SIGNED,
    TS_SOURCE,
    TS_START,
    layout,
    pack_frame,
)


def tx_layout(codec: Codec, names: tuple[str, ...],
              sources: tuple[tuple[int | float, ...], ...]) -> tuple[np.ndarray, np.ndarray]:
    """``tx_i``, ``tx_f`` for :func:`pack_physical` of the messages ``names``.

    ``sources[m][i]``: for signal ``i`` of message ``m`` an ``int`` index into
    the value vector, or a ``float`` constant.
    """
    return layout([codec.message(name) for name in names], sources)


@jit
def pack_physical(tx_i: np.ndarray, tx_f: np.ndarray, m: int, values: np.ndarray,
                  counter: int, out: np.ndarray) -> None:
    """Message ``m`` of the layout packed from physical ``values`` into ``out[:length]``."""
    pack_frame(tx_i, tx_f, m, values, counter, out, True)


def pack(tx_i: np.ndarray, tx_f: np.ndarray, m: int, values: np.ndarray,
         counter: int) -> bytes:
    """:func:`pack_physical` into new bytes (tests)."""
    out = np.zeros(tx_i[m, TM_LENGTH], dtype=np.uint8)
    pack_physical(tx_i, tx_f, m, values, counter, out)
    return bytes(out)
