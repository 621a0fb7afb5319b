"""How the nodes build the frames they send: ``make(timestamp, arbitration_id,
is_extended_id, data)``, four arguments by position (a third cheaper to call than
``can.Message``'s keywords: docs/BENCHMARKS.md).

:func:`message` makes a ``can.Message`` (the real-time nodes'); the SIL gives its
nodes its own frame classes, whose constructors take the same four
(:class:`tools.sim.sil.SilFrame`, :class:`tools.sim.sil.LaneFrame`).
"""

from __future__ import annotations

from collections.abc import Callable

import can

#: ``make(timestamp, arbitration_id, is_extended_id, data)``
FrameMaker = Callable[[float, int, bool, "bytes | bytearray"], can.Message]


def message(timestamp: float, arbitration_id: int, is_extended_id: bool,
            data: bytes | bytearray) -> can.Message:
    """A ``can.Message`` data frame (the default :data:`FrameMaker`)."""
    return can.Message(timestamp=timestamp, arbitration_id=arbitration_id,
                       is_extended_id=is_extended_id, data=data)
