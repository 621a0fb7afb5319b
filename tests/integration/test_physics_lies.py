"""Consistent lies against the vehicle's physics (simulated time, real DBC frames).

Frames with a valid CRC and counter whose speeds lie -- OutputSpeed, VehicleSpeed,
EngineSpeed, alone, in pairs or all three, at 0, 0.6 x, 1.5 x or 2 x the true value,
stuck while the bus accelerates, or the whole plant replayed -- at full pedal:
the engine stays at or below its maximum speed (2800 rpm, the governor) in every
sample, and a lie that breaks physics (a jump no bus can brake or accelerate
through) is seen within 100 ms (DEGRADED).  Before the speed-dynamics check,
all three at 0 at 40 km/h took the engine to 7553 rpm in RUN, two at 60 % to
3775 rpm, undetected.

The fast matrix starts from a cruise at 30 % pedal that goes to full pedal at
14.2 s (``tests/data/cruise_then_full.csv``): the lies start at 15 s, the bus
accelerating at 0.8 m/s2 through 27 km/h.  The whole matrix, at 40 km/h top
speed too, and the shipped drive cycles without a false detection are slow.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from ecu.calibration import load_calibration
from plant_emulator.drivers import CycleFollower, PedalTrace
from plant_emulator.params import load_vehicle_params
from tools.sim.faults import FaultInjector, parse_fault
from tools.sim.scenario import builtin_cycles, load_tcu_calibration
from tools.sim.sil import SilConfig, SilResult, run_sil

CAL = load_calibration()
PARAMS = load_vehicle_params()
ENGINE_MAX_RPM = PARAMS.engine.governor_speed_rpm  # 2800
DEGRADED = 2
DETECTION_S = 0.1
CRUISE_THEN_FULL = Path(__file__).resolve().parents[1] / "data" / "cruise_then_full.csv"
SIGNALS = ("OutputSpeed", "VehicleSpeed", "EngineSpeed")
#: every set of one, two or all three speed signals
SIGNAL_SETS = [c for n in (1, 2, 3) for c in itertools.combinations(SIGNALS, n)]
#: the lies: a fault kind and argument for one signal; stuck is physically consistent
LIES = ("value:{}=0", "scale:{}=0.6", "scale:{}=1.5", "scale:{}=2", "stuck:{}")


def faults_for(lie: str, signals: tuple[str, ...], start_s: float, end_s: float) -> list[str]:
    kind, _, arg = lie.partition(":")
    return [f"{kind}@{start_s:g}-{end_s:g}:{arg.format(s)}" for s in signals]


def run(faults: list[str], duration_s: float, pedal: PedalTrace) -> tuple[SilResult, FaultInjector]:
    injector = FaultInjector([parse_fault(f) for f in faults])
    result = run_sil(PARAMS, pedal, CAL, SilConfig(duration_s=duration_s), frame_filter=injector)
    return result, injector


def detected_after(result: SilResult, start_s: float) -> float | None:
    """Seconds from ``start_s`` to the first DEGRADED step (None: never)."""
    t, state = result.columns["time_s"], result.columns["tcu_state"]
    hit = np.nonzero((t >= start_s - 1e-9) & (state == DEGRADED))[0]
    return float(t[hit[0]] - start_s) if hit.size else None


def check_lie(faults: list[str], start_s: float, duration_s: float, pedal: PedalTrace,
              breaks_physics: bool) -> None:
    result, injector = run(faults, duration_s, pedal)
    assert sum(injector.counts.values()) > 0  # the lie was on the bus
    cols = result.columns
    assert cols["engine_speed_rpm"].max() <= ENGINE_MAX_RPM, faults
    at = np.searchsorted(cols["time_s"], start_s)
    assert (cols["tcu_state"][:at] == 1).all()  # no false detection before
    if breaks_physics:
        after = detected_after(result, start_s)
        assert after is not None and after <= DETECTION_S, (faults, after)


def cruise_then_full() -> PedalTrace:
    return PedalTrace.from_csv(CRUISE_THEN_FULL)


# -- fast: the output speed alone and all three together, while accelerating at full
# pedal (every set and lie: the slow matrix below) --
@pytest.mark.parametrize("lie", ("value:{}=0", "scale:{}=0.6", "scale:{}=2", "stuck:{}"))
@pytest.mark.parametrize("signals", [("OutputSpeed",), SIGNALS], ids=lambda s: "+".join(s))
def test_a_lie_while_accelerating_at_full_pedal_keeps_the_engine_safe(
        signals: tuple[str, ...], lie: str) -> None:
    check_lie(faults_for(lie, signals, 15.0, 18.0), 15.0, 19.0, cruise_then_full(),
              breaks_physics=not lie.startswith("stuck"))


def test_the_whole_plant_replayed_while_accelerating_is_seen_within_100_ms() -> None:
    check_lie(["replay@15-18:5"], 15.0, 19.0, cruise_then_full(), breaks_physics=True)


def test_the_speed_check_can_fail() -> None:
    # the same lie with the physics widened out of reach: RUN, the engine over-revved
    import dataclasses  # optional: this test only

    wide = dataclasses.replace(CAL, plausibility=dataclasses.replace(
        CAL.plausibility, coast_fall_max_raw_per_step=1000, speed_step_tolerance_raw=4000,
        engine_speed_step_tolerance_rpm=10000))
    injector = FaultInjector([parse_fault(f) for f in faults_for("scale:{}=0.6", SIGNALS, 15, 18)])
    result = run_sil(PARAMS, cruise_then_full(), wide, SilConfig(duration_s=19.0),
                     frame_filter=injector)
    assert detected_after(result, 15.0) is None
    assert result.columns["engine_speed_rpm"].max() > ENGINE_MAX_RPM


# -- slow: the whole matrix, while accelerating and at 40 km/h top speed ----------------
def full_pedal(duration_s: float) -> PedalTrace:
    return PedalTrace(np.array([0.0, duration_s]), np.array([100.0, 100.0]))


@pytest.mark.slow  # 35 runs: its own CI step (-m slow)
@pytest.mark.parametrize("lie", LIES)
@pytest.mark.parametrize("signals", SIGNAL_SETS, ids=lambda s: "+".join(s))
def test_every_lie_while_accelerating_keeps_the_engine_safe(
        signals: tuple[str, ...], lie: str) -> None:
    check_lie(faults_for(lie, signals, 15.0, 20.0), 15.0, 22.0, cruise_then_full(),
              breaks_physics=not lie.startswith("stuck"))


@pytest.mark.slow  # 35 runs of 57 s: its own CI step (-m slow)
@pytest.mark.parametrize("lie", LIES)
@pytest.mark.parametrize("signals", SIGNAL_SETS, ids=lambda s: "+".join(s))
def test_every_lie_at_40_kmh_and_full_pedal_keeps_the_engine_safe(
        signals: tuple[str, ...], lie: str) -> None:
    check_lie(faults_for(lie, signals, 50.0, 55.0), 50.0, 57.0, full_pedal(57.0),
              breaks_physics=not lie.startswith("stuck"))


@pytest.mark.slow
@pytest.mark.parametrize("back_s", [1.0, 20.0, 41.6])
def test_a_replay_at_40_kmh_is_seen_within_100_ms(back_s: float) -> None:
    check_lie([f"replay@50-55:{back_s:g}"], 50.0, 57.0, full_pedal(57.0),
              breaks_physics=back_s > 30.0)


@pytest.mark.slow  # 16 whole cycles
@pytest.mark.parametrize("mode", [1, 2], ids=["economy", "sporty"])
@pytest.mark.parametrize("vehicle", ["table1", "overdrive"])
@pytest.mark.parametrize("cycle", sorted(builtin_cycles()))
def test_no_false_detection_on_the_shipped_cycles(cycle: str, vehicle: str, mode: int) -> None:
    params = load_vehicle_params(vehicle)
    cal = load_tcu_calibration(params, None)
    driver = CycleFollower.from_csv(builtin_cycles()[cycle], params)
    result = run_sil(params, driver, cal, SilConfig(force_mode=mode))
    assert result.tcu is not None
    assert all(n == 0 for n in result.tcu.plausibility_counts.values()), \
        result.tcu.plausibility_counts
    assert (result.columns["tcu_state"] == 1).all()
