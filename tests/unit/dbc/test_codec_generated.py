"""The per-message packers and checkers, compiled and interpreted, against the oracles.

``Codec.packer`` / ``physical_packer`` / ``checker`` / ``pack_raw`` and
``dbc.kernel.pack_physical`` all run :mod:`dbc.kernel`; here they must agree
with each other, with cantools (unpacking) and crccheck (CRC) byte for byte
and code for code, over every message of the DBC, in-range and out-of-range
values, every counter, corrupted CRCs, wrong lengths and random payloads; and
the compiled functions must equal the same source run as plain Python.
"""

from __future__ import annotations

import random

import pytest

from dbc import load_database
from dbc.codec import CHECK_CRC, CHECK_LENGTH, CHECK_OK, CHECK_RANGE, Codec, default_codec
from dbc.e2e import frame_crc, frame_crc_reference

#: every frame but XCP's (one 56-bit data signal each, a byte string to XCP: docs/XCP.md)
NAMES = [m.name for m in load_database().messages if not m.name.startswith("XCP_")]


@pytest.mark.parametrize("length", range(0, 9))
def test_frame_crc_equals_crccheck_for_every_length(length: int) -> None:
    rng = random.Random(length)
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(length))
        assert frame_crc(0x123, data) == frame_crc_reference(0x123, data)


def _reference_check(codec: Codec, spec, data: bytes) -> tuple[int, list[int] | None]:  # type: ignore[no-untyped-def]
    """The checks with cantools (unpacking) and crccheck (CRC) as the oracles."""
    if len(data) != spec.length:
        return CHECK_LENGTH, None
    if spec.crc is not None and data[0] != frame_crc_reference(spec.frame_id, data):
        return CHECK_CRC, None
    decoded = codec.db.get_message_by_frame_id(spec.frame_id).decode(
        data, decode_choices=False, scaling=False)
    raws = [int(decoded[s.name]) for s in spec.signals]
    for sig, raw in zip(spec.signals, raws, strict=True):
        if raw < sig.raw_min or raw > sig.raw_max:
            return CHECK_RANGE, None
    return CHECK_OK, raws


@pytest.mark.parametrize("name", NAMES)
def test_packers_equal_the_generic_codec(name: str) -> None:
    codec = default_codec()
    spec = codec.message(name)
    pack = codec.packer(spec)
    pack_physical = codec.physical_packer(spec)
    rng = random.Random(len(name))
    for counter in range(-3, 600):
        # in range, at the edges and beyond them (the packers saturate)
        raws = []
        for sig in spec.signals:
            span = sig.raw_max - sig.raw_min
            raws.append(rng.choice([sig.raw_min, sig.raw_max, sig.raw_min - 1 - rng.randrange(9),
                                    sig.raw_max + 1 + rng.randrange(span + 9),
                                    rng.randint(sig.raw_min, sig.raw_max)]))
        assert pack(*raws, counter) == codec.pack_raw(spec, raws, counter)
        values = [rng.uniform(sig.to_physical(sig.raw_min - 50), sig.to_physical(sig.raw_max + 50))
                  for sig in spec.signals]
        reference = codec.pack_raw(spec, [s.to_raw(v) for s, v in zip(spec.signals, values,
                                                                        strict=True)], counter)
        assert pack_physical(*values, counter) == reference


@pytest.mark.parametrize("name", NAMES)
def test_checker_equals_the_generic_checks(name: str) -> None:
    codec = default_codec()
    spec = codec.message(name)
    check = codec.checker(spec)
    rng = random.Random(name)
    seen = set()
    for i in range(3000):
        kind = i % 4
        if kind == 0:  # a valid frame
            data = codec.pack_raw(spec, [rng.randint(s.raw_min, s.raw_max)
                                         for s in spec.signals], i)
        elif kind == 1:  # random bytes with a correct CRC: mostly range failures
            buf = bytearray(rng.randrange(256) for _ in range(spec.length))
            codec.seal(spec, buf)
            data = bytes(buf)
        elif kind == 2:  # random bytes: mostly CRC failures
            data = bytes(rng.randrange(256) for _ in range(spec.length))
        else:  # wrong length
            data = bytes(rng.randrange(256) for _ in range(rng.choice([0, 1, 7, 9, 12])))
        out = [0] * len(spec.signals)
        code, raws = _reference_check(codec, spec, data)
        assert check(data, out) == code
        assert check(bytearray(data), out) == code
        if code == CHECK_OK:
            assert out == raws
        seen.add(code)
    assert CHECK_OK in seen and CHECK_LENGTH in seen
    assert (CHECK_CRC in seen) == spec.protected  # no CRC on the diagnostic frames


@pytest.mark.parametrize("name", NAMES)
def test_compiled_physical_packer_equals_the_generated_one(name: str) -> None:
    import numpy as np

    from dbc import kernel

    if not kernel.AVAILABLE:
        pytest.skip("numba is not installed")
    codec = default_codec()
    spec = codec.message(name)
    n = len(spec.signals)
    # the last signal from a constant, the others from the value vector
    sources = (*range(n - 1), 7.0)
    tx_i, tx_f = kernel.tx_layout(codec, (name,), (sources,))
    pack = codec.physical_packer(spec)
    rng = random.Random(name + "compiled")
    for counter in range(3000):
        values = np.array([rng.choice([
            rng.uniform(s.to_physical(s.raw_min) - 3 * s.scale,
                        s.to_physical(s.raw_max) + 3 * s.scale),
            s.to_physical(rng.randint(s.raw_min, s.raw_max))
            + rng.choice([0.0, 0.5, -0.5]) * s.scale,  # exact ties: round half to even
            rng.uniform(-1e6, 1e6)]) for s in spec.signals])
        expected = pack(*values[:n - 1].tolist(), 7.0, counter)
        out = np.zeros(8, np.uint8)
        kernel.pack_physical(tx_i, tx_f, 0, values, counter, out)
        assert bytes(out) == expected, (counter, values)


@pytest.mark.parametrize("name", NAMES)
def test_compiled_frame_functions_equal_the_interpreted_source(name: str) -> None:
    """pack_frame and check_frame compiled vs their own source run as plain Python."""
    import numpy as np

    from dbc import kernel as frame

    if not hasattr(frame.pack_frame, "py_func"):
        pytest.skip("numba is not installed or disabled")
    codec = default_codec()
    spec = codec.message(name)
    m = codec.row[spec.frame_id]
    rng = random.Random(name + "interpreted")
    for i in range(400):
        values = np.array([rng.choice([rng.uniform(-1e6, 1e6), float(rng.randint(
            s.raw_min - 3, s.raw_max + 3)), s.to_physical(rng.randint(s.raw_min, s.raw_max))
            + 0.5 * s.scale, float("nan"), float("inf")]) for s in spec.signals])
        for physical in (False, True):
            a = np.zeros(spec.length, np.uint8)
            b = np.zeros(spec.length, np.uint8)
            code_a = frame.pack_frame(codec.tx_i, codec.tx_f, m, values, i, a, physical)
            code_b = frame.pack_frame.py_func(codec.tx_i, codec.tx_f, m, values, i, b, physical)
            assert code_a == code_b and bytes(a) == bytes(b)
        data = bytes(rng.randrange(256) for _ in range(rng.choice([spec.length, 3, 9])))
        if rng.random() < 0.5 and len(data) == spec.length:
            buf = bytearray(data)
            codec.seal(spec, buf)
            data = bytes(buf)
        for checks in (False, True):
            a = np.zeros(len(spec.signals), np.int64)
            b = np.zeros(len(spec.signals), np.int64)
            assert (frame.check_frame(codec.tx_i, m, data, a, checks)
                    == frame.check_frame.py_func(codec.tx_i, m, data, b, checks))
            assert np.array_equal(a, b)
