"""Fixed-point helpers of the TCU step: saturation, rounding division, tables.

Each helper stands for C on ``int32_t`` values and is compiled by
:func:`cvtbase.jit.jit` (plain Python without numba or with
``NUMBA_DISABLE_JIT=1``): integers only, no floor division of negative
numbers (C truncates, Python floors), explicit rounding, saturation wherever
a result could leave its range.  Rounding rule throughout: to nearest,
halves away from zero (``+2.5 -> 3``, ``-2.5 -> -3``), in C
``(|n| + d/2) / d`` with the sign put back.

Scaling of every quantity and the worst-case products: ``docs/FIXED_POINT.md``.
"""

from __future__ import annotations

from typing import Any

from cvtbase.jit import jit

INT32_MIN = -2147483648
INT32_MAX = 2147483647

#: Q16 one (probability 1.0, filter gain 1.0)
Q16_ONE = 65536
#: Q8 one (proportional gain 1.0)
Q8_ONE = 256
#: sample counters wrap modulo 2^30 (C: uint32 masked); ages are differences masked
COUNTER_MASK = (1 << 30) - 1


@jit
def sat(x: int, lo: int, hi: int) -> int:
    """``x`` limited to ``[lo, hi]`` (``lo <= hi``)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@jit
def div_round(num: int, den: int) -> int:
    """``num / den`` rounded to nearest, halves away from zero; ``den > 0``."""
    if num >= 0:
        return (num + (den >> 1)) // den
    return -((-num + (den >> 1)) // den)


@jit
def shift_round(num: int, bits: int) -> int:
    """``num / 2^bits`` rounded to nearest, halves away from zero; ``bits >= 1``."""
    half = 1 << (bits - 1)
    if num >= 0:
        return (num + half) >> bits
    return -((-num + half) >> bits)


@jit
def counter_age(now: int, then: int) -> int:
    """Steps from ``then`` to ``now`` on counters wrapping at :data:`COUNTER_MASK`."""
    return (now - then) & COUNTER_MASK


@jit
def table_segment(x: int, xs: Any) -> int:
    """Index ``i`` of the segment ``xs[i] <= x < xs[i+1]``, clamped to ``0 .. len - 2``.

    ``xs`` strictly increasing integer breakpoints, at least two; binary
    search (``bisect_right(xs, x) - 1``).
    """
    lo = 0
    hi = len(xs)
    while lo < hi:
        mid = (lo + hi) // 2
        if x < xs[mid]:
            hi = mid
        else:
            lo = mid + 1
    return sat(lo - 1, 0, len(xs) - 2)


@jit
def table_interp_scaled(x: int, xs: Any, ys: Any, i: int, bits: int) -> int:
    """``ys`` over ``xs`` at ``x`` in segment ``i``, in units of ``2^-bits`` of ``ys``.

    End values outside the table (no extrapolation); the fraction rounded by
    :func:`div_round`, so the rounding costs ``2^-bits`` of a unit where the
    value is divided later.  Intermediates at most ``|dy| * dx * 2^bits``.
    """
    x0 = xs[i]
    x1 = xs[i + 1]
    if x <= x0:
        return ys[i] << bits
    if x >= x1:
        return ys[i + 1] << bits
    y0 = ys[i]
    return (y0 << bits) + div_round(((ys[i + 1] - y0) << bits) * (x - x0), x1 - x0)


def table_lookup(x: int, xs: Any, ys: Any) -> int:
    """``ys`` interpolated over integer breakpoints ``xs`` at ``x`` (a whole unit)."""
    return int(table_interp_scaled(x, xs, ys, table_segment(x, xs), 0))
