"""The lock-step lane's loss faults (:func:`tools.sim.lockstep_kernel.lost_in_filter`)
take the frames :meth:`tools.sim.faults.FaultInjector.process` takes: ``silence`` and
``drop`` faults in random orders, windows and fractions, overlapping, over frames at
random times, the filter's own draws (taken ahead by :meth:`~FaultInjector.take_draws`
and put back by :meth:`~FaultInjector.drew`) decide both."""

from __future__ import annotations

import random

import can
import numpy as np
import pytest

from tools.sim.faults import FaultInjector, parse_faults
from tools.sim.lockstep_kernel import G_DRAWS, G_N_DRAWS, G_SIZE, lost_in_filter


def _faults(rng: random.Random) -> list[str]:
    texts = []
    for _ in range(rng.randint(1, 4)):
        start = round(rng.uniform(0.0, 2.0), 2)
        end = round(start + rng.uniform(0.01, 1.5), 2)
        if rng.random() < 0.3:
            texts.append(f"silence@{start:g}-{end:g}")
        else:
            texts.append(f"drop@{start:g}-{end:g}:{rng.choice([0.0, 0.05, 0.5, 0.9, 1.0]):g}")
    return texts


@pytest.mark.parametrize("case", range(40))
def test_the_compiled_loss_faults_take_what_the_filter_takes(case: int) -> None:
    rng = random.Random(case)
    texts = _faults(rng)
    reference, compiled = parse_faults(texts, seed=case), parse_faults(texts, seed=case)
    assert isinstance(reference, FaultInjector) and isinstance(compiled, FaultInjector)
    kinds, times = compiled.loss_table()
    draws = np.zeros(10_000)
    g = np.zeros(G_SIZE, dtype=np.int64)
    g[G_N_DRAWS] = compiled.take_draws(draws, 0, 10_000, 300)
    dropped = np.zeros(kinds.shape[0], dtype=np.int64)
    for tick in range(1, 301):  # 3 s of ticks, a random number of frames each
        now_s = tick * 10_000 / 1e6
        frames = [can.Message(arbitration_id=0x110, data=bytes(8), timestamp=now_s)
                  for _ in range(rng.randint(0, 3))]
        kept = reference.process(frames, now_s)
        ours = [lost_in_filter(kinds, times, draws, g, dropped, now_s) for _ in frames]
        assert -1 not in ours
        assert [m for m, taken in zip(frames, ours, strict=True) if not taken] == kept, \
            (texts, now_s)
    compiled.drew(int(g[G_DRAWS]), dropped)
    assert compiled.counts == reference.counts
    assert compiled.rng.getstate() == reference.rng.getstate()  # (the draws put back)


def test_another_kind_active_or_the_draws_run_out_is_not_for_the_call() -> None:
    injector = parse_faults(["drop@0-1:0.5", "crc@0.5-1"], seed=1)
    assert isinstance(injector, FaultInjector)
    kinds, times = injector.loss_table()
    assert kinds.tolist() == [1, -1]
    g = np.zeros(G_SIZE, dtype=np.int64)
    dropped = np.zeros(2, dtype=np.int64)
    assert lost_in_filter(kinds, times, np.zeros(1), g, dropped, 0.1) == -1  # no draw left
    g[G_N_DRAWS] = 1
    assert lost_in_filter(kinds, times, np.full(1, 0.9), g, dropped, 0.1) == 0  # 0.9 >= 0.5
    g[:] = 0
    g[G_N_DRAWS] = 1
    assert lost_in_filter(kinds, times, np.full(1, 0.9), g, dropped, 0.6) == -1  # crc active
