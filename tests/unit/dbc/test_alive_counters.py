"""The nodes' alive counters count their 10 ms cycles since the start.

A node running late skips cycles (``tools.rt.realtime.Ratekeeper``); a counter
that advanced one per frame sent would then stand still against the
receiver's clock and, after a skip of 3 frames or more without a silence, be
rejected as ``stale`` for good (``dbc.receive``).  In the SIL, which skips
nothing, the counters are what they always were (0, 1, 2, ... from the first
frame): the golden logs are unchanged.
"""

from __future__ import annotations

from dbc.codec import default_codec
from ecu.calibration import load_calibration
from ecu.node import EcuNode
from plant_emulator.node import PlantNode
from plant_emulator.params import load_vehicle_params
from plant_emulator.plant import Plant

CODEC = default_codec()


def _counter(data: bytes | bytearray) -> int:
    return data[1] & 0x0F


def test_the_tcus_counter_counts_cycles_also_across_skipped_ones() -> None:
    node = EcuNode(CODEC, load_calibration())
    cycles = [0, 1, 2, 3, 7, 8, 20, 21]  # 3 and 11 cycles skipped
    counters = [_counter(node.tick(c * 0.010)[0].data) for c in cycles]
    assert counters == [c % 16 for c in cycles]


def test_the_plants_counters_count_cycles_also_across_skipped_ones() -> None:
    plant = Plant(load_vehicle_params(), "cvt")
    plant.reset()
    node = PlantNode(plant, CODEC)
    cycles = [0, 1, 2, 6, 7, 10, 30, 31]
    fast, slow = [], []
    for c in cycles:
        frames = node.frames_due(c * 10, c * 0.010)
        fast.append(_counter(frames[0].data))
        if len(frames) == 3:
            slow.append((c, _counter(frames[2].data)))
    assert fast == [c % 16 for c in cycles]
    assert slow == [(0, 0), (10, 1), (30, 3)]
