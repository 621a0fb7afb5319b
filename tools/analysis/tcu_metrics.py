"""TCU figures of merit, computed the same way from a simulation and from a log.

Inputs are time-aligned 10 ms arrays of what crossed the bus at each TCU
tick.  Definitions (also in docs/OUTPUTS.md):

* ``mode_share_sporty`` / ``mode_share_economy``: fraction of TCU ticks whose
  ``DriveMode`` is SPORTY / ECONOMY.
* ``ratio_tracking_rmse``: RMS of ``TargetRatio - ActualRatio`` over ticks in
  RUN with ``VehicleSpeed >= LAUNCH_SPEED_KMH`` (outside launch, where the
  torque converter slips and the ratio is parked at its launch value).
* ``engine_speed_tracking_rmse_rpm``: RMS of ``TargetEngineSpeed -
  EngineSpeed`` over the same ticks, restricted further to ticks where the
  target ratio is strictly inside its limits (on a limit the ratio cannot
  move the engine speed any further).
"""

from __future__ import annotations

import numpy as np

STATE_RUN = 1
MODE_ECONOMY = 1
MODE_SPORTY = 2
LAUNCH_SPEED_KMH = 5.0
RATIO_MIN = 0.974
RATIO_MAX = 4.714
RATIO_EPS = 0.0015


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def tcu_metrics(
    drive_mode: np.ndarray,
    tcu_state: np.ndarray,
    target_ratio: np.ndarray,
    actual_ratio: np.ndarray,
    target_engine_speed_rpm: np.ndarray,
    engine_speed_rpm: np.ndarray,
    vehicle_speed_kmh: np.ndarray,
) -> dict[str, float]:
    n = drive_mode.size
    tracking = (tcu_state == STATE_RUN) & (vehicle_speed_kmh >= LAUNCH_SPEED_KMH)
    inside = tracking & (target_ratio > RATIO_MIN + RATIO_EPS) & (target_ratio < RATIO_MAX - RATIO_EPS)
    return {
        "mode_share_sporty": float(np.count_nonzero(drive_mode == MODE_SPORTY) / n) if n else 0.0,
        "mode_share_economy": float(np.count_nonzero(drive_mode == MODE_ECONOMY) / n) if n else 0.0,
        "ratio_tracking_rmse": _rms(target_ratio[tracking] - actual_ratio[tracking]),
        "engine_speed_tracking_rmse_rpm": _rms(
            target_engine_speed_rpm[inside] - engine_speed_rpm[inside]
        ),
        "run_share": float(np.count_nonzero(tcu_state == STATE_RUN) / n) if n else 0.0,
    }
