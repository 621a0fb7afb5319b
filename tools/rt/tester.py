"""The bench tester: ``TESTER_Bench`` frames (mode, p, limp home) on a bus.

Each frame is packed through the DBC (:meth:`dbc.codec.Codec.pack_physical`:
values saturated to their signals, the alive counter in bits 8..11, the CRC8
of :mod:`dbc.e2e` in byte 0), so a TCU started in bench mode
(``cvtbench ecu --bench``) accepts it.  The TCU obeys the frame only while it
is fresh: 4.5 cycle times of the DBC's 100 ms, i.e. 450 ms after the last
accepted frame (:mod:`dbc.receive`); to hold an override, send periodically.

The alive counter goes up by one per frame, wrapping at 16.  A TCU rejects
a counter equal to the last one it accepted even after a timeout (a frozen
sender), so two runs should not start where the last one ended: the first
counter is random unless given (``--counter``), and :func:`send_bench`
returns the next one to continue a sequence.
"""

from __future__ import annotations

import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import can

from tools.rt.realtime import Ratekeeper

if TYPE_CHECKING:  # start-up: the codec (its kernels) is the caller's
    from dbc.codec import Codec

MESSAGE = "TESTER_Bench"
#: ForceMode's values (the DBC's VAL_ table)
FORCE_MODES = {"auto": 0, "economy": 1, "sporty": 2}


@dataclass(frozen=True)
class BenchRequest:
    """What a TESTER_Bench frame asks: forced mode, fixed p (None: the TCU's own), limp home."""

    mode: str = "auto"
    probability: float | None = None
    limp_home: bool = False

    def values(self) -> dict[str, float]:
        """Physical signal values by name (the DBC's TESTER_Bench)."""
        return {
            "ForceMode": FORCE_MODES[self.mode],
            "ProbabilityOverrideEnable": 0 if self.probability is None else 1,
            "ProbabilityOverride": 0.0 if self.probability is None else self.probability,
            "LimpHomeRequest": int(self.limp_home),
        }


def random_counter() -> int:
    from dbc.e2e import COUNTER_MODULO  # start-up: the E2E kernels not for a usage error

    return secrets.randbelow(COUNTER_MODULO)


def bench_frame(codec: Codec, request: BenchRequest, counter: int,
                timestamp: float = 0.0) -> can.Message:
    """One TESTER_Bench frame with alive counter ``counter`` (mod 16) and its CRC."""
    from dbc.e2e import COUNTER_MODULO  # start-up: as random_counter's

    spec = codec.message(MESSAGE)
    return can.Message(timestamp=timestamp, arbitration_id=spec.frame_id, is_extended_id=False,
                       data=codec.pack_physical(spec, request.values(),
                                                counter % COUNTER_MODULO))


@dataclass
class TesterRun:
    frames_sent: int
    send_errors: int
    #: the counter the next frame of this sequence would carry
    next_counter: int
    interrupted: bool = False


def send_bench(
    bus: can.BusABC,
    codec: Codec,
    request: BenchRequest,
    counter: int,
    count: int | None = 1,
    period_s: float = 0.1,
    duration_s: float | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> TesterRun:
    """Send ``count`` frames (None: until ``duration_s`` or Ctrl-C) every ``period_s``
    on a non-drifting schedule, starting with alive counter ``counter``."""
    from dbc.e2e import COUNTER_MODULO  # start-up: as random_counter's

    rk = Ratekeeper(period_s, clock=clock, sleep=sleep)
    sent = errors = 0
    interrupted = False
    try:
        while count is None or sent + errors < count:
            if duration_s is not None and rk.deadline_s - rk.start_s >= duration_s:
                break
            try:
                bus.send(bench_frame(codec, request, counter, time.time()))
                sent += 1
            except can.CanError:
                errors += 1
            counter = (counter + 1) % COUNTER_MODULO
            if count is not None and sent + errors >= count:
                break
            rk.wait()
    except KeyboardInterrupt:
        interrupted = True
    return TesterRun(sent, errors, counter, interrupted)
