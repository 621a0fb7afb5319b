"""A lift-off does not push the bus on (docs/ARCHITECTURE.md): with the pedal released
the set-point's engine speed falls no faster than the engine's own drag slows it, so
the ratio does not take the engine's inertia out through the wheels against the
driver's brakes.  Closed loop through the DBC's frames, simulated time."""

from __future__ import annotations

import numpy as np

import cvtbench

LIFT_S = 12.0  # sporty at 40 % pedal from standstill: 26 km/h, 1900 rpm here


def lift_off(calibration: dict[str, int] | None) -> dict[str, np.ndarray]:
    t = np.array([0.0, LIFT_S, LIFT_S + 0.01, LIFT_S + 6.0])
    run = cvtbench.simulate(pedal={"time_s": t, "pedal_pct": np.array([40.0, 40.0, 0.0, 0.0]),
                                   "brake_pct": np.array([0.0, 0.0, 10.0, 10.0])},
                            vehicle="overdrive", probability=1.0, calibration=calibration)
    return run.signals


def after_lift(c: dict[str, np.ndarray], seconds: float) -> np.ndarray:
    return (c["time_s"] >= LIFT_S) & (c["time_s"] < LIFT_S + seconds)


def test_a_lift_off_with_the_brake_on_gets_no_push_from_the_engine() -> None:
    c = lift_off(None)
    first = after_lift(c, 1.0)
    k = int(np.argmax(first))
    assert c["engine_speed_rpm"][k] > 1800.0  # the lift-off is from high on the sporty line
    force = c["wheel_force_n"][first]
    assert force.mean() < 0.0, force.mean()  # the engine brakes a little, it does not push
    push_kj = float(np.sum(np.maximum(c["wheel_force_n"] * c["vehicle_speed_kmh"] / 3.6, 0.0)
                           [after_lift(c, 4.0)]) * 0.01 / 1000.0)
    assert push_kj < 2.0, push_kj
    # the engine comes down at about its own drag's rate (300 rpm/s), not at 1000
    drop = c["engine_speed_rpm"][k] - c["engine_speed_rpm"][k + 200]
    assert 450.0 < drop < 700.0, drop


def test_at_the_pedal_rate_the_engine_pushed_the_bus_on() -> None:
    """What the tip-out rate is for (and that the test above can fail): at the pedal's
    1000 rpm/s the bus was pushed on at ~1.8 kN over the first second."""
    c = lift_off({"ratio.tipout_engine_rate_rpm_per_s": 1000})
    assert c["wheel_force_n"][after_lift(c, 1.0)].mean() > 1000.0
