"""Soak: two simulated hours of manhattan_bus, repeated, with a seeded random
schedule of every fault kind, TCU in the loop (``pytest -m slow``).

Pins: no exception; the TCU's ratio command stays within the CVT's ratio
range at every tick; memory does not grow.  Memory is the process RSS
(/proc/self/statm) at checkpoints every 10 simulated minutes after a
10-minute warm-up; growth = last checkpoint - first checkpoint, under 10 MB.
The run keeps no signal columns (``record_signals=False``) and writes its
bus.log to tmp.
"""

from __future__ import annotations

import os
import random
from pathlib import Path

import numpy as np
import pytest

from cvtbase.csvio import read_columns
from ecu.calibration import load_calibration
from plant_emulator.drivers import CycleFollower
from plant_emulator.params import load_vehicle_params
from tools.sim.faults import KINDS, FaultInjector, parse_fault
from tools.sim.scenario import resolve_csv
from tools.sim.sil import SilConfig, run_sil

SOAK_S = 2 * 3600.0
WARM_UP_S = 600.0
CHECKPOINT_S = 600.0
MAX_GROWTH_BYTES = 10 * 1024 * 1024
ARGS = {"drop": lambda rng: f":{rng.uniform(0.05, 0.9):.2f}",
        "delay": lambda rng: f":{rng.choice((5, 20, 35, 60, 200))}",
        "babble": lambda rng: f":{rng.choice((50, 500, 2000))}",
        "value": lambda rng: ":" + rng.choice(("OutputSpeed=0", "VehicleSpeed=20",
                                               "EngineSpeed=0", "ActualRatio=2.5")),
        "stuck": lambda rng: ":" + rng.choice(("OutputSpeed", "ActualRatio", "EngineSpeed")),
        "scale": lambda rng: ":" + rng.choice(("OutputSpeed=0.6", "VehicleSpeed=1.5",
                                               "EngineSpeed=0.5")),
        "replay": lambda rng: f":{rng.choice((1, 5, 20, 50))}",
        "spoof": lambda rng: f":{rng.choice((0.974, 2.5, 4.714))}"}


def repeated_cycle(params, total_s: float) -> CycleFollower:
    cols = read_columns(resolve_csv("manhattan_bus"), ("time_s", "speed_kmh"))
    t, v = cols["time_s"], cols["speed_kmh"]
    period = float(t[-1]) + 1.0
    reps = int(np.ceil(total_s / period))
    times = np.concatenate([t + k * period for k in range(reps)])
    speeds = np.tile(v, reps)
    return CycleFollower(times, speeds, params, source=f"manhattan_bus x{reps}")


def random_faults(seed: int, total_s: float) -> list[str]:
    """One fault of a random kind every 20..90 s, lasting 0.05..5 s, all kinds covered."""
    rng = random.Random(seed)
    texts = []
    t = 30.0
    kinds = list(KINDS)
    while t < total_s - 10.0:
        kind = kinds.pop(0) if kinds else rng.choice(KINDS)
        length = rng.uniform(0.05, 5.0)
        texts.append(f"{kind}@{t:.3f}-{t + length:.3f}{ARGS.get(kind, lambda r: '')(rng)}")
        t += length + rng.uniform(20.0, 90.0)
    return texts


def rss_bytes() -> int:
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="RSS read from /proc (Linux)")
def test_two_hour_soak_with_random_faults_keeps_ratio_in_range_and_memory_flat(tmp_path):
    params = load_vehicle_params()
    calibration = load_calibration()
    texts = random_faults(seed=20240611, total_s=SOAK_S)
    faults = FaultInjector([parse_fault(text) for text in texts], seed=7)
    assert {parse_fault(text).kind for text in texts} == set(KINDS)
    ratio_min = round(params.cvt.ratio_min * 1000)
    ratio_max = round(params.cvt.ratio_max * 1000)
    checkpoints: list[tuple[float, int]] = []
    out_of_range: list[tuple[float, int]] = []
    next_checkpoint = [WARM_UP_S]

    def monitor(now_s, plant, tcu) -> None:
        raw = tcu.outputs.ratio_command_raw
        if not ratio_min <= raw <= ratio_max and len(out_of_range) < 10:
            out_of_range.append((now_s, raw))
        if now_s >= next_checkpoint[0]:
            checkpoints.append((now_s, rss_bytes()))
            next_checkpoint[0] += CHECKPOINT_S

    result = run_sil(params, repeated_cycle(params, SOAK_S), calibration,
                     SilConfig(duration_s=SOAK_S, record_signals=False),
                     log_path=tmp_path / "bus.log", frame_filter=faults, monitor=monitor)
    assert out_of_range == []
    assert result.plant.time_s == pytest.approx(SOAK_S)
    assert sum(faults.counts.values()) > 0 and all(faults.counts[k] > 0 for k in KINDS)
    assert result.tcu is not None and result.tcu.rx.counts.rejected > 0
    assert len(checkpoints) >= 10
    growth = checkpoints[-1][1] - checkpoints[0][1]
    print(f"soak: RSS {checkpoints[0][1] / 1e6:.1f} MB after warm-up, "
          f"{checkpoints[-1][1] / 1e6:.1f} MB at the end, growth {growth / 1e6:+.2f} MB; "
          f"frames {result.frames_logged}, faults {faults.counts}")
    assert growth < MAX_GROWTH_BYTES
