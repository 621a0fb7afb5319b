"""The engine's rev limiter: above its maximum (governor) speed no fuel, whatever the pedal.

An over-speed forced by the driveline (the vehicle driving the engine through a
too-high ratio) then shows in the log as on a vehicle: FuelRate 0 and a
negative EngineTorque (friction and pumping) at an EngineSpeed above 2800 rpm.
"""

from __future__ import annotations

import pytest

from plant_emulator.engine import Engine
from plant_emulator.params import load_vehicle_params

ENGINE = load_vehicle_params().engine


@pytest.mark.parametrize("speed_rpm", [ENGINE.governor_speed_rpm, 3000.0, 4500.0, 7000.0])
@pytest.mark.parametrize("pedal_pct", [0.0, 50.0, 100.0])
def test_fuel_cut_at_and_above_the_maximum_speed(speed_rpm: float, pedal_pct: float) -> None:
    torque, fuel = Engine(ENGINE).torque_and_fuel(speed_rpm, pedal_pct)
    assert fuel == 0.0
    assert torque < 0.0


def test_fuel_below_the_maximum_speed_at_full_pedal() -> None:
    torque, fuel = Engine(ENGINE).torque_and_fuel(ENGINE.governor_speed_rpm - 300.0, 100.0)
    assert fuel > 0.0 and torque > 0.0
