"""Rolling minimum / maximum over a sliding window: a monotonic queue.

A queue is two preallocated ring buffers of ``span + 1`` entries (sample
counters ``steps`` and ``values``) and two integers, its ``head`` and
``size``, kept at ``at`` and ``at + 1`` of a state vector; nothing is
allocated after start-up.  Each sample is pushed once and popped at most
once, so an update costs O(1) amortised.

For a minimum queue the values from front to back are strictly increasing:
a new sample removes every older sample that is not smaller (``>=``), so
among equal values the newest survives and the front's counter
(``steps[head]``, :func:`front_step`) is the *latest* position of the window
minimum.  The maximum queue is the mirror image.

The window of :func:`rolling_update` at counter ``now`` holds the samples
whose counter ``c`` has ``age = (now - c) & COUNTER_MASK <= span``, i.e.
``span + 1`` samples when one sample comes per step.
"""

from __future__ import annotations

from typing import Any

from cvtbase.jit import jit
from ecu.fixed import counter_age

#: offsets of a queue's two integers in its state vector, from ``at``
Q_HEAD = 0
Q_SIZE = 1


@jit
def rolling_clear(st: Any, at: int) -> None:
    """Forget all samples of the queue at ``st[at]`` (the buffers are kept)."""
    st[at + Q_HEAD] = 0
    st[at + Q_SIZE] = 0


@jit
def front_step(st: Any, at: int, steps: Any) -> int:
    """Counter of the sample holding the current extreme (queue not empty)."""
    return steps[st[at + Q_HEAD]]


@jit
def rolling_update(st: Any, at: int, steps: Any, values: Any, is_max: bool, now: int,
                   value: int, span: int) -> int:
    """Add ``value`` taken at counter ``now``; return the extreme of the last ``span`` steps.

    ``steps`` and ``values`` hold at least ``span + 1`` entries; the ring uses
    the first ``span + 1``.
    """
    cap = span + 1
    head = st[at + Q_HEAD]
    size = st[at + Q_SIZE]
    # drop samples that can never be the extreme again (from the back)
    if is_max:
        while size > 0 and values[(head + size - 1) % cap] <= value:
            size -= 1
    else:
        while size > 0 and values[(head + size - 1) % cap] >= value:
            size -= 1
    # drop samples that left the window (from the front)
    while size > 0 and counter_age(now, steps[head]) > span:
        head = (head + 1) % cap
        size -= 1
    if size == cap:  # cannot happen with one sample per step; keep the buffer sound
        head = (head + 1) % cap
        size -= 1
    tail = (head + size) % cap
    steps[tail] = now
    values[tail] = value
    st[at + Q_HEAD] = head
    st[at + Q_SIZE] = size + 1
    return values[head]
