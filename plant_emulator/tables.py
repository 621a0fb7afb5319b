"""Table helpers: piecewise-linear tables resampled once onto uniform grids.

Inside the plant's ``step`` a lookup is ``x * inv_step`` -> index -> one
multiply-add, with no search and no allocation.  Resampling a piecewise-linear
table onto a grid that contains its knots is exact.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence


def interp(x: float, xs: Sequence[float], ys: Sequence[float]) -> float:
    """Linear interpolation in ``(xs, ys)``, held constant outside."""
    if x <= xs[0]:
        return float(ys[0])
    if x >= xs[-1]:
        return float(ys[-1])
    i = bisect_right(xs, x) - 1
    f = (x - xs[i]) / (xs[i + 1] - xs[i])
    return float(ys[i] + f * (ys[i + 1] - ys[i]))


class UniformTable:
    """``ys`` sampled at ``x0 + k * step`` (k = 0..n-1), linear in between, clamped.

    ``values`` and ``slopes`` (per grid cell) are plain lists so a hot loop
    can inline the lookup::

        x = (q - t.x0) * t.inv_step; i = int(x)  # then clamp i to 0..t.last
        y = t.values[i] + (x - i) * t.slopes[i]
    """

    def __init__(self, x0: float, step: float, n: int, fn_or_xs: object, ys: Sequence[float] | None = None) -> None:
        self.x0 = float(x0)
        self.step = float(step)
        self.inv_step = 1.0 / self.step
        grid = [self.x0 + k * self.step for k in range(n)]
        if ys is None:
            fn = fn_or_xs
            assert callable(fn)
            vals = [float(fn(x)) for x in grid]
        else:
            xs = fn_or_xs
            assert isinstance(xs, Sequence)
            vals = [interp(x, xs, ys) for x in grid]
        self.values = vals
        self.slopes = [vals[k + 1] - vals[k] for k in range(n - 1)] + [0.0]
        self.last = n - 1

    def __call__(self, q: float) -> float:
        x = (q - self.x0) * self.inv_step
        if x <= 0.0:
            return self.values[0]
        i = int(x)
        if i >= self.last:
            return self.values[self.last]
        return self.values[i] + (x - i) * self.slopes[i]
