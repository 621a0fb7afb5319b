"""tools.logio.decode: vectorised decoding equals cantools; E2E checks equal the receiver."""

from __future__ import annotations

import random

import numpy as np
import pytest

from dbc.codec import default_codec
from dbc.e2e import frame_crc
from dbc.receive import Receiver
from tools.logio.decode import all_signals, crc_ok, decode_frames, decode_raw, to_physical
from tools.logio.logs import FrameArrays, known_frames, read_log


def _frames(rows: list[tuple[float, int, bytes]]) -> FrameArrays:
    n = len(rows)
    data = np.zeros((n, 8), np.uint8)
    for i, (_, _, payload) in enumerate(rows):
        data[i, : len(payload)] = np.frombuffer(payload, np.uint8)
    return FrameArrays(
        np.array([r[0] for r in rows], np.float64),
        np.array([r[1] for r in rows], np.uint32),
        np.array([len(r[2]) for r in rows], np.uint8),
        data,
        np.zeros(n, bool),
        np.zeros(n, bool),
    )


def test_every_decoded_value_of_a_sim_log_equals_cantools_decode_message(sim_run) -> None:  # type: ignore[no-untyped-def]
    out, _ = sim_run("--duration", "20")
    codec = default_codec()
    frames, report = read_log(out / "bus.log")
    decoded = decode_frames(known_frames(frames, codec, report), codec)
    assert set(decoded) >= {"PLANT_Driver", "PLANT_Powertrain", "TCU_Command", "TCU_Target"}
    for msg in decoded.values():
        phys = to_physical(msg.spec, msg.raw)
        for k, row in enumerate(msg.rows.tolist()):
            payload = frames.data[row, : frames.dlc[row]].tobytes()
            expected = codec.db.decode_message(msg.spec.frame_id, payload, decode_choices=False)
            got = {name: phys[name][k] for name in expected}
            assert got == expected, (msg.spec.name, k)


def test_random_frames_over_every_signal_range_decode_like_cantools() -> None:
    codec = default_codec()
    rng = np.random.default_rng(7)
    for spec in codec.by_id.values():
        data = rng.integers(0, 256, size=(500, 8), dtype=np.uint8)
        phys = to_physical(spec, decode_raw(spec, data))
        for k in range(data.shape[0]):
            expected = codec.db.decode_message(
                spec.frame_id, data[k].tobytes(), decode_choices=False, scaling=True
            )
            assert {name: phys[name][k] for name in expected} == expected


def test_signed_signals_are_sign_extended() -> None:
    codec = default_codec()
    spec = codec.message("PLANT_Status")
    payload = codec.pack_raw(spec, [-2000, 0, 0, -8000])
    raw = decode_raw(spec, np.frombuffer(payload, np.uint8).reshape(1, 8))
    assert raw["EngineTorque"][0] == -2000 and raw["WheelForce"][0] == -8000
    assert all(s.name in raw for s in all_signals(spec))


def test_vectorised_crc_equals_frame_crc_on_random_payloads() -> None:
    rng = np.random.default_rng(1)
    data = rng.integers(0, 256, size=(300, 8), dtype=np.uint8)
    for frame_id in (0x0A0, 0x110, 0x7A0):
        data[:, 0] = [frame_crc(frame_id, bytes(row)) for row in data]
        assert np.all(crc_ok(frame_id, data, 8))
        flipped = data.copy()
        flipped[:, 5] ^= 0x10
        assert not np.any(crc_ok(frame_id, flipped, 8))


@pytest.mark.parametrize("seed", range(40))
def test_e2e_verdicts_and_counts_equal_the_receivers_on_faulty_sequences(seed: int) -> None:
    """Random gaps, lost, repeated and jumping counters, bad CRCs, cut frames, ranges."""
    codec = default_codec()
    rng = random.Random(seed)
    spec = codec.message(rng.choice(["PLANT_Driver", "PLANT_Powertrain", "PLANT_Status"]))
    # the log decoder has the receiver's E2E checks, not its clock check (stale)
    receiver = Receiver(codec, "TCU", time_check=False)
    rows = []
    t, counter = 0.0, 0
    for _ in range(rng.randint(50, 400)):
        t += rng.choice([0.01] * 6 + [0.02, 0.05, 0.3, 0.6])
        counter += 1 if rng.random() < 0.7 else rng.choice([0, 0, 2, 3, 6, 9])
        raws = [rng.randint(s.raw_min, s.raw_max) for s in spec.signals]
        payload = bytearray(codec.pack_raw(spec, raws, counter))
        fault = rng.random()
        if fault < 0.05:
            payload[0] ^= 1
        elif fault < 0.1:
            payload = payload[:4]
        elif fault < 0.15:
            payload[7] = 0xFF
            codec.seal(spec, payload)
        rows.append((t, spec.frame_id, bytes(payload)))
    expected = [receiver.receive(fid, p, when) is not None for when, fid, p in rows]
    msg = decode_frames(_frames(rows), codec)[spec.name]
    assert msg.accepted.tolist() == expected
    counts = receiver.counts.as_dict()
    for key in ("accepted", "length", "crc", "range", "counter", "lost_frames"):
        assert msg.counts[key] == counts[key], key


def test_physical_of_accepted_frames_only_by_default() -> None:
    codec = default_codec()
    spec = codec.message("PLANT_Driver")
    good = codec.pack_raw(spec, [100, 0, 5000], 0)
    bad = bytearray(codec.pack_raw(spec, [900, 0, 5000], 1))
    bad[0] ^= 0xFF
    msg = decode_frames(_frames([(0.0, spec.frame_id, good), (0.01, spec.frame_id, bytes(bad))]),
                        codec)["PLANT_Driver"]
    assert msg.physical("PedalPosition").tolist() == [10.0]
    assert msg.physical("PedalPosition", accepted_only=False).tolist() == [10.0, 90.0]
    assert msg.counts["crc"] == 1 and msg.counts["rejected"] == 1
