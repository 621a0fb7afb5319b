"""Read recorded bus logs into numpy arrays.

candump -L text (``(1436509052.249713) vcan0 110#0011223344556677`` with an
optional trailing ``R``/``T``, as ``candump -L`` and python-can's ``.log``
writer produce it) is parsed by a vectorised reader of our own: the whole
file is one ``uint8`` array; line positions are found with numpy, and the
common line shape is parsed in one compiled pass (:mod:`tools.logio.logs_kernel`;
without numba: space and ``#`` positions found with numpy and timestamps,
IDs and data bytes decoded column-wise, the same results).  Lines
the vectorised path cannot take (remote frames, CAN FD ``##``, anything
unusual) go through a per-line parser that either reads them or reports them
as malformed with their line number.  Every other format (``.asc``,
``.blf``, ``.csv``, ``.trc``, ... whatever :class:`can.LogReader` supports)
is read by python-can and converted to the same arrays.

Malformed lines (candump text only):

* a malformed line before the last one stops the read with
  :class:`~cvtbase.errors.LogError` naming file and line, unless
  ``skip_bad_lines``: then it is skipped and counted (``LogReport.bad_lines``);
* an unterminated last line (no newline: a file cut short while being
  written) is never an error: dropped with a warning when it does not parse,
  kept with a warning when it does (``LogReport.warnings``).

Timestamps are parsed with the same correctly rounded decimal conversion
as ``float()`` (numpy's string-to-float), so they equal python-can's.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cvtbase.errors import LogError
from dbc.codec import Codec
from tools.logio import logs_kernel

#: widest timestamp field (between the parentheses) the vectorised path takes
_TS_MAX_CHARS = 24
_CAN_ERR_FLAG = 0x20000000

_HEX_LUT = np.full(256, 255, dtype=np.uint8)
for _i, _c in enumerate(b"0123456789ABCDEF"):
    _HEX_LUT[_c] = _i
for _i, _c in enumerate(b"abcdef"):
    _HEX_LUT[_c] = 10 + _i
#: two hex characters at once: index ``first | second << 8`` (the little-endian
#: uint16 of the two bytes) -> the byte they spell, 0xFFFF where either is not hex
_HEX_PAIR = np.full(1 << 16, 0xFFFF, dtype=np.uint16)
_HEX_CHARS = np.flatnonzero(_HEX_LUT != 255)
_HEX_PAIR[(_HEX_CHARS[:, None] | (_HEX_CHARS[None, :] << 8)).ravel()] = (
    (_HEX_LUT[_HEX_CHARS][:, None].astype(np.uint16) << 4) | _HEX_LUT[_HEX_CHARS][None, :]).ravel()
#: bytes before and after the file's bytes in the parse buffer (windows never leave it)
_PAD_FRONT = 8
_PAD_BACK = _TS_MAX_CHARS + 16

#: extended IDs have 29 bits; anything above carries candump's flags (error frame)
CAN_EFF_MASK = 0x1FFFFFFF
#: what the line parser returns for an error frame
ERROR_FRAME = (0.0, -1, b"", False, False, 0)

_LINE = re.compile(
    r"^\((?P<ts>\d+(?:\.\d*)?)\)\s+(?P<chan>\S+)\s+(?P<id>[0-9A-Fa-f]{1,8})#"
    r"(?P<fd>#[0-9A-Fa-f])?(?P<data>(?:[0-9A-Fa-f]{2})*|[Rr]\d*)(?:\s+(?P<dir>[RrTt]))?$"
)


@dataclass
class FrameArrays:
    """Frames as columns, in log order (one row per frame)."""

    timestamp_s: np.ndarray  # float64 (n,)
    arbitration_id: np.ndarray  # uint32 (n,)
    dlc: np.ndarray  # uint8 (n,): number of data bytes present (<= 8)
    data: np.ndarray  # uint8 (n, 8), zero padded beyond dlc
    is_extended: np.ndarray  # bool (n,)
    is_remote: np.ndarray  # bool (n,)

    def __len__(self) -> int:
        return int(self.timestamp_s.size)

    def take(self, rows: np.ndarray) -> FrameArrays:
        """The frames at ``rows`` (index or boolean mask), in that order."""
        return FrameArrays(
            self.timestamp_s[rows],
            self.arbitration_id[rows],
            self.dlc[rows],
            self.data[rows],
            self.is_extended[rows],
            self.is_remote[rows],
        )


@dataclass
class LogReport:
    """What reading a log skipped or tolerated."""

    path: str
    lines: int = 0
    #: 1-based numbers of malformed lines skipped (with skip_bad_lines)
    bad_lines: list[int] = field(default_factory=list)
    #: frames whose ID is not in the DBC (or extended/remote/error/FD), skipped
    unknown_id_frames: int = 0
    #: error frames (CAN_ERR_FLAG and other flags in the ID), skipped
    error_frames: int = 0
    warnings: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, object]:
        return {
            "log_path": self.path,
            "log_lines": self.lines,
            "bad_lines_skipped": len(self.bad_lines),
            "first_bad_line": self.bad_lines[0] if self.bad_lines else None,
            "unknown_id_frames": self.unknown_id_frames,
            "error_frames": self.error_frames,
            "warnings": list(self.warnings),
        }


def empty_frames() -> FrameArrays:
    return FrameArrays(
        np.zeros(0, np.float64),
        np.zeros(0, np.uint32),
        np.zeros(0, np.uint8),
        np.zeros((0, 8), np.uint8),
        np.zeros(0, bool),
        np.zeros(0, bool),
    )


# -- candump -L text -------------------------------------------------------------
def _parse_line(text: str) -> tuple[float, int, bytes, bool, bool, int] | None:
    """One candump -L line -> (t, id, data, extended, remote, dlc); None if malformed."""
    m = _LINE.match(text.strip())
    if m is None:
        return None
    can_id = int(m["id"], 16)
    data_text = m["data"]
    extended = len(m["id"]) > 3
    if can_id > CAN_EFF_MASK:
        return ERROR_FRAME  # error (or flag-carrying) frame: no data frame to decode
    ts = float(m["ts"])
    if not math.isfinite(ts):
        return None
    if m["fd"] is not None:
        return None  # CAN FD: not in this DBC, treated as malformed for a classic bus
    if data_text[:1] in ("R", "r"):
        dlc = int(data_text[1:]) if len(data_text) > 1 else 0
        if dlc > 8:
            return None
        return ts, can_id, b"", extended, True, dlc
    data = bytes.fromhex(data_text)
    if len(data) > 8:
        return None
    return ts, can_id, data, extended, False, len(data)


def _no_fast_lines(n: int) -> tuple[np.ndarray, ...]:
    f = empty_frames()
    return np.zeros(n, bool), f.timestamp_s, f.arbitration_id, f.dlc, f.data, f.is_extended


def _first_and_count(positions: np.ndarray, starts: np.ndarray, ends: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Per line: index into ``positions`` of its first entry, and how many it has."""
    first = np.searchsorted(positions, starts)
    return first, np.searchsorted(positions, ends) - first


def _line_spaces(spaces: np.ndarray, starts: np.ndarray, ends: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per line: first, second and third space position and the number of spaces."""
    n = starts.size
    for per_line in (3, 2):  # every line alike (with or without R/T): no search needed
        if spaces.size == per_line * n:
            grid = spaces.reshape(n, per_line)
            if np.all((grid[:, 0] >= starts) & (grid[:, -1] < ends)):
                third = grid[:, 2] if per_line == 3 else ends
                return grid[:, 0], grid[:, 1], third, np.full(n, per_line)
    first, count = _first_and_count(spaces, starts, ends)
    last = spaces.size - 1
    return (spaces[np.minimum(first, last)], spaces[np.minimum(first + 1, last)],
            spaces[np.minimum(first + 2, last)], count)


def _fast_lines(padded: np.ndarray, starts: np.ndarray, ends: np.ndarray
                ) -> tuple[np.ndarray, ...]:
    """Vectorised parse of the common line shape; returns the ok mask and the columns.

    ``padded``: the file's bytes with :data:`_PAD_FRONT` zero bytes before and
    :data:`_PAD_BACK` after (``starts``/``ends`` index the file's bytes).
    Fields are gathered with one fancy index per field over a sliding-window
    view of the buffer (``window[offsets]`` copies W bytes per row); hex is
    decoded two characters at a time (:data:`_HEX_PAIR`).
    """
    buf = padded[_PAD_FRONT:padded.size - _PAD_BACK]
    n = starts.size
    ok = ends > starts
    spaces = np.flatnonzero(buf == 32)
    hashes = np.flatnonzero(buf == 35)
    if spaces.size < 2 or hashes.size == 0:
        return _no_fast_lines(n)
    s1, s2, s3, n_spaces = _line_spaces(spaces, starts, ends)
    ok &= (n_spaces == 2) | (n_spaces == 3)
    token_end = np.where(n_spaces == 3, s3, ends)
    top = buf.size - 1
    ok &= buf[np.minimum(starts, top)] == 40  # "("
    ok &= buf[np.clip(s1 - 1, 0, top)] == 41  # ")"
    # direction flag: one character R/T after the third space
    flag = buf[np.minimum(s3 + 1, top)] | 0x20
    ok &= (n_spaces == 2) | (((flag == ord("r")) | (flag == ord("t"))) & (ends - s3 == 2))
    # the frame token: ID#DATA, exactly one '#'
    if hashes.size == n and np.all((hashes >= starts) & (hashes < ends)):
        h = hashes  # one '#' per line: the usual case, no search needed
    else:
        first_hash, n_hash = _first_and_count(hashes, starts, ends)
        ok &= n_hash == 1
        h = hashes[np.minimum(first_hash, hashes.size - 1)]
    id_len = h - s2 - 1
    data_len = token_end - h - 1
    ts_len = s1 - 1 - (starts + 1)
    ok &= (h > s2) & (h < token_end) & ((id_len == 3) | (id_len == 8))
    ok &= (data_len >= 0) & (data_len <= 16) & (data_len % 2 == 0)
    ok &= (ts_len >= 1) & (ts_len <= _TS_MAX_CHARS)
    rows = np.flatnonzero(ok)
    if rows.size == 0:
        return _no_fast_lines(n)
    starts, h = starts[rows], h[rows]
    id_len, data_len, ts_len = id_len[rows], data_len[rows], ts_len[rows]
    # timestamps
    width = int(ts_len.max())
    ts_bytes = np.lib.stride_tricks.sliding_window_view(padded, width)[starts + 9]
    digit = (ts_bytes >= 48) & (ts_bytes <= 57)
    dot = ts_bytes == 46
    if int(ts_len.min()) == width:  # every field the same width: nothing to blank
        good_ts = np.all(digit | dot, axis=1)
    else:
        inside = np.arange(width) < ts_len[:, None]
        ts_bytes = np.where(inside, ts_bytes, np.uint8(0))
        digit &= inside
        dot &= inside
        good_ts = np.all(digit | dot | ~inside, axis=1)
    good_ts &= (dot.sum(axis=1) <= 1) & digit[:, 0]
    # IDs: the 8 characters before '#', the first 5 set to '0' for 3-digit IDs
    id_chars = np.lib.stride_tricks.sliding_window_view(padded, 8)[h]
    id_chars[id_len == 3, :5] = 48
    id_pairs = _HEX_PAIR[id_chars.view("<u2")]
    good_id = np.all(id_pairs != 0xFFFF, axis=1)
    id_pairs = id_pairs.astype(np.uint32)
    can_id = (id_pairs[:, 0] << 24) | (id_pairs[:, 1] << 16) | (id_pairs[:, 2] << 8) | id_pairs[:, 3]
    # data: up to 16 hex characters after '#', those past the data set to '0'
    data_chars = np.lib.stride_tricks.sliding_window_view(padded, 16)[h + 9]
    short = data_len < 16
    if np.any(short):
        data_chars[short] = np.where(np.arange(16) < data_len[short, None], data_chars[short],
                                     np.uint8(48))
    data_pairs = _HEX_PAIR[data_chars.view("<u2")]
    good_data = np.all(data_pairs != 0xFFFF, axis=1)
    data = data_pairs.astype(np.uint8)
    # an ID above 29 bits carries candump's flags (error frame): the line parser's
    good = good_ts & good_id & good_data & (can_id <= CAN_EFF_MASK)
    # numpy's string-to-float on the NUL-padded fields: correctly rounded, as float()
    if good.all():  # the usual case: no row to drop, no copies
        timestamps = ts_bytes.view(f"S{width}").ravel().astype(np.float64)
        return ok, timestamps, can_id, (data_len // 2).astype(np.uint8), data, id_len == 8
    ok[rows[~good]] = False
    timestamps = ts_bytes[good].view(f"S{width}").ravel().astype(np.float64)
    return (
        ok,
        timestamps,
        can_id[good],
        (data_len[good] // 2).astype(np.uint8),
        data[good],
        id_len[good] == 8,
    )


def read_candump(path: Path, skip_bad_lines: bool = False) -> tuple[FrameArrays, LogReport]:
    """Read a candump -L text log (see the module doc for malformed lines)."""
    report = LogReport(str(path))
    padded = _read_padded(path)
    buf = padded[_PAD_FRONT:padded.size - _PAD_BACK]
    newlines = np.flatnonzero(buf == 10)
    unterminated = buf.size > 0 and (newlines.size == 0 or newlines[-1] != buf.size - 1)
    ends = newlines if not unterminated else np.append(newlines, buf.size)
    starts = np.concatenate(([0], newlines + 1))[: ends.size]
    # strip a trailing CR (CRLF files)
    if ends.size:
        cr = (ends > starts) & (buf[np.maximum(ends - 1, 0)] == 13)
        ends = ends - cr
    report.lines = int(ends.size)
    if logs_kernel.AVAILABLE:  # the same lines and values, one compiled pass
        ok, ts, ids, dlc, data, ext = logs_kernel.fast_lines(padded, _PAD_FRONT, starts, ends)
    else:
        ok, ts, ids, dlc, data, ext = _fast_lines(padded, starts, ends)
    remote = np.zeros(ts.size, bool)
    if unterminated and ok[-1]:
        report.warnings.append(
            f"{path}: line {ends.size}: last line has no newline (file cut short?), "
            "kept since it parses"
        )
    slow = np.flatnonzero(~ok & (ends > starts))
    if slow.size:
        extra: list[tuple[int, float, int, bytes, bool, bool, int]] = []
        last = ends.size - 1
        for line_index in slow.tolist():
            text = buf[starts[line_index] : ends[line_index]].tobytes().decode("ascii", "replace")
            if not text.strip():
                continue
            parsed = _parse_line(text)
            if parsed is ERROR_FRAME:
                report.error_frames += 1
                continue
            if parsed is None:
                if line_index == last and unterminated:
                    report.warnings.append(
                        f"{path}: line {line_index + 1}: last line cut short (no newline), ignored"
                    )
                    continue
                if not skip_bad_lines:
                    raise LogError(
                        f"{path}: line {line_index + 1}: not a candump -L frame line: "
                        f"{text.strip()[:60]!r} (expected '(TIME) CHANNEL ID#DATA')"
                    )
                report.bad_lines.append(line_index + 1)
                continue
            extra.append((line_index, *parsed))
        if report.bad_lines:
            report.warnings.append(
                f"{path}: skipped {len(report.bad_lines)} malformed line(s), "
                f"first at line {report.bad_lines[0]}"
            )
        if extra:
            fast_lines = np.flatnonzero(ok)
            order_key = np.concatenate((fast_lines, np.array([e[0] for e in extra])))
            order = np.argsort(order_key, kind="stable")
            ts = np.concatenate((ts, np.array([e[1] for e in extra], np.float64)))[order]
            ids = np.concatenate((ids, np.array([e[2] for e in extra], np.uint32)))[order]
            dlc = np.concatenate((dlc, np.array([e[6] for e in extra], np.uint8)))[order]
            extra_data = np.zeros((len(extra), 8), np.uint8)
            for i, e in enumerate(extra):
                extra_data[i, : len(e[3])] = np.frombuffer(e[3], np.uint8)
            data = np.concatenate((data, extra_data))[order]
            ext = np.concatenate((ext, np.array([e[4] for e in extra], bool)))[order]
            remote = np.concatenate((remote, np.array([e[5] for e in extra], bool)))[order]
    frames = FrameArrays(ts, ids, dlc, np.ascontiguousarray(data), ext, remote)
    return frames, report


# -- other formats through python-can --------------------------------------------
def read_with_python_can(path: Path) -> tuple[FrameArrays, LogReport]:
    """Any format :class:`can.LogReader` reads, by suffix, converted to arrays."""
    import can

    report = LogReport(str(path))
    ts: list[float] = []
    ids: list[int] = []
    dlcs: list[int] = []
    ext: list[bool] = []
    remote: list[bool] = []
    payload = bytearray()
    try:
        with can.LogReader(str(path)) as reader:
            for msg in reader:
                if msg.is_error_frame or msg.is_fd:
                    report.unknown_id_frames += 1
                    continue
                data = bytes(msg.data or b"")[:8]
                ts.append(float(msg.timestamp))
                ids.append(int(msg.arbitration_id))
                dlcs.append(len(data) if not msg.is_remote_frame else int(msg.dlc))
                ext.append(bool(msg.is_extended_id))
                remote.append(bool(msg.is_remote_frame))
                payload += data.ljust(8, b"\0")
    except ValueError as exc:  # unknown suffix or a parse error inside the reader
        raise LogError(f"{path}: cannot read as a bus log ({exc})") from None
    except Exception as exc:  # noqa: BLE001 - python-can readers raise many kinds
        raise LogError(f"{path}: cannot read as a bus log ({type(exc).__name__}: {exc})") from None
    n = len(ts)
    frames = FrameArrays(
        np.asarray(ts, np.float64),
        np.asarray(ids, np.uint32),
        np.asarray(dlcs, np.uint8),
        np.frombuffer(bytes(payload), np.uint8).reshape(n, 8).copy(),
        np.asarray(ext, bool),
        np.asarray(remote, bool),
    )
    report.lines = n
    return frames, report


def _read_padded(path: Path) -> np.ndarray:
    """The file's bytes in a zero-padded buffer for :func:`_fast_lines`, read in place
    (no copy of a large log)."""
    size = _file_size(path)
    out = np.zeros(_PAD_FRONT + size + _PAD_BACK, dtype=np.uint8)
    try:
        with path.open("rb") as handle:
            got = handle.readinto(out[_PAD_FRONT:_PAD_FRONT + size].data)
            grown = handle.read(1)
    except OSError as exc:
        raise LogError(f"{path}: cannot read ({exc.strerror})") from None
    if got != size or grown:  # the file changed while read: take it as it is now
        raw = _read_bytes(path)
        out = np.zeros(_PAD_FRONT + len(raw) + _PAD_BACK, dtype=np.uint8)
        out[_PAD_FRONT:_PAD_FRONT + len(raw)] = np.frombuffer(raw, dtype=np.uint8)
    return out


def _file_size(path: Path) -> int:
    try:
        if path.is_dir():
            raise LogError(f"{path}: is a folder, expected a bus log file")
        return path.stat().st_size
    except FileNotFoundError:
        raise LogError(f"{path}: no such file") from None
    except OSError as exc:
        raise LogError(f"{path}: cannot read ({exc.strerror})") from None


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise LogError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise LogError(f"{path}: is a folder, expected a bus log file") from None
    except OSError as exc:
        raise LogError(f"{path}: cannot read ({exc.strerror})") from None


def read_log(path: str | Path, skip_bad_lines: bool = False) -> tuple[FrameArrays, LogReport]:
    """Read a bus log by suffix (``.log``: candump -L; else python-can's readers).

    Raises :class:`LogError` for a missing, empty or unreadable file.
    """
    path = Path(path)
    if not path.exists():
        raise LogError(f"{path}: no such file")
    if path.is_dir():
        raise LogError(f"{path}: is a folder, expected a bus log file")
    if path.suffix.lower() in (".log", ".txt", ".candump", ""):
        frames, report = read_candump(path, skip_bad_lines)
    else:
        frames, report = read_with_python_can(path)
    if len(frames) == 0:
        raise LogError(f"{path}: no CAN frames in the log")
    return frames, report


def known_frames(frames: FrameArrays, codec: Codec, report: LogReport) -> FrameArrays:
    """Only frames whose standard ID is in the DBC; the rest counted in ``report``."""
    known_ids = np.array(sorted(codec.by_id), dtype=np.uint32)
    keep = np.isin(frames.arbitration_id, known_ids) & ~frames.is_extended & ~frames.is_remote
    report.unknown_id_frames += int(np.count_nonzero(~keep))
    return frames.take(keep) if not np.all(keep) else frames
