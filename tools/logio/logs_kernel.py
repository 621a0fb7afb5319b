"""The candump -L line parser, written once, compiled (numba) or run as plain Python.

A line (``buf[a:b]``, newline and a trailing CR already cut off) is, after
leading and trailing white space, ``(TS)``, white space, a channel (no white
space), white space, the frame ``ID#DATA``, and optionally white space and a
one-character direction ``R``/``T`` (either case):

* ``TS``: digits, optionally a dot and more digits (``7.`` too);
* ``ID``: 1..8 hex digits, extended when more than 3; above 29 bits it
  carries candump's flags: an error frame (:data:`ERROR_FRAME`), whatever
  the data's length;
* ``DATA``: 0..8 bytes in hex, or ``R`` / ``r`` with an optional decimal
  DLC up to 8 (a remote frame); CAN FD (``##`` and a flags digit) and
  anything else is malformed.

White space is what Python's ``str.isspace`` takes among ASCII (tab, LF,
VT, FF, CR, 0x1C..0x1F, space).  Timestamps of up to 15 digits are an integer
``N < 2^53`` over ``10^k``, both exact doubles, so one IEEE division gives
the correctly rounded value, which is what ``float()`` returns; a longer
field is marked :data:`LONG_TS` for the caller to convert with ``float()``
(:func:`tools.logio.logs.read_candump`).
"""

from __future__ import annotations

import numpy as np

from cvtbase.jit import AVAILABLE as AVAILABLE  # numba is installed
from cvtbase.jit import jit

#: per-line results of :func:`parse_lines`
FRAME, BLANK, ERROR_FRAME, MALFORMED, LONG_TS = range(5)
CAN_EFF_MASK = 0x1FFFFFFF
#: 10^k for k = 0..22, each an exact double
POW10 = np.array([10.0 ** k for k in range(23)])
#: per byte: hex digit value, 255 for anything else
HEX = np.full(256, 255, dtype=np.uint8)
for _i, _c in enumerate(b"0123456789ABCDEF"):
    HEX[_c] = _i
for _i, _c in enumerate(b"abcdef"):
    HEX[_c] = 10 + _i


@jit
def is_space(c: int) -> bool:
    """ASCII white space as ``str.isspace``: tab, LF, VT, FF, CR, 0x1C..0x1F, space."""
    return c <= 32 and (c == 32 or 9 <= c <= 13 or c >= 28)


@jit
def parse_lines(buf: np.ndarray, starts: np.ndarray, ends: np.ndarray, hexv: np.ndarray,
                pow10: np.ndarray, status: np.ndarray, line_of: np.ndarray, ts: np.ndarray,
                ids: np.ndarray, dlc: np.ndarray, data: np.ndarray, ext: np.ndarray,
                remote: np.ndarray, ts_field: np.ndarray) -> int:
    """The line parser: every line ``buf[starts[i]:ends[i]]`` (see the module doc).

    ``status[i]`` per line: :data:`FRAME`, :data:`LONG_TS` (a frame whose
    timestamp ``buf[ts_field[r, 0]:ts_field[r, 1]]`` is left to the caller),
    :data:`BLANK`, :data:`ERROR_FRAME` or :data:`MALFORMED`; the frames in rows
    ``r = 0..n-1`` of the outputs in line order (``line_of[r]``); returns ``n``.
    One function, the loop and the line together: a call per line, with its
    arrays, would cost as much as the parsing.
    """
    n = 0
    for i in range(starts.shape[0]):
        a = starts[i]
        b = ends[i]
        status[i] = MALFORMED
        while a < b and is_space(buf[a]):
            a += 1
        while b > a and is_space(buf[b - 1]):
            b -= 1
        if a == b:
            status[i] = BLANK
            continue
        # "(TS)" and white space
        if buf[a] != 40:  # "("
            continue
        j = a + 1
        value = np.int64(0)
        digits = 0
        frac = 0
        while j < b and 48 <= buf[j] <= 57:
            if digits < 18:
                value = value * 10 + (buf[j] - 48)
            digits += 1
            j += 1
        if digits == 0:
            continue
        if j < b and buf[j] == 46:  # "."
            j += 1
            while j < b and 48 <= buf[j] <= 57:
                if digits < 18:
                    value = value * 10 + (buf[j] - 48)
                digits += 1
                frac += 1
                j += 1
        ts_end = j
        if j >= b or buf[j] != 41:  # ")"
            continue
        j += 1
        if j >= b or not is_space(buf[j]):
            continue
        # the channel: anything but white space, then white space
        while j < b and is_space(buf[j]):
            j += 1
        while j < b and not is_space(buf[j]):
            j += 1
        if j >= b:
            continue
        while j < b and is_space(buf[j]):
            j += 1
        # the frame token, then an optional direction
        t = j
        while j < b and not is_space(buf[j]):
            j += 1
        token_end = j
        if j < b:
            while j < b and is_space(buf[j]):
                j += 1
            f = buf[j] | 0x20
            if b - j != 1 or (f != 114 and f != 116):  # r, t
                continue
        # ID
        can_id = np.int64(0)
        k = t
        while k < token_end and hexv[buf[k]] < 16:
            if k - t < 8:
                can_id = (can_id << 4) | hexv[buf[k]]
            k += 1
        id_len = k - t
        if id_len < 1 or id_len > 8 or k >= token_end or buf[k] != 35:  # "#"
            continue
        k += 1
        # the data's syntax first: an error frame is one whatever the lengths
        fd = False
        if k < token_end and buf[k] == 35:  # "##" and a flags digit: CAN FD
            if k + 1 >= token_end or hexv[buf[k + 1]] > 15:
                continue
            fd = True
            k += 2
        is_remote = k < token_end and (buf[k] | 0x20) == 114  # R, r: remote, optional DLC
        length = 0
        if is_remote:
            k += 1
            while k < token_end and 48 <= buf[k] <= 57:
                length = min(length * 10 + (buf[k] - 48), 9)
                k += 1
            if k != token_end:
                continue
        else:
            if (token_end - k) % 2:
                continue
            length = (token_end - k) // 2
            bad = False
            for q in range(length):
                hi = hexv[buf[k + 2 * q]]
                lo = hexv[buf[k + 2 * q + 1]]
                if hi > 15 or lo > 15:
                    bad = True
                    break
                if q < 8:
                    data[n, q] = (hi << 4) | lo
            if bad:
                continue
        if can_id > CAN_EFF_MASK:
            status[i] = ERROR_FRAME
            continue
        if fd or length > 8:
            continue
        for q in range(0 if is_remote else length, 8):
            data[n, q] = 0
        ids[n] = can_id
        dlc[n] = length
        ext[n] = id_len > 3
        remote[n] = is_remote
        if digits > 15:
            ts_field[n, 0] = a + 1
            ts_field[n, 1] = ts_end
            status[i] = LONG_TS
        else:
            ts[n] = value / pow10[frac]
            status[i] = FRAME
        line_of[n] = i
        n += 1
    return n


def read_lines(buf: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, ...]:
    """:func:`parse_lines` with its output arrays: ``status`` per line, then per frame
    ``line_of``, ``ts``, ``ids``, ``dlc``, ``data``, ``ext``, ``remote``, ``ts_field``."""
    m = starts.size
    status = np.empty(m, dtype=np.int8)
    line_of = np.empty(m, dtype=np.int64)
    ts = np.empty(m)
    ids = np.empty(m, dtype=np.uint32)
    dlc = np.empty(m, dtype=np.uint8)
    data = np.empty((m, 8), dtype=np.uint8)
    ext = np.empty(m, dtype=np.bool_)
    remote = np.empty(m, dtype=np.bool_)
    ts_field = np.zeros((m, 2), dtype=np.int64)
    n = parse_lines(buf, starts.astype(np.int64), ends.astype(np.int64), HEX, POW10, status,
                    line_of, ts, ids, dlc, data, ext, remote, ts_field)
    return (status, line_of[:n], ts[:n], ids[:n], dlc[:n], data[:n], ext[:n], remote[:n],
            ts_field[:n])
