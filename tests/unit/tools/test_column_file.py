"""The SIL's sample rows on disk (tools.logio.column_file): the same values bit for bit
as the rows in memory, blocks across the buffer's edges, derived columns, the
file gone with the object, and signals.csv the same bytes from either."""

from __future__ import annotations

import gc
from pathlib import Path

import numpy as np
import pytest

from tools.logio.column_file import BLOCK_ROWS, ColumnFile, ColumnWriter, plot_columns
from tools.metrics.summary import write_signals_csv

NAMES = ("time_s", "a", "b")


def written(tmp_path: Path, rows: np.ndarray, capacity: int, chunk: int) -> ColumnFile:
    writer = ColumnWriter(tmp_path / "s.f64", NAMES, capacity)
    for i in range(0, rows.shape[0], chunk):
        writer.write(rows[i:i + chunk])
    derived = {"twice_a": ("a", lambda a: 2.0 * a)}
    return writer.finish(derived, ("time_s", "a", "twice_a", "b"))


def test_columns_read_back_bit_for_bit(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    rows = rng.normal(size=(BLOCK_ROWS * 2 + 17, 3))
    rows[5, 1] = np.nan
    rows[6, 2] = -0.0
    cols = written(tmp_path, rows, capacity=rows.shape[0] + 100, chunk=BLOCK_ROWS)
    assert list(cols) == ["time_s", "a", "twice_a", "b"] and len(cols) == 4
    for j, name in enumerate(NAMES):
        assert cols[name].tobytes() == rows[:, j].copy().tobytes()
        assert cols[name].flags.c_contiguous
    assert cols["twice_a"].tobytes() == (2.0 * rows[:, 1]).tobytes()
    block = cols.rows(BLOCK_ROWS - 1, BLOCK_ROWS + 2)
    assert block["b"].tobytes() == rows[BLOCK_ROWS - 1:BLOCK_ROWS + 2, 2].tobytes()
    assert sum(len(b["a"]) for b in cols.blocks(1000)) == rows.shape[0]
    with pytest.raises(KeyError):
        cols["nope"]


def test_too_many_rows_is_an_error(tmp_path: Path) -> None:
    writer = ColumnWriter(tmp_path / "s.f64", NAMES, 4)
    writer.write(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="room for 4"):
        writer.write(np.zeros((2, 3)))
    writer.close()


def test_the_file_goes_with_the_object(tmp_path: Path) -> None:
    cols = written(tmp_path, np.ones((10, 3)), 10, 4)
    path = cols.path
    assert path.exists()
    del cols
    gc.collect()
    assert not path.exists()


def test_signals_csv_is_the_same_from_the_file_or_memory(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    rows = rng.normal(size=(BLOCK_ROWS + 3, 3)) * 1000
    cols = written(tmp_path, rows, rows.shape[0], 999)
    in_memory = {name: cols[name] for name in cols}
    write_signals_csv(tmp_path / "file.csv", cols)
    write_signals_csv(tmp_path / "memory.csv", in_memory)
    text = (tmp_path / "file.csv").read_bytes()
    assert text == (tmp_path / "memory.csv").read_bytes()
    assert text.count(b"\r\n") == rows.shape[0] + 1


def test_plot_columns_thin_long_runs_only(tmp_path: Path) -> None:
    rows = np.arange(30.0).reshape(10, 3)
    cols = written(tmp_path, rows, 10, 10)
    assert plot_columns(cols, max_rows=10)["a"].tolist() == rows[:, 1].tolist()
    thin = plot_columns(cols, max_rows=4)  # every 3rd of 10
    assert thin["time_s"].tolist() == rows[::3, 0].tolist()
    assert thin["twice_a"].tolist() == (2 * rows[::3, 1]).tolist()
