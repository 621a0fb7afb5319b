"""The one codec both ends use: DBC frames <-> raw signal values.

The message and signal layout (start bit, length, sign, scale, offset,
minimum, maximum) comes from the DBC through cantools, which stays the
source of truth: tests check every message against ``cantools`` encode and
decode over its whole range.  Packing, checking and unpacking of Intel
(little-endian) signals is :mod:`dbc.kernel`, written once in the subset of
Python numba compiles; the methods here are thin wrappers over it, and
nothing else in the project packs bytes.

Raw values are the integers on the wire (``physical = raw * scale +
offset``).  The TCU works on raw values; the plant uses the physical
helpers.  Alive counter and CRC (see :mod:`dbc.e2e`) are filled by
:meth:`Codec.pack_raw` and checked by :class:`dbc.receive.Receiver`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache

import cantools.database
import numpy as np

from dbc import kernel as _frame
from dbc import load_database
from dbc.kernel import CHECK_CRC, CHECK_LENGTH, CHECK_OK, CHECK_RANGE  # noqa: F401 (re-exported)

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
        """Physical value to raw, rounded half to even and saturated to the range."""
        x = (value - self.offset) / self.scale
        return int(_frame.to_raw(x, self.raw_min, self.raw_max)) if math.isfinite(x) else round(x)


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


def _raise_not_finite(code: int) -> None:
    """Raise what ``round()`` raises for a value that is not finite (:func:`pack_frame`'s code)."""
    if code:
        round(float("nan") if code == _frame.PACK_NAN else float("inf"))


class Codec:
    """Pack and unpack the DBC's frames on raw values (see :mod:`dbc.kernel`)."""

    def __init__(self, db: cantools.database.Database | None = None) -> None:
        self.db = db if db is not None else load_database()
        self.by_name: dict[str, MessageSpec] = {}
        self.by_id: dict[int, MessageSpec] = {}
        for msg in self.db.messages:
            spec = _message_spec(msg)
            self.by_name[spec.name] = spec
            self.by_id[spec.frame_id] = spec
        specs = list(self.by_id.values())
        #: every message's layout (:func:`dbc.kernel.layout`), signals from values 0..n-1
        self.tx_i, self.tx_f = _frame.layout(
            specs, [tuple(range(len(spec.signals))) for spec in specs])
        #: the layout row of each frame ID
        self.row: dict[int, int] = {spec.frame_id: m for m, spec in enumerate(specs)}
        self._packers: dict[tuple[int, bool], Packer] = {}
        self._checkers: dict[int, Checker] = {}

    def message(self, name: str) -> MessageSpec:
        try:
            return self.by_name[name]
        except KeyError:
            raise KeyError(f"no message {name!r} in the DBC") from None

    # -- packing ---------------------------------------------------------------
    def _pack(self, spec: MessageSpec, values: Sequence[float], counter: int,
              physical: bool) -> bytes:
        if len(values) != len(spec.signals):
            raise ValueError(f"{spec.name}: {len(spec.signals)} values expected, "
                             f"got {len(values)}")
        out = np.empty(spec.length, dtype=np.uint8)
        _raise_not_finite(_frame.pack_frame(self.tx_i, self.tx_f, self.row[spec.frame_id],
                                            np.array(values, dtype=np.float64), counter, out,
                                            physical))
        return out.tobytes()

    def pack_raw(self, spec: MessageSpec, raws: Sequence[int], counter: int = 0) -> bytes:
        """Pack raw values (in ``spec.signals`` order), counter and CRC.

        Raw values are saturated to their DBC range: a sender never puts an
        out-of-range value on the bus.
        """
        return self._pack(spec, raws, counter, False)

    def pack_physical(
        self, spec: MessageSpec, values: Mapping[str, float], counter: int = 0
    ) -> bytes:
        """Pack physical values by signal name; missing signals are 0 raw."""
        unknown = set(values) - {s.name for s in spec.signals}
        if unknown:
            raise EncodeError(f"{spec.name} has no signal {sorted(unknown)[0]}")
        # a missing signal at its offset: 0 raw
        return self._pack(spec, [float(values[s.name]) if s.name in values else s.offset
                                 for s in spec.signals], counter, True)

    def packer(self, spec: MessageSpec) -> Packer:
        """``pack(raw0, ..., rawN, counter) -> bytes``: :meth:`pack_raw` for one message."""
        return self._packer(spec, False)

    def physical_packer(self, spec: MessageSpec) -> Packer:
        """``pack(value0, ..., valueN, counter) -> bytes`` from physical values: each
        rounded half to even and saturated (:meth:`SignalSpec.to_raw`), then packed."""
        return self._packer(spec, True)

    def _packer(self, spec: MessageSpec, physical: bool) -> Packer:
        fn = self._packers.get((spec.frame_id, physical))
        if fn is None:
            def fn(*args: float) -> bytes:
                return self._pack(spec, args[:-1], int(args[-1]), physical)

            self._packers[(spec.frame_id, physical)] = fn
        return fn

    def checker(self, spec: MessageSpec) -> Checker:
        """``check(data, out) -> code``: length, CRC and range checks with unpacking.

        Returns :data:`CHECK_OK` (the raw values are in ``out``), else
        :data:`CHECK_LENGTH`, :data:`CHECK_CRC` or :data:`CHECK_RANGE`, checked
        in that order.  The alive counter is left to
        :class:`dbc.receive.Receiver`.
        """
        fn = self._checkers.get(spec.frame_id)
        if fn is None:
            tx_i, m, buf = self.tx_i, self.row[spec.frame_id], np.zeros(len(spec.signals), np.int64)

            def fn(data: bytes | bytearray, out: list[int]) -> int:
                code = int(_frame.check_frame(tx_i, m, data, buf, True))
                if code == CHECK_OK:
                    out[:] = buf.tolist()
                return code

            self._checkers[spec.frame_id] = fn
        return fn

    # -- editing packed frames (fault injection, tests) ---------------------------
    # (dbc.kernel's editing kernels, which the lock-step lane's fault filter runs too)
    def _edit(self, spec: MessageSpec, payload: bytearray) -> tuple[int, np.ndarray]:
        return self.row[spec.frame_id], np.frombuffer(payload, dtype=np.uint8)

    def seal(self, spec: MessageSpec, payload: bytearray) -> None:
        """Recompute the CRC of an edited payload in place (fault injection, tests)."""
        _frame.seal_frame(self.tx_i, *self._edit(spec, payload))

    def corrupt_crc(self, spec: MessageSpec, payload: bytearray) -> None:
        """Invert the CRC byte in place: a frame that must fail its check."""
        _frame.corrupt_crc(self.tx_i, *self._edit(spec, payload))

    def with_counter(self, spec: MessageSpec, payload: bytearray, counter: int) -> None:
        """Set the alive counter in place and re-seal the CRC."""
        _frame.set_counter(self.tx_i, *self._edit(spec, payload), counter)

    def with_raw(self, spec: MessageSpec, payload: bytearray, signal: str, raw: int) -> None:
        """Set one signal's raw bits in place (no range check) and re-seal the CRC."""
        m, data = self._edit(spec, payload)
        _frame.set_signal_raw(self.tx_i, m, spec.index(signal), data, int(raw))

    # -- unpacking ------------------------------------------------------------
    def unpack_raw(self, spec: MessageSpec, data: bytes | bytearray) -> list[int]:
        """Raw values in ``spec.signals`` order; no checks (see Receiver)."""
        out = np.zeros(len(spec.signals), dtype=np.int64)
        _frame.check_frame(self.tx_i, self.row[spec.frame_id], bytes(data), out, False)
        return out.tolist()

    def unpack_into(self, spec: MessageSpec, data: bytes | bytearray, out: list[int]) -> None:
        """Like :meth:`unpack_raw` but into a preallocated list."""
        out[:] = self.unpack_raw(spec, data)

    @staticmethod
    def counter_of(spec: MessageSpec, data: bytes | bytearray) -> int:
        """The alive counter of a packed frame (-1 for a frame without one)."""
        if spec.counter is None:
            return -1
        return int(_frame.get_bits(bytes(data), spec.counter.start, spec.counter.length))

    def physical(self, spec: MessageSpec, raws: Sequence[int]) -> dict[str, float]:
        return {s.name: r * s.scale + s.offset for s, r in zip(spec.signals, raws, strict=True)}


@lru_cache(maxsize=1)
def default_codec() -> Codec:
    """The codec for the shipped DBC (built once)."""
    return Codec()
