"""The plant's engine on the TCU's torque request (TCU_EngineRequest), and its
fallback to the throttle map: real frames packed by the DBC codec into the
plant node's receiver, the same checks as every frame."""

from __future__ import annotations

import can
import pytest

from dbc.codec import default_codec
from plant_emulator.engine import Engine
from plant_emulator.node import PlantNode
from plant_emulator.params import load_vehicle_params
from plant_emulator.plant import Plant

CODEC = default_codec()
REQUEST = CODEC.message("TCU_EngineRequest")
PERIOD_S = 0.01


def _frame(torque_nm: float, active: int, counter: int, now_s: float,
           corrupt: bool = False) -> can.Message:
    data = bytearray(CODEC.pack_physical(REQUEST, {"EngineTorqueRequest": torque_nm,
                                                   "DemandedPower": 20.0,
                                                   "EngineRequestActive": active}, counter))
    if corrupt:
        data[0] ^= 0xFF
    return can.Message(timestamp=now_s, arbitration_id=REQUEST.frame_id, is_extended_id=False,
                       data=data)


def _node() -> PlantNode:
    return PlantNode(Plant(load_vehicle_params(), "cvt"), CODEC)


def test_a_fresh_active_request_sets_the_engine_torque_and_its_loss_the_throttle_map() -> None:
    node = _node()
    t = 0.0
    for k in range(5):
        t = k * PERIOD_S
        node.on_frame(_frame(150.0, 1, k, t), t)
        node.apply_inputs(t)
    assert node.plant.torque_request_nm == pytest.approx(150.0)
    assert node.tcu_requesting
    node.apply_inputs(t + 0.04)  # within 4.5 cycles: still fresh
    assert node.plant.torque_request_nm == pytest.approx(150.0)
    node.apply_inputs(t + 0.05)  # the stream lost: the throttle map
    assert node.plant.torque_request_nm is None and not node.tcu_requesting


def test_an_inactive_or_corrupted_request_leaves_the_throttle_map() -> None:
    node = _node()
    node.on_frame(_frame(150.0, 0, 0, 0.0), 0.0)
    node.apply_inputs(0.0)
    assert node.plant.torque_request_nm is None  # inactive (the TCU outside RUN)
    node.on_frame(_frame(150.0, 1, 1, 0.01, corrupt=True), 0.01)
    node.apply_inputs(0.01)
    assert node.plant.torque_request_nm is None  # rejected by the CRC check
    assert node.rx.counts.crc == 1


def test_the_engine_delivers_the_request_within_its_full_load_curve() -> None:
    params = load_vehicle_params()
    engine = Engine(params.engine)
    plant = Plant(params, "cvt")
    plant.neutral = True  # the engine alone (with the converter's input inertia)
    plant.pedal_pct = 0.0
    plant.torque_request_nm = 200.0
    plant.advance(1)
    assert plant.engine_torque_nm == pytest.approx(200.0, abs=0.5)
    plant.torque_request_nm = 5000.0  # far above full load: full load
    plant.advance(1)
    speed = plant.engine_speed_rpm
    assert plant.engine_torque_nm == pytest.approx(engine.full_load_torque_nm(speed), rel=0.02)
    plant.torque_request_nm = None  # the throttle map, pedal 0: engine braking, no fuel
    plant.advance(1)
    assert plant.engine_torque_nm < 0.0 and plant.fuel_rate_gps == 0.0
