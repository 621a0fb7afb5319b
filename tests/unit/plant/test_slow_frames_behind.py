"""The plant's 100 ms frame keeps going when its node skips cycles (behind schedule)."""

from __future__ import annotations

from dbc.codec import default_codec
from plant_emulator.node import PlantNode
from plant_emulator.params import load_vehicle_params
from plant_emulator.plant import Plant

CODEC = default_codec()
SLOW_ID = CODEC.message("PLANT_Status").frame_id


def _slow_ticks(ticks_ms: list[int]) -> list[int]:
    node = PlantNode(Plant(load_vehicle_params(), "cvt"), CODEC)
    return [t for t in ticks_ms
            if any(m.arbitration_id == SLOW_ID for m in node.frames_due(t, t / 1000.0))]


def test_on_schedule_the_slow_frame_is_every_100_ms() -> None:
    assert _slow_ticks(list(range(0, 1000, 10))) == list(range(0, 1000, 100))


def test_skipping_cycles_does_not_skip_the_slow_frame() -> None:
    # every third cycle runs (30 ms of work a 10 ms cycle): 0, 30, 60, 90, 120, ...
    ticks = list(range(0, 1000, 30))
    sent = _slow_ticks(ticks)
    assert sent == [0, 120, 210, 300, 420, 510, 600, 720, 810, 900]
