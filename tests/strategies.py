"""Hypothesis strategies shared by the tests: TCU inputs and calibrations, CAN IDs.

One definition each, so the property tests of the step, its compiled run, its
int32 proof and the fuzzers all draw from the same ranges.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from hypothesis import strategies as st

from dbc.codec import default_codec
from ecu.calibration import Calibration, load_calibration
from ecu.core import TcuInputs

CAL = load_calibration()
CODEC = default_codec()
#: every frame ID of the DBC
KNOWN_IDS = sorted(CODEC.by_id)

# full raw ranges of the DBC signals feeding each input
inputs_strategy = st.builds(
    TcuInputs,
    pedal_raw=st.integers(0, 1023),
    brake_raw=st.integers(0, 1023),
    vehicle_speed_raw=st.integers(0, 65535),
    engine_speed_raw=st.integers(0, 16383),
    actual_ratio_raw=st.integers(0, 8191),
    output_speed_raw=st.integers(0, 65535),
    inputs_valid=st.booleans(),
    force_mode=st.integers(0, 3),
    probability_override_raw=st.one_of(st.just(-1), st.integers(0, 1023)),
    limp_home_request=st.booleans(),
    id_conflict=st.booleans(),
)
sequence_strategy = st.lists(st.tuples(inputs_strategy, st.integers(1, 400)), min_size=1,
                             max_size=8)


def _meta_range(cls: type, name: str) -> st.SearchStrategy[int]:
    meta = {f.name: f.metadata for f in dataclasses.fields(cls)}[name]
    return st.integers(meta["min"], meta["max"])


@st.composite
def calibration_strategy(draw: st.DrawFn) -> Calibration:
    """The shipped calibration with gains, limits and tables anywhere in their bounds."""
    pi = CAL.pi
    n = len(CAL.lines.pedal_breakpoints_raw)
    rpm = st.lists(st.integers(0, 8000), min_size=n, max_size=n).map(tuple)
    return dataclasses.replace(
        CAL,
        pi=dataclasses.replace(
            pi,
            kp_q8=draw(_meta_range(type(pi), "kp_q8")),
            ki_q16_per_step=draw(_meta_range(type(pi), "ki_q16_per_step")),
            integral_limit_raw=draw(_meta_range(type(pi), "integral_limit_raw")),
        ),
        ratio=dataclasses.replace(
            CAL.ratio, rate_limit_raw_per_step=draw(st.integers(1, 500)),
            launch_output_speed_raw=draw(st.integers(1, 40000)),
            target_engine_rate_rpm_per_s=draw(
                _meta_range(type(CAL.ratio), "target_engine_rate_rpm_per_s")),
            tipout_engine_rate_rpm_per_s=draw(
                _meta_range(type(CAL.ratio), "tipout_engine_rate_rpm_per_s")),
            tipout_pedal_max_raw=draw(st.integers(0, 1000)),
        ),
        probability=_probability(draw),
        classifier=_classifier(draw),
        lines=dataclasses.replace(
            CAL.lines, sporty_engine_speed_rpm=draw(rpm), economy_engine_speed_rpm=draw(rpm),
            throttle_sporty_engine_speed_rpm=draw(rpm),
            throttle_economy_engine_speed_rpm=draw(rpm),
        ),
        engine=_engine(draw),
        engine_request=_engine_request(draw),
        plausibility=dataclasses.replace(CAL.plausibility, **{
            name: draw(_meta_range(type(CAL.plausibility), name)) for name in (
                "output_per_vehicle_speed_q12", "output_speed_tolerance_raw",
                "engine_speed_below_rpm", "engine_speed_above_rpm", "ratio_tolerance_raw",
                "max_output_speed_rise_raw_per_step")},
            ratio_delay_ms=10 * draw(st.integers(0, 50)),
            actuator_time_constant_ms=draw(st.integers(1, 2000)),
            actuator_rate_limit_raw_per_step=draw(st.integers(1, 5000)),
            ratio_debounce_ms=10 * draw(st.integers(1, 100)),
            debounce_ms=10 * draw(st.integers(1, 100))),
        neutral_at_stop=dataclasses.replace(CAL.neutral_at_stop, **{
            name: draw(_meta_range(type(CAL.neutral_at_stop), name)) for name in (
                "enabled", "brake_min_raw", "pedal_max_raw", "output_speed_max_raw")},
            delay_ms=10 * draw(st.integers(1, 500)), fill_ms=10 * draw(st.integers(0, 100))),
    )


def _classifier(draw: st.DrawFn) -> Any:
    window_steps = draw(st.integers(10, 1000))
    return dataclasses.replace(CAL.classifier, window_ms=10 * window_steps,
                               rise_time_ms=10 * draw(st.integers(1, window_steps)),
                               dwell_ms=10 * draw(st.integers(0, 6000)))


def _probability(draw: st.DrawFn) -> Any:
    block_ms = 10 * draw(st.integers(1, 6000))
    return dataclasses.replace(CAL.probability, block_ms=block_ms,
                               horizon_ms=10 * draw(st.integers(block_ms, 360000)),
                               backdate=draw(st.integers(0, 1)))


def _engine_request(draw: st.DrawFn) -> Any:
    r = type(CAL.engine_request)
    return dataclasses.replace(CAL.engine_request, **{
        name: draw(_meta_range(r, name))
        for name in ("power_max_10w", "min_speed_rpm", "inertia_g_m2", "control_mode",
                     "sporty_progression_pct", "economy_progression_pct")})


def _engine(draw: st.DrawFn) -> Any:
    e = type(CAL.engine)
    max_speed = draw(_meta_range(e, "max_speed_rpm"))
    margin = draw(st.integers(0, min(1000, max_speed - 1)))
    return dataclasses.replace(
        CAL.engine, max_speed_rpm=max_speed, overspeed_margin_rpm=margin,
        min_speed_rpm=draw(st.integers(0, min(4000, max_speed - margin - 1))),
        min_speed_above_output_raw=draw(_meta_range(e, "min_speed_above_output_raw")))


#: the DBC's IDs, any standard ID, any extended ID
frame_ids = st.one_of(st.sampled_from(KNOWN_IDS), st.integers(0, 0x7FF),
                      st.integers(0, 0x1FFFFFFF))
