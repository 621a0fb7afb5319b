"""The SIL's sample rows, written once (compiled where numba is).

:class:`Sampler` writes a row per tick: the time, the plant's columns straight
from its state vector (:mod:`plant_emulator.layout`) and the TCU's columns,
raw values times the DBC scale of the signal that carries them (bound by name
through :mod:`dbc.binding`, no scale copied here).

The TCU's cells are found by the names :mod:`ecu.layout` declares them with
(:func:`tcu_source`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cvtbase.jit import bound, jit
from dbc.binding import bind
from dbc.codec import Codec
from ecu.layout import mem_offset
from plant_emulator.layout import S
from tools.logio import columns
from tools.logio.column_file import BLOCK_ROWS, ColumnWriter

#: the plant columns after time_s (:data:`tools.logio.columns.PLANT_COLUMNS`) as
#: state vector indices
PLANT_SOURCES = np.array([getattr(S, source) for _, source, _ in columns.PLANT_COLUMNS],
                         dtype=np.int64)
#: (the TCU's output or input field, the DBC signal whose scale applies; None: a flag)
TCU_SIGNALS: tuple[tuple[str, str | None], ...] = tuple(
    (source, signal) for _, source, signal in columns.TCU_COLUMNS)


def tcu_source(tcu: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(mem, indices)``: the TCU step's memory (:class:`ecu.core.TcuState`, always
    current, compiled or not) and where each of :data:`TCU_SIGNALS` is in it, by the
    name its cell is declared with (:func:`ecu.layout.mem_offset`)."""
    return tcu.state.mem, np.array([mem_offset(n) for n, _ in TCU_SIGNALS], dtype=np.int64)


@jit
def sample_row(s: np.ndarray, sources: np.ndarray, tcu: np.ndarray, tcu_sources: np.ndarray,
               scales: np.ndarray, table: np.ndarray, row: int, now_s: float) -> None:
    """Row ``row`` of ``table``: time, the plant's columns, the TCU's columns
    (``scales[j]`` 0: a flag, 1.0 when nonzero)."""
    out = table[row]
    out[0] = now_s
    n = sources.shape[0]
    for j in range(n):
        out[1 + j] = s[sources[j]]
    for j in range(tcu_sources.shape[0]):
        raw = tcu[tcu_sources[j]]
        if scales[j] == 0.0:
            out[1 + n + j] = 1.0 if raw != 0 else 0.0
        else:
            out[1 + n + j] = raw * scales[j]


class Sampler:
    """The SIL's sample rows: :meth:`sample` writes one row per tick into a block of
    :data:`tools.logio.column_file.BLOCK_ROWS` rows, which goes to ``writer`` (a
    :class:`tools.logio.column_file.ColumnWriter`) when full and at :meth:`flush`:
    the rows are on disk, not in memory.  Without a writer nothing is kept."""

    def __init__(self, plant_state: np.ndarray, tcu: Any, codec: Codec,
                 writer: ColumnWriter | None) -> None:
        self.state = plant_state
        if tcu is not None:
            self.tcu, self.tcu_sources = tcu_source(tcu)
            binding = bind(codec, [sig for _, sig in TCU_SIGNALS if sig is not None])
            scale = iter(binding.scales)
            self.scales = np.array([0.0 if sig is None else next(scale)
                                    for _, sig in TCU_SIGNALS])
        else:
            self.tcu = np.zeros(0, dtype=np.int64)
            self.tcu_sources = np.zeros(0, dtype=np.int64)
            self.scales = np.zeros(0)
        self.writer = writer
        width = 1 + len(PLANT_SOURCES) + len(self.tcu_sources)
        self.table = np.zeros((BLOCK_ROWS if writer is not None else 0, width))
        #: rows in the block not written yet
        self.rows = 0
        #: :func:`sample_row` on these arrays: ``row(index, now_s)``
        self._row = bound(sample_row, self.state, PLANT_SOURCES, self.tcu, self.tcu_sources,
                         self.scales, self.table, rest=(0, 0.0))

    def sample(self, now_s: float) -> None:
        if self.rows == BLOCK_ROWS:
            self.flush()
        self._row(self.rows, now_s)
        self.rows += 1

    def flush(self) -> None:
        """The block's rows to the writer."""
        if self.rows and self.writer is not None:
            self.writer.write(self.table[:self.rows])
        self.rows = 0
