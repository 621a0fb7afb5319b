"""Neutral at standstill in the closed loop (TCU_Command.NeutralRequest through the
DBC's frames, simulated time): the bus stands braked, the TCU releases the forward
clutch after the delay and the engine idles unloaded; the brake let go and the
pedal pressed, the clutch fills and bites with the engine held at idle, then the
bus launches as before, a fill time later."""

from __future__ import annotations

import numpy as np

import cvtbench

STOP_S, GO_S = 1.0, 8.0


def stand_then_go(calibration: dict[str, int] | None) -> dict[str, np.ndarray]:
    t = np.array([0.0, GO_S, GO_S + 0.01, GO_S + 12.0])
    run = cvtbench.simulate(pedal={"time_s": t, "pedal_pct": np.array([0.0, 0.0, 40.0, 40.0]),
                                   "brake_pct": np.array([30.0, 30.0, 0.0, 0.0])},
                            probability=0.0, calibration=calibration)
    return run.signals


def test_released_while_standing_braked_and_a_launch_a_fill_time_later() -> None:
    nas, drive = stand_then_go(None), stand_then_go({"neutral_at_stop.enabled": 0})
    t = nas["time_s"]
    standing = (t > STOP_S + 1.5) & (t < GO_S)
    assert nas["neutral_request"][standing].min() == 1.0
    assert drive["neutral_request"].max() == 0.0
    assert not nas["neutral_request"][t > GO_S + 0.02].any()  # engaged as the brake goes
    # idle with the converter at stall against idle unloaded
    fuel_nas = float(np.mean(nas["fuel_rate_gps"][standing]))
    fuel_drive = float(np.mean(drive["fuel_rate_gps"][standing]))
    assert fuel_nas < 0.7 * fuel_drive, (fuel_nas, fuel_drive)
    # the clutch fills with the engine held at idle: no flare, then the launch
    filling = (t > GO_S) & (t < GO_S + 0.28)
    assert nas["engine_torque_request_nm"][filling].max() == 0.0
    assert nas["engine_speed_rpm"][filling].max() < 800.0
    def moving(c: dict[str, np.ndarray]) -> float:
        return float(c["time_s"][np.argmax(c["vehicle_speed_kmh"] > 1.0)])
    delay = moving(nas) - moving(drive)
    assert 0.2 < delay < 0.5, delay
    for c in (nas, drive):  # the engine kept in its window throughout
        assert c["engine_speed_rpm"].max() < 2800.0 and c["engine_speed_rpm"].min() > 600.0
