"""The engine map's minimum BSFC, computed, and the vehicle files' comment about it."""

from __future__ import annotations

import re

import pytest

from ecu.lines import min_bsfc_g_per_kwh
from plant_emulator.engine import Engine
from plant_emulator.params import builtin_vehicles, load_vehicle_params


def test_the_overdrive_overlay_keeps_table1s_engine() -> None:
    """The overdrive file is an overlay without an engine of its own: the comment
    checked below is Table I's, and holds for it too."""
    assert load_vehicle_params("overdrive").engine == load_vehicle_params("table1").engine


@pytest.mark.parametrize("name", ["table1"])
def test_the_comment_states_the_maps_minimum_bsfc(name: str) -> None:
    engine = Engine(load_vehicle_params(name).engine)
    bsfc, speed, torque = min_bsfc_g_per_kwh(engine)
    assert (speed, torque) == (1500.0, 392.0)  # peak torque, full load
    text = builtin_vehicles()[name].read_text(encoding="utf-8")
    stated = re.search(r"minimum BSFC of ([\d.]+) g/kWh \(([\d.]+) Nm3/kWh\) at (\d+) rpm", text)
    assert stated, "the vehicle file's comment on the minimum BSFC is missing"
    assert float(stated.group(1)) == pytest.approx(bsfc, abs=0.05)
    assert float(stated.group(2)) == pytest.approx(engine.bsfc_nm3_per_kwh(speed, torque),
                                                   abs=0.0005)
    assert int(stated.group(3)) == speed
    rated = re.search(r"and ([\d.]+) g/kWh at rated power", text)
    assert rated and float(rated.group(1)) == pytest.approx(
        engine.bsfc_g_per_kwh(2300.0, 335.9), abs=0.05)


def test_the_fuel_grid_is_fuel_rate_gps_at_every_point() -> None:
    """The static optimum's table (one compiled call) holds exactly what
    ``fuel_rate_gps`` gives point by point: 0 at or below the drag (fuel cut), NaN
    above full load, both vehicles."""
    import numpy as np

    from plant_emulator.engine import Engine
    from tools.sim.choices import vehicle_choice

    for name in (None, "overdrive"):
        params = vehicle_choice(name)[0].engine
        engine = Engine(params)
        speeds = np.arange(params.idle_speed_rpm, params.governor_speed_rpm + 1.0, 37.0)
        torques = np.arange(-200.0, 520.0, 3.5)
        grid = engine.fuel_rate_grid(speeds, torques)
        point = np.array([[engine.fuel_rate_gps(float(n), float(t)) for t in torques]
                          for n in speeds])
        assert np.array_equal(grid, point, equal_nan=True)
        assert (grid[:, torques < -150.0] == 0.0).all()  # below the drag: cut
        full = np.array([engine.full_load_torque_nm(float(n)) for n in speeds])
        above = torques[None, :] > full[:, None] + 5.0
        within = (torques[None, :] >= 0.0) & (torques[None, :] < full[:, None] - 5.0)
        assert above.any() and within.any()
        assert np.isnan(grid[above]).all() and np.isfinite(grid[within]).all()
