"""Strict CSV input: numeric columns by header name.

Errors name the file and the line (1-based, the header is line 1) and say
what was expected.  Time columns must start at 0 or later, never go
backwards and stay within the bounds of :mod:`cvtbase.bounds` (as must the
file's size and row count).
"""

from __future__ import annotations

import csv
import math
import os
from array import array
from pathlib import Path
from typing import Any

import numpy as np

from cvtbase.bounds import MAX_CSV_BYTES, MAX_CSV_ROWS, MAX_DURATION_S
from cvtbase.errors import CsvError


def read_columns(
    path: str | Path,
    required: tuple[str, ...],
    optional: tuple[str, ...] = (),
    time_column: str | None = "time_s",
    max_bytes: int = MAX_CSV_BYTES,
    max_rows: int = MAX_CSV_ROWS,
) -> dict[str, np.ndarray]:
    """Read the named numeric columns of a CSV file into float arrays.

    ``required`` columns must be in the header; ``optional`` ones are read
    when present.  Other columns are ignored.  With ``time_column`` set, that
    column must start at 0 or later, be strictly increasing, span at most
    :data:`cvtbase.bounds.MAX_DURATION_S` and have at least two rows.  The
    file is read row by row (its size in memory is the numbers it holds), at
    most ``max_bytes`` and ``max_rows`` data rows.
    """
    p = Path(path)
    try:
        handle = p.open(newline="", encoding="utf-8")
    except FileNotFoundError:
        raise CsvError(f"{p}: file not found") from None
    except OSError as exc:
        raise CsvError(f"{p}: cannot read ({exc.strerror})") from None
    with handle:
        try:
            size = os.fstat(handle.fileno()).st_size
        except OSError:
            size = 0
        if size > max_bytes:
            raise CsvError(f"{p}: {size / 2**20:.1f} MiB is over the {max_bytes / 2**20:.0f} MiB "
                           "limit for a CSV input")
        bounded = _Bounded(handle, max_bytes, p)
        try:
            return _parse(p, csv.reader(bounded), required, optional, time_column, max_rows)
        except (csv.Error, UnicodeDecodeError) as exc:
            raise CsvError(f"{p}: not a readable CSV file ({exc})") from None


class _Bounded:
    """Lines of a text file, at most ``limit`` characters in all (a pipe has no size)."""

    def __init__(self, handle: Any, limit: int, path: Path) -> None:
        self.handle, self.left, self.path = handle, limit, path

    def __iter__(self) -> _Bounded:
        return self

    def __next__(self) -> str:
        line = self.handle.readline(self.left + 1)
        if not line:
            raise StopIteration
        self.left -= len(line)
        if self.left < 0:
            raise CsvError(f"{self.path}: over the {MAX_CSV_BYTES / 2**20:.0f} MiB limit for a "
                           "CSV input")
        return str(line)


def _parse(p: Path, reader: Any, required: tuple[str, ...], optional: tuple[str, ...],
           time_column: str | None, max_rows: int) -> dict[str, np.ndarray]:
    first = next(reader, None)
    if not first or not any(cell.strip() for cell in first):
        raise CsvError(f"{p}: file is empty, expected a header line '{','.join(required)}'")
    header = [cell.strip() for cell in first]
    missing = [name for name in required if name not in header]
    if missing:
        raise CsvError(
            f"{p}: line 1: missing column '{missing[0]}' "
            f"(expected header with {', '.join(required)}; got {','.join(header)})"
        )
    wanted = list(required) + [name for name in optional if name in header]
    index = [header.index(name) for name in wanted]
    values = [array("d") for _ in wanted]
    lines = array("q")
    for row in reader:
        line_no = reader.line_num
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) < len(header):
            raise CsvError(
                f"{p}: line {line_no}: expected {len(header)} cells, got {len(row)}"
            )
        if len(lines) >= max_rows:
            raise CsvError(f"{p}: more than {max_rows} data rows, the limit for a CSV input")
        for name, col, store in zip(wanted, index, values, strict=True):
            cell = row[col].strip()
            try:
                number = float(cell)
            except ValueError:
                raise CsvError(
                    f"{p}: line {line_no}: column '{name}': expected a number, got {cell!r}"
                ) from None
            if not math.isfinite(number):
                raise CsvError(
                    f"{p}: line {line_no}: column '{name}': expected a finite number, got {cell!r}"
                )
            store.append(number)
        lines.append(line_no)
    if not lines:
        raise CsvError(f"{p}: no data rows after the header")
    out = {name: np.frombuffer(store, dtype=float).copy()
           for name, store in zip(wanted, values, strict=True)}
    if time_column is not None and time_column in out:
        t = out[time_column]
        if t.size < 2:
            raise CsvError(f"{p}: one data row; a trace needs at least two (a start and an end)")
        if t[0] < 0.0:
            raise CsvError(f"{p}: line {lines[0]}: column '{time_column}' starts at {t[0]:g} s; "
                           "expected a time from 0 on")
        steps = np.diff(t)
        bad = np.nonzero(steps <= 0)[0]
        if bad.size:
            raise CsvError(
                f"{p}: line {lines[int(bad[0]) + 1]}: column '{time_column}' goes backwards or "
                f"repeats ({t[bad[0]]:g} then {t[bad[0] + 1]:g}); expected strictly increasing time"
            )
        if t[-1] > MAX_DURATION_S:
            raise CsvError(
                f"{p}: line {lines[-1]}: column '{time_column}' ends at {t[-1]:g} s, over the "
                f"{MAX_DURATION_S:g} s limit for a run"
            )
    return out


def _data_line(path: str | Path, data_index: int) -> int:
    """1-based file line of the ``data_index``-th non-blank data row."""
    seen = -1
    with Path(path).open(newline="", encoding="utf-8") as handle:
        reader = csv.reader(handle)
        next(reader, None)
        for row in reader:
            if not row or all(not cell.strip() for cell in row):
                continue
            seen += 1
            if seen == data_index:
                return reader.line_num
    return seen + 2


def check_range(
    path: str | Path, columns: dict[str, np.ndarray], name: str, lo: float, hi: float
) -> None:
    """Every value of column ``name`` must lie in [lo, hi]; the error names the file line."""
    values = columns[name]
    bad = np.nonzero((values < lo) | (values > hi))[0]
    if bad.size:
        line = _data_line(path, int(bad[0]))
        raise CsvError(
            f"{path}: line {line}: column '{name}': value {values[bad[0]]:g} "
            f"outside {lo:g}..{hi:g}"
        )
