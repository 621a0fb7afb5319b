"""``ecu --stats-json``'s ``degraded_onsets``: at each RUN -> DEGRADED the TCU's own
view, with real nodes and real frames: a silence shows as the inputs' ages and no
rejection; frames its checks refuse show as rejections with the last reason; a
late read shows as the read lag."""

from __future__ import annotations

from dbc.codec import default_codec
from ecu.calibration import load_calibration
from ecu.core import DEGRADED, RUN
from ecu.layout import OUT
from ecu.node import EcuNode
from plant_emulator.node import PlantNode
from plant_emulator.params import load_vehicle_params
from plant_emulator.plant import Plant
from tests.system.test_socketcan import _tcu_explains, _tcu_record
from tools.rt.degraded import DegradedOnsets


def _run(schedule: list[tuple[float, str]], end_s: float, lag_s: float = 0.0
         ) -> tuple[DegradedOnsets, list[int]]:
    """Plant frames to the TCU every 10 ms until ``end_s``; ``schedule``: from each time
    on, ``ok`` frames, ``none`` (a silence) or ``crc`` (every frame's CRC broken)."""
    codec = default_codec()
    plant = Plant(load_vehicle_params(), "cvt")
    plant.reset()
    plant_node = PlantNode(plant, codec, use_tcu=True)
    tcu = EcuNode(codec, load_calibration())
    clock = {"wall": 1000.0}
    onsets = DegradedOnsets(tcu, wall=lambda: clock["wall"])
    states = []
    for k in range(round(end_s / 0.01)):
        now_s = k * 0.01
        clock["wall"] = 1000.0 + now_s + lag_s
        mode = [m for t, m in schedule if t <= now_s + 1e-9][-1]
        for msg in plant_node.frames_due(k * 10, now_s):
            if mode == "none":
                continue
            if mode == "crc":
                msg.data[0] ^= 0xFF
            msg.timestamp = 1000.0 + now_s  # the bus's stamp, in the wall clock
            onsets.on_frame(msg)
            tcu.on_frame(msg, now_s)
        for msg in tcu.tick(now_s):  # the plant follows the TCU (ratio plausible)
            plant_node.on_frame(msg, now_s)
        plant_node.apply_inputs(now_s)
        plant.advance(10)
        onsets.after_tick(now_s, 0.002)
        states.append(int(tcu.core.out[OUT.tcu_state]))
    return onsets, states


def test_a_silence_and_refused_frames_are_told_apart() -> None:
    onsets, states = _run([(0.0, "ok"), (1.5, "none"), (1.8, "ok"), (3.5, "crc"),
                           (3.8, "ok")], 7.0)
    assert RUN in states and states[-1] == RUN
    first, second = onsets.onsets
    assert first["causes"] == second["causes"] == ["inputs"]
    assert 1.54 <= first["tick_s"] <= 1.56 and first["wall_s"] == 1000.0 + first["tick_s"]
    assert first["rejected_before"] == 0 and first["last_reject"] is None
    ages = [m["age_ms"] for m in first["messages"].values()]
    assert all(a > 45.0 for a in ages), first
    assert first["tick_late_ms"] == 2.0
    assert 3.54 <= second["tick_s"] <= 3.56
    assert second["rejected_before"] >= 8  # ~two frames a tick for 45 ms, all refused
    assert second["last_reject"]["reason"] == "crc" and second["last_reject"]["ago_ms"] <= 10
    assert onsets.as_json()["not_recorded"] == 0
    assert states.count(DEGRADED) > 0


def test_the_read_lag_is_the_wall_clock_after_the_bus_stamp() -> None:
    onsets, _ = _run([(0.0, "ok"), (1.5, "none"), (1.8, "ok")], 2.5, lag_s=0.030)
    lags = [m["read_lag_ms"] for m in onsets.onsets[0]["messages"].values()]
    assert lags == [30.0, 30.0]


def test_the_tcu_s_own_view_explains_an_onset_only_with_a_cause() -> None:
    """The SocketCAN guest's hil check (tests/system/test_socketcan.py) takes an onset the bus does not
    explain as explained only by a cause in the TCU's record: refused frames, a late
    read or tick, a plausibility check, a stranger; fresh inputs read on time with
    nothing refused are not."""
    calm = {"causes": ["inputs"], "wall_s": 10.0, "rejected_before": 0, "tick_late_ms": 1.0,
            "messages": {"PLANT_Driver": {"age_ms": 46.0, "read_lag_ms": 0.4},
                         "PLANT_Powertrain": {"age_ms": 46.0, "read_lag_ms": None}}}
    assert not _tcu_explains(calm)
    assert _tcu_explains(dict(calm, rejected_before=3))
    assert _tcu_explains(dict(calm, tick_late_ms=60.0))
    assert _tcu_explains(dict(calm, messages={"PLANT_Driver": {"age_ms": 50.0,
                                                               "read_lag_ms": 48.0}}))
    assert _tcu_explains(dict(calm, causes=["implausible:speed_dynamics"]))
    assert _tcu_explains(dict(calm, causes=["inputs", "id_conflict"]))
    records = [dict(calm, wall_s=9.0), calm, dict(calm, wall_s=10.25)]
    assert _tcu_record(records, 10.1) is calm
    assert _tcu_record(records, 11.0) is None
