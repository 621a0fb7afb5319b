""":func:`cvtbase.jit.bound`: a kernel's machine code called without numba's dispatch
gives what the kernel gives through it, and the receive path takes either way the same
decisions (a frame's data as a ``bytearray``: the bound call; as ``bytes``: dispatch)."""

from __future__ import annotations

import random

import numpy as np
import pytest

from cvtbase import jit as cvtjit
from dbc.codec import default_codec
from dbc.receive import Receiver, receive_frame, slot_state
from plant_emulator.node import PlantNode
from plant_emulator.params import load_vehicle_params
from plant_emulator.plant import Plant


def plant_frames(n: int) -> list[tuple[float, int, bytearray]]:
    """``n`` ticks of the plant's frames, every seventh one damaged (a byte flipped,
    cut short) or repeated, so every check has something to decide."""
    codec = default_codec()
    plant = Plant(load_vehicle_params(), "cvt", 0.001)
    plant.reset()
    node = PlantNode(plant, codec)
    rng = random.Random(7)
    out = []
    for k in range(n):
        plant.pedal_pct = 30.0 + 20.0 * np.sin(k / 50.0)
        plant.advance(10)
        for msg in node.frames_due(10 * k, k / 100.0):
            data = bytearray(msg.data)
            roll = rng.random()
            if roll < 0.05:
                data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
            elif roll < 0.08:
                data = data[:-1]
            out.append((k / 100.0 + rng.uniform(0.0, 0.004), msg.arbitration_id, data))
            if roll > 0.97:
                out.append((k / 100.0 + 0.005, msg.arbitration_id, bytearray(data)))
    return out


def test_a_bound_kernel_gives_what_numbas_dispatch_gives() -> None:
    codec = default_codec()
    rx = Receiver(codec, "TCU")
    frames = plant_frames(400)
    spec = codec.by_id[frames[0][1]]
    row = codec.row[spec.frame_id]
    st_a = slot_state(0.045, True, True)
    st_b = st_a.copy()
    scratch_a = np.zeros(len(spec.signals), dtype=np.int64)
    scratch_b = scratch_a.copy()
    values_a = np.zeros(len(spec.signals), dtype=np.int64)
    values_b = values_a.copy()
    call = cvtjit.bound(receive_frame, rx._tx_i, row, scratch_a, values_a, st_a,
                        rest=(bytearray(8), 0.0, 0.0))
    decisions = set()
    for now_s, frame_id, data in frames:
        if frame_id != spec.frame_id:
            continue
        got = call(data, now_s, now_s)
        want = receive_frame(rx._tx_i, row, scratch_b, values_b, st_b, data, now_s, now_s)
        assert got == want
        assert np.array_equal(st_a, st_b, equal_nan=True)
        assert np.array_equal(scratch_a, scratch_b)
        assert np.array_equal(values_a, values_b)
        if got[0] == 0:  # accepted: its values stored
            assert np.array_equal(values_a, scratch_a)
        decisions.add(got[0])
    assert len(decisions) >= 3  # accepted, and at least two reasons to reject


def test_the_receive_path_decides_the_same_for_bytes_and_bytearrays() -> None:
    codec = default_codec()
    by_bytearray = Receiver(codec, "TCU", required=("PLANT_Driver", "PLANT_Powertrain"))
    by_bytes = Receiver(codec, "TCU", required=("PLANT_Driver", "PLANT_Powertrain"))
    for now_s, frame_id, data in plant_frames(300):
        a = by_bytearray.receive(frame_id, data, now_s)
        b = by_bytes.receive(frame_id, bytes(data), now_s)
        assert a == b
        assert by_bytearray.last_reject == by_bytes.last_reject
    assert by_bytearray.counts == by_bytes.counts
    assert by_bytearray.counts.accepted > 0 and by_bytearray.counts.rejected > 0
    for frame_id, slot in by_bytearray.slots.items():
        assert slot.raw.tolist() == by_bytes.slots[frame_id].raw.tolist()


def test_without_compiled_kernels_bound_is_the_function_with_its_arguments(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cvtjit, "COMPILED", False)
    seen = []
    call = cvtjit.bound(lambda a, b, c: seen.append((a, b, c)), 1, 2, rest=(0,))
    call(3)
    assert seen == [(1, 2, 3)]
