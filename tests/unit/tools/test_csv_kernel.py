"""signals.csv's compiled number formatting writes Python's bytes: ``{:.6g}`` and
``{:.Nf}`` of every kind of double (random bit patterns, every magnitude, ties and
near-ties, the special values), and the whole writer the bytes of ``str.format``
row by row, rows it leaves to Python included."""

from __future__ import annotations

import csv
import random
import struct
from pathlib import Path

import numpy as np

from tools.logio.csv_kernel import GENERAL, format_rows, put_fixed, put_general
from tools.metrics.summary import write_signals_csv

SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.5, 1.5, 2.5, -2.5, 123456.5, 1234565.0, 9.999995,
           9.9999951, 99999.95, 999999.5, 999999.4, 1e-5, 1.23456e-5, 0.0001, 0.00012345678,
           1e6, 1e16, 1e22, 1e23, 1e-300, 5e-324, 1.7976931348623157e308, 0.1, 0.3, 1 / 3,
           100.0, 1e5, 123456789.0, 0.0005, 0.0015, 2.0005, 946684800.01,
           float("nan"), float("inf"), -float("inf")]


def _values(n: int, seed: int) -> list[float]:
    rng = random.Random(seed)
    out = list(SPECIAL)
    for _ in range(n):
        pick = rng.random()
        if pick < 0.25:  # any double at all
            out.append(struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0])
        elif pick < 0.55:
            out.append(rng.uniform(-1.0, 1.0) * 10.0 ** rng.randint(-9, 16))
        elif pick < 0.8:  # short decimals: ties and near-ties of the roundings
            out.append(rng.randint(-10 ** 8, 10 ** 8) / 10 ** rng.randint(0, 8))
        else:
            out.append(round(rng.uniform(-5000.0, 5000.0), rng.randint(0, 7)))
    return out


def test_every_cell_is_python_s_or_left_to_python() -> None:
    buf = np.empty(64, dtype=np.uint8)
    wrong = []
    written = 0
    for x in _values(60_000, 3):
        for fmt, put in (("{:.6g}", lambda v: put_general(v, buf, 0)),
                         ("{:.3f}", lambda v: put_fixed(v, 3, buf, 0)),
                         ("{:.0f}", lambda v: put_fixed(v, 0, buf, 0))):
            end = put(x)
            if end < 0:
                continue  # left to Python: the writer formats that row with str.format
            written += 1
            if buf[:end].tobytes().decode() != fmt.format(x):
                wrong.append((fmt, x, buf[:end].tobytes().decode()))
    assert not wrong, wrong[:10]
    assert written > 120_000  # most cells are the kernel's own (not all left to Python)


def test_the_writer_gives_str_format_s_bytes(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    n = 5000
    values = _values(n - len(SPECIAL), 9)
    columns = {
        "time_s": np.arange(n) * 0.01,
        "gear": rng.integers(0, 6, n).astype(float),
        "x": np.array(values),
        "y": rng.normal(0.0, 1e3, n),
        "tiny": rng.normal(0.0, 1e-21, n),  # k > 22: every such cell left to Python
    }
    path = tmp_path / "signals.csv"
    write_signals_csv(path, columns)
    expected = tmp_path / "expected.csv"
    line = "{:.3f},{:.0f},{:.6g},{:.6g},{:.6g}\r\n"
    with expected.open("w", newline="", encoding="utf-8") as handle:
        csv.writer(handle).writerow(list(columns))
        handle.writelines(line.format(*row) for row in zip(*(c.tolist() for c in
                                                             columns.values()), strict=True))
    assert path.read_bytes() == expected.read_bytes()


def test_format_rows_stops_before_a_row_it_cannot_be_sure_of() -> None:
    values = np.array([[1.25, 2.0], [3.0, 0.5], [7.0, 1e-30]])
    kinds = np.array([GENERAL, 0], dtype=np.int64)
    out = np.empty(1024, dtype=np.uint8)
    written, stop = format_rows(values, kinds, 0, out)
    assert (out[:written].tobytes(), stop) == (b"1.25,2\r\n", 1)  # 0.5 -> {:.0f}: a tie
    written, stop = format_rows(values, kinds, 2, out)
    assert (out[:written].tobytes(), stop) == (b"7,0\r\n", 3)
