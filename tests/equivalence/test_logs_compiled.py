"""The candump line parser (tools.logio.logs_kernel): against the line grammar's
regular expression and python-can's reader, and compiled against its own source
run as plain Python.

Valid lines of every shape the fuzz tests use (timestamps with and without
fraction, up to 16+ digits, 3- and 8-digit IDs, 0..8 data bytes, upper and
lower case, R/T flags, CRLF) and the same lines mutated byte by byte.
"""

from __future__ import annotations

import math
import random
import re
from pathlib import Path

import can
import numpy as np
import pytest

from tools.logio import logs, logs_kernel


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


def _buffer(lines: list[bytes], crlf: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    text = (b"\r\n" if crlf else b"\n").join(lines) + (b"\r\n" if crlf else b"\n")
    buf = np.frombuffer(text, np.uint8).copy()
    newlines = np.flatnonzero(buf == 10)
    ends = newlines
    starts = np.concatenate(([0], newlines + 1))[:ends.size]
    cr = (ends > starts) & (buf[np.maximum(ends - 1, 0)] == 13)
    return buf, starts, ends - cr


#: the line grammar as a regular expression: an independent reference for the parser
_LINE = re.compile(
    r"^\((?P<ts>\d+(?:\.\d*)?)\)\s+(?P<chan>\S+)\s+(?P<id>[0-9A-Fa-f]{1,8})#"
    r"(?P<fd>#[0-9A-Fa-f])?(?P<data>(?:[0-9A-Fa-f]{2})*|[Rr]\d*)(?:\s+(?P<dir>[RrTt]))?$"
)


def _reference(line: bytes) -> tuple[int, tuple[float, int, bytes, bool, bool, int] | None]:
    """(status, frame) of one line by the regular expression."""
    text = line.decode("ascii", "replace").strip()
    if not text:
        return logs_kernel.BLANK, None
    m = _LINE.match(text)
    if m is None:
        return logs_kernel.MALFORMED, None
    can_id = int(m["id"], 16)
    if can_id > logs_kernel.CAN_EFF_MASK:
        return logs_kernel.ERROR_FRAME, None
    ts = float(m["ts"])
    if not math.isfinite(ts) or m["fd"] is not None:
        return logs_kernel.MALFORMED, None
    extended = len(m["id"]) > 3
    if m["data"][:1] in ("R", "r"):
        dlc = int(m["data"][1:]) if len(m["data"]) > 1 else 0
        if dlc > 8:
            return logs_kernel.MALFORMED, None
        return logs_kernel.FRAME, (ts, can_id, b"", extended, True, dlc)
    data = bytes.fromhex(m["data"])
    if len(data) > 8:
        return logs_kernel.MALFORMED, None
    return logs_kernel.FRAME, (ts, can_id, data, extended, False, len(data))


def _lines(seed: int) -> list[bytes]:
    rng = random.Random(seed)
    lines = [_line(rng) for _ in range(2000)]
    lines += [_mutate(rng, rng.choice(lines)) for _ in range(2000)]
    lines += [b" \t(1.5)\tvcan0  123#R5  t ", b"(2) x 1#r", b"(3) x 20000001#ZZ",
              b"(3) x 20000001##5AA", b"(4) x 123##5AA", b"(" + b"9" * 400 + b") x 1#",
              b"(5.) x 12345678#0011 R", b"(6) x 123456789#00", b"(7) x 1#R9", b"\x1c",
              b"(8) \xff\x00 7FF#FF"]
    rng.shuffle(lines)
    return lines


@pytest.mark.parametrize("seed", range(4))
def test_parser_equals_the_line_grammar(seed: int, tmp_path: Path) -> None:
    """read_candump, line by line, against the regular expression of the grammar."""
    lines = _lines(seed)
    path = tmp_path / "bus.log"
    path.write_bytes(b"\n".join(lines) + b"\n")
    frames, report = logs.read_candump(path, skip_bad_lines=True)
    expected = [_reference(line) for line in lines]
    got = [(frames.timestamp_s[i], int(frames.arbitration_id[i]),
            bytes(frames.data[i, :frames.dlc[i]]) if not frames.is_remote[i] else b"",
            bool(frames.is_extended[i]), bool(frames.is_remote[i]), int(frames.dlc[i]))
           for i in range(len(frames))]
    assert got == [frame for status, frame in expected if frame is not None]
    assert report.bad_lines == [i + 1 for i, (status, _) in enumerate(expected)
                                if status == logs_kernel.MALFORMED]
    assert report.error_frames == sum(status == logs_kernel.ERROR_FRAME for status, _ in expected)
    assert len(frames) > 1000 and len(report.bad_lines) > 500 and report.error_frames > 10


@pytest.mark.parametrize("seed", range(3))
def test_compiled_parser_equals_the_interpreted_source(seed: int) -> None:
    if not hasattr(logs_kernel.parse_lines, "py_func"):
        pytest.skip("numba is not installed or disabled")
    buf, starts, ends = _buffer(_lines(seed), crlf=seed % 2 == 1)
    compiled = logs_kernel.read_lines(buf, starts, ends)
    m = starts.size
    outputs = (np.empty(m, np.int8), np.empty(m, np.int64), np.empty(m),
               np.empty(m, np.uint32), np.empty(m, np.uint8), np.empty((m, 8), np.uint8),
               np.empty(m, np.bool_), np.empty(m, np.bool_), np.zeros((m, 2), np.int64))
    n = logs_kernel.parse_lines.py_func(buf, starts, ends, logs_kernel.HEX, logs_kernel.POW10,
                                        *outputs)  # the same source as plain Python
    assert np.array_equal(compiled[0], outputs[0])
    short = compiled[0][compiled[1]] == logs_kernel.FRAME
    for k, (have, want) in enumerate(zip(compiled[1:], outputs[1:], strict=True)):
        if k == 1:  # timestamps: set on FRAME rows only
            assert np.array_equal(have[short], want[:n][short])
        elif k == 7:  # timestamp fields: set on LONG_TS rows only
            assert np.array_equal(have[~short], want[:n][~short])
        else:
            assert np.array_equal(have, want[:n])
    assert (~short).sum() > 10


def test_valid_logs_read_as_python_can_reads_them(tmp_path: Path) -> None:
    rng = random.Random(42)
    lines = []
    for _ in range(3000):
        fid = rng.choice([f"{rng.randrange(0x800):03X}", f"{rng.randrange(1 << 29):08X}"])
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
        body = data.hex().upper() if rng.random() < 0.8 else "R"
        lines.append(f"({rng.uniform(0, 2e9):.6f}) vcan0 {fid}#{body}".encode())
    path = tmp_path / "bus.log"
    path.write_bytes(b"\n".join(lines) + b"\n")
    frames, _ = logs.read_log(path)
    with can.LogReader(str(path)) as reader:
        want = list(reader)
    assert len(want) == len(frames)
    for i, msg in enumerate(want):
        assert frames.timestamp_s[i] == msg.timestamp
        assert frames.arbitration_id[i] == msg.arbitration_id
        assert bool(frames.is_extended[i]) == msg.is_extended_id
        assert bool(frames.is_remote[i]) == msg.is_remote_frame
        if not msg.is_remote_frame:
            assert bytes(frames.data[i, :frames.dlc[i]]) == bytes(msg.data)
