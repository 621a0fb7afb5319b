"""Random and mutated bus logs into the log reader of replay/analyze (hypothesis).

``read_log`` either returns consistent frame arrays or raises ``LogError`` (an
``InputError``: one line, exit 2) naming the file -- and, for a malformed
candump line, its line number, a line that is malformed on its own -- never
another exception; ``decode_frames`` on whatever it returns never raises.
About 4,000 examples, a few seconds.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cvtbase.errors import InputError, LogError
from dbc.codec import default_codec
from tools.logio.decode import decode_frames
from tools.logio.logs import FrameArrays, LogReport, known_frames, read_log

CODEC = default_codec()
KNOWN_IDS = sorted(CODEC.by_id)
FUZZ = settings(
    max_examples=600, deadline=None, database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
#: the whole-file verdict, the one LogError of a candump log without a line number
NO_FRAMES = "no CAN frames in the log"

# -- valid candump -L lines --------------------------------------------------------
timestamps = st.one_of(
    st.floats(0, 2e9, allow_nan=False).map(lambda t: f"{t:.6f}"),
    st.integers(0, 10**6).map(str),
)
frame_ids = st.one_of(
    st.sampled_from(KNOWN_IDS).map(lambda i: f"{i:03X}"),
    st.integers(0, 0x7FF).map(lambda i: f"{i:03X}"),
    st.integers(0, 0x1FFFFFFF).map(lambda i: f"{i:08X}"),
)
payloads = st.one_of(
    st.binary(min_size=0, max_size=8).map(lambda b: b.hex().upper()),
    st.binary(min_size=0, max_size=8).map(bytes.hex),
    st.integers(0, 8).map(lambda n: f"R{n}"),
    st.just("R"),
)
lines = st.builds(
    lambda t, chan, fid, data, direction: f"({t}) {chan} {fid}#{data}{direction}",
    timestamps, st.sampled_from(["vcan0", "can1", "x"]), frame_ids, payloads,
    st.sampled_from(["", "", " R", " T", " r"]),
)

# -- mutations of one line (bytes), each with a parameter -------------------------------
MUTATIONS = {
    "cut": lambda b, k: b[: k % (len(b) + 1)],
    "extra field": lambda b, k: b + b" extra" * (1 + k % 2),
    "bad hex": lambda b, k: _put(b, k, b"G"),
    "huge timestamp": lambda b, k: b"(" + b"9" * (20 + k % 400) + b".5" + b[b.find(b")"):],
    "negative timestamp": lambda b, k: b"(-" + b[1:],
    "odd dlc": lambda b, k: b + b"A" if k % 2 else b[:-1],
    "long data": lambda b, k: b + b"00" * (1 + k % 8),
    "crlf": lambda b, k: b + b"\r",
    "nul byte": lambda b, k: _put(b, k, b"\x00", insert=True),
    "non-utf8": lambda b, k: _put(b, k, [b"\xff", b"\xc3\x28", b"\xe2\x82", b"\x80"][k % 4]),
    "tab": lambda b, k: b.replace(b" ", b"\t", 1 + k % 2),
    "double space": lambda b, k: b.replace(b" ", b"  ", 1),
    "fd marker": lambda b, k: b.replace(b"#", b"##", 1),
    "second hash": lambda b, k: b + b"#00",
    "no parentheses": lambda b, k: b.replace(b"(", b"", 1).replace(b")", b"", 1),
    "empty": lambda b, k: b"",
    "whitespace": lambda b, k: b" \t " * (1 + k % 3),
    "error flag id": lambda b, k: re.sub(rb" [0-9A-Fa-f]+#", b" 20000001#", b, count=1),
    "random bytes": lambda b, k: bytes((k * 7919 + i * 131) % 256 for i in range(k % 40)),
}


def _put(line: bytes, k: int, what: bytes, insert: bool = False) -> bytes:
    i = k % (len(line) + 1)
    return line[:i] + what + line[i + (0 if insert else len(what)):]


mutations = st.lists(
    st.tuples(st.integers(0, 10**6), st.sampled_from(sorted(MUTATIONS)), st.integers(0, 10**4)),
    max_size=4,
)


@st.composite
def mutated_logs(draw: st.DrawFn) -> bytes:
    """A few valid lines, some mutated, with or without the last newline, LF or CRLF."""
    body = [line.encode() for line in draw(st.lists(lines, min_size=1, max_size=12))]
    for index, name, param in draw(mutations):
        i = index % len(body)
        body[i] = MUTATIONS[name](body[i], param)
    end = draw(st.sampled_from([b"\n", b"\r\n"]))
    text = end.join(body)
    return text + end if draw(st.booleans()) else text


# -- the properties -------------------------------------------------------------------------
def _read(path: Path, skip_bad_lines: bool) -> tuple[FrameArrays, LogReport] | LogError:
    try:
        return read_log(path, skip_bad_lines=skip_bad_lines)
    except LogError as exc:
        return exc
    # anything else (IndexError, ValueError, UnicodeError, ...) fails the test as it is


def _check_frames(frames: FrameArrays, report: LogReport) -> None:
    n = len(frames)
    assert n > 0
    assert frames.timestamp_s.shape == (n,) and frames.timestamp_s.dtype == np.float64
    assert frames.arbitration_id.shape == (n,) and frames.arbitration_id.dtype == np.uint32
    assert frames.dlc.shape == (n,) and frames.dlc.dtype == np.uint8
    assert frames.data.shape == (n, 8) and frames.data.dtype == np.uint8
    assert frames.is_extended.dtype == bool and frames.is_remote.dtype == bool
    assert np.all(frames.dlc <= 8)
    assert np.all(frames.arbitration_id[~frames.is_extended] <= 0xFFF)  # 3 hex digits
    assert n + len(report.bad_lines) <= report.lines
    decode_frames(frames, CODEC)  # must not raise, unknown IDs and all
    decoded = decode_frames(known_frames(frames, CODEC, report), CODEC)
    for msg in decoded.values():
        assert msg.accepted.shape == msg.time_s.shape


def _line_count(content: bytes) -> int:
    return content.count(b"\n") + (1 if content and not content.endswith(b"\n") else 0)


def _check_candump(path: Path, content: bytes, skip_bad_lines: bool) -> None:
    path.write_bytes(content)
    result = _read(path, skip_bad_lines)
    if isinstance(result, LogError):
        message = str(result)
        assert isinstance(result, InputError)
        assert message.startswith(f"{path}: "), message
        assert len(message.splitlines()) == 1, message
        if message == f"{path}: {NO_FRAMES}":
            return
        assert not skip_bad_lines, message  # skipping leaves only the whole-file verdict
        match = re.match(rf"{re.escape(str(path))}: line (\d+): ", message)
        assert match, message
        number = int(match[1])
        assert 1 <= number <= _line_count(content), message
        # the line named is malformed on its own
        alone = content.split(b"\n")[number - 1]
        path.write_bytes(alone + b"\n")
        assert isinstance(_read(path, False), LogError), (message, alone)
        return
    frames, report = result
    _check_frames(frames, report)
    if skip_bad_lines and report.bad_lines:
        assert all(1 <= k <= _line_count(content) for k in report.bad_lines)
    elif not skip_bad_lines:
        assert report.bad_lines == []


@pytest.mark.parametrize("skip_bad_lines", [False, True])
@FUZZ
@given(content=mutated_logs())
def test_mutated_candump_lines_give_arrays_or_a_log_error_naming_file_and_line(
    tmp_path: Path, skip_bad_lines: bool, content: bytes
) -> None:
    _check_candump(tmp_path / "fuzz.log", content, skip_bad_lines)


@pytest.mark.parametrize("skip_bad_lines", [False, True])
@settings(FUZZ, max_examples=400)
@given(content=st.binary(max_size=600))
def test_random_bytes_give_arrays_or_a_log_error_naming_file_and_line(
    tmp_path: Path, skip_bad_lines: bool, content: bytes
) -> None:
    _check_candump(tmp_path / "fuzz.log", content, skip_bad_lines)


@pytest.mark.parametrize("suffix", [".asc", ".blf", ".csv", ".trc"])
@settings(FUZZ, max_examples=100)
@given(content=st.one_of(st.binary(max_size=400), mutated_logs().map(lambda b: b[:400])))
def test_other_formats_give_arrays_or_a_log_error_naming_the_file(
    tmp_path: Path, suffix: str, content: bytes
) -> None:
    """python-can's readers on random bytes: whatever they raise becomes one LogError."""
    path = tmp_path / f"fuzz{suffix}"
    path.write_bytes(content)
    result = _read(path, False)
    if isinstance(result, LogError):
        assert str(result).startswith(f"{path}: ") and len(str(result).splitlines()) == 1
        return
    _check_frames(*result)


def test_an_error_flag_id_is_not_read_as_a_data_frame(tmp_path: Path) -> None:
    path = tmp_path / "err.log"
    path.write_bytes(b"(0.000000) vcan0 20000080#0000000000000000\n(0.1) vcan0 110#11\n")
    frames, report = read_log(path)
    assert frames.arbitration_id.tolist() == [0x110]
    assert report.error_frames == 1


def test_an_infinite_timestamp_is_a_malformed_line(tmp_path: Path) -> None:
    path = tmp_path / "inf.log"
    path.write_bytes(b"(0.1) vcan0 110#11\n(" + b"9" * 400 + b".0) vcan0 110#11\n(0.3) vcan0 110#11\n")
    with pytest.raises(LogError, match="line 2"):
        read_log(path)
