"""Inputs whose redundant signals agree, for tests that drive the step by hand.

The step cross-checks vehicle speed against output speed and engine speed
against ``actual ratio x output speed`` (:func:`ecu.core.supervise`); a test
bench that only sets the output speed and the actual ratio makes them agree
with :func:`make_plausible` (a locked converter, the engine at least at idle).
"""

from __future__ import annotations

from ecu.calibration import load_calibration
from ecu.core import TcuInputs

#: output speed raw (0.25 rpm) per vehicle speed raw (0.01 km/h), Q12
OUT_PER_VS_Q12 = load_calibration().plausibility.output_per_vehicle_speed_q12


def vehicle_speed_raw(output_speed_raw: int) -> int:
    return round(output_speed_raw * 4096 / OUT_PER_VS_Q12)


def engine_speed_raw(actual_ratio_raw: int, output_speed_raw: int) -> int:
    return max(round(actual_ratio_raw * output_speed_raw / 4000), 700)


def make_plausible(inp: TcuInputs) -> TcuInputs:
    """``inp`` with vehicle and engine speed set from its output speed and actual ratio."""
    inp.vehicle_speed_raw = vehicle_speed_raw(inp.output_speed_raw)
    inp.engine_speed_raw = engine_speed_raw(inp.actual_ratio_raw, inp.output_speed_raw)
    return inp
