"""The fault filter's one implementation (:func:`tools.sim.fault_kernel.filter_tick`,
which :meth:`tools.sim.faults.FaultInjector.process` and the lock-step lane's compiled
call both run) against a plain-Python reference of its rules kept here: the filter as
it was written in Python before it was compiled (its ``process``, word for word but for
the names), on Python's own ``random.Random``.  Faults of every kind but ``spoof`` (a
third sender's, not the filter's) in random orders, windows and arguments, overlapping,
over the plant's frames (random values and counters) at random times; the frames out,
their order, the counts and the generator's state must agree.  And the filter's
Mersenne Twister draws what ``random.Random`` draws."""

from __future__ import annotations

import random
from collections import deque

import can
import numpy as np
import pytest

from dbc.codec import Codec, default_codec
from tools.sim.fault_kernel import mt_below, mt_bits, mt_random
from tools.sim.faults import (
    BABBLE_IDS,
    CALL_KINDS,
    KINDS,
    RANGE_TARGETS,
    Fault,
    FaultInjector,
    parse_faults,
)

PLANT = ("PLANT_Driver", "PLANT_Powertrain", "PLANT_Status")
#: a signal of each plant frame for value, stuck and scale, and a value in its range
SIGNALS = (("PLANT_Driver.VehicleSpeed", 42.5), ("OutputSpeed", 1234.0),
           ("PLANT_Status.EngineTorque", -120.0), ("PLANT_Status.FuelRate", 3.3))


class ReferenceFilter:
    """The fault filter's rules in plain Python (the reference the compiled one is held to)."""

    def __init__(self, faults: list[Fault], seed: int, codec: Codec) -> None:
        self.faults, self.codec = faults, codec
        self.rng = random.Random(seed)
        self.counts = dict.fromkeys(KINDS, 0)
        self._held: list[tuple[float, can.Message]] = []
        self._frozen: dict[tuple[int, int], int] = {}
        self._stuck: dict[int, int] = {}
        self._babble_credit = 0.0
        self._last_s: float | None = None
        self._history: dict[int, deque[tuple[float, bytes]]] = {}
        self._keep = max((f.arg or 0.0 for f in faults if f.kind == "replay"), default=0.0)

    def _mutate(self, msg: can.Message, kind: str, index: int) -> can.Message:
        spec = self.codec.by_id.get(msg.arbitration_id)
        data = bytearray(msg.data)
        if spec is None:
            return msg
        if kind == "crc":
            self.codec.corrupt_crc(spec, data)
        elif kind == "counter":
            frozen = self._frozen.setdefault((index, msg.arbitration_id),
                                             self.codec.counter_of(spec, data))
            self.codec.with_counter(spec, data, frozen)
        elif kind == "range" and spec.name in RANGE_TARGETS:
            sig = spec.signals[spec.index(RANGE_TARGETS[spec.name])]
            self.codec.with_raw(spec, data, sig.name, sig.mask)
        elif kind == "dlc":
            data = data[:4]
        elif kind in ("value", "stuck", "scale"):
            fault = self.faults[index]
            message, _, name = (fault.signal or "").partition(".")
            if spec.name != message:
                return msg
            sig = spec.signals[spec.index(name)]
            if kind == "value":
                raw = sig.to_raw(fault.arg or 0.0)
            elif kind == "scale":
                current = self.codec.unpack_raw(spec, data)[spec.index(name)]
                raw = sig.to_raw(sig.to_physical(current) * (fault.arg or 0.0))
            else:
                current = self.codec.unpack_raw(spec, data)[spec.index(name)]
                raw = self._stuck.setdefault(index, current)
            self.codec.with_raw(spec, data, name, raw)
        elif kind == "replay":
            old = self._replayed(msg.arbitration_id,
                                 msg.timestamp - (self.faults[index].arg or 0.0))
            if old is None:
                return msg
            data = bytearray(old)
        else:
            return msg
        self.counts[kind] += 1
        return can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id,
                           is_extended_id=msg.is_extended_id, data=bytes(data))

    def _replayed(self, frame_id: int, then_s: float) -> bytes | None:
        found = None
        for t, data in self._history.get(frame_id, ()):
            if t > then_s + 1e-9:
                break
            found = data
        return found

    def inject(self, plant_sent: list[can.Message], sent: list[can.Message],
               now_s: float) -> list[can.Message]:
        out: list[can.Message] = []
        for fault in self.faults:
            if fault.kind != "spoof" or not fault.active(now_s):
                continue
            spec = self.codec.message(fault.spoof[0][0].partition(".")[0])
            raws = {spec.index(name.partition(".")[2]): spec.signals[
                spec.index(name.partition(".")[2])].to_raw(x) for name, x in fault.spoof}
            for msg in (*plant_sent, *sent):
                if msg.arbitration_id != spec.frame_id:
                    continue
                values = self.codec.unpack_raw(spec, msg.data)
                for i, raw in raws.items():
                    values[i] = raw
                self.counts["spoof"] += 1
                counter = self.codec.counter_of(spec, msg.data) + 1
                out.append(can.Message(timestamp=now_s, arbitration_id=msg.arbitration_id,
                                       is_extended_id=False,
                                       data=self.codec.pack_raw(spec, values, counter)))
        return out

    def process(self, frames: list[can.Message], now_s: float) -> list[can.Message]:
        dt_s = 0.0 if self._last_s is None else now_s - self._last_s
        self._last_s = now_s
        if self._keep > 0.0:
            for msg in frames:
                history = self._history.setdefault(msg.arbitration_id, deque())
                history.append((now_s, bytes(msg.data)))
                while history and history[0][0] < now_s - self._keep - 0.1:
                    history.popleft()
        out: list[can.Message] = []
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
        for fault in self.faults:
            if fault.kind == "babble" and fault.active(now_s):
                self._babble_credit += (fault.arg or 0.0) * dt_s
                while self._babble_credit >= 1.0:
                    self._babble_credit -= 1.0
                    self.counts["babble"] += 1
                    length = self.rng.randint(0, 8)
                    out.insert(0, can.Message(
                        timestamp=now_s, arbitration_id=self.rng.choice(BABBLE_IDS),
                        is_extended_id=False,
                        data=bytes(self.rng.getrandbits(8) for _ in range(length))))
        return out


def _faults(rng: random.Random) -> list[str]:
    texts = []
    for _ in range(rng.randint(1, 5)):
        start = round(rng.uniform(0.3, 2.0), 2)
        window = f"{start:g}-{round(start + rng.uniform(0.01, 1.5), 2):g}"
        kind = rng.choice([k for k in CALL_KINDS if k != "spoof"])  # (inject's: below)
        signal, value = rng.choice(SIGNALS)
        if kind == "drop":
            texts.append(f"drop@{window}:{rng.choice([0.0, 0.05, 0.5, 0.9, 1.0]):g}")
        elif kind == "delay":
            texts.append(f"delay@{window}:{rng.choice([5, 10, 30, 250]):g}")
        elif kind == "babble":
            texts.append(f"babble@{window}:{rng.choice([30, 250, 1000, 5000]):g}")
        elif kind == "replay":
            texts.append(f"replay@{window}:{rng.choice([0.05, 0.2, 0.3]):g}")
        elif kind == "value":
            texts.append(f"value@{window}:{signal}={value:g}")
        elif kind == "stuck":
            texts.append(f"stuck@{window}:{signal}")
        elif kind == "scale":
            texts.append(f"scale@{window}:{signal}={rng.choice([0.0, 0.6, 1.5, 10.0]):g}")
        else:
            texts.append(f"{kind}@{window}")
    return texts


def _frame(rng: random.Random, now_s: float) -> can.Message:
    codec = default_codec()
    spec = codec.message(rng.choice(PLANT))
    values = {}
    for sig in spec.signals:
        lo, hi = sorted((sig.to_physical(sig.raw_min), sig.to_physical(sig.raw_max)))
        values[sig.name] = rng.uniform(lo, hi)
    return can.Message(arbitration_id=spec.frame_id, timestamp=now_s, is_extended_id=False,
                       data=codec.pack_physical(spec, values, rng.randrange(16)))


def _key(msg: can.Message) -> tuple[int, bytes, float]:
    return msg.arbitration_id, bytes(msg.data), msg.timestamp


@pytest.mark.parametrize("case", range(80))
def test_the_filter_does_what_its_python_reference_does(case: int) -> None:
    rng = random.Random(case)
    texts = _faults(rng)
    compiled = parse_faults(texts, seed=case)
    assert isinstance(compiled, FaultInjector)
    reference = ReferenceFilter(compiled.faults, case, compiled.codec)
    assert compiled.rng_state() == reference.rng.getstate()
    for tick in range(1, 401):  # 4 s of ticks, a random number of frames each
        now_s = tick * 10_000 / 1e6
        frames = [_frame(rng, now_s) for _ in range(rng.randint(0, 3))]
        theirs = [_key(m) for m in reference.process(list(frames), now_s)]
        ours = [_key(m) for m in compiled.process(frames, now_s)]
        assert ours == theirs, (texts, now_s)
    assert compiled.counts == reference.counts
    assert compiled.rng_state() == reference.rng.getstate()
    assert sum(compiled.counts.values()) > 0 or not any(
        f.kind != "drop" for f in compiled.faults), texts


@pytest.mark.parametrize("seed", [0, 1, 7, 12345, 2 ** 40 + 3])
def test_the_generator_draws_what_python_s_draws(seed: int) -> None:
    python = random.Random(seed)
    ours = np.array(python.getstate()[1], dtype=np.int64)
    for k in range(3000):  # across several of the generator's 624-word refills
        what = k % 4
        if what == 0:
            assert mt_random(ours) == python.random()
        elif what == 1:
            bits = 1 + k % 32
            assert mt_bits(ours, bits) == python.getrandbits(bits)
        elif what == 2:
            assert mt_below(ours, 9) == python.randint(0, 8)
        else:
            assert BABBLE_IDS[mt_below(ours, len(BABBLE_IDS))] == python.choice(BABBLE_IDS)
    assert tuple(ours.tolist()) == python.getstate()[1]


#: spoofs of plant and TCU messages, their signals at values in range
SPOOFS = ("PLANT_Driver.PedalPosition=90", "PLANT_Powertrain.OutputSpeed=0,EngineSpeed=3000",
          "TCU_Command.RatioCommand=0.5", "TCU_EngineRequest.EngineTorqueRequest=800,"
          "EngineRequestActive=1", "PLANT_Status.FuelRate=0")


@pytest.mark.parametrize("case", range(20))
def test_the_third_sender_sends_what_its_python_reference_sends(case: int) -> None:
    """``spoof`` (:func:`tools.sim.fault_kernel.spoof_tick`, :meth:`FaultInjector.inject`)
    against the reference's: overlapping spoofs of plant and TCU messages after the
    plant's frames (through a drop and a crc fault) and the TCU's."""
    rng = random.Random(100 + case)
    texts = ["drop@0.5-1.5:0.3", "crc@1-1.2"]
    for _ in range(rng.randint(1, 3)):
        start = round(rng.uniform(0.0, 2.0), 2)
        texts.append(f"spoof@{start:g}-{start + rng.uniform(0.05, 1.5):.2f}:"
                     f"{rng.choice(SPOOFS)}")
    compiled = parse_faults(texts, seed=case)
    assert isinstance(compiled, FaultInjector)
    reference = ReferenceFilter(compiled.faults, case, compiled.codec)
    codec = compiled.codec
    for tick in range(1, 301):
        now_s = tick * 10_000 / 1e6
        frames = [_frame(rng, now_s) for _ in range(rng.randint(0, 3))]
        plant_sent = reference.process(list(frames), now_s)
        assert [_key(m) for m in compiled.process(frames, now_s)] == \
            [_key(m) for m in plant_sent]
        sent = []
        for name in ("TCU_Command", "TCU_Target", "TCU_EngineRequest"):
            spec = codec.message(name)
            values = [rng.randint(sig.raw_min, sig.raw_max) for sig in spec.signals]
            sent.append(can.Message(arbitration_id=spec.frame_id, timestamp=now_s,
                                    is_extended_id=False,
                                    data=codec.pack_raw(spec, values, tick)))
        assert [_key(m) for m in compiled.inject(sent, now_s)] == \
            [_key(m) for m in reference.inject(plant_sent, sent, now_s)], (texts, now_s)
    assert compiled.counts == reference.counts and compiled.counts["spoof"] > 0
