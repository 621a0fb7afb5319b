"""Rolling minimum / maximum over a sliding window: a monotonic queue.

The queue lives in two preallocated ring buffers (sample counters and
values); nothing is allocated after construction.  Each sample is pushed
once and popped at most once, so an update costs O(1) amortised.

For a minimum queue the values from front to back are strictly increasing:
a new sample removes every older sample that is not smaller (``>=``), so
among equal values the newest survives and :attr:`front_step` is the *latest*
position of the window minimum.  The maximum queue is the mirror image.
"""

from __future__ import annotations

from ecu.fixed import COUNTER_MASK


class RollingExtreme:
    """Minimum (``is_max=False``) or maximum of the samples of the last ``span`` steps.

    The window of :meth:`update` at counter ``now`` holds the samples whose
    counter ``c`` has ``age = (now - c) & COUNTER_MASK <= span``, i.e.
    ``span + 1`` samples when one sample comes per step.
    """

    __slots__ = ("is_max", "capacity", "steps", "values", "head", "size")

    def __init__(self, span: int, is_max: bool) -> None:
        self.is_max = is_max
        self.capacity = span + 1
        self.steps = [0] * self.capacity
        self.values = [0] * self.capacity
        self.head = 0
        self.size = 0

    def clear(self) -> None:
        """Forget all samples (the buffers are kept)."""
        self.head = 0
        self.size = 0

    @property
    def front_step(self) -> int:
        """Counter of the sample holding the current extreme (queue not empty)."""
        return self.steps[self.head]

    def update(self, now: int, value: int, span: int) -> int:
        """Add the sample ``value`` taken at counter ``now``; return the window extreme.

        ``span`` must not exceed the span the queue was built for.
        """
        cap = self.capacity
        steps = self.steps
        values = self.values
        head = self.head
        size = self.size
        # drop samples that can never be the extreme again (from the back)
        if self.is_max:
            while size and values[(head + size - 1) % cap] <= value:
                size -= 1
        else:
            while size and values[(head + size - 1) % cap] >= value:
                size -= 1
        # drop samples that left the window (from the front)
        while size and ((now - steps[head]) & COUNTER_MASK) > span:
            head = (head + 1) % cap
            size -= 1
        if size == cap:  # cannot happen with one sample per step; keep the buffer sound
            head = (head + 1) % cap
            size -= 1
        tail = (head + size) % cap
        steps[tail] = now
        values[tail] = value
        self.head = head
        self.size = size + 1
        return values[head]
