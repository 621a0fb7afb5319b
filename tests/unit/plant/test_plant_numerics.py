"""Integration step, determinism, CVT actuator and the Fig. 5 findings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cvtbase import metrics
from plant_emulator.drivers import CycleFollower, PedalTrace
from plant_emulator.params import load_vehicle_params
from plant_emulator.plant import Plant
from plant_emulator.run import Trace, simulate

MANHATTAN = Path(__file__).resolve().parents[3] / "plant_emulator" / "cycles" / "manhattan_bus.csv"


@pytest.fixture(scope="module")
def params():  # type: ignore[no-untyped-def]
    return load_vehicle_params()


def full_pedal(duration_s: float) -> PedalTrace:
    return PedalTrace(np.array([0.0, duration_s]), np.array([100.0, 100.0]))


@pytest.fixture(scope="module")
def launch(params) -> dict[str, Trace]:  # type: ignore[no-untyped-def]
    return {name: simulate(params, full_pedal(25.0), name) for name in ("at", "cvt")}


@pytest.mark.parametrize("transmission", ["cvt", "at"])
def test_halving_the_step_changes_the_speed_trace_by_less_than_0_1_kmh(params, transmission) -> None:  # type: ignore[no-untyped-def]
    cycle = CycleFollower.from_csv(MANHATTAN, params)
    coarse = simulate(params, cycle, transmission, dt_s=0.001)  # the whole cycle
    fine = simulate(params, cycle, transmission, dt_s=0.0005)
    assert np.array_equal(coarse.time_s, fine.time_s)
    assert np.max(np.abs(coarse["vehicle_speed_kmh"] - fine["vehicle_speed_kmh"])) < 0.1


@pytest.mark.parametrize("transmission", ["cvt", "at"])
def test_same_inputs_give_byte_identical_outputs(params, transmission, tmp_path) -> None:  # type: ignore[no-untyped-def]
    cycle = CycleFollower.from_csv(MANHATTAN, params)
    paths = []
    for k in range(2):
        trace = simulate(params, cycle, transmission, duration_s=60.0)
        paths.append(tmp_path / f"run{k}.csv")
        trace.write_csv(paths[-1])
    assert paths[0].read_bytes() == paths[1].read_bytes()
    # and a reset plant replays the same states
    plant = Plant(params, transmission)
    first = []
    for _ in range(2):
        plant.reset()
        plant.pedal_pct = 70.0
        for _ in range(3000):
            plant.step()
        first.append((plant.vehicle_speed_kmh, plant.engine_speed_rpm, plant.fuel_g, plant.ratio))
    assert first[0] == first[1]


def test_cvt_follows_a_commanded_ratio_within_its_actuator_rate(params) -> None:  # type: ignore[no-untyped-def]
    plant = Plant(params, "cvt")
    plant.pedal_pct = 40.0
    for _ in range(4000):
        plant.step()
    plant.ratio_command = 0.974
    ratios = []
    for _ in range(3000):
        plant.step()
        ratios.append(plant.ratio)
    rate = np.max(np.abs(np.diff(ratios))) / plant.dt_s
    assert rate <= params.cvt.max_ratio_rate_per_s + 1e-9
    assert ratios[-1] == pytest.approx(0.974, abs=1e-3)
    plant.ratio_command = 9.0  # clamped to the ratio range
    for _ in range(3000):
        plant.step()
    assert plant.ratio == pytest.approx(params.cvt.ratio_max, abs=1e-3)


def test_full_pedal_launch_cvt_ratio_has_no_steps_while_at_steps_between_gears(launch) -> None:  # type: ignore[no-untyped-def]
    at, cvt = launch["at"], launch["cvt"]
    assert set(np.unique(at["gear"])) == {1.0, 2.0, 3.0}
    assert metrics.ratio_steps(at["ratio"], 0.1) >= 2
    assert metrics.ratio_steps(cvt["ratio"], 0.1) == 0
    assert cvt["ratio"][-1] == pytest.approx(0.974)


def test_full_pedal_launch_cvt_shows_no_shift_torque_dip_or_engine_speed_drop(launch) -> None:  # type: ignore[no-untyped-def]
    at, cvt = launch["at"], launch["cvt"]
    events = metrics.shift_times(at.time_s, at["gear"])
    assert len(events) == 2
    at_dips = metrics.torque_dips_nm(at.time_s, at["trans_output_torque_nm"], events)
    cvt_dips = metrics.torque_dips_nm(cvt.time_s, cvt["trans_output_torque_nm"], events)
    at_drops = metrics.engine_speed_drops_rpm(at.time_s, at["engine_speed_rpm"], events)
    cvt_drops = metrics.engine_speed_drops_rpm(cvt.time_s, cvt["engine_speed_rpm"], events)
    assert min(at_dips) > 150.0 and min(at_drops) > 200.0  # the AT's shift shock
    assert all(c < 0.5 * a for c, a in zip(cvt_dips, at_dips, strict=True))
    assert all(c < 0.25 * a for c, a in zip(cvt_drops, at_drops, strict=True))


def test_full_pedal_launch_cvt_speed_is_not_below_the_at_speed(launch) -> None:  # type: ignore[no-untyped-def]
    at, cvt = launch["at"], launch["cvt"]
    deficit = at["vehicle_speed_kmh"] - cvt["vehicle_speed_kmh"]
    # tolerance: in 1st gear both run 4.714; the CVT's heavier primary pulley and
    # pump cost it < 0.3 km/h for a moment; from then on it is ahead (Fig. 5)
    assert np.max(deficit) < 0.3
    after_first_shift = at.time_s > metrics.shift_times(at.time_s, at["gear"])[0] + 0.5
    assert np.all(deficit[after_first_shift] <= 0.05)
    assert cvt["distance_m"][-1] > at["distance_m"][-1]


def test_at_upshift_has_torque_and_inertia_phases_of_about_half_a_second(params) -> None:  # type: ignore[no-untyped-def]
    trace = simulate(params, full_pedal(6.0), "at")
    t, ratio, gear = trace.time_s, trace["ratio"], trace["gear"]
    first = metrics.shift_times(t, gear)[0]
    slipping = (ratio < params.at.gear_ratios[0] - 1e-6) & (ratio > params.at.gear_ratios[1] + 1e-6)
    slip_time = np.count_nonzero(slipping & (t < first + 0.05)) * (t[1] - t[0])
    assert 0.5 * params.at.inertia_phase_s < slip_time <= 1.2 * params.at.inertia_phase_s
    total = params.at.torque_phase_s + params.at.inertia_phase_s
    assert 0.3 < total < 0.8
