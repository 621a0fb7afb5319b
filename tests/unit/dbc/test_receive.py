"""Every rejection reason is produced by a crafted frame and counted; supervision."""

from __future__ import annotations

import pytest

from dbc.codec import default_codec
from dbc.receive import REJECT_REASONS, TIMEOUT_CYCLES, Receiver


@pytest.fixture
def rx() -> Receiver:
    return Receiver(default_codec(), "TCU", required=("PLANT_Driver", "PLANT_Powertrain"))


def _driver(counter: int, pedal_raw: int = 200) -> bytes:
    codec = default_codec()
    return codec.pack_raw(codec.message("PLANT_Driver"), [pedal_raw, 0, 1234], counter)


def _command(ratio_raw: int, counter: int) -> bytes:
    """A TCU_Command in RUN with this ratio (command and set-point), the rest 0;
    by signal name, so a signal added to the message does not move these."""
    codec = default_codec()
    spec = codec.message("TCU_Command")
    raws = [0] * len(spec.signals)
    for name, value in (("RatioCommand", ratio_raw), ("TargetRatio", ratio_raw), ("TcuState", 1)):
        raws[spec.index(name)] = value
    return codec.pack_raw(spec, raws, counter)


def _only(rx: Receiver, reason: str, n: int = 1) -> None:
    counts = rx.counts.as_dict()
    assert counts[reason] == n
    for other in REJECT_REASONS:
        if other != reason:
            assert counts[other] == 0, other


def test_good_frame_is_accepted_and_stored(rx: Receiver) -> None:
    assert rx.receive(0x110, _driver(0), 0.0) is not None
    assert rx.raw("PLANT_Driver").tolist() == [200, 0, 1234]
    assert rx.counts.accepted == 1


def test_unknown_id_is_rejected(rx: Receiver) -> None:
    assert rx.receive(0x123, bytes(8), 0.0) is None
    _only(rx, "unknown_id")


def test_extended_id_is_rejected_as_unknown(rx: Receiver) -> None:
    assert rx.receive(0x110, _driver(0), 0.0, is_extended=True) is None
    _only(rx, "unknown_id")


def test_wrong_length_is_rejected(rx: Receiver) -> None:
    assert rx.receive(0x110, _driver(0)[:5], 0.0) is None
    _only(rx, "length")


def test_bad_crc_is_rejected(rx: Receiver) -> None:
    data = bytearray(_driver(0))
    data[0] ^= 0x01
    assert rx.receive(0x110, bytes(data), 0.0) is None
    _only(rx, "crc")


def test_frame_under_another_id_fails_its_crc(rx: Receiver) -> None:
    codec = default_codec()
    powertrain = codec.pack_raw(codec.message("PLANT_Powertrain"), [1000, 2000, 400, 0, 0], 0)
    assert rx.receive(0x110, powertrain, 0.0) is None
    _only(rx, "crc")


def test_repeated_counter_is_rejected(rx: Receiver) -> None:
    rx.receive(0x110, _driver(3), 0.00)
    assert rx.receive(0x110, _driver(3), 0.01) is None
    _only(rx, "counter")


def test_counter_jump_within_limit_is_accepted_and_counts_lost_frames(rx: Receiver) -> None:
    rx.receive(0x110, _driver(3), 0.00)
    assert rx.receive(0x110, _driver(8), 0.03) is not None  # delta 5: 4 lost
    assert rx.counts.lost_frames == 4
    assert rx.counts.counter == 0


def test_counter_jump_too_far_is_rejected_then_resynchronises(rx: Receiver) -> None:
    rx.receive(0x110, _driver(3), 0.00)
    assert rx.receive(0x110, _driver(9), 0.04) is None  # delta 6
    _only(rx, "counter")
    assert rx.receive(0x110, _driver(10), 0.05) is not None


def test_counter_wraps_from_15_to_0(rx: Receiver) -> None:
    rx.receive(0x110, _driver(15), 0.00)
    assert rx.receive(0x110, _driver(0), 0.01) is not None
    assert rx.counts.rejected == 0


def test_raw_value_out_of_range_is_rejected(rx: Receiver) -> None:
    codec = default_codec()
    spec = codec.message("PLANT_Driver")
    data = bytearray(codec.pack_raw(spec, [0, 0, 0], 0))
    value = int.from_bytes(data, "little") | (1023 << 12)  # pedal raw 1023 > 1000
    data = bytearray(value.to_bytes(8, "little"))
    codec.seal(spec, data)
    assert rx.receive(0x110, bytes(data), 0.0) is None
    _only(rx, "range")


def test_frames_for_other_nodes_are_ignored_not_rejected() -> None:
    codec = default_codec()
    plant = Receiver(codec, "PLANT")
    spec = codec.message("TESTER_Bench")  # for the TCU only
    assert plant.receive(spec.frame_id, codec.pack_raw(spec, [0, 0, 0, 0], 0), 0.0) is None
    assert plant.counts.ignored == 1
    assert plant.counts.rejected == 0


def test_a_frame_with_the_nodes_own_id_is_an_impostors(rx: Receiver) -> None:
    # a node does not receive its own frames: a TCU_Command reaching the TCU is foreign
    codec = default_codec()
    spec = codec.message("TCU_Command")
    assert rx.own_id_first_s is None
    assert rx.receive(spec.frame_id, _command(1000, 0), 2.5) is None
    assert rx.receive(spec.frame_id, _command(1000, 1), 2.6) is None
    _only(rx, "own_id", 2)
    assert rx.own_id_first_s == 2.5 and rx.own_id_last_s == 2.6


def test_an_exclusive_message_keeps_the_sender_it_is_locked_onto() -> None:
    # a second sender right after each genuine frame, with the counter + 1 and a valid
    # CRC: rejected as early; the genuine sequence goes on being accepted
    codec = default_codec()
    plant = Receiver(codec, "PLANT", required=("TCU_Command",), exclusive=("TCU_Command",))
    spec = codec.message("TCU_Command")
    for k in range(50):
        t = k * 0.01
        assert plant.receive(spec.frame_id, _command(1000, k), t)
        assert plant.receive(spec.frame_id, _command(4714, k + 1),
                             t) is None
        assert plant.raw("TCU_Command")[0] == 1000
    assert plant.counts.early == 50 and plant.counts.counter == 0
    assert plant.counts.accepted == 50


def test_inputs_valid_only_once_every_required_frame_is_fresh(rx: Receiver) -> None:
    codec = default_codec()
    assert not rx.all_fresh(0.0)
    rx.receive(0x110, _driver(0), 0.0)
    assert not rx.all_fresh(0.0)
    rx.receive(0x111, codec.pack_raw(codec.message("PLANT_Powertrain"), [1, 1000, 1, 0, 0], 0), 0.0)
    assert rx.all_fresh(0.0)


def test_timeout_is_four_and_a_half_cycles_and_counted_once(rx: Receiver) -> None:
    codec = default_codec()
    rx.receive(0x110, _driver(0), 0.0)
    rx.receive(0x111, codec.pack_raw(codec.message("PLANT_Powertrain"), [1, 1000, 1, 0, 0], 0), 0.0)
    limit = TIMEOUT_CYCLES * 0.010
    assert rx.all_fresh(limit - 1e-6)
    assert not rx.all_fresh(limit + 1e-6)
    assert not rx.all_fresh(limit + 0.5)
    assert rx.counts.timeouts == 2  # both messages, once each


def test_first_frame_after_a_timeout_resynchronises_the_counter(rx: Receiver) -> None:
    rx.receive(0x110, _driver(3), 0.0)
    rx.update(1.0)
    # the sender counted on while its frames were lost: 100 cycles later, 3 + 100 (mod 16)
    assert rx.receive(0x110, _driver(7), 1.0) is not None
    assert rx.counts.counter == 0 and rx.counts.lost_frames == 0


def test_frames_held_back_are_stale_until_the_senders_time_base_returns(
        rx: Receiver) -> None:
    # 1 s of silence, then the frames of that second, one by one: the counter goes on at
    # + 1 as if no time had passed (it does not move with time): rejected as stale
    for k in range(10):
        assert rx.receive(0x110, _driver(k), k * 0.01) is not None
    for k in range(10, 60):
        assert rx.receive(0x110, _driver(k), 0.9 + k * 0.01) is None
    _only(rx, "stale", 50)
    # the frames of now (the counter moved with time) are taken again at once
    assert rx.receive(0x110, _driver(150), 1.5) is not None
    assert rx.receive(0x110, _driver(151), 1.51) is not None


def test_replayed_frames_are_never_taken_a_restarted_sender_after_a_while(
        rx: Receiver) -> None:
    from dbc.receive import RELOCK_S

    for k in range(100):
        rx.receive(0x110, _driver(k), k * 0.01)
    # replayed in place of the real frames (no silence): rejected for as long as it lasts
    for k in range(100, 100 + round(2 * RELOCK_S / 0.01)):
        assert rx.receive(0x110, _driver(k - 8), k * 0.01) is None
    # a sender that restarted after a silence: its new time base is taken after RELOCK_S
    t0 = 10.0
    steps = round(RELOCK_S / 0.01)
    accepted = [rx.receive(0x110, _driver(k + 5), t0 + k * 0.01) is not None
                for k in range(steps + 5)]
    assert not any(accepted[:steps - 1]) and all(accepted[steps + 1:])


def test_frozen_counter_stays_rejected_after_a_timeout(rx: Receiver) -> None:
    rx.receive(0x110, _driver(3), 0.0)
    for i in range(1, 20):
        assert rx.receive(0x110, _driver(3), i * 0.01) is None
    # repeated, then (a counter that does not move with time) stale
    assert rx.counts.counter >= 1 and rx.counts.counter + rx.counts.stale == 19
    assert not rx.is_fresh("PLANT_Driver", 0.19)


def _powertrain(counter: int) -> bytes:
    codec = default_codec()
    return codec.pack_raw(codec.message("PLANT_Powertrain"), [1, 1000, 1, 0, 0], counter)


def test_inputs_invalid_until_every_required_message_arrived(rx: Receiver) -> None:
    rx.receive(0x110, _driver(0), 0.0)
    assert not rx.inputs_valid(0.0)
    rx.receive(0x111, _powertrain(0), 0.0)
    assert rx.inputs_valid(0.0)


def test_all_inputs_stale_at_once_invalid_after_45_ms(rx: Receiver) -> None:
    rx.receive(0x110, _driver(0), 0.0)
    rx.receive(0x111, _powertrain(0), 0.0)
    assert rx.inputs_valid(0.045 - 1e-6)
    assert not rx.inputs_valid(0.045 + 1e-6)


def test_one_message_lost_invalid_after_100_ms_only(rx: Receiver) -> None:
    rx.receive(0x111, _powertrain(0), 0.0)
    for k in range(0, 15):  # PLANT_Driver keeps coming, PLANT_Powertrain is gone
        rx.receive(0x110, _driver(k), k * 0.01)
        now = k * 0.01
        assert rx.inputs_valid(now) == (now <= 0.100 + 1e-9), now


def test_frames_read_late_in_a_burst_are_judged_by_the_bus_timestamp(rx: Receiver) -> None:
    # a receiving process that stalled 120 ms finds 12 frames queued and reads them at
    # once: by the time it reads them their counters run ahead of its clock, but the
    # bus stamped each when it came (cvtbench hil on the bus server: read at one time
    # they looked like a phase jump without a silence, and the plant ignored every
    # TCU_Command after it)
    for k in range(50):
        assert rx.receive(0x110, _driver(k), k * 0.01 + 0.002, arrival_s=k * 0.01) is not None
    read_at = 0.62
    for k in range(50, 62):
        assert rx.receive(0x110, _driver(k), read_at, arrival_s=k * 0.01) is not None
    for k in range(62, 100):
        assert rx.receive(0x110, _driver(k), k * 0.01 + 0.002, arrival_s=k * 0.01) is not None
    _only(rx, "stale", 0)


def test_without_the_bus_timestamp_a_burst_read_late_looks_like_a_jump(rx: Receiver) -> None:
    # the same burst judged by the time it was read: the counter test of the check
    for k in range(50):
        rx.receive(0x110, _driver(k), k * 0.01)
    stale = [rx.receive(0x110, _driver(k), 0.62) is None for k in range(50, 62)]
    assert any(stale)


def test_a_sender_counting_its_cycles_keeps_its_phase_across_missed_deadlines(
        rx: Receiver) -> None:
    # a sender 30 ms late skips 3 cycles and its counter with them (counted as lost
    # frames): the counter still moves with time
    times = [k * 0.01 for k in range(40)] + [k * 0.01 for k in range(43, 100)]
    for t in times:
        assert rx.receive(0x110, _driver(round(t / 0.01)), t) is not None
    assert rx.counts.lost_frames == 3
    _only(rx, "stale", 0)


def test_genuine_frames_read_together_are_not_early_a_spoofers_are() -> None:
    # a plant that reads two queued genuine TCU_Command frames at once: 10 ms apart on
    # the bus, so not early (by the time read they were 0 ms apart: 5-272 genuine
    # frames per 20 s hil run were rejected so); a spoofer's right after one still is
    codec = default_codec()
    plant = Receiver(codec, "PLANT", required=("TCU_Command",), exclusive=("TCU_Command",))
    spec = codec.message("TCU_Command")
    for k in range(50):
        read_at = (k // 2) * 0.02 + 0.011  # every other cycle, both frames at once
        assert plant.receive(spec.frame_id, _command(1000, k),
                             read_at, arrival_s=k * 0.01) is not None
    assert plant.receive(spec.frame_id, _command(4714, 50),
                         0.5 + 0.011, arrival_s=0.49 + 0.001) is None
    assert plant.counts.early == 1 and plant.counts.accepted == 50


def test_a_senders_late_first_frames_do_not_set_the_phase(rx: Receiver) -> None:
    # the first frame 50 ms late (a sender's first step), then every frame on time: the
    # phase is the one most frames come at, so none of the on-time ones is stale
    assert rx.receive(0x110, _driver(0), 0.05, arrival_s=0.05) is not None
    for k in range(1, 300):
        assert rx.receive(0x110, _driver(k), k * 0.01, arrival_s=k * 0.01) is not None, k
    _only(rx, "stale", 0)
    # ... and after the phase is taken, a frame 50 ms late is stale again
    assert rx.receive(0x110, _driver(300), 3.05, arrival_s=3.05) is None
    _only(rx, "stale", 1)


def _slow_start(slow_s: float, tick_s: float = 0.05, until_s: float = 4.0
                ) -> list[tuple[int, float]]:
    """(counter, bus stamp) of a 10 ms sender as tools.rt.realtime runs it when each of
    its steps takes ``tick_s`` for its first ``slow_s``: each frame goes out a step
    after its deadline, the cycles missed meanwhile skipped (its counter moves with
    time, so it jumps), then every frame on time."""
    frames = []
    deadline = 0.0
    while deadline < until_s:
        late = tick_s if deadline < slow_s else 0.0
        frames.append((round(deadline / 0.01), deadline + late))
        deadline = max(deadline + 0.01, round((deadline + late) / 0.01) * 0.01)
    return frames


@pytest.mark.parametrize("slow_s", [0.3, 0.6, 1.5])
def test_a_sender_behind_its_schedule_at_its_start_is_not_stale_once_on_it(
        rx: Receiver, slow_s: float) -> None:
    # a new interpreter's first steps beside a running node on one emulated CPU: every
    # frame 50 ms late, the cycles between skipped, for longer than ACQUIRE_S. The phase
    # is taken from frames on the sender's schedule: none of the on-time ones is stale
    frames = _slow_start(slow_s)
    for counter, stamp in frames:
        rx.receive(0x110, _driver(counter % 16), stamp, arrival_s=stamp)
    _only(rx, "stale", 0)
    assert rx.counts.accepted == len(frames)
    # ... and once taken, a frame 50 ms late is stale again
    assert rx.receive(0x110, _driver(400 % 16), 4.05, arrival_s=4.05) is None
    _only(rx, "stale", 1)


def test_a_sender_never_on_its_schedule_gets_its_phase_taken_all_the_same(
        rx: Receiver) -> None:
    from dbc.receive import ACQUIRE_MAX_S

    # behind its schedule for longer than ACQUIRE_MAX_S: the phase is taken from what
    # came (a frame 50 ms late after each step), and a jump from it later is stale
    frames = _slow_start(ACQUIRE_MAX_S + 1.0, until_s=ACQUIRE_MAX_S + 0.9)
    for counter, stamp in frames:
        assert rx.receive(0x110, _driver(counter % 16), stamp, arrival_s=stamp) is not None
    k = round(frames[-1][0]) + 5  # the sender on time at once: its phase jumped by 5
    assert rx.receive(0x110, _driver(k % 16), k * 0.01, arrival_s=k * 0.01) is None
    _only(rx, "stale", 1)


def test_replayed_from_the_first_frame_on_stays_rejected_after_the_phase_is_taken(
        rx: Receiver) -> None:
    from dbc.receive import ACQUIRE_S

    # genuine frames for ACQUIRE_S, then frames 80 ms old in their place: rejected
    n = round(ACQUIRE_S / 0.01) + 5
    for k in range(n):
        assert rx.receive(0x110, _driver(k), k * 0.01) is not None
    assert all(rx.receive(0x110, _driver(k - 8), k * 0.01) is None for k in range(n, n + 300))


def test_the_emulated_guests_start_judged_by_kernel_stamps_has_few_stale_frames() -> None:
    # a real candump -L of cvtbench hil on vcan0 in tools/vcan_vm.sh's emulated guest:
    # each node's first frames came 50-80 ms late; the phase taken from the first frame
    # made nearly every frame after it stale (the TCU: 470 of the plant's 499 here)
    from pathlib import Path

    codec = default_codec()
    log = Path(__file__).resolve().parents[2] / "data" / "vcan_guest_start.log"
    frames = []
    for line in log.read_text().splitlines():
        if line.startswith("("):
            stamp, _, frame = line.split()[:3]
            frame_id, data = frame.split("#")
            frames.append((float(stamp.strip("()")), int(frame_id, 16), bytes.fromhex(data)))
    t0 = frames[0][0]
    for node in ("TCU", "PLANT"):
        receiver = Receiver(codec, node)
        for t, frame_id, data in frames:
            if frame_id in receiver.slots:
                receiver.receive(frame_id, data, t - t0, arrival_s=t)
        counts = receiver.counts
        assert counts.accepted > 400, (node, counts)
        assert counts.stale <= 0.01 * counts.accepted, (node, counts)


def _exclusive_plant() -> tuple[Receiver, int]:
    codec = default_codec()
    plant = Receiver(codec, "PLANT", required=("TCU_Command",), exclusive=("TCU_Command",))
    return plant, codec.message("TCU_Command").frame_id


def test_bursts_of_held_back_frames_are_the_sender_not_a_stranger() -> None:
    # a stalled host or bus server holds the sender's frames back, then sends them at
    # once: each burst's frames after the first are early (rejected), but they carry
    # the counters in order and the sender's next frame follows them; stall after
    # stall (as under a loaded machine) is never a stranger
    plant, frame_id = _exclusive_plant()
    k = 0
    for k in range(100):  # past the phase's acquisition
        assert plant.receive(frame_id, _command(1000, k), k * 0.01) is not None
    for _ in range(30):  # 30 stalls of 30 ms, each 10 ms after the one before
        for j in range(1, 4):  # the 3 frames held back, 0.2 ms apart, at the third's time
            plant.receive(frame_id, _command(1000, k + j), (k + 3) * 0.01 + 0.0002 * j)
        k += 4
        # the sender's next frame on time: taken, the sequence going on from the burst
        assert plant.receive(frame_id, _command(1000, k), k * 0.01) is not None
    assert plant.counts.early == 30 * 2 and plant.counts.counter == 0
    assert plant.counts.lost_frames == 30 * 2
    assert plant.conflict_last_s is None and plant.conflict_first_s is None


def test_a_sender_that_skips_cycles_behind_its_schedule_is_not_a_stranger() -> None:
    # a sender behind its schedule (a loaded host, an emulated guest) sends a cycle's
    # frame late, skips the cycles it missed and sends the current one right after:
    # its counter moves with time, so that frame is early and ahead by the cycles
    # skipped; spell after spell, it is never a stranger (a CI guest run saw such a
    # plant taken for one: IdConflict, DEGRADED)
    plant, frame_id = _exclusive_plant()
    k = 0
    for k in range(100):  # past the phase's acquisition
        assert plant.receive(frame_id, _command(1000, k), k * 0.01) is not None
    lost = plant.counts.lost_frames
    for spell in range(30):
        skipped = 1 + spell % 4  # 1..4 cycles skipped
        late = k + 1  # sent 9 ms late, ...
        assert plant.receive(frame_id, _command(1000, late), late * 0.01 + 0.009) is not None
        k = late + 1 + skipped  # ... the current cycle's frame 2 ms after it: early
        assert plant.receive(frame_id, _command(1000, k), late * 0.01 + 0.011) is None
        k += 1  # then on time again
        assert plant.receive(frame_id, _command(1000, k), k * 0.01) is not None
    assert plant.conflict_last_s is None and plant.counts.counter == 0
    assert plant.counts.early == 30
    # the skipped cycles and the early frame's values: lost, counted
    assert plant.counts.lost_frames - lost == sum(2 + spell % 4 for spell in range(30))


def test_a_stranger_sending_the_next_counter_first_is_seen_on_its_fifth_frame() -> None:
    from dbc.receive import EARLY_CONFLICT_FRAMES

    plant, frame_id = _exclusive_plant()
    for k in range(30):
        assert plant.receive(frame_id, _command(1000, k), k * 0.01) is not None
    # a second sender, counter + 1 right after every genuine frame: its frames look
    # like a burst's, but the genuine frame after each carries its counter again
    t = 0.0
    for k in range(30, 30 + EARLY_CONFLICT_FRAMES + 1):
        t = k * 0.01
        assert plant.conflict_last_s is None
        assert plant.receive(frame_id, _command(1000, k), t) is not None
        assert plant.receive(frame_id, _command(1000, k + 1), t + 0.001) is None
    assert plant.conflict_last_s == pytest.approx(t)
    assert plant.conflict_first_s == pytest.approx(t)


@pytest.mark.parametrize("counter_of", [lambda k: k, lambda k: k + 7, lambda k: 3])
def test_early_frames_out_of_sequence_are_a_stranger_on_the_fifth(counter_of) -> None:
    from dbc.receive import EARLY_CONFLICT_FRAMES

    plant, frame_id = _exclusive_plant()
    for k in range(20):
        assert plant.receive(frame_id, _command(1000, k), k * 0.01) is not None
    # early frames that repeat the last counter, jump, or stand still: the first few
    # alone are no stranger, the fifth makes one
    for j in range(EARLY_CONFLICT_FRAMES):
        assert plant.conflict_last_s is None
        k = 20 + j
        assert plant.receive(frame_id, _command(1000, k), k * 0.01) is not None
        assert plant.receive(frame_id, _command(1000, counter_of(k)), k * 0.01 + 0.002) is None
    assert plant.conflict_last_s == pytest.approx((20 + EARLY_CONFLICT_FRAMES - 1) * 0.01 + 0.002)


def test_own_ids_from_someone_else_are_a_stranger_at_once() -> None:
    codec = default_codec()
    tcu = Receiver(codec, "TCU", required=("PLANT_Driver",))
    spec = codec.message("TCU_Command")
    assert tcu.receive(spec.frame_id, _command(1000, 3), 1.0) is None
    assert tcu.counts.own_id == 1 and tcu.conflict_last_s == 1.0


def test_a_late_frame_and_a_burst_do_not_walk_the_phase_off_the_senders_schedule() -> None:
    # Recorded in a hil run (the TCU a new interpreter): one frame 6.5 ms late (its phase
    # one frame off), then a stall holding three frames back, sent at once (phases 3, 2
    # and 1 frames off). The phase held followed each accepted frame, 1 then 3 frames off,
    # and every on-time frame after was 3 off it: stale for good (224 refused). Now it
    # follows only a run of frames at one new phase (the clocks' drift).
    plant, frame_id = _exclusive_plant()
    for k in range(200):
        assert plant.receive(frame_id, _command(1000, k), k * 0.01 + 0.002) is not None, k
    plant.receive(frame_id, _command(1000, 200), 2.0085)
    for k, stamp in ((201, 2.0365), (202, 2.0366), (203, 2.0368)):
        plant.receive(frame_id, _command(1000, k), stamp)
    refused = plant.counts.stale
    for k in range(204, 500):
        assert plant.receive(frame_id, _command(1000, k), k * 0.01 + 0.002) is not None, k
    assert refused <= 1 and plant.counts.stale == refused, plant.counts
    assert plant.slot("TCU_Command").phase == 0


def test_the_phase_follows_a_clocks_drift() -> None:
    # the sender's clock 0.5 % slow against the receiver's: the phase moves one frame
    # every 200 frames, round the whole counter; every frame is taken
    plant, frame_id = _exclusive_plant()
    for k in range(3300):
        stamp = k * 0.01005 + 0.002
        assert plant.receive(frame_id, _command(1000, k), stamp) is not None, k
    assert plant.counts.stale == 0 and plant.counts.rejected == 0
    assert plant.slot("TCU_Command").phase == (3299 - round(3299 * 1.005 + 0.2)) % 16
