"""The one codec both ends use: DBC frames <-> raw signal values.

The message and signal layout (start bit, length, sign, scale, offset,
minimum, maximum) comes from the DBC through cantools, which stays the
source of truth: tests check every message against ``cantools`` encode and
decode over its whole range.  For speed the codec packs and unpacks Intel
(little-endian) signals with integer shifts on ``int.from_bytes``; nothing
else in the project packs bytes.

Raw values are the integers on the wire (``physical = raw * scale +
offset``).  The TCU works on raw values; the plant uses the physical
helpers.  Alive counter and CRC (see :mod:`dbc.e2e`) are filled by
:meth:`Codec.pack_raw` and checked by :class:`dbc.receive.Receiver`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import cantools.database

from dbc import load_database
from dbc.e2e import COUNTER_MODULO, CRC_TABLE, CRC_TABLE16, crc_source, frame_crc, id_seed

#: result codes of a generated checker (:meth:`Codec.checker`)
CHECK_OK = 0
CHECK_LENGTH = 1
CHECK_CRC = 2
CHECK_RANGE = 3

Packer = Callable[..., bytes]
Checker = Callable[[bytes | bytearray, list[int]], int]


class EncodeError(ValueError):
    """A value cannot be put in a frame (unknown signal, not a number)."""


@dataclass(frozen=True, slots=True)
class SignalSpec:
    name: str
    start: int
    length: int
    signed: bool
    scale: float
    offset: float
    raw_min: int
    raw_max: int
    unit: str
    choices: Mapping[int, str] | None

    @property
    def mask(self) -> int:
        return (1 << self.length) - 1

    def to_physical(self, raw: int) -> float:
        return raw * self.scale + self.offset

    def to_raw(self, value: float) -> int:
        """Physical value to raw, rounded to nearest and saturated to the range."""
        raw = round((value - self.offset) / self.scale)
        if raw < self.raw_min:
            return self.raw_min
        if raw > self.raw_max:
            return self.raw_max
        return int(raw)


@dataclass(frozen=True, slots=True)
class MessageSpec:
    name: str
    frame_id: int
    length: int
    cycle_time_ms: int | None
    senders: tuple[str, ...]
    receivers: tuple[str, ...]
    #: the application signals, without CRC and counter, in DBC order
    signals: tuple[SignalSpec, ...]
    counter: SignalSpec | None
    crc: SignalSpec | None

    @property
    def protected(self) -> bool:
        return self.counter is not None and self.crc is not None

    def index(self, signal_name: str) -> int:
        for i, sig in enumerate(self.signals):
            if sig.name == signal_name:
                return i
        raise KeyError(f"{self.name} has no signal {signal_name}")


def _raw_bounds(sig: cantools.database.can.Signal) -> tuple[int, int]:
    lo_bits = -(1 << (sig.length - 1)) if sig.is_signed else 0
    hi_bits = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
    lo, hi = lo_bits, hi_bits
    if sig.minimum is not None:
        lo = max(lo, round((sig.minimum - sig.offset) / sig.scale))
    if sig.maximum is not None:
        hi = min(hi, round((sig.maximum - sig.offset) / sig.scale))
    return int(lo), int(hi)


def _signal_spec(sig: cantools.database.can.Signal) -> SignalSpec:
    if sig.byte_order != "little_endian":
        raise ValueError(f"signal {sig.name}: only Intel (little-endian) signals are supported")
    lo, hi = _raw_bounds(sig)
    choices = {int(k): str(v) for k, v in sig.choices.items()} if sig.choices else None
    return SignalSpec(
        name=sig.name,
        start=sig.start,
        length=sig.length,
        signed=sig.is_signed,
        scale=float(sig.scale),
        offset=float(sig.offset),
        raw_min=lo,
        raw_max=hi,
        unit=sig.unit or "",
        choices=choices,
    )


def _message_spec(msg: cantools.database.can.Message) -> MessageSpec:
    counter = crc = None
    signals = []
    for sig in msg.signals:
        spec = _signal_spec(sig)
        if sig.name == f"{msg.name}_Counter":
            counter = spec
        elif sig.name == f"{msg.name}_CRC":
            crc = spec
        else:
            signals.append(spec)
    if crc is not None and (crc.start != 0 or crc.length != 8):
        raise ValueError(f"{msg.name}: the CRC must be byte 0")
    if counter is not None and (counter.start != 8 or counter.length != 4):
        raise ValueError(f"{msg.name}: the alive counter must be bits 8..11")
    return MessageSpec(
        name=msg.name,
        frame_id=msg.frame_id,
        length=msg.length,
        cycle_time_ms=msg.cycle_time,
        senders=tuple(msg.senders),
        receivers=tuple(sorted({r for s in msg.signals for r in s.receivers})),
        signals=tuple(signals),
        counter=counter,
        crc=crc,
    )


class Codec:
    """Pack and unpack the DBC's frames on raw values."""

    def __init__(self, db: cantools.database.Database | None = None) -> None:
        self.db = db if db is not None else load_database()
        self.by_name: dict[str, MessageSpec] = {}
        self.by_id: dict[int, MessageSpec] = {}
        for msg in self.db.messages:
            spec = _message_spec(msg)
            self.by_name[spec.name] = spec
            self.by_id[spec.frame_id] = spec
        # per message: (start, mask, raw min, raw max) for packing
        self._pack_layout: dict[int, tuple[tuple[int, int, int, int], ...]] = {
            spec.frame_id: tuple((s.start, s.mask, s.raw_min, s.raw_max) for s in spec.signals)
            for spec in self.by_id.values()
        }
        # per message: tuple of (start, mask, signed, sign_bit) for fast unpacking
        self._layout: dict[int, tuple[tuple[int, int, bool, int], ...]] = {
            spec.frame_id: tuple(
                (s.start, s.mask, s.signed, 1 << (s.length - 1)) for s in spec.signals
            )
            for spec in self.by_id.values()
        }
        self._packers: dict[int, Packer] = {}
        self._checkers: dict[int, Checker] = {}
        self._physical_packers: dict[int, Packer] = {}

    def message(self, name: str) -> MessageSpec:
        try:
            return self.by_name[name]
        except KeyError:
            raise KeyError(f"no message {name!r} in the DBC") from None

    # -- packing ---------------------------------------------------------------
    def pack_raw(self, spec: MessageSpec, raws: Sequence[int], counter: int = 0) -> bytes:
        """Pack raw values (in ``spec.signals`` order), counter and CRC.

        Raw values are saturated to their DBC range: a sender never puts an
        out-of-range value on the bus.
        """
        value = 0
        for (start, mask, lo, hi), raw in zip(self._pack_layout[spec.frame_id], raws,
                                              strict=True):
            raw = int(raw)
            if raw < lo:
                raw = lo
            elif raw > hi:
                raw = hi
            value |= (raw & mask) << start
        if spec.counter is not None:
            value |= (counter % COUNTER_MODULO) << 8
        payload = bytearray(value.to_bytes(spec.length, "little"))
        if spec.crc is not None:
            payload[0] = frame_crc(spec.frame_id, payload)
        return bytes(payload)

    def pack_physical(
        self, spec: MessageSpec, values: Mapping[str, float], counter: int = 0
    ) -> bytes:
        """Pack physical values by signal name; missing signals are 0 raw."""
        unknown = set(values) - {s.name for s in spec.signals}
        if unknown:
            raise EncodeError(f"{spec.name} has no signal {sorted(unknown)[0]}")
        raws = [s.to_raw(float(values[s.name])) if s.name in values else 0 for s in spec.signals]
        return self.pack_raw(spec, raws, counter)

    @staticmethod
    def seal(spec: MessageSpec, payload: bytearray) -> None:
        """Recompute the CRC of an edited payload in place (fault injection, tests)."""
        if spec.crc is not None:
            payload[0] = frame_crc(spec.frame_id, payload)

    # -- editing packed frames (fault injection, tests) ---------------------------
    @staticmethod
    def corrupt_crc(spec: MessageSpec, payload: bytearray) -> None:
        """Invert the CRC byte in place: a frame that must fail its check."""
        if spec.crc is not None:
            payload[spec.crc.start // 8] ^= spec.crc.mask

    @classmethod
    def with_counter(cls, spec: MessageSpec, payload: bytearray, counter: int) -> None:
        """Set the alive counter in place and re-seal the CRC."""
        if spec.counter is not None:
            cls._set_bits(payload, spec.counter, counter % COUNTER_MODULO)
            cls.seal(spec, payload)

    @classmethod
    def with_raw(cls, spec: MessageSpec, payload: bytearray, signal: str, raw: int) -> None:
        """Set one signal's raw bits in place (no range check) and re-seal the CRC."""
        cls._set_bits(payload, spec.signals[spec.index(signal)], raw)
        cls.seal(spec, payload)

    @staticmethod
    def _set_bits(payload: bytearray, sig: SignalSpec, raw: int) -> None:
        value = int.from_bytes(payload, "little")
        value &= ~(sig.mask << sig.start)
        value |= (raw & sig.mask) << sig.start
        payload[:] = value.to_bytes(len(payload), "little")

    # -- generated per-message functions (the hot path) ---------------------------
    def packer(self, spec: MessageSpec) -> Packer:
        """``pack(raw0, ..., rawN, counter) -> bytes``: :meth:`pack_raw` for one message.

        Generated once per message as straight-line Python (saturation, shifts,
        counter, CRC with :data:`dbc.e2e.CRC_TABLE16`), about three times
        faster than the generic loop and byte-identical to it for integer raw
        values (a test checks every message over random values).  Raw values
        must be ``int``; the generic :meth:`pack_raw` also takes floats.
        """
        fn = self._packers.get(spec.frame_id)
        if fn is None:
            fn = self._packers[spec.frame_id] = _compile(_packer_source(spec), spec, "pack")
        return fn

    def physical_packer(self, spec: MessageSpec) -> Packer:
        """``pack(value0, ..., valueN, counter) -> bytes`` from physical values.

        Each value goes through :meth:`SignalSpec.to_raw` (round to nearest,
        saturate), written out per signal, then as :meth:`packer`: the same
        bytes as ``pack_raw(spec, [s.to_raw(v) ...], counter)``.
        """
        fn = self._physical_packers.get(spec.frame_id)
        if fn is None:
            fn = self._physical_packers[spec.frame_id] = _compile(
                _packer_source(spec, physical=True), spec, "pack")
        return fn

    def checker(self, spec: MessageSpec) -> Checker:
        """``check(data, out) -> code``: length, CRC and range checks with unpacking.

        Returns :data:`CHECK_OK` (the raw values are in ``out``), else
        :data:`CHECK_LENGTH`, :data:`CHECK_CRC` or :data:`CHECK_RANGE`, checked
        in that order; ``out`` is partly written on a failed range check.  The
        alive counter is left to :class:`dbc.receive.Receiver`.
        """
        fn = self._checkers.get(spec.frame_id)
        if fn is None:
            fn = self._checkers[spec.frame_id] = _compile(_checker_source(spec), spec, "check")
        return fn

    # -- unpacking ------------------------------------------------------------
    def unpack_raw(self, spec: MessageSpec, data: bytes | bytearray) -> list[int]:
        """Raw values in ``spec.signals`` order; no checks (see Receiver)."""
        value = int.from_bytes(data, "little")
        out = []
        for start, mask, signed, sign_bit in self._layout[spec.frame_id]:
            raw = (value >> start) & mask
            if signed and raw & sign_bit:
                raw -= mask + 1
            out.append(raw)
        return out

    def unpack_into(self, spec: MessageSpec, data: bytes | bytearray, out: list[int]) -> None:
        """Like :meth:`unpack_raw` but into a preallocated list."""
        value = int.from_bytes(data, "little")
        for i, (start, mask, signed, sign_bit) in enumerate(self._layout[spec.frame_id]):
            raw = (value >> start) & mask
            if signed and raw & sign_bit:
                raw -= mask + 1
            out[i] = raw

    @staticmethod
    def counter_of(spec: MessageSpec, data: bytes | bytearray) -> int:
        """The alive counter of a packed frame (-1 for a frame without one)."""
        if spec.counter is None:
            return -1
        return (int.from_bytes(data, "little") >> spec.counter.start) & spec.counter.mask

    def physical(self, spec: MessageSpec, raws: Sequence[int]) -> dict[str, float]:
        return {s.name: r * s.scale + s.offset for s, r in zip(spec.signals, raws, strict=True)}


def _crc_free(spec: MessageSpec) -> bool:
    """True when no application signal or counter touches the CRC byte."""
    if spec.crc is None:
        return True
    sigs = spec.signals + ((spec.counter,) if spec.counter is not None else ())
    return all(s.start >= 8 for s in sigs)


def _packer_source(spec: MessageSpec, physical: bool = False) -> str:
    args = [f"r{i}" for i in range(len(spec.signals))]
    lines = [f"def pack({', '.join([*args, 'counter'])}):"]
    terms = []
    for i, sig in enumerate(spec.signals):
        if physical:  # SignalSpec.to_raw, operation for operation
            shifted = f"(r{i} - {sig.offset!r})" if sig.offset != 0.0 else f"r{i}"
            scaled = f"{shifted} / {sig.scale!r}" if sig.scale != 1.0 else shifted
            lines.append(f"    r{i} = round({scaled})")
        lines.append(f"    if r{i} < {sig.raw_min}: r{i} = {sig.raw_min}")
        lines.append(f"    elif r{i} > {sig.raw_max}: r{i} = {sig.raw_max}")
        full = sig.raw_min >= 0 and sig.raw_max <= sig.mask
        terms.append(f"(r{i} << {sig.start})" if full else f"((r{i} & {sig.mask}) << {sig.start})")
    if spec.counter is not None:
        terms.append(f"((counter & {COUNTER_MODULO - 1}) << {spec.counter.start})")
    lines.append(f"    v = {' | '.join(terms) or '0'}")
    if spec.crc is not None and _crc_free(spec):
        lines.append(f"    b = v.to_bytes({spec.length}, 'little')")
        lines += ["    " + line for line in crc_source(id_seed(spec.frame_id), "b", spec.length)]
        lines.append(f"    return (v | crc).to_bytes({spec.length}, 'little')")
    elif spec.crc is not None:  # a layout the fast CRC does not cover: the generic one
        lines.append(f"    b = bytearray(v.to_bytes({spec.length}, 'little'))")
        lines.append(f"    b[0] = frame_crc({spec.frame_id}, b)")
        lines.append("    return bytes(b)")
    else:
        lines.append(f"    return v.to_bytes({spec.length}, 'little')")
    return "\n".join(lines) + "\n"


def _checker_source(spec: MessageSpec) -> str:
    lines = ["def check(data, out):", f"    if len(data) != {spec.length}: return {CHECK_LENGTH}"]
    if spec.crc is not None:
        lines += ["    " + line for line in crc_source(id_seed(spec.frame_id), "data", spec.length)]
        lines.append(f"    if data[0] != crc: return {CHECK_CRC}")
    lines.append("    w = int.from_bytes(data, 'little')")
    for i, sig in enumerate(spec.signals):
        lines.append(f"    v = (w >> {sig.start}) & {sig.mask}")
        lo_bits = -(1 << (sig.length - 1)) if sig.signed else 0
        hi_bits = (1 << (sig.length - 1)) - 1 if sig.signed else sig.mask
        if sig.signed:
            lines.append(f"    if v & {1 << (sig.length - 1)}: v -= {sig.mask + 1}")
        tests = []
        if sig.raw_min > lo_bits:
            tests.append(f"v < {sig.raw_min}")
        if sig.raw_max < hi_bits:
            tests.append(f"v > {sig.raw_max}")
        if tests:
            lines.append(f"    if {' or '.join(tests)}: return {CHECK_RANGE}")
        lines.append(f"    out[{i}] = v")
    lines.append(f"    return {CHECK_OK}")
    return "\n".join(lines) + "\n"


def _compile(source: str, spec: MessageSpec, kind: str) -> Callable[..., Any]:
    namespace: dict[str, Any] = {"T8": CRC_TABLE, "T16": CRC_TABLE16, "frame_crc": frame_crc}
    exec(compile(source, f"<dbc.codec {kind} {spec.name}>", "exec"), namespace)  # noqa: S102
    fn = namespace[kind]
    fn.__doc__ = f"Generated {kind} for {spec.name} (0x{spec.frame_id:X}):\n\n{source}"
    return fn


@lru_cache(maxsize=1)
def default_codec() -> Codec:
    """The codec for the shipped DBC (built once)."""
    return Codec()
