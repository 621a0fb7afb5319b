"""The rate timer keeps absolute deadlines and counts overruns (injected clock)."""

from __future__ import annotations

from tools.rt.realtime import Ratekeeper


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds


def test_deadlines_do_not_drift_with_work_time() -> None:
    clock = FakeClock()
    rk = Ratekeeper(0.010, clock=clock, sleep=clock.sleep)
    for _ in range(1000):
        clock.now += 0.0037  # work
        rk.wait()
    assert abs(clock.now - (100.0 + 1000 * 0.010)) < 1e-9
    assert rk.overruns == 0 and rk.deadline_misses == 0


def test_late_cycle_counts_an_overrun_but_keeps_the_grid() -> None:
    clock = FakeClock()
    rk = Ratekeeper(0.010, clock=clock, sleep=clock.sleep)
    clock.now += 0.012  # overruns the first deadline by 2 ms
    rk.wait()
    assert rk.overruns == 1 and rk.deadline_misses == 0
    clock.now += 0.001
    rk.wait()
    assert abs(clock.now - 100.020) < 1e-9  # back on the grid


def test_cycles_skipped_when_more_than_a_period_late_are_deadline_misses() -> None:
    clock = FakeClock()
    rk = Ratekeeper(0.010, clock=clock, sleep=clock.sleep)
    clock.now += 0.035
    rk.wait()
    assert rk.overruns == 1
    assert rk.deadline_misses == 2  # the 10 and 20 ms cycles are skipped
    assert abs(rk.deadline_s - 100.030) < 1e-9  # the 30 ms cycle runs at once, late
    assert clock.sleeps == []


def test_node_loop_counts_a_receive_error_and_keeps_running() -> None:
    """A bus whose recv raises (SocketCAN's ENETDOWN when the interface goes down)
    is counted in receive_errors; the loop goes on ticking and receiving
    (on an injected clock: each receive call takes 1 ms of it)."""
    import can

    from tools.rt.realtime import NodeLoop

    clock = FakeClock()

    class FlakyBus(can.BusABC):
        def __init__(self) -> None:
            super().__init__(channel="flaky")
            self.calls = 0
            self.sent: list[can.Message] = []

        def send(self, msg: can.Message, timeout: float | None = None) -> None:
            self.sent.append(msg)

        def _recv_internal(self, timeout: float | None):  # type: ignore[no-untyped-def]
            self.calls += 1
            clock.now += 0.001
            if self.calls <= 3:
                raise can.CanOperationError("Error receiving: Network is down", 100)
            return can.Message(arbitration_id=0x110), False

    bus = FlakyBus()
    frames: list[can.Message] = []
    loop = NodeLoop(bus, 0.002, lambda now, cycle: [can.Message(arbitration_id=0xA0)],
                    lambda msg, now: frames.append(msg), clock=clock)
    loop.sleep_on_error = clock.sleep
    loop.run(0.02)
    assert loop.receive_errors == 3
    assert frames and loop.frames_received == len(frames)
    assert loop.ratekeeper.cycle >= 9 and len(bus.sent) == loop.frames_sent >= 9


def test_time_histogram_percentiles_are_bin_upper_edges_and_never_below() -> None:
    from tools.rt.realtime import TimeHistogram

    h = TimeHistogram(bin_us=5, bins=100)
    assert h.percentile_us(99) is None and h.as_dict()["max_us"] is None
    for us in [12.0] * 98 + [47.0, 2000.0]:  # the last beyond the bins' 500 us
        h.add(us * 1e-6)
    assert h.count == 100
    assert h.percentile_us(50) == 15.0           # 12 us is in the bin [10, 15)
    assert h.percentile_us(99) == 50.0           # 47 us: [45, 50)
    assert h.percentile_us(100) == 2000.0        # the last bin: the exact maximum
    assert h.as_dict() == {"count": 100, "p50_us": 15.0, "p99_us": 50.0, "p999_us": 2000.0,
                           "max_us": 2000.0}


def test_a_node_always_late_still_reads_every_frame_before_its_tick() -> None:
    """A tick that takes longer than the period leaves no wait, so no receive in it:
    the frames queued meanwhile are read before the next tick, none left to go stale
    or to fill the kernel's queue (the emulated guest's TCU read under half of them)."""
    from collections import deque

    import can

    from tools.rt.realtime import NodeLoop

    clock = FakeClock()

    class QueueBus(can.BusABC):
        def __init__(self) -> None:
            super().__init__(channel="queue")
            self.queue: deque[can.Message] = deque()

        def send(self, msg: can.Message, timeout: float | None = None) -> None:
            pass

        def _recv_internal(self, timeout: float | None):  # type: ignore[no-untyped-def]
            if self.queue:
                return self.queue.popleft(), False
            clock.now += timeout or 0.0  # nothing comes: the wait passes
            return None, False

    bus = QueueBus()
    queued = 0
    ticks_seen: list[int] = []

    def tick(now: float, cycle: int) -> list[can.Message]:
        nonlocal queued
        ticks_seen.append(len(frames))
        clock.now += 0.015  # 1.5 periods of work: always late
        for _ in range(3):  # the plant's frames meanwhile
            bus.queue.append(can.Message(arbitration_id=0x110))
            queued += 1
        return []

    frames: list[can.Message] = []
    loop = NodeLoop(bus, 0.010, tick, lambda msg, now: frames.append(msg), clock=clock)
    loop.run(0.5)
    rk = loop.ratekeeper
    assert rk.overruns > 10 and rk.deadline_misses > 10
    # every frame queued before a tick was read before the next one
    assert len(frames) == loop.frames_received == queued - len(bus.queue)
    assert len(bus.queue) <= 3
    assert ticks_seen == [3 * i for i in range(len(ticks_seen))]
