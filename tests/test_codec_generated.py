"""The generated per-message packers and checkers equal the generic codec.

``Codec.packer`` / ``physical_packer`` / ``checker`` are the hot path of the
SIL and the nodes; ``pack_raw`` / ``to_raw`` / ``unpack_raw`` + ``frame_crc``
are the reference they must equal byte for byte and code for code, over
every message of the DBC, in-range and out-of-range values, every counter,
corrupted CRCs, wrong lengths and random payloads.
"""

from __future__ import annotations

import random

import pytest

from dbc import load_database
from dbc.codec import CHECK_CRC, CHECK_LENGTH, CHECK_OK, CHECK_RANGE, Codec, default_codec
from dbc.e2e import CRC_TABLE, CRC_TABLE16, crc_source, frame_crc, id_seed

NAMES = [m.name for m in load_database().messages]


def test_two_byte_table_is_two_single_byte_steps() -> None:
    rng = random.Random(3)
    for _ in range(2000):
        reg, x, b = rng.randrange(256), rng.randrange(256), rng.randrange(256)
        assert CRC_TABLE16[((reg ^ x) << 8) | b] == CRC_TABLE[CRC_TABLE[reg ^ x] ^ b]


@pytest.mark.parametrize("length", range(0, 9))
def test_generated_crc_equals_frame_crc_for_every_length(length: int) -> None:
    rng = random.Random(length)
    source = "\n".join(["def f(data):", *("    " + s for s in crc_source(
        id_seed(0x123), "data", length)), "    return crc"])
    namespace = {"T8": CRC_TABLE, "T16": CRC_TABLE16}
    exec(source, namespace)  # noqa: S102
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(length))
        assert namespace["f"](data) == frame_crc(0x123, data)


def _reference_check(codec: Codec, spec, data: bytes) -> tuple[int, list[int] | None]:  # type: ignore[no-untyped-def]
    if len(data) != spec.length:
        return CHECK_LENGTH, None
    if spec.crc is not None and data[0] != frame_crc(spec.frame_id, data):
        return CHECK_CRC, None
    raws = codec.unpack_raw(spec, data)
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
    assert CHECK_OK in seen and CHECK_CRC in seen and CHECK_LENGTH in seen


def test_generated_source_is_kept_for_reading() -> None:
    codec = default_codec()
    spec = codec.message("TCU_Command")
    assert "def pack(r0, r1, r2, r3, counter):" in (codec.packer(spec).__doc__ or "")
    assert "def check(data, out):" in (codec.checker(spec).__doc__ or "")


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
        assert kernel.pack(tx_i, tx_f, 0, values, counter) == expected, (counter, values)
