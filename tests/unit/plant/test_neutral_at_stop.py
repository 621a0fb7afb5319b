"""The plant's forward clutch for neutral at standstill (TCU_Command.NeutralRequest):
released while asked, the engine unloaded at idle; driving again the clutch's fill
time after the request ends; a lost command stream means engaged.  Real frames
packed by the DBC codec into the plant node's receiver."""

from __future__ import annotations

import can
import pytest

from dbc.codec import default_codec
from plant_emulator.node import PlantNode
from plant_emulator.params import load_vehicle_params
from plant_emulator.plant import Plant

CODEC = default_codec()
COMMAND = CODEC.message("TCU_Command")
PARAMS = load_vehicle_params()
STEPS_PER_S = 1000  # the plant's 1 ms step


def _command(neutral: int, counter: int, now_s: float) -> can.Message:
    data = CODEC.pack_physical(COMMAND, {"RatioCommand": 4.714, "TargetRatio": 4.714,
                                         "TcuState": 1, "DriveMode": 1,
                                         "NeutralRequest": neutral}, counter)
    return can.Message(timestamp=now_s, arbitration_id=COMMAND.frame_id, is_extended_id=False,
                       data=bytearray(data))


def _standing() -> Plant:
    plant = Plant(PARAMS, "cvt")
    plant.brake_pct = 30.0
    plant.pedal_pct = 0.0
    plant.ratio_command = 4.714
    plant.torque_request_nm = 0.0  # the TCU asks nothing: the idle governor holds idle
    plant.advance(3 * STEPS_PER_S)
    return plant


def test_released_the_engine_idles_unloaded_and_burns_less() -> None:
    plant = _standing()
    in_drive = plant.fuel_rate_gps
    assert plant.turbine_speed_rpm == pytest.approx(0.0, abs=1.0)  # the converter at stall
    plant.neutral_request = True
    plant.advance(3 * STEPS_PER_S)
    assert plant.forward_clutch_released
    assert plant.turbine_speed_rpm == pytest.approx(plant.engine_speed_rpm, abs=1.0)
    assert plant.vehicle_speed_kmh == 0.0
    # idle in drive pays the converter's stall torque (~50 Nm at 700 rpm); released, not
    assert plant.fuel_rate_gps < 0.7 * in_drive, (plant.fuel_rate_gps, in_drive)
    assert 650.0 < plant.engine_speed_rpm < 750.0


def test_engaged_again_the_fill_time_after_the_request_ends() -> None:
    plant = _standing()
    plant.neutral_request = True
    plant.advance(STEPS_PER_S)
    plant.neutral_request = False
    fill_ms = round(PARAMS.cvt.forward_clutch_fill_s * 1000)
    assert fill_ms == 300
    plant.advance(fill_ms - 5)
    assert plant.forward_clutch_released  # still filling
    plant.advance(10)
    assert not plant.forward_clutch_released
    plant.advance(50)
    assert plant.turbine_speed_rpm == pytest.approx(0.0, abs=1.0)  # tied to the output again


def test_the_node_takes_the_request_from_fresh_commands_only() -> None:
    node = PlantNode(Plant(PARAMS, "cvt"), CODEC)
    t = 0.0
    for k in range(3):
        t = k * 0.01
        node.on_frame(_command(1, k, t), t)
        node.apply_inputs(t)
    assert node.plant.neutral_request
    node.on_frame(_command(0, 3, 0.03), 0.03)
    node.apply_inputs(0.03)
    assert not node.plant.neutral_request
    node.on_frame(_command(1, 4, 0.04), 0.04)
    node.apply_inputs(0.04)
    assert node.plant.neutral_request
    node.apply_inputs(0.10)  # the stream lost: the CVT's own map, the clutch engaged
    assert not node.plant.neutral_request and node.plant.ratio_command is None
