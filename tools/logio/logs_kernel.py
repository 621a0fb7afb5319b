"""The common candump -L line shape parsed in compiled code (numba), one line at a time.

The same acceptance rules and results as the vectorised numpy path
(:func:`tools.logio.logs._fast_lines`): ``(TS) CHANNEL ID#DATA`` with an optional
`` R``/`` T``, exactly two or three spaces and one ``#`` in the line, the
timestamp 1..24 characters of digits with at most one dot and a digit first,
a 3- or 8-digit hex ID without candump's error flag, 0..8 data bytes in hex.
Lines it does not take go to :func:`tools.logio.logs._parse_line`, as from the
numpy path; ``tests/test_logs_kernel.py`` checks both paths give the same
arrays on generated and fuzzed logs.

Timestamps equal ``float(text)``: with up to 15 digits the field is an
integer ``N < 2^53`` over ``10^k`` (``k`` digits after the dot), both exact
doubles, and one IEEE division gives the correctly rounded value of the
decimal, which is what ``float()`` returns.  A longer field is left to the
per-line parser.  Without numba, :data:`AVAILABLE` is False and the numpy
path runs.
"""

from __future__ import annotations

import numpy as np

from cvtbase.jit import AVAILABLE as AVAILABLE  # numba is installed
from cvtbase.jit import jit as _jit

TS_MAX_CHARS = 24
CAN_EFF_MASK = 0x1FFFFFFF
#: 10^k for k = 0..22, each an exact double
POW10 = np.array([10.0 ** k for k in range(23)])
#: hex digit values, 255 for anything else
HEX = np.full(256, 255, dtype=np.uint8)
for _i, _c in enumerate(b"0123456789ABCDEF"):
    HEX[_c] = _i
for _i, _c in enumerate(b"abcdef"):
    HEX[_c] = 10 + _i




@_jit
def parse_lines(buf: np.ndarray, starts: np.ndarray, ends: np.ndarray, hexv: np.ndarray,
                pow10: np.ndarray, ok: np.ndarray, ts: np.ndarray, ids: np.ndarray,
                dlc: np.ndarray, data: np.ndarray, ext: np.ndarray, line_of: np.ndarray,
                ts_chars: np.ndarray) -> int:
    """Parse lines ``buf[starts[i]:ends[i]]``; ``ok[i]`` tells which were taken.

    The taken lines' fields go to rows ``0..n-1`` of the outputs, in line
    order; returns ``n``.
    """
    n = 0
    for i in range(starts.shape[0]):
        a = starts[i]
        b = ends[i]
        ok[i] = False
        if b - a < 4 or buf[a] != 40:  # "("
            continue
        # spaces and '#': exactly two or three spaces, one '#'
        s1 = -1
        s2 = -1
        s3 = -1
        n_sp = 0
        h = -1
        n_hash = 0
        for j in range(a, b):
            c = buf[j]
            if c == 32:
                n_sp += 1
                if n_sp == 1:
                    s1 = j
                elif n_sp == 2:
                    s2 = j
                elif n_sp == 3:
                    s3 = j
            elif c == 35:
                n_hash += 1
                h = j
        if (n_sp != 2 and n_sp != 3) or n_hash != 1:
            continue
        if buf[s1 - 1] != 41:  # ")"
            continue
        token_end = b
        if n_sp == 3:
            if b - s3 != 2:
                continue
            f = buf[s3 + 1] | 0x20
            if f != 114 and f != 116:  # r, t
                continue
            token_end = s3
        if not (s2 < h < token_end):
            continue
        id_len = h - s2 - 1
        data_len = token_end - h - 1
        ts_len = s1 - 1 - (a + 1)
        if (id_len != 3 and id_len != 8) or data_len < 0 or data_len > 16 or data_len % 2:
            continue
        if ts_len < 1 or ts_len > TS_MAX_CHARS:
            continue
        # timestamp: digits, at most one dot, a digit first, up to 15 digits
        if buf[a + 1] < 48 or buf[a + 1] > 57:
            continue
        value = np.int64(0)
        digits = 0
        dot_at = -1
        good = True
        for j in range(a + 1, s1 - 1):
            c = buf[j]
            if 48 <= c <= 57:
                value = value * 10 + (c - 48)
                digits += 1
            elif c == 46 and dot_at < 0:
                dot_at = j
            else:
                good = False
                break
        if not good:
            continue
        frac = 0 if dot_at < 0 else s1 - 2 - dot_at
        # ID
        can_id = np.int64(0)
        for j in range(s2 + 1, h):
            v = hexv[buf[j]]
            if v == 255:
                good = False
                break
            can_id = (can_id << 4) | v
        if not good or can_id > CAN_EFF_MASK:  # flags: an error frame, the line parser's
            continue
        # data
        for k in range(data_len // 2):
            hi = hexv[buf[h + 1 + 2 * k]]
            lo = hexv[buf[h + 2 + 2 * k]]
            if hi == 255 or lo == 255:
                good = False
                break
            data[n, k] = (hi << 4) | lo
        if not good:
            for k in range(8):
                data[n, k] = 0
            continue
        for k in range(data_len // 2, 8):
            data[n, k] = 0
        # over 15 digits: -1, converted afterwards from the text (fast_lines)
        ts[n] = value / pow10[frac] if digits <= 15 else -1.0
        line_of[n] = i
        ts_chars[n] = ts_len
        ids[n] = can_id
        dlc[n] = data_len // 2
        ext[n] = id_len == 8
        ok[i] = True
        n += 1
    return n


def fast_lines(padded: np.ndarray, pad_front: int, starts: np.ndarray,
               ends: np.ndarray) -> tuple[np.ndarray, ...]:
    """:func:`tools.logio.logs._fast_lines`'s results (ok mask and columns), compiled.

    ``padded``: the file's bytes after ``pad_front`` zero bytes, and at least
    :data:`TS_MAX_CHARS` zero bytes after them.  Timestamps of more than 15
    digits are converted as the numpy path converts them (numpy's
    string-to-float on the field, correctly rounded as ``float()``).
    """
    buf = padded[pad_front:]
    m = starts.size
    ok = np.zeros(m, dtype=np.bool_)
    ts = np.empty(m)
    ids = np.empty(m, dtype=np.uint32)
    dlc = np.empty(m, dtype=np.uint8)
    data = np.empty((m, 8), dtype=np.uint8)
    ext = np.empty(m, dtype=np.bool_)
    line_of = np.empty(m, dtype=np.int64)
    ts_chars = np.empty(m, dtype=np.int64)
    n = parse_lines(buf, starts.astype(np.int64), ends.astype(np.int64), HEX, POW10, ok, ts,
                    ids, dlc, data, ext, line_of, ts_chars)
    ts = ts[:n]
    long = np.flatnonzero(ts < 0.0)
    if long.size:
        lens = ts_chars[long]
        width = int(lens.max())
        fields = np.lib.stride_tricks.sliding_window_view(padded, width)[
            starts[line_of[long]] + pad_front + 1]
        fields = np.where(np.arange(width) < lens[:, None], fields, np.uint8(0))
        ts[long] = np.ascontiguousarray(fields).view(f"S{width}").ravel().astype(np.float64)
    return ok, ts, ids[:n], dlc[:n], data[:n], ext[:n]
