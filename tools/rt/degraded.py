"""What a real-time TCU saw each time it went from RUN to DEGRADED (``cvtbench ecu
--stats-json``'s ``degraded_onsets``).

A TCU goes DEGRADED when its receive checks have accepted no frame of its
required inputs for 45 ms (or of one of them for 100 ms).  Seen from the bus
(a recording) the cause is a silence of the plant; but the TCU may also have
rejected the frames it got (counted, by reason) or read them late (its process
stalled while they waited in the socket).  A recording cannot show those; this
log keeps, for each onset (at most :data:`MAX_ONSETS`):

* ``causes``: what the step saw: ``inputs`` (the receive checks' inputs not
  valid), ``implausible:<check>`` (a plausibility check failing, docs/FAULTS.md),
  ``id_conflict`` (a stranger on the bus);
* ``wall_s``: the wall clock (``time.time()``, the clock SocketCAN stamps frames
  with), ``tick_s``: the TCU's own time of the tick;
* ``rejected_before``: the frames its checks rejected in the
  :data:`WINDOW_TICKS` ticks before, and ``last_reject``: the last one's reason,
  message ID and age (ms);
* per required message: ``age_ms``, how long before the tick its checks last
  accepted a frame of it (the TCU's clock), and ``read_lag_ms``, how long
  after its bus timestamp the TCU read the last frame of it (wall clock);
* ``tick_late_ms``: how far behind its 10 ms schedule the TCU ran the tick.

It runs in the runner (which owns the clock), not in the TCU node: the node
reads no clock.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from typing import Any

from ecu.core import DEGRADED, PLAUSIBILITY_NAMES, RUN
from ecu.layout import IN, OUT
from ecu.node import REQUIRED

#: onsets kept (a run that keeps degrading says so by its first ones)
MAX_ONSETS = 50
#: the rejections counted over this many ticks before an onset (0.5 s)
WINDOW_TICKS = 50


class DegradedOnsets:
    """Call :meth:`on_frame` with every frame the TCU reads and :meth:`after_tick`
    after each of its ticks; :attr:`onsets` holds the records (module doc)."""

    def __init__(self, node: Any, wall: Callable[[], float] = time.time) -> None:
        self.node = node
        self.wall = wall
        self.onsets: list[dict[str, Any]] = []
        #: onsets past MAX_ONSETS, not recorded
        self.more = 0
        self._state = -1
        self._rejected: deque[int] = deque(maxlen=WINDOW_TICKS)
        self._ids = {node.codec.message(name).frame_id: name for name in REQUIRED}
        self._lag_s: dict[int, float] = {}

    def on_frame(self, msg: Any) -> None:
        if msg.arbitration_id in self._ids and msg.timestamp:
            self._lag_s[msg.arbitration_id] = self.wall() - msg.timestamp

    def after_tick(self, now_s: float, late_s: float) -> None:
        """After the tick of (scheduled) time ``now_s``, run ``late_s`` after it."""
        node = self.node
        rejected = node.rx.counts.rejected
        state = int(node.core.out[OUT.tcu_state])
        if state == DEGRADED and self._state == RUN:
            if len(self.onsets) < MAX_ONSETS:
                self.onsets.append(self._record(now_s, late_s, rejected))
            else:
                self.more += 1
        self._state = state
        self._rejected.append(rejected)

    def _record(self, now_s: float, late_s: float, rejected: int) -> dict[str, Any]:
        node = self.node
        last = node.rx.last_reject
        messages = {}
        for frame_id, name in self._ids.items():
            slot = node.rx.slots[frame_id]
            age = now_s - slot.last_time_s
            lag = self._lag_s.get(frame_id)
            messages[name] = {
                "age_ms": round(age * 1000.0, 1) if age != float("inf") else None,
                "read_lag_ms": None if lag is None else round(lag * 1000.0, 1)}
        inputs = node.core.inp
        implausible = int(node.core.out[OUT.implausible])
        causes = ([] if inputs[IN.inputs_valid] else ["inputs"]) + \
            [f"implausible:{name}" for bit, name in enumerate(PLAUSIBILITY_NAMES)
             if implausible >> bit & 1] + (["id_conflict"] if inputs[IN.id_conflict] else [])
        return {
            "causes": causes,
            "wall_s": round(self.wall(), 6),
            "tick_s": round(now_s, 6),
            "tick_late_ms": round(max(0.0, late_s) * 1000.0, 1),
            "rejected_before": rejected - (self._rejected[0] if self._rejected else 0),
            "last_reject": None if last is None else {
                "reason": last[2], "frame_id": last[1],
                "ago_ms": round((now_s - last[0]) * 1000.0, 1)},
            "messages": messages,
        }

    def as_json(self) -> dict[str, Any]:
        return {"onsets": self.onsets, "not_recorded": self.more}
