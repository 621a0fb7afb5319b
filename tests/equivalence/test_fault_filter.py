"""The lock-step lane's fault filter (:func:`tools.sim.lockstep_kernel.filter_frame`)
takes and changes the frames :meth:`tools.sim.faults.FaultInjector.process` takes and
changes: faults of every kind the compiled call applies (``silence``, ``drop`` and the
kinds that change a frame where it is) in random orders, windows and arguments,
overlapping, over the plant's frames (random values and counters) at random times.  The
filter's own draws (taken ahead by :meth:`~FaultInjector.take_draws`, put back by
:meth:`~FaultInjector.drew`) decide the drops of both, and the state the faults keep
(a frozen counter, a stuck value) is the filter's own, shared by both."""

from __future__ import annotations

import random

import can
import numpy as np
import pytest

from dbc.codec import default_codec
from tools.sim.faults import CALL_KINDS, FaultInjector, parse_faults
from tools.sim.lockstep_kernel import (
    G_DRAWS,
    G_N_DRAWS,
    G_SIZE,
    REFUSED,
    TAKEN,
    filter_frame,
)

PLANT = ("PLANT_Driver", "PLANT_Powertrain", "PLANT_Status")
#: a signal of each plant frame for value, stuck and scale, and a value in its range
SIGNALS = (("PLANT_Driver.VehicleSpeed", 42.5), ("OutputSpeed", 1234.0),
           ("PLANT_Status.EngineTorque", -120.0), ("PLANT_Status.FuelRate", 3.3))


def _faults(rng: random.Random) -> list[str]:
    texts = []
    for _ in range(rng.randint(1, 5)):
        start = round(rng.uniform(0.0, 2.0), 2)
        window = f"{start:g}-{round(start + rng.uniform(0.01, 1.5), 2):g}"
        kind = rng.choice(CALL_KINDS)
        signal, value = rng.choice(SIGNALS)
        if kind == "drop":
            texts.append(f"drop@{window}:{rng.choice([0.0, 0.05, 0.5, 0.9, 1.0]):g}")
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
    data = codec.pack_physical(spec, values, rng.randrange(16))
    return can.Message(arbitration_id=spec.frame_id, data=data, timestamp=now_s,
                       is_extended_id=False)


@pytest.mark.parametrize("case", range(60))
def test_the_compiled_filter_takes_and_changes_what_the_filter_does(case: int) -> None:
    rng = random.Random(case)
    texts = _faults(rng)
    reference, compiled = parse_faults(texts, seed=case), parse_faults(texts, seed=case)
    assert isinstance(reference, FaultInjector) and isinstance(compiled, FaultInjector)
    codec = compiled.codec
    draws = np.zeros(10_000)
    g = np.zeros(G_SIZE, dtype=np.int64)
    g[G_N_DRAWS] = compiled.take_draws(draws, 0, 10_000, 300)
    hits = np.zeros(len(texts), dtype=np.int64)
    data = np.zeros(8, dtype=np.uint8)
    for tick in range(1, 301):  # 3 s of ticks, a random number of frames each
        now_s = tick * 10_000 / 1e6
        frames = [_frame(rng, now_s) for _ in range(rng.randint(0, 3))]
        kept = [bytes(m.data) for m in reference.process(frames, now_s)]
        ours = []
        for msg in frames:
            n = len(msg.data)
            data[:n] = msg.data
            n = filter_frame(compiled.kinds, compiled.times, compiled.targets,
                             compiled.range_signal, compiled.state, codec.tx_i, codec.tx_f,
                             draws, g, hits, codec.row[msg.arbitration_id], data, n, now_s)
            assert n != REFUSED
            if n != TAKEN:
                ours.append(data[:n].tobytes())
        assert ours == kept, (texts, now_s)
    compiled.drew(int(g[G_DRAWS]), hits)
    assert compiled.counts == reference.counts
    assert compiled.rng.getstate() == reference.rng.getstate()  # (the draws put back)
    assert np.array_equal(compiled.state, reference.state)


def test_another_kind_active_or_the_draws_run_out_is_not_for_the_call() -> None:
    injector = parse_faults(["drop@0-1:0.5", "delay@0.5-0.7:20", "babble@0.7-1:100"], seed=1)
    assert isinstance(injector, FaultInjector)
    codec = injector.codec
    m = codec.row[codec.message("PLANT_Driver").frame_id]
    tables = (injector.kinds, injector.times, injector.targets, injector.range_signal,
              injector.state, codec.tx_i, codec.tx_f)
    g = np.zeros(G_SIZE, dtype=np.int64)
    hits = np.zeros(3, dtype=np.int64)
    data = np.zeros(8, dtype=np.uint8)
    assert filter_frame(*tables, np.zeros(1), g, hits, m, data, 8, 0.1) == REFUSED  # no draw
    g[G_N_DRAWS] = 1
    assert filter_frame(*tables, np.full(1, 0.9), g, hits, m, data, 8, 0.1) == 8  # 0.9 >= 0.5
    for now_s in (0.6, 0.8):  # a delay active; a babble (adds frames: not for the call)
        g[:] = 0
        g[G_N_DRAWS] = 1
        assert filter_frame(*tables, np.full(1, 0.9), g, hits, m, data, 8, now_s) == REFUSED
