"""Fixed-point helpers for the TCU step: saturation, rounding division, tables.

Everything here works on Python ints that stand for C ``int32_t`` values.
The helpers are written so that a C port is line-for-line: no floor
division of negative numbers (C truncates, Python floors), rounding is
explicit, and every result is saturated where it could leave its range.

Rounding rule used throughout: :func:`div_round` rounds to the nearest
integer, halves away from zero (``+2.5 -> 3``, ``-2.5 -> -3``), the same in C
as ``(|n| + d/2) / d`` with the sign put back.

Scaling of every internal quantity of :mod:`ecu.core` (also in
``docs/FIXED_POINT.md``):

=============================  ==========================  =================
quantity                       unit of one LSB             range
=============================  ==========================  =================
pedal_raw, brake_raw           0.1 %                       0 .. 1000
vehicle_speed_raw              0.01 km/h                   0 .. 25000
engine_speed_raw               1 rpm                       0 .. 10000
output_speed_raw               0.25 rpm                    0 .. 40000
*_ratio_raw, ratio_command     0.001 (CVT ratio)           0 .. 5000
*_engine_speed_rpm             1 rpm                       0 .. 8000
probability_q16                2^-16 (65536 = 1.0)         0 .. 65536
probability_alpha_q16          2^-16 per 10 ms step        1 .. 6554
target_probability_raw         0.001                       0 .. 1000
ratio_kp_q8                    2^-8 (256 = gain 1.0)       0 .. 4096
ratio_ki_q16_per_step          2^-16 per 10 ms step        0 .. 6554
integral_q16                   2^-16 ratio LSB             +-(5000 << 16)
p_term_raw, i_term_raw         0.001 (ratio)               +-5000
step / sample counters         10 ms                       0 .. 2^30 - 1
timers (hold, dwell, valid)    10 ms, saturating           0 .. limit
=============================  ==========================  =================

Largest products (all below 2^31 - 1 = 2147483647):

* probability filter: ``65536 * 6554 = 4.3e8``
* blend: ``65536 * 8000 = 5.2e8``
* PI integral: ``6554 * 5000 = 3.3e7`` added to ``|integral_q16| <= 3.3e8``
* P term: ``4096 * 5000 = 2.0e7``
* target ratio: ``8000 * 4000 = 3.2e7``
* table interpolation: ``8000 * 1000 = 8.0e6``

``tests/test_tcu_int32.py`` runs the step on int32-checked integers and fails
if any intermediate leaves the int32 range.
"""

from __future__ import annotations

from bisect import bisect_right

INT16_MIN = -32768
INT16_MAX = 32767
INT32_MIN = -2147483648
INT32_MAX = 2147483647

#: Q16 one (probability 1.0, filter gain 1.0)
Q16_ONE = 65536
#: Q8 one (proportional gain 1.0)
Q8_ONE = 256
#: sample counters wrap modulo 2^30 (C: uint32 masked); ages are differences masked
COUNTER_MASK = (1 << 30) - 1


def sat(x: int, lo: int, hi: int) -> int:
    """``x`` limited to ``[lo, hi]`` (``lo <= hi``)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


def sat_int16(x: int) -> int:
    """``x`` limited to the int16 range."""
    return sat(x, INT16_MIN, INT16_MAX)


def sat_int32(x: int) -> int:
    """``x`` limited to the int32 range."""
    return sat(x, INT32_MIN, INT32_MAX)


def div_round(num: int, den: int) -> int:
    """``num / den`` rounded to nearest, halves away from zero; ``den > 0``.

    The same result as C ``(abs(num) + den / 2) / den`` with the sign of
    ``num`` (no floor division of negative numbers).
    """
    if num >= 0:
        return (num + (den >> 1)) // den
    return -((-num + (den >> 1)) // den)


def shift_round(num: int, bits: int) -> int:
    """``num / 2^bits`` rounded to nearest, halves away from zero."""
    half = 1 << (bits - 1)
    if num >= 0:
        return (num + half) >> bits
    return -((-num + half) >> bits)


def rate_limit(new: int, last: int, max_step: int) -> int:
    """``new`` moved at most ``max_step`` away from ``last``."""
    return sat(new, last - max_step, last + max_step)


def counter_age(now: int, then: int) -> int:
    """Steps from ``then`` to ``now`` on counters wrapping at :data:`COUNTER_MASK`."""
    return (now - then) & COUNTER_MASK


def table_segment(x: int, xs: tuple[int, ...]) -> int:
    """Index ``i`` of the segment ``xs[i] <= x < xs[i+1]`` (clamped to the ends).

    ``xs`` strictly increasing, at least two points.  Binary search (C:
    the usual ``lo/hi`` loop); returns ``0 .. len(xs) - 2``.
    """
    i = bisect_right(xs, x) - 1
    last = len(xs) - 2
    if i < 0:
        return 0
    if i > last:
        return last
    return i


def table_interp(x: int, xs: tuple[int, ...], ys: tuple[int, ...], i: int) -> int:
    """Linear interpolation of ``ys`` over ``xs`` at ``x`` in segment ``i``.

    ``x`` outside the table gives the end value (no extrapolation).  The
    fraction is rounded by :func:`div_round`; intermediates are at most
    ``|dy| * dx``.
    """
    x0 = xs[i]
    x1 = xs[i + 1]
    if x <= x0:
        return ys[i]
    if x >= x1:
        return ys[i + 1]
    y0 = ys[i]
    return y0 + div_round((ys[i + 1] - y0) * (x - x0), x1 - x0)


def table_interp_scaled(x: int, xs: tuple[int, ...], ys: tuple[int, ...], i: int,
                        bits: int) -> int:
    """Like :func:`table_interp`, the result in units of ``2^-bits`` of ``ys``' unit.

    For a value that is divided later: the interpolation's rounding then costs
    ``2^-bits`` of a unit instead of half a unit.  Intermediates are at most
    ``|dy| * dx * 2^bits``.
    """
    x0 = xs[i]
    x1 = xs[i + 1]
    if x <= x0:
        return ys[i] << bits
    if x >= x1:
        return ys[i + 1] << bits
    y0 = ys[i]
    return (y0 << bits) + div_round(((ys[i + 1] - y0) << bits) * (x - x0), x1 - x0)


def table_lookup(x: int, xs: tuple[int, ...], ys: tuple[int, ...]) -> int:
    """``ys`` interpolated over integer breakpoints ``xs`` at ``x``."""
    return table_interp(x, xs, ys, table_segment(x, xs))
