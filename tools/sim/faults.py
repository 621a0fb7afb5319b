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
from collections import deque
from dataclasses import dataclass

import can
import numpy as np

from cvtbase.bounds import MAX_DURATION_S, MAX_FRAME_RATE_HZ
from cvtbase.errors import InputError
from cvtbase.jit import jit
from dbc.codec import Codec, default_codec
from dbc.kernel import (
    N_TF,
    N_TM,
    N_TS,
    TF_OFFSET,
    TF_SCALE,
    TS_HI,
    TS_LO,
    TS_MASK,
    corrupt_crc,
    counter_of,
    set_counter,
    set_signal_raw,
    signal_raw,
    to_raw,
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
#: each kind's code in the compiled calls (its place in KINDS)
(K_SILENCE, K_DROP, K_DELAY, K_CRC, K_COUNTER, K_RANGE, K_DLC, K_BABBLE, K_VALUE, K_STUCK,
 K_SCALE, K_REPLAY, K_SPOOF) = range(len(KINDS))
#: the kinds that change a frame where it is (:func:`mutate_frame`)
MUTATE_KINDS = ("crc", "counter", "range", "dlc", "value", "stuck", "scale")
#: a fault's row of :attr:`FaultInjector.targets`: the codec's row of the message whose
#: signal it sets (value, stuck, scale; -1 other kinds), the signal's place in it, and
#: ``value``'s raw value
FT_ROW, FT_SIGNAL, FT_RAW = 0, 1, 2


@jit
def mutate_frame(kind: int, j: int, tx_i: np.ndarray, tx_f: np.ndarray,
                 range_signal: np.ndarray, targets: np.ndarray, state: np.ndarray,
                 factor: float, m: int, data: np.ndarray, n: int) -> tuple[int, bool]:
    """Fault ``j`` (of ``kind``, a :data:`MUTATE_KINDS` code) on a frame of the codec's
    message row ``m``, its ``data[:n]`` changed in place (``data`` has room for 8 bytes):
    its new length, and whether the fault changed it (counted).  The one implementation
    of these kinds, for both lanes (:meth:`FaultInjector._mutate` and the lock-step
    lane's compiled call).

    ``crc`` inverts the CRC byte; ``counter`` freezes the alive counter at the first
    frame's (``state[j, m]``, -1: none yet) and reseals the CRC; ``range`` sets the
    message's :data:`RANGE_TARGETS` signal (``range_signal[m]``, -1: none) to all ones,
    above its maximum; ``dlc`` cuts the frame to 4 bytes; ``value``, ``stuck`` and
    ``scale`` set their signal (``targets[j]``) to the value, to the first frame's
    (``state[j, -1]``, with ``state[j, -2]`` 1 once taken), or to the physical value
    times ``factor``, rounded half to even and saturated as :meth:`dbc.codec.SignalSpec.to_raw`
    does, each resealed."""
    frame = data[:n]
    if kind == K_CRC:
        corrupt_crc(tx_i, m, frame)
        return n, True
    if kind == K_COUNTER:
        if state[j, m] < 0:
            state[j, m] = counter_of(tx_i, m, frame)
        set_counter(tx_i, m, frame, state[j, m])
        return n, True
    if kind == K_RANGE:
        i = range_signal[m]
        if i < 0:
            return n, False
        set_signal_raw(tx_i, m, i, frame, tx_i[m, N_TM + i * N_TS + TS_MASK])
        return n, True
    if kind == K_DLC:
        return min(n, 4), True
    if kind == K_VALUE or kind == K_STUCK or kind == K_SCALE:
        if targets[j, FT_ROW] != m:
            return n, False
        i = targets[j, FT_SIGNAL]
        if kind == K_VALUE:
            raw = targets[j, FT_RAW]
        elif kind == K_SCALE:
            o = N_TM + i * N_TS
            scale = tx_f[m, i * N_TF + TF_SCALE]
            offset = tx_f[m, i * N_TF + TF_OFFSET]
            physical = signal_raw(tx_i, m, i, frame) * scale + offset  # (SignalSpec's)
            raw = to_raw((physical * factor - offset) / scale, tx_i[m, o + TS_LO],
                         tx_i[m, o + TS_HI])
        else:
            if state[j, state.shape[1] - 2] == 0:
                state[j, state.shape[1] - 2] = 1
                state[j, state.shape[1] - 1] = signal_raw(tx_i, m, i, frame)
            raw = state[j, state.shape[1] - 1]
        set_signal_raw(tx_i, m, i, frame, raw)
        return n, True
    return n, False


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
#: the kinds that only take frames off the bus (silence, drop) ...
LOSS_KINDS = ("silence", "drop")
#: ... and with those that change a frame where it is, the kinds the lock-step lane's
#: compiled call applies itself (:meth:`FaultInjector.call_ticks`)
CALL_KINDS = LOSS_KINDS + MUTATE_KINDS
#: the plant sends at most this many frames a tick (without SecOC)
FRAMES_PER_TICK = 3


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
    """A frame filter for :func:`tools.sim.sil.run_sil`."""

    def __init__(self, faults: list[Fault], seed: int = 1, codec: Codec | None = None) -> None:
        self.faults = faults
        self.codec = codec or default_codec()
        self.rng = random.Random(seed)
        self._before_draws = self.rng.getstate()  # (take_draws)
        self._held: list[tuple[float, can.Message]] = []
        self._babble_credit = 0.0
        self._last_s: float | None = None
        self.counts = {kind: 0 for kind in KINDS}
        #: replay: the plant frames sent, per ID, oldest first (10 ms each)
        self._history: dict[int, deque[tuple[float, bytes]]] = {}
        self._keep = max((f.arg or 0.0 for f in faults if f.kind == "replay"), default=0.0)
        codec = self.codec
        #: the faults for the compiled calls (:func:`mutate_frame`, the lock-step lane's):
        #: each one's kind's code, its start, end and argument, its target (``FT_*``)
        self.kinds = np.array([KINDS.index(f.kind) for f in faults], dtype=np.int64)
        self.times = np.array([(f.start_s, f.end_s, f.arg or 0.0) for f in faults],
                              dtype=np.float64).reshape(len(faults), 3)
        self.targets = np.full((len(faults), 3), -1, dtype=np.int64)
        for j, fault in enumerate(faults):
            if fault.kind in ("value", "stuck", "scale"):
                message, _, name = (fault.signal or "").partition(".")
                spec = codec.message(message)
                i = spec.index(name)
                raw = spec.signals[i].to_raw(fault.arg or 0.0) if fault.kind == "value" else 0
                self.targets[j] = (codec.row[spec.frame_id], i, raw)
        #: per codec row, the signal ``range`` sets (-1: none)
        self.range_signal = np.full(len(codec.row), -1, dtype=np.int64)
        for name, signal in RANGE_TARGETS.items():
            spec = codec.message(name)
            self.range_signal[codec.row[spec.frame_id]] = spec.index(signal)
        #: what the faults keep: per codec row the frozen counter (``counter``; -1: none
        #: yet), then ``stuck``'s value taken (1) and the value
        self.state = np.full((len(faults), len(codec.row) + 2), -1, dtype=np.int64)
        self.state[:, -2:] = 0
        self._frame = np.zeros(8, dtype=np.uint8)  # (a frame being changed)
        #: spoof: per fault, (message, its authenticator's ID or -1, {position: raw})
        self._spoofs: list[tuple[int, int, dict[int, int]]] = []
        #: the plant frames last put on the bus (a spoofed plant message follows them)
        self._plant_sent: list[can.Message] = []
        from dbc.secoc import SECURED  # start-up: not for `import cvtbench`

        for fault in faults:
            if fault.kind != "spoof" or not fault.spoof:
                self._spoofs.append((-1, -1, {}))
                continue
            spec = self.codec.message(fault.spoof[0][0].partition(".")[0])
            raws = {}
            for name, x in fault.spoof:
                i = spec.index(name.partition(".")[2])
                raws[i] = spec.signals[i].to_raw(x)
            auth = SECURED.get(spec.name)
            self._spoofs.append((spec.frame_id, self.codec.message(auth).frame_id
                                 if auth else -1, raws))

    def quiet_ticks(self, t_us: int, period_us: int, limit: int) -> int:
        """How many of the ``limit`` ticks after the one at ``t_us`` (every ``period_us``)
        this filter passes unchanged with nothing of its own to keep, so that the
        lock-step lane's compiled call (:mod:`tools.sim.lockstep_kernel`) may run them
        without it: none while a delayed frame waits; else the ticks before the first
        one in a fault's window, a replay fault's window taken from
        :data:`REPLAY_LEAD_S` more than the longest reach back before its start (the
        plant frames it may replay are remembered from then on).  Each tick's time is
        compared as :meth:`Fault.active` compares it."""
        return self._out_of_reach(t_us, period_us, limit, ())

    def call_ticks(self, t_us: int, period_us: int, limit: int) -> int:
        """:meth:`quiet_ticks` with the kinds of :data:`CALL_KINDS` left out: the ticks
        before the first one in the reach of a fault of another kind.  The lock-step
        lane's compiled call runs those ticks with this filter's faults applied in it
        (:func:`tools.sim.lockstep_kernel.filter_frame`: the same :func:`mutate_frame`,
        the same state, the draws :meth:`take_draws`)."""
        return self._out_of_reach(t_us, period_us, limit, CALL_KINDS)

    def _out_of_reach(self, t_us: int, period_us: int, limit: int,
                      left_out: tuple[str, ...]) -> int:
        """Of the ``limit`` ticks after ``t_us``, those before the first one in the reach
        of a fault whose kind is not in ``left_out`` (0 while a delayed frame waits)."""
        if self._held:
            return 0
        n = limit
        for fault in self.faults:
            if fault.kind in left_out:
                continue
            lead = self._keep + REPLAY_LEAD_S if fault.kind == "replay" else 0.0
            n = _ticks_before(t_us, period_us, fault.start_s - lead, fault.end_s, n)
        return n

    def take_draws(self, out: np.ndarray, t_us: int, period_us: int, n: int) -> int:
        """Draws of this filter's random generator for the ``n`` ticks after ``t_us``,
        into ``out`` (as many as a ``drop`` fault in their time may take: one per frame
        per fault; 0 when none is), taken ahead: :meth:`drew` puts the generator where
        taking only the ones used leaves it."""
        self._before_draws = self.rng.getstate()
        first_s, last_s = (t_us + period_us) / 1e6, (t_us + n * period_us) / 1e6
        drops = sum(1 for f in self.faults if f.kind == "drop"
                    and f.start_s <= last_s and first_s < f.end_s)
        count = min(out.shape[0], drops * n * FRAMES_PER_TICK)
        draw = self.rng.random
        out[:count] = [draw() for _ in range(count)]
        return count

    def drew(self, used: int, hits: np.ndarray) -> None:
        """After the compiled call (:meth:`take_draws`): the generator as if only the
        ``used`` draws had been taken, the frames each fault took or changed (``hits``)
        counted."""
        self.rng.setstate(self._before_draws)
        draw = self.rng.random
        for _ in range(used):
            draw()
        for fault, n in zip(self.faults, hits.tolist(), strict=True):
            self.counts[fault.kind] += n

    def passed(self, now_s: float) -> None:
        """The ticks up to ``now_s`` went by without this filter (:meth:`quiet_ticks`):
        what :meth:`process` keeps of a tick that changes nothing (its time)."""
        self._last_s = now_s

    def _mutate(self, msg: can.Message, kind: str, fault_index: int) -> can.Message:
        m = self.codec.row.get(msg.arbitration_id)
        if m is None:
            return msg
        if kind == "replay":
            old = self._replayed(msg.arbitration_id, msg.timestamp - (
                self.faults[fault_index].arg or 0.0))
            if old is None:
                return msg
            data = old
        elif kind in MUTATE_KINDS:
            frame, n = self._frame, len(msg.data)
            frame[:n] = msg.data
            n, changed = mutate_frame(self.kinds[fault_index], fault_index, self.codec.tx_i,
                                      self.codec.tx_f, self.range_signal, self.targets,
                                      self.state, self.times[fault_index, 2], m, frame, n)
            if not changed:
                return msg
            data = frame[:n].tobytes()
        else:
            return msg
        self.counts[kind] += 1
        return can.Message(
            timestamp=msg.timestamp,
            arbitration_id=msg.arbitration_id,
            is_extended_id=msg.is_extended_id,
            data=data,
        )

    def _replayed(self, frame_id: int, then_s: float) -> bytes | None:
        """The frame of this ID sent at ``then_s`` (the last one at or before it)."""
        history = self._history.get(frame_id)
        if not history:
            return None
        found = None
        for t, data in history:
            if t > then_s + 1e-9:
                break
            found = data
        return found

    def _remember(self, frames: list[can.Message], now_s: float) -> None:
        for msg in frames:
            history = self._history.setdefault(msg.arbitration_id, deque())
            history.append((now_s, bytes(msg.data)))
            while history and history[0][0] < now_s - self._keep - 0.1:
                history.popleft()

    def inject(self, sent: list[can.Message], now_s: float) -> list[can.Message]:
        """Frames a third node puts on the bus after the TCU sent ``sent`` (and the plant
        its frames of the tick): ``spoof``, a frame of its message right after each
        genuine one, the genuine signals with the fault's set, the genuine counter + 1,
        the CRC valid (and after the genuine authenticator, a forged one)."""
        out: list[can.Message] = []
        for index, fault in enumerate(self.faults):
            if fault.kind != "spoof" or not fault.active(now_s):
                continue
            frame_id, auth_id, raws = self._spoofs[index]
            for msg in (*self._plant_sent, *sent):
                if msg.arbitration_id not in (frame_id, auth_id):
                    continue
                spec = self.codec.by_id[msg.arbitration_id]
                values = self.codec.unpack_raw(spec, msg.data)
                if msg.arbitration_id == frame_id:
                    for i, raw in raws.items():
                        values[i] = raw
                    self.counts["spoof"] += 1
                counter = self.codec.counter_of(spec, msg.data) + 1
                out.append(can.Message(
                    timestamp=now_s, arbitration_id=msg.arbitration_id, is_extended_id=False,
                    data=self.codec.pack_raw(spec, values, counter)))
        return out

    def process(self, frames: list[can.Message], now_s: float) -> list[can.Message]:
        dt_s = 0.0 if self._last_s is None else now_s - self._last_s
        self._last_s = now_s
        if self._keep > 0.0:
            self._remember(frames, now_s)
        out: list[can.Message] = []
        # frames held back by ``delay`` whose time has come go first
        if self._held:
            keep = []
            for due_s, msg in self._held:
                if due_s <= now_s + 1e-9:
                    msg.timestamp = now_s
                    out.append(msg)
                else:
                    keep.append((due_s, msg))
            self._held = keep
        for msg in frames:
            dropped = False
            for index, fault in enumerate(self.faults):
                if not fault.active(now_s):
                    continue
                if fault.kind == "silence":
                    dropped = True
                elif fault.kind == "drop" and self.rng.random() < (fault.arg or 0.0):
                    dropped = True
                elif fault.kind == "delay":
                    self._held.append((now_s + (fault.arg or 0.0) / 1000.0, msg))
                    dropped = True
                else:
                    msg = self._mutate(msg, fault.kind, index)
                if dropped:
                    self.counts[fault.kind] += 1
                    break
            if not dropped:
                out.append(msg)
        self._plant_sent = out
        for fault in self.faults:
            if fault.kind == "babble" and fault.active(now_s):
                self._babble_credit += (fault.arg or 0.0) * dt_s
                while self._babble_credit >= 1.0:
                    self._babble_credit -= 1.0
                    self.counts["babble"] += 1
                    length = self.rng.randint(0, 8)
                    out.insert(
                        0,
                        can.Message(
                            timestamp=now_s,
                            arbitration_id=self.rng.choice(BABBLE_IDS),
                            is_extended_id=False,
                            data=bytes(self.rng.getrandbits(8) for _ in range(length)),
                        ),
                    )
        return out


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
