"""signals.csv's number formatting, written once, compiled (numba) or run as plain Python.

:func:`format_rows` writes rows of float64 values as CSV lines (``,`` between
cells, ``\\r\\n`` after each row) into a byte buffer, each cell as Python's
``format`` writes it: ``{:.6g}`` (:data:`GENERAL`) or ``{:.Nf}`` (``N`` >= 0
decimals), ``nan``, ``inf``, ``-inf`` and ``-0`` included.

Python rounds the exact binary value of a double correctly.  Here the value is
scaled by an exact power of ten (``10^k``, ``k <= 22``, is an exact double),
which costs at most one rounding (relative error ``2^-53``); the scaled value's
fraction then decides the last digit unless it lies within :data:`TIE_MARGIN`
of one half, where that rounding could have moved it across.  Such a cell
(and one outside the powers of ten kept exact, or too large for an exact
integer) is not guessed: :func:`format_rows` stops before its row and returns
that row, for the caller to write with ``str.format`` and go on after it
(:func:`tools.metrics.summary.write_signals_csv`).  The bytes are therefore
always Python's; a test compares them over every magnitude and the ties.
"""

from __future__ import annotations

import math

import numpy as np

from cvtbase.jit import jit

#: a column's kind: ``{:.6g}``; a kind >= 0 is ``{:.Nf}`` with that many decimals
GENERAL = -1
#: significant digits of ``{:.6g}``
G_DIGITS = 6
#: a scaled value's fraction this close to one half: left to Python (see the module doc)
TIE_MARGIN = 1e-6
#: 10^k for k = 0..22, each an exact double
POW10 = np.array([10.0 ** k for k in range(23)])
#: the largest scaled value taken as an exact integer (2^53)
MAX_EXACT = 9007199254740992.0
#: the most bytes one cell takes here (``-d.ddddde-308``, or 22 digits and decimals)
CELL_BYTES = 48


@jit
def _put_int(value: int, width: int, out: np.ndarray, pos: int) -> int:
    """``value`` (>= 0) in decimal, zero-padded to ``width`` digits (0: no padding)."""
    n = 1
    v = value
    while v >= 10:
        v //= 10
        n += 1
    if width > n:
        n = width
    for i in range(n - 1, -1, -1):
        out[pos + i] = 48 + value % 10
        value //= 10
    return pos + n


@jit
def _special(x: float, out: np.ndarray, pos: int) -> int:
    """``nan``, ``inf``, ``-inf``; -1 for a finite ``x``."""
    if x != x:
        out[pos] = 110
        out[pos + 1] = 97
        out[pos + 2] = 110
        return pos + 3
    if x == math.inf or x == -math.inf:
        if x < 0.0:
            out[pos] = 45
            pos += 1
        out[pos] = 105
        out[pos + 1] = 110
        out[pos + 2] = 102
        return pos + 3
    return -1


@jit
def _rounded(scaled: float) -> int:
    """``scaled`` (>= 0) rounded to an integer; -1 where the rounding is not certain."""
    if scaled >= MAX_EXACT:
        return -1
    whole = math.floor(scaled)
    frac = scaled - whole
    if abs(frac - 0.5) < TIE_MARGIN:
        return -1
    return int(whole) + (1 if frac > 0.5 else 0)


@jit
def put_fixed(x: float, decimals: int, out: np.ndarray, pos: int) -> int:
    """``{:.Nf}`` of ``x`` at ``out[pos:]``; the end, or -1 (left to Python)."""
    end = _special(x, out, pos)
    if end >= 0:
        return end
    if decimals > 22:
        return -1
    negative = x < 0.0 or (x == 0.0 and math.copysign(1.0, x) < 0.0)
    n = _rounded(abs(x) * POW10[decimals])
    if n < 0:
        return -1
    if negative:
        out[pos] = 45
        pos += 1
    scale = 1
    for _ in range(decimals):
        scale *= 10
    pos = _put_int(n // scale, 0, out, pos)
    if decimals > 0:
        out[pos] = 46
        pos = _put_int(n % scale, decimals, out, pos + 1)
    return pos


@jit
def put_general(x: float, out: np.ndarray, pos: int) -> int:
    """``{:.6g}`` of ``x`` at ``out[pos:]``; the end, or -1 (left to Python)."""
    end = _special(x, out, pos)
    if end >= 0:
        return end
    if x == 0.0:
        if math.copysign(1.0, x) < 0.0:
            out[pos] = 45
            pos += 1
        out[pos] = 48
        return pos + 1
    a = abs(x)
    e = int(math.floor(math.log10(a)))
    digits = -1
    for _ in range(3):  # log10 may be one off near a power of ten
        k = G_DIGITS - 1 - e
        if k > 22 or k < -22:
            return -1
        scaled = a * POW10[k] if k >= 0 else a / POW10[-k]
        digits = _rounded(scaled)
        if digits < 0:
            return -1
        if digits >= 1000000:
            if scaled >= 999999.5 + TIE_MARGIN and scaled < 1000000.0:
                digits = 100000  # rounds up to the next power of ten
                e += 1
                break
            e += 1
            digits = -1
            continue
        if digits < 100000:
            e -= 1
            digits = -1
            continue
        break
    if digits < 0:
        return -1
    if x < 0.0:
        out[pos] = 45
        pos += 1
    # the six digits, then the trailing zeros dropped (Python's %g)
    significant = G_DIGITS
    while significant > 1 and digits % 10 == 0:
        digits //= 10
        significant -= 1
    if -4 <= e < G_DIGITS:
        if e >= 0:
            if significant <= e + 1:  # an integer: the digits, then zeros to e + 1
                pos = _put_int(digits, 0, out, pos)
                for _ in range(e + 1 - significant):
                    out[pos] = 48
                    pos += 1
                return pos
            scale = 1
            for _ in range(significant - e - 1):
                scale *= 10
            pos = _put_int(digits // scale, 0, out, pos)
            out[pos] = 46
            return _put_int(digits % scale, significant - e - 1, out, pos + 1)
        out[pos] = 48
        out[pos + 1] = 46
        pos += 2
        for _ in range(-e - 1):
            out[pos] = 48
            pos += 1
        return _put_int(digits, significant, out, pos)
    scale = 1
    for _ in range(significant - 1):
        scale *= 10
    pos = _put_int(digits // scale, 0, out, pos)
    if significant > 1:
        out[pos] = 46
        pos = _put_int(digits % scale, significant - 1, out, pos + 1)
    out[pos] = 101
    out[pos + 1] = 45 if e < 0 else 43
    return _put_int(abs(e), 2, out, pos + 2)


@jit
def format_rows(values: np.ndarray, kinds: np.ndarray, start: int, out: np.ndarray
                ) -> tuple[int, int]:
    """Rows ``start ..`` of ``values`` (rows x columns, float64) as CSV lines into
    ``out``, column ``j`` as ``kinds[j]`` (:data:`GENERAL` or decimals); returns
    (bytes written, the row it stopped before): all rows, or the first row with a
    cell left to Python, or the row that would not fit into ``out``."""
    rows, cols = values.shape
    pos = 0
    row_bytes = cols * CELL_BYTES + 2
    for i in range(start, rows):
        if pos + row_bytes > out.size:
            return pos, i
        p = pos
        for j in range(cols):
            if j:
                out[p] = 44
                p += 1
            kind = kinds[j]
            if kind == GENERAL:
                p = put_general(values[i, j], out, p)
            else:
                p = put_fixed(values[i, j], kind, out, p)
            if p < 0:
                return pos, i
        out[p] = 13
        out[p + 1] = 10
        pos = p + 2
    return pos, rows
