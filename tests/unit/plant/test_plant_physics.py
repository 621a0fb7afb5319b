"""Physics checks computed in the test from Table I numbers, not from model code."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_emulator.engine import Engine
from plant_emulator.params import load_vehicle_params
from plant_emulator.plant import Plant
from plant_emulator.torque_converter import TorqueConverter

# Table I
MASS_KG = 9930.0
FRONTAL_AREA_M2 = 5.39
DRAG_COEFFICIENT = 1.06
ROLLING_COEFFICIENT = 0.01
TYRE_RADIUS_M = 0.405
FINAL_DRIVE = 10.544
RATED_POWER_KW = 80.9
G = 9.80665


def run_plant(plant: Plant, seconds: float) -> None:
    for _ in range(int(round(seconds / plant.dt_s))):
        plant.step()


@pytest.fixture(scope="module")
def params():  # type: ignore[no-untyped-def]
    return load_vehicle_params()


def road_load_n(speed_mps: float, air_density: float) -> float:
    return 0.5 * air_density * DRAG_COEFFICIENT * FRONTAL_AREA_M2 * speed_mps**2 \
        + ROLLING_COEFFICIENT * MASS_KG * G


def test_full_load_curve_peaks_at_rated_80_9_kw_at_2300_rpm(params) -> None:  # type: ignore[no-untyped-def]
    engine = Engine(params.engine)
    power_kw = [engine.full_load_torque_nm(n) * n * math.pi / 30.0 / 1000.0 for n in range(600, 2900, 10)]
    assert engine.full_load_torque_nm(2300.0) * 2300.0 * math.pi / 30.0 / 1000.0 == pytest.approx(
        RATED_POWER_KW, abs=0.05)
    assert max(power_kw) == pytest.approx(RATED_POWER_KW, abs=0.05)


def test_part_throttle_torque_falls_with_speed_like_a_throttled_engine(params) -> None:  # type: ignore[no-untyped-def]
    engine = Engine(params.engine)
    torques = [engine.torque_nm(n, 30.0) for n in range(1200, 2500, 100)]
    assert all(b < a for a, b in zip(torques, torques[1:], strict=False))
    assert all(engine.torque_nm(1500.0, p) < engine.torque_nm(1500.0, p + 10.0) for p in range(0, 60, 10))


def test_closed_throttle_gives_drag_torque_and_fuel_cut(params) -> None:  # type: ignore[no-untyped-def]
    engine = Engine(params.engine)
    drag = engine.torque_nm(2000.0, 0.0)
    assert drag < 0.0
    assert engine.fuel_rate_gps(2000.0, drag) == 0.0
    assert engine.fuel_rate_gps(2000.0, 100.0) > 0.0


def test_governor_cuts_torque_to_zero_above_governor_speed(params) -> None:  # type: ignore[no-untyped-def]
    engine = Engine(params.engine)
    assert engine.torque_nm(engine.governor_speed_rpm + 10.0, 100.0) < 0.0
    assert engine.full_load_torque_nm(engine.governor_speed_rpm - 100.0) < engine.full_load_torque_nm(
        engine.rated_speed_rpm)


def test_bsfc_map_is_plausible_for_a_natural_gas_engine(params) -> None:  # type: ignore[no-untyped-def]
    engine = Engine(params.engine)
    grid = [engine.bsfc_g_per_kwh(n, t) for n in range(800, 2600, 100) for t in range(40, 400, 20)]
    finite = [b for b in grid if not math.isnan(b)]
    assert 190.0 < min(finite) < 240.0  # ~0.26..0.32 Nm3/kWh
    assert engine.bsfc_g_per_kwh(1500.0, 50.0) > 1.3 * engine.bsfc_g_per_kwh(1500.0, 300.0)
    assert engine.bsfc_nm3_per_kwh(1500.0, 300.0) == pytest.approx(
        engine.bsfc_g_per_kwh(1500.0, 300.0) / 750.0)


def test_idle_governor_holds_the_engine_near_idle_in_neutral(params) -> None:  # type: ignore[no-untyped-def]
    plant = Plant(params, "cvt")
    plant.neutral = True
    run_plant(plant, 5.0)
    assert params.engine.idle_speed_rpm - 30.0 < plant.engine_speed_rpm <= params.engine.idle_speed_rpm
    assert plant.fuel_rate_gps > 0.0


def test_converter_multiplies_torque_at_stall_and_sizes_stall_near_1850_rpm(params) -> None:  # type: ignore[no-untyped-def]
    converter = TorqueConverter(params.torque_converter)
    engine = Engine(params.engine)
    pump, turbine = converter.torques(1000.0 * math.pi / 30.0, 0.0)
    assert turbine / pump == pytest.approx(params.torque_converter.torque_ratio[0])
    # full-throttle stall: where pump torque meets the full-load curve
    stall = next(n for n in range(800, 2800, 10)
                 if converter.torques(n * math.pi / 30.0, 0.0)[0] > engine.full_load_torque_nm(n))
    assert 1700 <= stall <= 2000
    assert converter.torques(200.0, 200.0) == (0.0, 0.0)


@pytest.mark.parametrize("transmission", ["cvt", "at"])
def test_steady_top_speed_wheel_power_equals_drag_plus_rolling_resistance(params, transmission) -> None:  # type: ignore[no-untyped-def]
    plant = Plant(params, transmission)
    plant.pedal_pct = 100.0
    run_plant(plant, 90.0)
    v = plant.vehicle_speed_kmh / 3.6
    assert abs(plant.accel_mps2) < 1e-3
    expected_w = road_load_n(v, params.vehicle.air_density_kg_per_m3) * v
    assert plant.wheel_force_n * v == pytest.approx(expected_w, rel=0.005)
    # and the engine delivers it through the documented losses
    omega = plant.engine_speed_rpm * math.pi / 30.0
    pump_loss = params.cvt.oil_pump_torque_nm if transmission == "cvt" else params.at.oil_pump_torque_nm
    eta = params.cvt.efficiency if transmission == "cvt" else params.at.gear_efficiency[2]
    engine_w = (plant.engine_torque_nm - pump_loss) * omega * eta * params.vehicle.final_drive_efficiency
    assert engine_w == pytest.approx(expected_w, rel=0.005)
    # top speed: governor and the 0.974 ratio
    assert plant.ratio == pytest.approx(0.974, abs=1e-6)
    governor_kmh = params.engine.governor_speed_rpm * math.pi / 30.0 / (0.974 * FINAL_DRIVE) * TYRE_RADIUS_M * 3.6
    assert 36.0 < plant.vehicle_speed_kmh < governor_kmh


def test_coast_down_in_neutral_matches_road_load_deceleration(params) -> None:  # type: ignore[no-untyped-def]
    plant = Plant(params, "cvt")
    plant.pedal_pct = 100.0
    run_plant(plant, 30.0)
    plant.pedal_pct = 0.0
    plant.neutral = True
    v0 = plant.vehicle_speed_kmh / 3.6
    times, speeds = [], []
    for k in range(40000):
        plant.step()
        if k % 1000 == 999:
            times.append((k + 1) * plant.dt_s)
            speeds.append(plant.vehicle_speed_kmh / 3.6)
    # analytic: M dv/dt = -(a v^2 + b), rotating wheels + differential reflected to the road
    body = params.vehicle
    inertia = (body.wheel_inertia_kgm2 + body.differential_inertia_kgm2 * FINAL_DRIVE**2) / TYRE_RADIUS_M**2
    m_eff = MASS_KG + inertia
    a = 0.5 * body.air_density_kg_per_m3 * DRAG_COEFFICIENT * FRONTAL_AREA_M2
    b = ROLLING_COEFFICIENT * MASS_KG * G
    k_ab = math.sqrt(a * b)
    expected = [math.sqrt(b / a) * math.tan(math.atan(v0 * math.sqrt(a / b)) - k_ab * t / m_eff) for t in times]
    assert np.max(np.abs(np.array(speeds) - np.array(expected))) * 3.6 < 0.02
    assert speeds[-1] < 0.8 * v0


def test_bus_does_not_roll_backwards_or_creep_when_held_at_standstill(params) -> None:  # type: ignore[no-untyped-def]
    plant = Plant(params, "at")
    plant.neutral = True
    run_plant(plant, 3.0)
    assert plant.vehicle_speed_kmh == 0.0 and plant.distance_m == 0.0
    plant.neutral = False
    plant.brake_pct = params.driver.standstill_brake_pct  # in drive: brake holds converter creep
    run_plant(plant, 3.0)
    assert plant.vehicle_speed_kmh == 0.0 and plant.distance_m == 0.0
    plant.brake_pct = 0.0  # released: converter creep moves it forwards, never backwards
    run_plant(plant, 3.0)
    assert plant.vehicle_speed_kmh > 0.5


def test_service_brake_decelerates_by_brake_force_over_mass(params) -> None:  # type: ignore[no-untyped-def]
    plant = Plant(params, "cvt")
    plant.pedal_pct = 100.0
    run_plant(plant, 10.0)
    plant.pedal_pct = 0.0
    plant.neutral = True
    plant.brake_pct = 50.0
    v0 = plant.vehicle_speed_kmh
    run_plant(plant, 1.0)
    decel = (v0 - plant.vehicle_speed_kmh) / 3.6
    brake_only = 0.5 * params.vehicle.max_brake_force_n / MASS_KG
    assert brake_only < decel < brake_only * 1.15
    run_plant(plant, 10.0)
    assert plant.vehicle_speed_kmh == 0.0


def test_engine_speed_is_its_own_state_while_the_converter_slips(params) -> None:  # type: ignore[no-untyped-def]
    plant = Plant(params, "cvt")
    plant.pedal_pct = 100.0
    run_plant(plant, 0.5)
    assert not plant.lockup_engaged
    assert plant.engine_speed_rpm > plant.turbine_speed_rpm + 200.0
    run_plant(plant, 3.0)
    assert plant.lockup_engaged
    assert plant.engine_speed_rpm == pytest.approx(plant.turbine_speed_rpm)
