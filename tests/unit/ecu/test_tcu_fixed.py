"""Fixed-point helpers: rounding, tables and the rolling extreme queues."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ecu.fixed import div_round, shift_round, table_lookup
from ecu.rolling import front_step, rolling_update


class RollingExtreme:
    """One queue of :mod:`ecu.rolling` with its own buffers, for the test."""

    def __init__(self, span: int, is_max: bool) -> None:
        self.is_max = is_max
        self.st = np.zeros(2, dtype=np.int64)
        self.steps = np.zeros(span + 1, dtype=np.int64)
        self.values = np.zeros(span + 1, dtype=np.int64)

    def update(self, now: int, value: int, span: int) -> int:
        return int(rolling_update(self.st, 0, self.steps, self.values, self.is_max, now, value,
                                  span))

    @property
    def front_step(self) -> int:
        return int(front_step(self.st, 0, self.steps))


def test_div_round_rounds_halves_away_from_zero() -> None:
    assert [div_round(n, 2) for n in (5, 3, -3, -5, 4)] == [3, 2, -2, -3, 2]
    assert [shift_round(n, 1) for n in (5, -5, 4)] == [3, -3, 2]


def test_table_lookup_interpolates_and_holds_the_ends() -> None:
    xs, ys = (0, 50, 100), (700, 1000, 1000)
    assert table_lookup(-5, xs, ys) == 700
    assert table_lookup(25, xs, ys) == 850
    assert table_lookup(1, xs, ys) == 706
    assert table_lookup(150, xs, ys) == 1000


@settings(deadline=None)  # the first call compiles (or loads) the queue
@given(st.lists(st.integers(0, 1000), min_size=1, max_size=400), st.integers(0, 40))
def test_rolling_extremes_equal_brute_force(values: list[int], span: int) -> None:
    low, high = RollingExtreme(span, False), RollingExtreme(span, True)
    for now, value in enumerate(values):
        window = values[max(0, now - span): now + 1]
        assert low.update(now, value, span) == min(window)
        assert high.update(now, value, span) == max(window)
        latest_min = max(i for i in range(max(0, now - span), now + 1) if values[i] == min(window))
        assert low.front_step == latest_min
