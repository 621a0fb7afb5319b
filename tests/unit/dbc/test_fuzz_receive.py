"""Random frames into the TCU's and the plant's receive paths: nothing raises,
outputs stay in range (hypothesis, 100k+ frames in all)."""

from __future__ import annotations

import random

import can
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dbc.codec import default_codec
from dbc.receive import Receiver
from ecu import node as ecu_node
from ecu.calibration import load_calibration
from ecu.node import EcuNode
from plant_emulator.node import PlantNode
from plant_emulator.params import load_vehicle_params
from plant_emulator.plant import Plant
from tests.strategies import frame_ids

CODEC = default_codec()
KNOWN_IDS = sorted(CODEC.by_id)
FRAMES_PER_EXAMPLE = 500
EXAMPLES = 120  # x 500 frames x 2 nodes > 100k frames



def _random_frames(seed: int, n: int) -> list[can.Message]:
    """Mostly garbage, some real frames with one byte flipped, some valid."""
    rng = random.Random(seed)
    frames = []
    for i in range(n):
        kind = rng.random()
        if kind < 0.5:
            fid = rng.choice(KNOWN_IDS) if rng.random() < 0.7 else rng.randrange(0x800)
            data = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 8)))
            frames.append(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
        elif kind < 0.8:
            spec = CODEC.by_id[rng.choice(KNOWN_IDS)]
            raws = [rng.randint(s.raw_min, s.raw_max) for s in spec.signals]
            data = bytearray(CODEC.pack_raw(spec, raws, i))
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
            frames.append(can.Message(arbitration_id=spec.frame_id, data=bytes(data),
                                      is_extended_id=False))
        else:
            spec = CODEC.by_id[rng.choice(KNOWN_IDS)]
            raws = [rng.randint(s.raw_min, s.raw_max) for s in spec.signals]
            frames.append(can.Message(arbitration_id=spec.frame_id,
                                      data=CODEC.pack_raw(spec, raws, rng.randrange(16)),
                                      is_extended_id=rng.random() < 0.05))
    return frames


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), bench=st.booleans())
def test_tcu_receive_path_never_raises_and_commands_stay_in_range(seed: int, bench: bool) -> None:
    cal = load_calibration()
    node = EcuNode(CODEC, cal, bench_mode=bench)
    cal_min, cal_max = cal.ratio.min_raw, cal.ratio.max_raw
    rate = cal.ratio.rate_limit_raw_per_step
    last = None
    for i, msg in enumerate(_random_frames(seed, FRAMES_PER_EXAMPLE)):
        node.on_frame(msg, i * 0.002)
        if i % 5 == 4:
            node.tick(i * 0.002)
            cmd = node.outputs.ratio_command_raw
            assert cal_min <= cmd <= cal_max
            if last is not None:
                assert abs(cmd - last) <= rate
            last = cmd
            assert 0 <= node.outputs.target_probability_raw <= 1000
            assert node.outputs.drive_mode in (0, 1, 2)
            assert node.outputs.tcu_state in (0, 1, 2, 3)
    counts = node.rx.counts
    # every frame is counted once: by the receive checks, by the node for the UDS
    # server, or by the XCP slave
    assert (counts.accepted + counts.rejected + counts.ignored + node.diag_frames
            + node.xcp.received == FRAMES_PER_EXAMPLE)


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
def test_plant_receive_path_never_raises_and_ratio_command_stays_in_range(seed: int) -> None:
    plant = Plant(load_vehicle_params(), "cvt")
    node = PlantNode(plant, CODEC)
    for i, msg in enumerate(_random_frames(seed, FRAMES_PER_EXAMPLE)):
        node.on_frame(msg, i * 0.002)
        node.apply_inputs(i * 0.002)
        if plant.ratio_command is not None:
            assert 0.0 <= plant.ratio_command <= 5.0
    counts = node.rx.counts
    assert counts.accepted + counts.rejected + counts.ignored == FRAMES_PER_EXAMPLE


@given(frame_id=frame_ids, data=st.binary(min_size=0, max_size=8), extended=st.booleans(),
       remote=st.booleans())
@settings(max_examples=2000, deadline=None)
def test_any_single_frame_is_accepted_or_counted_as_rejected(
    frame_id: int, data: bytes, extended: bool, remote: bool
) -> None:
    rx = Receiver(CODEC, "TCU", required=ecu_node.REQUIRED)  # the TCU's receiver, fresh
    rx.receive(frame_id, data, 0.0, extended, remote)
    c = rx.counts
    assert c.accepted + c.rejected + c.ignored == 1
