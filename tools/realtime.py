"""Real time: a non-drifting rate timer and the loop that runs a node on a bus.

:class:`Ratekeeper` schedules on absolute deadlines ``start + k * period``
(never ``now + period``, so errors do not accumulate).  After each cycle's
work, if the clock is already past the next deadline the cycle *overran*;
if it is past one or more whole further deadlines those cycles are skipped
and counted as *deadline misses* (the schedule stays on the same grid).
The clock and sleep are injected, so the same code is tested in simulated
time.
"""

from __future__ import annotations

import time
from collections.abc import Callable


class Ratekeeper:
    def __init__(
        self,
        period_s: float,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        start_s: float | None = None,
    ) -> None:
        if period_s <= 0:
            raise ValueError("period must be positive")
        self.period_s = period_s
        self.clock = clock
        self.sleep = sleep
        self.start_s = clock() if start_s is None else start_s
        self.cycle = 0
        self.overruns = 0
        self.deadline_misses = 0
        self.max_lateness_s = 0.0

    @property
    def deadline_s(self) -> float:
        """The start time of the current cycle on the grid."""
        return self.start_s + self.cycle * self.period_s

    def wait(self) -> float:
        """End the current cycle; sleep until the next deadline and return it."""
        self.cycle += 1
        next_deadline = self.deadline_s
        now = self.clock()
        if now > next_deadline:
            self.overruns += 1
            late_cycles = int((now - next_deadline) // self.period_s)
            if late_cycles:
                self.deadline_misses += late_cycles
                self.cycle += late_cycles
                next_deadline = self.deadline_s
            self.max_lateness_s = max(self.max_lateness_s, now - next_deadline)
        remaining = next_deadline - now
        if remaining > 0:
            self.sleep(remaining)
        return next_deadline
