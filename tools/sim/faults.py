"""Fault injection between the plant and the bus (``cvtbench sim --fault``).

Syntax ``KIND@START-END[:ARG]``, times in simulated seconds, repeatable:

==========  ======================================================================
silence     plant frames stop
drop:P      each plant frame is lost with probability P (seeded)
delay:MS    each plant frame is held back MS milliseconds (released at the first
            10 ms tick at or after its due time, timestamped then)
crc         the CRC byte is inverted
counter     the alive counter is frozen at its value when the fault starts
            (CRC recomputed, so only the counter check can catch it)
range       a signal of each 10 ms frame is set above its DBC maximum (CRC
            recomputed): PedalPosition, ActualRatio
dlc         frames are cut to 4 bytes
babble:HZ   HZ extra frames per second with IDs unknown to the DBC, most of them
            higher priority (lower ID) than any real frame
value:S=X   signal S (``OutputSpeed`` or ``Message.Signal``) of the plant's frames
            set to the physical value X: plausible-looking, CRC and counter valid
stuck:S     signal S frozen at its value when the fault starts (CRC and counter
            valid)
scale:S=F   signal S multiplied by F (0 <= F <= 10, e.g. 0.6 or 1.5) in every
            frame: the true value's fraction or multiple, following it (CRC and
            counter valid; clipped to the DBC's range)
replay:S    each plant frame replaced by the one of the same ID sent S seconds
            earlier, its alive counter included (CRC valid: it is that frame)
spoof:M.S=X[,S=Y...]
            a third node puts frames of message M (any DBC message with a
            sender, TCU's or the plant's) on the bus right after each genuine
            one: the genuine frame's signals with S set to X (physical), the
            genuine counter + 1 and a valid CRC; with SecOC on, a secured
            message's forged frame is followed by a forged authenticator (the
            genuine one's freshness and MAC, linked to the forged frame: the
            best a node without the key can send)
spoof:R     the short form of ``spoof:TCU_Command.RatioCommand=R``
==========  ======================================================================

``value``, ``stuck``, ``scale`` and ``replay`` pass every receive check by design: only
the TCU's plausibility checks (:func:`ecu.core.supervise`) can catch them.
``spoof`` is sent by :meth:`FaultInjector.inject` after the TCU's frames (the
SIL puts it on the bus as a third sender, seen by the plant and the TCU): a
spoofed TCU message is the TCU's own ID from someone else (``own_id``) and a
second sender at the plant (``early``), a spoofed plant message the other way
round (docs/SECURITY.md: what each end does).

Seeded with ``--seed``: the same command gives the same faults.  Only
frames are changed; the plant and the TCU run as they are.
"""

from __future__ import annotations

import math
import random
import re
from dataclasses import dataclass
from typing import Any

import can
import numpy as np

from cvtbase.bounds import MAX_DURATION_S, MAX_FRAME_RATE_HZ
from cvtbase.errors import InputError
from cvtbase.jit import bound
from dbc.codec import Codec, default_codec
from tools.sim import fault_kernel
from tools.sim.fault_kernel import (
    FT_ROW,
    I_HELD,
    MT_N,
    N_FLOATS,
    N_INTS,
    filter_idle,
    filter_room,
    filter_tick,
    spoof_tick,
)

KINDS_WITH_ARG = {"drop": float, "delay": float, "babble": float, "value": str, "stuck": str,
                  "scale": str, "replay": float, "spoof": float}
KINDS = ("silence", "drop", "delay", "crc", "counter", "range", "dlc", "babble", "value",
         "stuck", "scale", "replay", "spoof")
#: the largest factor of ``scale``
SCALE_MAX = 10.0
#: the plant frames a replay keeps (10 ms each): up to 120 s back
REPLAY_MAX_S = 120.0
_SYNTAX = re.compile(r"^([a-z]+)@([0-9.]+)-([0-9.]+)(?::(.+))?$")
#: frame -> signal set out of range by the ``range`` fault
RANGE_TARGETS = {"PLANT_Driver": "PedalPosition", "PLANT_Powertrain": "ActualRatio"}
#: IDs used by ``babble``: none of them in the DBC
BABBLE_IDS = (0x000, 0x001, 0x010, 0x05F, 0x09F, 0x200, 0x7FF)
#: the kinds that change a frame where it is (:func:`tools.sim.fault_kernel.mutate_frame`)
MUTATE_KINDS = ("crc", "counter", "range", "dlc", "value", "stuck", "scale")
assert BABBLE_IDS == tuple(fault_kernel.BABBLE_IDS.tolist())
assert KINDS.index("babble") == fault_kernel.K_BABBLE and KINDS.index("spoof") == fault_kernel.K_SPOOF


@dataclass(frozen=True)
class Fault:
    kind: str
    start_s: float
    end_s: float
    arg: float | None = None
    #: ``value`` / ``stuck``: the signal (``Message.Signal``)
    signal: str | None = None
    #: ``spoof``: the message and its signals set, ``(("Message.Signal", X), ...)``
    spoof: tuple[tuple[str, float], ...] = ()

    def active(self, now_s: float) -> bool:
        return self.start_s <= now_s < self.end_s


def parse_fault(text: str, where: str = "faults") -> Fault:
    """One fault from its ``KIND@START-END[:ARG]`` text; an error names ``where`` it came
    from (``--fault`` on the command line, ``faults`` in the API)."""
    m = _SYNTAX.match(text.strip())
    if not m:
        raise InputError(
            f"{where} {text!r}: expected KIND@START-END[:ARG], e.g. silence@10-11 or drop@5-20:0.2"
        )
    kind, start, end, arg = m.group(1), m.group(2), m.group(3), m.group(4)
    if kind not in KINDS:
        raise InputError(f"{where} {text!r}: unknown kind {kind!r} (known: {', '.join(KINDS)})")
    try:
        start_s, end_s = float(start), float(end)
    except ValueError:
        raise InputError(f"{where} {text!r}: START and END must be seconds") from None
    if not end_s > start_s:
        raise InputError(f"{where} {text!r}: END must be after START")
    value: float | None = None
    signal: str | None = None
    if kind in KINDS_WITH_ARG:
        if arg is None:
            raise InputError(f"{where} {text!r}: {kind} needs :ARG")
        if kind == "spoof" and not re.fullmatch(r"[-+0-9.eE]+", arg):  # not RATIO
            spoof = _spoof_signals(text, arg, where)
            check_fault_bounds(text, kind, start_s, end_s, None, where)
            return Fault(kind, start_s, end_s, None, None, spoof)
        if kind in ("value", "stuck", "scale"):
            name, eq, number = arg.partition("=")
            signal = _plant_signal(text, name, where)
            if (kind != "stuck") != bool(eq):
                raise InputError(f"{where} {text!r}: expected " + (
                    "stuck:SIGNAL" if kind == "stuck" else f"{kind}:SIGNAL=X"))
            arg = "0" if kind == "stuck" else number
        try:
            value = float(arg)
        except ValueError:
            raise InputError(f"{where} {text!r}: ARG must be a number, got {arg!r}") from None
        if value != value or value in (float("inf"), float("-inf")):
            raise InputError(f"{where} {text!r}: ARG must be finite")
        if kind == "value" and signal is not None:
            lo, hi = _signal_range(signal)
            if not lo <= value <= hi:
                raise InputError(f"{where} {text!r}: {signal} carries {lo:g}..{hi:g} "
                                 f"(the DBC's range), got {value:g}")
        if kind == "scale" and not 0.0 <= value <= SCALE_MAX:
            raise InputError(f"{where} {text!r}: scale needs 0 <= F <= {SCALE_MAX:g}")
        if kind == "replay" and not 0.0 < value <= REPLAY_MAX_S:
            raise InputError(f"{where} {text!r}: replay needs 0 < S <= {REPLAY_MAX_S:g}")
        if kind == "replay" and value > start_s:
            raise InputError(f"{where} {text!r}: nothing was sent {value:g} s before START")
        if kind == "spoof" and not 0.0 <= value <= 5.0:
            raise InputError(f"{where} {text!r}: spoof ratio must be 0..5")
        if kind == "drop" and not 0.0 <= value <= 1.0:
            raise InputError(f"{where} {text!r}: drop probability must be 0..1")
        if kind in ("delay", "babble") and not value > 0:
            raise InputError(f"{where} {text!r}: {kind} needs a positive ARG")
    elif arg is not None:
        raise InputError(f"{where} {text!r}: {kind} takes no :ARG")
    check_fault_bounds(text, kind, start_s, end_s, value, where)
    spoof = (("TCU_Command.RatioCommand", value or 0.0),) if kind == "spoof" else ()
    return Fault(kind, start_s, end_s, value, signal, spoof)


def _spoof_signals(text: str, arg: str, where: str) -> tuple[tuple[str, float], ...]:
    """``MESSAGE.SIGNAL=X[,SIGNAL=Y...]`` of ``spoof``: the signals, checked against the
    DBC (a message someone sends, its signals, each value within the signal's range)."""
    codec = default_codec()
    head, _, rest = arg.partition(".")
    try:
        spec = codec.message(head)
    except KeyError:
        raise InputError(f"{where} {text!r}: no message {head!r} in the DBC (expected "
                         "spoof:MESSAGE.SIGNAL=X[,SIGNAL=Y...])") from None
    if not spec.senders or not spec.signals:
        raise InputError(f"{where} {text!r}: {spec.name} has no sender or signals to spoof")
    out: list[tuple[str, float]] = []
    for item in rest.split(","):
        name, eq, number = item.partition("=")
        name = name.strip()
        if not eq or not name:
            raise InputError(f"{where} {text!r}: expected spoof:MESSAGE.SIGNAL=X[,SIGNAL=Y...]")
        if name not in {s.name for s in spec.signals}:
            raise InputError(f"{where} {text!r}: {spec.name} has no signal {name!r} (it has: "
                             f"{', '.join(s.name for s in spec.signals)})")
        try:
            x = float(number)
        except ValueError:
            raise InputError(f"{where} {text!r}: {name} needs a number, got {number!r}") from None
        full = f"{spec.name}.{name}"
        if not math.isfinite(x):
            raise InputError(f"{where} {text!r}: {name} must be a finite number")
        lo, hi = _signal_range(full)
        if not lo <= x <= hi:
            raise InputError(f"{where} {text!r}: {full} carries {lo:g}..{hi:g} "
                             f"(the DBC's range), got {number}")
        out.append((full, x))
    return tuple(out)


def _plant_signal(text: str, name: str, where: str = "faults") -> str:
    """``Message.Signal`` of a signal in a plant frame, for ``value`` and ``stuck``."""
    from dbc.binding import BindingError, resolve  # start-up: not for `import cvtbench`

    try:
        spec, i = resolve(default_codec(), name)
    except BindingError as exc:
        raise InputError(f"{where} {text!r}: {exc}") from None
    if "PLANT" not in spec.senders:
        raise InputError(f"{where} {text!r}: {spec.name} is not a plant frame")
    return f"{spec.name}.{spec.signals[i].name}"


def _signal_range(signal: str) -> tuple[float, float]:
    """The physical range ``Message.Signal`` carries (its DBC [min|max])."""
    codec = default_codec()
    message, _, name = signal.partition(".")
    spec = codec.message(message)
    sig = spec.signals[spec.index(name)]
    ends = (sig.to_physical(sig.raw_min), sig.to_physical(sig.raw_max))
    return min(ends), max(ends)


#: input bounds of a fault (issue 12): a babble rate a CAN bus can carry, a
#: delay under the receive timeouts' scale, times within a run
MAX_DELAY_MS = 10_000.0


def check_fault_bounds(text: str, kind: str, start_s: float, end_s: float,
                       value: float | None, where: str = "faults") -> None:
    if not (math.isfinite(start_s) and math.isfinite(end_s)) or start_s < 0 \
            or end_s > MAX_DURATION_S:
        raise InputError(f"{where} {text!r}: START and END must lie in 0..{MAX_DURATION_S:g} s")
    if value is not None and not math.isfinite(value):
        raise InputError(f"{where} {text!r}: ARG must be a finite number")
    if kind == "babble" and value is not None and value > MAX_FRAME_RATE_HZ:
        raise InputError(f"{where} {text!r}: babble rate over {MAX_FRAME_RATE_HZ:g} Hz, more "
                         "frames than a 1 Mbit/s CAN bus carries")
    if kind == "delay" and value is not None and value > MAX_DELAY_MS:
        raise InputError(f"{where} {text!r}: delay over {MAX_DELAY_MS:g} ms")


#: a replay fault's window for :meth:`FaultInjector.quiet_ticks` starts this much more
#: than the longest reach back before its start (the frames kept are those of the
#: last reach + 0.1 s: from here on the history is the same as a run's kept throughout)
REPLAY_LEAD_S = 0.2
#: the kinds the lock-step lane's compiled call applies itself (:meth:`FaultInjector.call_ticks`):
#: every one
CALL_KINDS = KINDS


def _ticks_before(t_us: int, period_us: int, begin_s: float, end_s: float, n: int) -> int:
    """Of the ``n`` ticks after ``t_us``, how many come before the first one at a time
    ``now_s`` with ``begin_s <= now_s < end_s`` (all ``n`` if none is)."""
    def at(k: int) -> float:
        return (t_us + k * period_us) / 1e6

    if at(1) >= end_s:
        return n
    k = max(1, math.ceil((begin_s * 1e6 - t_us) / period_us))
    while k > 1 and at(k - 1) >= begin_s:  # (the float comparisons decide, as in active())
        k -= 1
    while at(k) < begin_s:
        k += 1
    if k > n or at(k) >= end_s:
        return n
    return k - 1


class FaultInjector:
    """A frame filter for :func:`tools.sim.sil.run_sil`: :meth:`process` puts a tick's
    plant frames through the faults (:func:`tools.sim.fault_kernel.filter_tick`, on this
    filter's arrays, as the lock-step lane's compiled call does), :meth:`inject` adds a
    spoofing third sender's frames."""

    # the arrays of tools.sim.fault_kernel's module doc (made by _arrays)
    held_t: np.ndarray
    held_i: np.ndarray
    held_d: np.ndarray
    hist_t: np.ndarray
    hist_d: np.ndarray
    hist_i: np.ndarray
    in_i: np.ndarray
    in_d: np.ndarray
    in_t: np.ndarray
    out_i: np.ndarray
    out_d: np.ndarray
    src_i: np.ndarray
    src_d: np.ndarray
    sp_i: np.ndarray
    sp_d: np.ndarray
    values: np.ndarray

    def __init__(self, faults: list[Fault], seed: int = 1, codec: Codec | None = None) -> None:
        self.faults = faults
        self.codec = codec = codec or default_codec()
        self.counts = {kind: 0 for kind in KINDS}
        n = len(faults)
        #: the faults (fault_kernel's module doc): each one's kind's code, its start, end
        #: and argument, its target
        self.kinds = np.array([KINDS.index(f.kind) for f in faults], dtype=np.int64)
        self.times = np.array([(f.start_s, f.end_s, f.arg or 0.0) for f in faults],
                              dtype=np.float64).reshape(n, 3)
        self.targets = np.full((n, 3), -1, dtype=np.int64)
        for j, fault in enumerate(faults):
            if fault.kind in ("value", "stuck", "scale"):
                message, _, name = (fault.signal or "").partition(".")
                spec = codec.message(message)
                i = spec.index(name)
                raw = spec.signals[i].to_raw(fault.arg or 0.0) if fault.kind == "value" else 0
                self.targets[j] = (codec.row[spec.frame_id], i, raw)
        assert FT_ROW == 0
        #: per codec row, the signal ``range`` sets (-1: none)
        self.range_signal = np.full(len(codec.row), -1, dtype=np.int64)
        for name, signal in RANGE_TARGETS.items():
            spec = codec.message(name)
            self.range_signal[codec.row[spec.frame_id]] = spec.index(signal)
        #: what the faults keep: per codec row the frozen counter (``counter``; -1: none
        #: yet), then ``stuck``'s value taken (1) and the value
        self.state = np.full((n, len(codec.row) + 2), -1, dtype=np.int64)
        self.state[:, -2:] = 0
        #: the generator (random.Random(seed)'s state: fault_kernel.mt_next)
        self.mt = np.array(random.Random(seed).getstate()[1], dtype=np.int64)
        assert self.mt.shape == (MT_N + 1,)
        self.fs = np.zeros(N_FLOATS)
        self.fs[fault_kernel.F_LAST] = np.nan
        self.ints = np.zeros(N_INTS, dtype=np.int64)
        #: replay: how long the frames sent are kept (the longest reach back)
        self._keep = max((f.arg or 0.0 for f in faults if f.kind == "replay"), default=0.0)
        self.hits = np.zeros(n, dtype=np.int64)
        #: spoof: per fault its message's ID and its authenticator's (-1: none, or not a
        #: spoof), and each signal's raw value to set (fault_kernel.LEFT: left)
        self.spoof_i = np.full((n, 2), -1, dtype=np.int64)
        self.spoof_raw = np.full((n, max(len(spec.signals) for spec in codec.by_id.values())),
                                 fault_kernel.LEFT, dtype=np.int64)
        #: each 11-bit ID's codec row (-1: not in the DBC)
        self.id_rows = np.full(2048, -1, dtype=np.int64)
        for frame_id, m in codec.row.items():
            if frame_id < 2048:
                self.id_rows[frame_id] = m
        from dbc.secoc import SECURED  # start-up: not for `import cvtbench`

        for j, fault in enumerate(faults):
            if fault.kind != "spoof" or not fault.spoof:
                continue
            spec = self.codec.message(fault.spoof[0][0].partition(".")[0])
            for name, x in fault.spoof:
                i = spec.index(name.partition(".")[2])
                self.spoof_raw[j, i] = spec.signals[i].to_raw(x)
            auth = SECURED.get(spec.name)
            self.spoof_i[j] = (spec.frame_id, self.codec.message(auth).frame_id if auth else -1)
        #: the plant frames last put on the bus (a spoofed plant message follows them)
        self._plant_sent: list[can.Message] = []
        # the held frames', the history's and a tick's frames' arrays (grown as needed:
        # _room), and the kernels bound to them (at the first tick: _bind)
        delays = [f.arg or 0.0 for f in faults if f.kind == "delay"]
        self._arrays(held=max(16, sum(8 * (math.ceil(ms / 10.0) + 2) for ms in delays)),
                     kept=math.ceil((self._keep + 0.1) / 0.01) + 8 if self._keep else 1,
                     frames=16, out=256)

    def _arrays(self, held: int, kept: int, frames: int, out: int) -> None:
        """The arrays of fault_kernel's module doc with room for ``held`` frames held back,
        ``kept`` per message in the history, ``frames`` a tick in and ``out`` out, what
        they hold kept; :attr:`version` counts each new set (the lock-step lane binds them)."""
        old = getattr(self, "version", None)
        rows = len(self.codec.row)
        held_t, held_i, held_d = np.zeros(held), np.zeros((held, 2), dtype=np.int64), \
            np.zeros((held, 8), dtype=np.uint8)
        hist_t, hist_d = np.zeros((rows, kept)), np.zeros((rows, kept, 9), dtype=np.uint8)
        hist_i = np.zeros((rows, 2), dtype=np.int64)
        if old is not None:  # what is kept, kept: the held frames, each ring oldest first
            n_held = int(self.ints[I_HELD])
            held_t[:n_held], held_i[:n_held], held_d[:n_held] = \
                self.held_t[:n_held], self.held_i[:n_held], self.held_d[:n_held]
            cap = self.hist_t.shape[1]
            for row, (first, count) in enumerate(self.hist_i.tolist()):
                at = (first + np.arange(count)) % cap
                hist_t[row, :count], hist_d[row, :count] = self.hist_t[row, at], \
                    self.hist_d[row, at]
                hist_i[row] = (0, count)
        self.held_t, self.held_i, self.held_d = held_t, held_i, held_d
        self.hist_t, self.hist_d, self.hist_i = hist_t, hist_d, hist_i
        self.in_i, self.in_d, self.in_t = np.zeros((frames, 3), dtype=np.int64), \
            np.zeros((frames, 8), dtype=np.uint8), np.zeros(frames)
        self.out_i, self.out_d = np.zeros((out, 3), dtype=np.int64), \
            np.zeros((out, 8), dtype=np.uint8)
        # the lock-step lane's third sender (spoof_tick): a tick's frames sent, its own
        spoofs = max(1, sum(1 for f in self.faults if f.kind == "spoof"))
        self.src_i, self.src_d = np.zeros((out + 16, 2), dtype=np.int64), \
            np.zeros((out + 16, 8), dtype=np.uint8)
        self.sp_i, self.sp_d = np.zeros((spoofs * (out + 16), 2), dtype=np.int64), \
            np.zeros((spoofs * (out + 16), 8), dtype=np.uint8)
        self.values = np.zeros(self.spoof_raw.shape[1])
        self.version = getattr(self, "version", -1) + 1
        self._tick: Any = None
        self._room: Any = None
        self._idle: Any = None

    def tables(self) -> tuple[Any, ...]:
        """:func:`tools.sim.fault_kernel.filter_tick`'s arguments up to ``hits`` (the
        faults, the codec, the state): the lock-step lane's call takes them too."""
        return (self.kinds, self.times, self.targets, self.range_signal, self.state,
                self.codec.tx_i, self.codec.tx_f, self._keep, self.mt, self.fs, self.ints,
                self.held_t, self.held_i, self.held_d, self.hist_t, self.hist_d, self.hist_i,
                self.hits)

    def kept(self) -> tuple[np.ndarray, ...]:
        """The arrays :func:`~tools.sim.fault_kernel.filter_tick` changes but for the
        history's rings (only appended to: their indexes are among these), to put back."""
        return (self.state, self.mt, self.fs, self.ints, self.held_t, self.held_i,
                self.held_d, self.hist_i, self.hits)

    def rng_state(self) -> tuple[int, tuple[int, ...], None]:
        """The generator's state as ``random.Random.getstate`` gives it."""
        return (3, tuple(self.mt.tolist()), None)

    def quiet_ticks(self, t_us: int, period_us: int, limit: int) -> int:
        """How many of the ``limit`` ticks after the one at ``t_us`` (every ``period_us``)
        this filter passes unchanged with nothing of its own to keep, so that the
        lock-step lane's compiled call (:mod:`tools.sim.lockstep_kernel`) may run them
        without it (with SecOC): none while a delayed frame waits; else the ticks before
        the first one in a fault's window, a replay fault's window taken from
        :data:`REPLAY_LEAD_S` more than the longest reach back before its start (the
        plant frames it may replay are remembered from then on).  Each tick's time is
        compared as :meth:`Fault.active` compares it."""
        if self.ints[I_HELD]:
            return 0
        return self._out_of_reach(t_us, period_us, limit, ())

    def call_ticks(self, t_us: int, period_us: int, limit: int) -> int:
        """:meth:`quiet_ticks` with the kinds of :data:`CALL_KINDS` left out: the ticks
        before the first one in the reach of a fault of another kind (none now: all
        ``limit``).  The lock-step lane's compiled call runs those ticks through this
        filter itself (:func:`tools.sim.fault_kernel.filter_tick` and ``spoof_tick`` on
        these arrays)."""
        return self._out_of_reach(t_us, period_us, limit, CALL_KINDS)

    def _out_of_reach(self, t_us: int, period_us: int, limit: int,
                      left_out: tuple[str, ...]) -> int:
        """Of the ``limit`` ticks after ``t_us``, those before the first one in the reach
        of a fault whose kind is not in ``left_out``."""
        n = limit
        for fault in self.faults:
            if fault.kind in left_out:
                continue
            lead = self._keep + REPLAY_LEAD_S if fault.kind == "replay" else 0.0
            n = _ticks_before(t_us, period_us, fault.start_s - lead, fault.end_s, n)
        return n

    def count_hits(self) -> None:
        """The frames each fault took, changed or added since the last count, counted by
        kind (:attr:`counts`)."""
        for fault, n in zip(self.faults, self.hits.tolist(), strict=True):
            if n:
                self.counts[fault.kind] += n
        self.hits[:] = 0

    def passed(self, now_s: float) -> None:
        """The ticks up to ``now_s`` went by without :meth:`process`: what it keeps of a
        tick (its time)."""
        self.fs[fault_kernel.F_LAST] = now_s

    def inject(self, sent: list[can.Message], now_s: float) -> list[can.Message]:
        """Frames a third node puts on the bus after the TCU sent ``sent`` (and the plant
        its frames of the tick): ``spoof``, a frame of its message right after each
        genuine one, the genuine signals with the fault's set, the genuine counter + 1,
        the CRC valid (and after the genuine authenticator, a forged one):
        :func:`tools.sim.fault_kernel.spoof_tick`."""
        if not any(f.kind == "spoof" and f.active(now_s) for f in self.faults):
            return []
        source = [m for m in (*self._plant_sent, *sent) if m.arbitration_id < 2048]
        n = len(source)
        src_i, src_d = np.zeros((n, 2), dtype=np.int64), np.zeros((n, 64), dtype=np.uint8)
        for k, msg in enumerate(source):
            src_i[k] = (msg.arbitration_id, len(msg.data))
            src_d[k, :len(msg.data)] = msg.data
        out_i = np.zeros((n * len(self.faults), 2), dtype=np.int64)
        out_d = np.zeros((n * len(self.faults), 64), dtype=np.uint8)
        n_out = spoof_tick(self.kinds, self.times, self.spoof_i, self.spoof_raw,
                           self.codec.tx_i, self.codec.tx_f, self.id_rows, self.hits, src_i,
                           src_d, n, out_i, out_d, np.zeros(self.spoof_raw.shape[1]), now_s)
        self.count_hits()
        return [can.Message(timestamp=now_s, arbitration_id=frame_id, is_extended_id=False,
                            data=out_d[k, :length].tobytes())
                for k, (frame_id, length) in enumerate(out_i[:n_out].tolist())]

    def process(self, frames: list[can.Message], now_s: float) -> list[can.Message]:
        """The frames of the tick at ``now_s`` through the faults
        (:func:`tools.sim.fault_kernel.filter_tick`): what goes on the bus, a frame passed
        unchanged as it came, one changed as a new frame with its timestamp, one held
        back, replayed or added at ``now_s``."""
        if self._tick is None:
            self._bind()
        if self._idle(now_s):  # (nothing to do: as it would pass them)
            self.fs[fault_kernel.F_LAST] = now_s
            self._plant_sent = list(frames)
            return list(frames)
        n_in = len(frames)
        if n_in > self.in_t.shape[0]:
            self._arrays(self.held_t.shape[0], self.hist_t.shape[1], 2 * n_in,
                         self.out_i.shape[0])
        if self._tick is None:
            self._bind()
        while self._room(n_in, self.out_i.shape[0], now_s) < 0:  # (rare: more room)
            self._arrays(2 * self.held_t.shape[0], 2 * self.hist_t.shape[1],
                         self.in_t.shape[0], 2 * self.out_i.shape[0])
            self._bind()
        in_i, in_d, in_t, row = self.in_i, self.in_d, self.in_t, self.codec.row.get
        for k, msg in enumerate(frames):
            data = msg.data
            if len(data) > 8:
                raise ValueError("the fault filter takes classic frames (up to 8 bytes)")
            in_i[k, 0], in_i[k, 1], in_i[k, 2] = msg.arbitration_id, len(data), \
                row(msg.arbitration_id, -1)
            in_d[k, :len(data)] = data
            in_t[k] = msg.timestamp
        n_out = self._tick(n_in, now_s)
        self.count_hits()
        out: list[can.Message] = []
        payload = self.out_d[:n_out].tobytes()
        for k, (frame_id, n, source) in enumerate(self.out_i[:n_out].tolist()):
            if source >= 0:  # passed unchanged
                out.append(frames[source])
                continue
            was = frames[-source - 2] if source <= -2 else None  # changed, else new
            out.append(can.Message(
                timestamp=now_s if was is None else was.timestamp, arbitration_id=frame_id,
                is_extended_id=False if was is None else was.is_extended_id,
                data=payload[8 * k:8 * k + n]))
        self._plant_sent = out
        return out

    def prepare(self) -> None:
        """Load (or compile) the filter's kernels now, not at the first tick of a real-time
        loop (``cvtbench plant``): :meth:`process`'s bound kernels, :meth:`inject`'s."""
        if self._tick is None:
            self._bind()
        spoof_tick(self.kinds, self.times, self.spoof_i, self.spoof_raw, self.codec.tx_i,
                   self.codec.tx_f, self.id_rows, self.hits, np.zeros((0, 2), dtype=np.int64),
                   np.zeros((0, 64), dtype=np.uint8), 0, np.zeros((0, 2), dtype=np.int64),
                   np.zeros((0, 64), dtype=np.uint8), np.zeros(self.spoof_raw.shape[1]), -1.0)

    def _bind(self) -> None:
        """:func:`~tools.sim.fault_kernel.filter_tick` and ``filter_room`` bound to this
        filter's arrays (called every tick: no dispatch, :func:`cvtbase.jit.bound`)."""
        self._tick = bound(filter_tick, *self.tables(), self.in_i, self.in_d, self.in_t,
                           self.out_i, self.out_d, rest=(0, 0.0))
        self._room = bound(filter_room, self.kinds, self.times, self._keep, self.fs,
                           self.ints, self.held_t, self.hist_t, self.hist_i, self.hits,
                           rest=(0, 0, 0.0))
        self._idle = bound(filter_idle, self.kinds, self.times, self._keep, self.fs,
                           self.ints, rest=(0.0,))


#: at most this many faults in one run: each is looked at for every frame of every tick
MAX_FAULTS = 100
#: at most this many babble frames in one run, all babble faults together (rate x
#: their time in the run): each frame is made, sent, logged and checked in Python
MAX_BABBLE_FRAMES = 5_000_000


def check_fault_limits(faults: list[Fault], where: str = "faults",
                       duration_s: float | None = None, frames: bool = True) -> None:
    """InputError (one line, naming the limit) for more than :data:`MAX_FAULTS`
    faults, babble faults asking together for more than :data:`MAX_FRAME_RATE_HZ`
    at any time, or more than :data:`MAX_BABBLE_FRAMES` babble frames in the run
    (over each fault's START..END, cut at ``duration_s`` when known; not looked at
    with ``frames`` False: the run checks it once it knows its length)."""
    if len(faults) > MAX_FAULTS:
        raise InputError(f"{where}: {len(faults)} faults, more than the limit of {MAX_FAULTS} "
                         "in one run")
    babble = [f for f in faults if f.kind == "babble"]
    if not babble:
        return
    end_of_run = math.inf if duration_s is None else duration_s
    # the rate at every fault's start (the highest overlap starts at one of them)
    for fault in babble:
        at = fault.start_s
        rate = sum(f.arg or 0.0 for f in babble if f.start_s <= at < f.end_s)
        if rate > MAX_FRAME_RATE_HZ:
            raise InputError(f"{where}: babble faults at {rate:g} Hz together from {at:g} s, "
                             f"over the limit of {MAX_FRAME_RATE_HZ:g} Hz (more frames than a "
                             "1 Mbit/s CAN bus carries)")
    if not frames:
        return
    total = sum((f.arg or 0.0) * max(0.0, min(f.end_s, end_of_run) - f.start_s) for f in babble)
    if total > MAX_BABBLE_FRAMES:
        raise InputError(f"{where}: babble faults make {total:,.0f} frames, over the limit of "
                         f"{MAX_BABBLE_FRAMES:,} babble frames in one run (a lower rate or "
                         "a shorter time)")


def parse_faults(texts: list[str], seed: int = 1, where: str = "faults",
                 duration_s: float | None = None) -> FaultInjector | None:
    """The injector of the faults ``texts`` (None without any), within the limits of
    :func:`check_fault_limits`."""
    if not texts:
        return None
    if len(texts) > MAX_FAULTS:  # before parsing thousands of them
        raise InputError(f"{where}: {len(texts)} faults, more than the limit of {MAX_FAULTS} "
                         "in one run")
    faults = [parse_fault(t, where) for t in texts]
    check_fault_limits(faults, where, duration_s)
    return FaultInjector(faults, seed=seed)
