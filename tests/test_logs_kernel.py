"""The compiled candump parser (tools.logio.logs_kernel) equals the numpy path line for line.

Both get the same buffers: valid lines of every shape the fuzz tests use
(timestamps with and without fraction, up to 16+ digits, 3- and 8-digit IDs,
0..8 data bytes, upper and lower case, R/T flags, CRLF) and the same lines
mutated byte by byte; the ok mask, timestamps, IDs, lengths, data and
extended flags must be identical.  And a whole read through ``read_log`` is
the same with either path.
"""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest

from tools.logio import logs, logs_kernel

pytestmark = pytest.mark.skipif(not logs_kernel.AVAILABLE, reason="numba is not installed")


def _line(rng: random.Random) -> bytes:
    ts = rng.choice([f"{rng.uniform(0, 2e9):.6f}", str(rng.randrange(10**6)),
                     f"{rng.uniform(0, 100):.{rng.randrange(0, 12)}f}",
                     "1234567890123456.5", "7.", "0.1", f"{rng.randrange(10**15)}.5"])
    fid = rng.choice([f"{rng.randrange(0x800):03X}", f"{rng.randrange(1 << 29):08X}",
                      f"{rng.randrange(1 << 32):08x}", f"{rng.randrange(0x800):03x}"])
    data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
    text = data.hex().upper() if rng.random() < 0.5 else data.hex()
    flag = rng.choice(["", "", " R", " T", " r", " t", " X", " RR"])
    chan = rng.choice(["vcan0", "can1", "x", "a#b", "c(1)"])
    return f"({ts}) {chan} {fid}#{text}{flag}".encode()


def _mutate(rng: random.Random, line: bytes) -> bytes:
    b = bytearray(line)
    for _ in range(rng.randrange(1, 3)):
        kind = rng.randrange(5)
        k = rng.randrange(len(b) + 1)
        if kind == 0 and b:
            b[min(k, len(b) - 1)] = rng.choice(b" #().GgRr\t0123456789abcdefABCDEF\x00\xff")
        elif kind == 1:
            b.insert(k, rng.choice(b" #.()0aZ"))
        elif kind == 2 and b:
            del b[min(k, len(b) - 1)]
        elif kind == 3:
            b = b[:k]
        else:
            b += b" extra"
    return bytes(b)


def _buffer(lines: list[bytes], crlf: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    text = (b"\r\n" if crlf else b"\n").join(lines) + (b"\r\n" if crlf else b"\n")
    padded = np.zeros(logs._PAD_FRONT + len(text) + logs._PAD_BACK, dtype=np.uint8)
    padded[logs._PAD_FRONT:logs._PAD_FRONT + len(text)] = np.frombuffer(text, np.uint8)
    buf = padded[logs._PAD_FRONT:padded.size - logs._PAD_BACK]
    newlines = np.flatnonzero(buf == 10)
    ends = newlines
    starts = np.concatenate(([0], newlines + 1))[:ends.size]
    cr = (ends > starts) & (buf[np.maximum(ends - 1, 0)] == 13)
    return padded, buf, starts, ends - cr


@pytest.mark.parametrize("seed", range(6))
def test_compiled_parser_equals_the_numpy_path(seed: int) -> None:
    rng = random.Random(seed)
    lines = [_line(rng) for _ in range(3000)]
    lines += [_mutate(rng, rng.choice(lines)) for _ in range(3000)]
    rng.shuffle(lines)
    padded, buf, starts, ends = _buffer(lines, crlf=seed % 2 == 1)
    expected = logs._fast_lines(padded, starts, ends)
    got = logs_kernel.fast_lines(padded, logs._PAD_FRONT, starts, ends)
    assert ok_sum_ok(expected[0])
    for want, have in zip(expected, got, strict=True):
        assert np.array_equal(want, have), (want[:5], have[:5])


def ok_sum_ok(ok: np.ndarray) -> bool:
    """Both kinds of line are well represented."""
    return bool(ok.sum() > 1500 and (~ok).sum() > 1500)


def test_read_log_is_the_same_with_either_path(tmp_path: Path, monkeypatch) -> None:
    rng = random.Random(42)
    lines = [_line(rng) for _ in range(4000)]
    path = tmp_path / "bus.log"
    path.write_bytes(b"\n".join(lines) + b"\n")
    compiled, _ = logs.read_log(path, skip_bad_lines=True)
    monkeypatch.setattr(logs_kernel, "AVAILABLE", False)
    numpy_path, _ = logs.read_log(path, skip_bad_lines=True)
    for name in ("timestamp_s", "arbitration_id", "dlc", "data", "is_extended", "is_remote"):
        assert np.array_equal(getattr(compiled, name), getattr(numpy_path, name)), name
    assert len(compiled) > 2000
