"""Strict CSV input: numeric columns by header name.

Errors name the file and the line (1-based, the header is line 1) and say
what was expected.  Time columns must start at a finite value and never go
backwards.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from cvtbase.errors import CsvError


def read_columns(
    path: str | Path,
    required: tuple[str, ...],
    optional: tuple[str, ...] = (),
    time_column: str | None = "time_s",
) -> dict[str, np.ndarray]:
    """Read the named numeric columns of a CSV file into float arrays.

    ``required`` columns must be in the header; ``optional`` ones are read
    when present.  Other columns are ignored.  With ``time_column`` set, that
    column must be strictly increasing.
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
            rows = list(csv.reader(handle))
        except (csv.Error, UnicodeDecodeError) as exc:
            raise CsvError(f"{p}: not a readable CSV file ({exc})") from None
    if not rows or not any(cell.strip() for cell in rows[0]):
        raise CsvError(f"{p}: file is empty, expected a header line '{','.join(required)}'")
    header = [cell.strip() for cell in rows[0]]
    missing = [name for name in required if name not in header]
    if missing:
        raise CsvError(
            f"{p}: line 1: missing column '{missing[0]}' "
            f"(expected header with {', '.join(required)}; got {','.join(header)})"
        )
    wanted = list(required) + [name for name in optional if name in header]
    index = {name: header.index(name) for name in wanted}
    values: dict[str, list[float]] = {name: [] for name in wanted}
    for line_no, row in enumerate(rows[1:], start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) < len(header):
            raise CsvError(
                f"{p}: line {line_no}: expected {len(header)} cells, got {len(row)}"
            )
        for name in wanted:
            cell = row[index[name]].strip()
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
            values[name].append(number)
    if not values[wanted[0]]:
        raise CsvError(f"{p}: no data rows after the header")
    out = {name: np.asarray(v, dtype=float) for name, v in values.items()}
    if time_column is not None and time_column in out:
        t = out[time_column]
        steps = np.diff(t)
        bad = np.nonzero(steps <= 0)[0]
        if bad.size:
            # +3: header line, 1-based lines, and the second row of the pair
            line = _data_line(rows, int(bad[0]) + 1)
            raise CsvError(
                f"{p}: line {line}: column '{time_column}' goes backwards or repeats "
                f"({t[bad[0]]:g} then {t[bad[0] + 1]:g}); expected strictly increasing time"
            )
    return out


def _data_line(rows: list[list[str]], data_index: int) -> int:
    """1-based file line of the ``data_index``-th non-blank data row."""
    seen = -1
    for line_no, row in enumerate(rows[1:], start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        seen += 1
        if seen == data_index:
            return line_no
    return len(rows)


def check_range(
    path: str | Path, columns: dict[str, np.ndarray], name: str, lo: float, hi: float
) -> None:
    """Every value of column ``name`` must lie in [lo, hi]; the error names the file line."""
    values = columns[name]
    bad = np.nonzero((values < lo) | (values > hi))[0]
    if bad.size:
        with Path(path).open(newline="", encoding="utf-8") as handle:
            line = _data_line(list(csv.reader(handle)), int(bad[0]))
        raise CsvError(
            f"{path}: line {line}: column '{name}': value {values[bad[0]]:g} "
            f"outside {lo:g}..{hi:g}"
        )
