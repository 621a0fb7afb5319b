"""The compiled receiver (dbc.fastrx) equals dbc.receive.Receiver frame by frame.

Both get the same streams: valid frames with their counters running,
repeated and skipped counters, corrupted CRCs, wrong lengths (0..12 bytes),
out-of-range values with a correct CRC, unknown, ignored, extended and
remote IDs, silences longer than the timeouts; the counts, the stored raw
values, freshness, the last counter and time of every slot and the last
rejection must be equal after every frame and every supervision update.
"""

from __future__ import annotations

import random

import pytest

from dbc.codec import default_codec
from dbc.fastrx import AVAILABLE, CompiledReceiver, is_fresh, update
from dbc.receive import Receiver

pytestmark = pytest.mark.skipif(not AVAILABLE, reason="numba is not installed")
CODEC = default_codec()


def _snapshot(rx: Receiver) -> tuple[object, ...]:
    slots = tuple((fid, s.last_counter, s.fresh, s.received, tuple(s.raw), s.last_time_s)
                  for fid, s in rx.slots.items())
    return rx.counts.as_dict(), slots, rx.last_reject


def _frame(rng: random.Random, node: str, counters: dict[int, int]) -> tuple[int, bytes, bool, bool]:
    specs = list(CODEC.by_id.values())
    spec = rng.choice(specs)
    kind = rng.random()
    counter = counters.get(spec.frame_id, 0)
    if kind < 0.55:  # in sequence (mostly), sometimes repeated or skipped
        counter += rng.choice([1, 1, 1, 1, 1, 0, 2, 3, 7])
    counters[spec.frame_id] = counter
    raws = [rng.randint(s.raw_min, s.raw_max) for s in spec.signals]
    data = bytearray(CODEC.pack_raw(spec, raws, counter))
    frame_id, ext, remote = spec.frame_id, False, False
    if kind >= 0.55:
        roll = rng.random()
        if roll < 0.15:
            CODEC.corrupt_crc(spec, data)
        elif roll < 0.3:
            data = bytearray(rng.randrange(256) for _ in range(rng.choice([0, 1, 2, 7, 9, 12])))
        elif roll < 0.5:  # random payload with a valid CRC: range failures
            data = bytearray(rng.randrange(256) for _ in range(spec.length))
            CODEC.seal(spec, data)
        elif roll < 0.6:
            frame_id = rng.randrange(0x800)
        elif roll < 0.7:
            ext = True
        elif roll < 0.75:
            remote = True
        elif roll < 0.8:
            frame_id = rng.randrange(0x800, 1 << 29)
            ext = True
    return frame_id, bytes(data), ext, remote


@pytest.mark.parametrize("node,seed", [("TCU", 1), ("PLANT", 2), ("TCU", 3), ("PLANT", 4)])
def test_compiled_receiver_equals_python_receiver_on_fuzzed_streams(node: str, seed: int):
    required = ("PLANT_Driver", "PLANT_Powertrain") if node == "TCU" else ("TCU_Command",)
    reference = Receiver(CODEC, node, required=required)
    mirror = Receiver(CODEC, node, required=required)
    compiled = CompiledReceiver(mirror)
    rng = random.Random(seed)
    counters: dict[int, int] = {}
    now = 0.0
    for k in range(20000):
        now += rng.choice([0.0, 0.001, 0.005, 0.01, 0.01, 0.01, 0.03, 0.2]) if k % 50 else 0.7
        frame_id, data, ext, remote = _frame(rng, node, counters)
        ref_spec = reference.receive(frame_id, data, now, ext, remote)
        slot = compiled.receive(frame_id, data, now, ext, remote)
        assert (ref_spec is not None) == (slot >= 0), k
        if k % 7 == 0:
            reference.update(now)
            update(compiled.cfg, compiled.ist, compiled.fst, now)
        for i, frame in enumerate(compiled.slot_ids):
            name = CODEC.by_id[frame].name
            assert reference.is_fresh(name, now) == is_fresh(compiled.cfg, compiled.ist,
                                                              compiled.fst, i, now)
        compiled.store()
        assert _snapshot(mirror) == _snapshot(reference), k
    counts = reference.counts.as_dict()
    for reason in ("accepted", "ignored", "unknown_id", "length", "crc", "counter", "range",
                   "timeouts", "lost_frames"):
        assert counts[reason] > 0, reason


def test_load_takes_a_receivers_state():
    rx = Receiver(CODEC, "PLANT", required=("TCU_Command",))
    spec = CODEC.message("TCU_Command")
    for k in range(5):
        rx.receive(spec.frame_id, CODEC.pack_raw(spec, [1000 + k, 900, 1, 0], k), k * 0.01)
    rx.receive(0x7AB, b"\x00", 0.05)
    twin = Receiver(CODEC, "PLANT", required=("TCU_Command",))
    compiled = CompiledReceiver(rx)
    compiled.receiver = twin
    compiled.store()
    assert _snapshot(twin) == _snapshot(rx)
