"""The codec agrees with cantools over every message's whole range; CRC vector."""

from __future__ import annotations

import random

import pytest
from crccheck.crc import Crc8SaeJ1850

from dbc import load_database
from dbc.codec import Codec, default_codec
from dbc.e2e import crc8, frame_crc, frame_crc_reference


def test_crc_check_value_is_the_sae_j1850_one() -> None:
    assert crc8(b"123456789") == 0x4B == Crc8SaeJ1850.calc(b"123456789")


def test_crc_test_vector_of_a_frame() -> None:
    # PLANT_Driver (0x110), bytes 1..7 = 01 02 03 04 05 06 07: CRC over 10 01 01 02 .. 07
    payload = bytes([0, 1, 2, 3, 4, 5, 6, 7])
    assert frame_crc(0x110, payload) == 0x73
    assert frame_crc_reference(0x110, payload) == 0x73


def test_table_crc_equals_crccheck_on_random_data() -> None:
    rng = random.Random(7)
    for _ in range(500):
        frame_id = rng.randrange(0x800)
        payload = bytes(rng.getrandbits(8) for _ in range(8))
        assert frame_crc(frame_id, payload) == frame_crc_reference(frame_id, payload)


# every frame but XCP's (one 56-bit data signal each, a byte string to XCP: docs/XCP.md)
@pytest.mark.parametrize("name", [m.name for m in load_database().messages
                                  if not m.name.startswith("XCP_")])
def test_every_message_round_trips_over_its_range_like_cantools(name: str) -> None:
    codec = default_codec()
    db = codec.db
    spec = codec.message(name)
    cmsg = db.get_message_by_name(name)
    rng = random.Random(hash(name) & 0xFFFF)
    cases = [[s.raw_min for s in spec.signals], [s.raw_max for s in spec.signals]]
    cases += [[rng.randint(s.raw_min, s.raw_max) for s in spec.signals] for _ in range(300)]
    for counter, raws in enumerate(cases):
        data = codec.pack_raw(spec, raws, counter)
        assert len(data) == spec.length
        assert codec.unpack_raw(spec, data) == raws
        decoded = db.decode_message(spec.frame_id, data, decode_choices=False, scaling=False)
        for sig, raw in zip(spec.signals, raws, strict=True):
            assert decoded[sig.name] == raw
        physical = codec.physical(spec, raws)
        if spec.protected:  # the diagnostic (ISO-TP) frames have no E2E protection
            assert decoded[f"{name}_Counter"] == counter % 16
            assert decoded[f"{name}_CRC"] == frame_crc(spec.frame_id, data)
            physical[f"{name}_Counter"] = counter % 16
            physical[f"{name}_CRC"] = data[0]
        # and cantools' physical encode of the same values gives the same signal bits
        assert cmsg.encode(physical, strict=False) == data


def test_pack_saturates_out_of_range_values() -> None:
    codec = default_codec()
    spec = codec.message("PLANT_Driver")
    data = codec.pack_physical(spec, {"PedalPosition": 150.0, "VehicleSpeed": -3.0})
    values = codec.physical(spec, codec.unpack_raw(spec, data))
    assert values["PedalPosition"] == pytest.approx(100.0)
    assert values["VehicleSpeed"] == 0.0


def test_codec_rejects_non_intel_signals() -> None:
    import cantools

    db = cantools.database.can.Database()
    sig = cantools.database.can.Signal("X", start=7, length=8, byte_order="big_endian")
    db.messages.append(cantools.database.can.Message(0x10, "M", 8, [sig]))
    db.refresh()
    with pytest.raises(ValueError, match="Intel"):
        Codec(db)


def test_frame_editing_helpers_keep_or_break_the_crc_as_named() -> None:
    from dbc.receive import Receiver

    codec = default_codec()
    spec = codec.message("PLANT_Driver")
    data = bytearray(codec.pack_raw(spec, [100, 0, 500], 3))
    codec.with_counter(spec, data, 9)
    assert codec.counter_of(spec, data) == 9
    codec.with_raw(spec, data, "VehicleSpeed", 777)
    assert codec.unpack_raw(spec, data) == [100, 0, 777]
    rx = Receiver(codec, "TCU")
    assert rx.receive(spec.frame_id, bytes(data), 0.0) is not None  # re-sealed: valid
    codec.corrupt_crc(spec, data)
    assert rx.receive(spec.frame_id, bytes(data), 0.01) is None
    assert rx.counts.crc == 1
