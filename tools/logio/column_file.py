"""A run's sampled signals on disk: float64 columns, one after the other, in one file.

The SIL writes its sample rows in blocks (:class:`ColumnWriter`) instead of
holding them, so a run's memory does not grow with its simulated length (a
24 h run is 8.6 million rows of ~60 columns: 4 GB in memory).  A finished run's
signals are a :class:`ColumnFile`: a read-only mapping ``{column: 1-D float64
array}`` in signals.csv's column order that reads a column from the file
when it is asked for (the same values, bit for bit, that an array in memory
held), and a block of rows with :meth:`ColumnFile.rows` (signals.csv is
written so, a block at a time).  The file goes with the object.

The layout: column ``j`` holds rows ``0 .. capacity-1`` at byte
``8 * j * capacity``; the first ``rows`` of them are the run's.
"""

from __future__ import annotations

import os
import weakref
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

import numpy as np

#: rows of one block of :meth:`ColumnFile.blocks` (and of the SIL's sample buffer)
BLOCK_ROWS = 8192

#: a column computed from another one's values, block by block: (source column, function)
Derived = tuple[str, Callable[[np.ndarray], np.ndarray]]


class ColumnWriter:
    """Writes row blocks (``rows x len(names)`` float64) into ``path`` column-major,
    room for ``capacity`` rows."""

    def __init__(self, path: Path, names: tuple[str, ...], capacity: int) -> None:
        self.path = Path(path)
        self.names = names
        self.capacity = capacity
        self.rows = 0
        self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o600)
        os.ftruncate(self._fd, 8 * len(names) * capacity)  # sparse until written

    def write(self, block: np.ndarray) -> None:
        """Append the rows of ``block`` (its first ``len(names)`` columns)."""
        n = block.shape[0]
        if self.rows + n > self.capacity:
            raise ValueError(f"{self.path}: {self.rows + n} rows, room for {self.capacity}")
        for j in range(len(self.names)):
            data = np.ascontiguousarray(block[:, j], dtype=np.float64).tobytes()
            os.pwrite(self._fd, data, 8 * (j * self.capacity + self.rows))
        self.rows += n

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def finish(self, derived: dict[str, Derived] | None = None,
               order: tuple[str, ...] | None = None, delete: bool = True) -> ColumnFile:
        """The written columns as a :class:`ColumnFile` (the file deleted with it when
        ``delete``)."""
        self.close()
        return ColumnFile(self.path, self.names, self.rows, self.capacity, derived, order,
                          delete=delete)


def _unlink(path: str) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


class ColumnFile(Mapping[str, np.ndarray]):
    """The columns of a :class:`ColumnWriter`'s file as a read-only mapping.

    ``derived``: columns computed from another column's values (``reference_speed_kmh``
    from ``time_s``), in the key order ``order`` (default: the stored ones, then
    the derived ones).  Every ``self[name]`` reads the column again (nothing kept
    in memory): take it into a variable where it is used several times.
    """

    def __init__(self, path: Path, names: tuple[str, ...], rows: int, capacity: int,
                 derived: dict[str, Derived] | None = None,
                 order: tuple[str, ...] | None = None, delete: bool = True) -> None:
        self.path = Path(path)
        self._index = {name: j for j, name in enumerate(names)}
        self._derived = dict(derived or {})
        self._order = order if order is not None else (*names, *self._derived)
        missing = set(self._order) ^ (set(names) | set(self._derived))
        if missing:
            raise ValueError(f"columns named twice or not ordered: {sorted(missing)}")
        self.n_rows = rows
        self._capacity = capacity
        if delete:
            weakref.finalize(self, _unlink, str(self.path))

    def __len__(self) -> int:
        return len(self._order)

    def __iter__(self) -> Iterator[str]:
        return iter(self._order)

    def __contains__(self, name: object) -> bool:
        return name in self._index or name in self._derived

    def __getitem__(self, name: str) -> np.ndarray:
        return self._read(name, 0, self.n_rows)

    def rows(self, start: int, stop: int) -> dict[str, np.ndarray]:
        """Rows ``start .. stop-1`` of every column, ``{column: array}`` in order."""
        start, stop = max(0, start), min(stop, self.n_rows)
        return {name: self._read(name, start, stop) for name in self._order}

    def blocks(self, block_rows: int = BLOCK_ROWS) -> Iterator[dict[str, np.ndarray]]:
        """The rows a block at a time (:meth:`rows`)."""
        for start in range(0, self.n_rows, block_rows):
            yield self.rows(start, start + block_rows)

    def _read(self, name: str, start: int, stop: int) -> np.ndarray:
        if name in self._derived:
            source, function = self._derived[name]
            return np.asarray(function(self._read(source, start, stop)), dtype=np.float64)
        j = self._index[name]  # KeyError for an unknown column, as a dict
        count = max(0, stop - start)
        with self.path.open("rb") as handle:
            return np.fromfile(handle, dtype=np.float64, count=count,
                               offset=8 * (j * self._capacity + start))

    def __repr__(self) -> str:
        return f"<ColumnFile {self.path.name}: {len(self)} columns x {self.n_rows} rows>"


#: at most this many rows of a run go into its plots (100,000: 16.7 simulated minutes
#: at 10 ms); a longer run's plots draw every k-th sample (k the least that fits)
PLOT_MAX_ROWS = 100_000


def plot_columns(columns: Mapping[str, np.ndarray], max_rows: int = PLOT_MAX_ROWS
                 ) -> dict[str, np.ndarray]:
    """``columns`` in memory for the plots: all of them up to ``max_rows`` rows, else
    every k-th row (k = ceil(rows / max_rows)), one column read at a time."""
    names = list(columns)
    if not names:
        return {}
    first = columns[names[0]]
    step = max(1, -(-len(first) // max_rows))
    return {name: (first if i == 0 else columns[name])[::step].copy()
            for i, name in enumerate(names)}
