"""Manhattan bus cycle: the model follows it like the paper's validated AT model."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from plant_emulator.drivers import CycleFollower
from plant_emulator.params import load_vehicle_params
from plant_emulator.run import simulate, summary

MANHATTAN = Path(__file__).resolve().parents[3] / "plant_emulator" / "cycles" / "manhattan_bus.csv"


@pytest.fixture(scope="module", params=["cvt", "at"])
def manhattan(request: pytest.FixtureRequest) -> dict[str, Any]:
    params = load_vehicle_params()
    cycle = CycleFollower.from_csv(MANHATTAN, params)
    trace = simulate(params, cycle, request.param)  # 1 ms, the default step
    return summary(trace, cycle)


def test_manhattan_speed_pearson_r_is_at_least_0_997(manhattan: dict[str, Any]) -> None:
    assert manhattan["speed_pearson_r"] >= 0.997, manhattan


def test_manhattan_max_speed_error_is_within_2_93_kmh_where_the_bus_can_follow(
        manhattan: dict[str, Any]) -> None:
    assert manhattan["speed_max_error_followable_kmh"] <= 2.93, manhattan


def test_manhattan_cannot_follow_only_a_small_part_of_the_cycle(manhattan: dict[str, Any]) -> None:
    # the exclusion above must not hide the cycle: under 10 % of it is at full pedal
    assert manhattan["cannot_follow_s"] < 0.1 * manhattan["duration_s"], manhattan


def test_manhattan_distance_is_within_2_percent_of_the_cycle(manhattan: dict[str, Any]) -> None:
    assert abs(manhattan["distance_error_pct"]) <= 2.0, manhattan
    assert manhattan["fuel_g"] > 0.0 and manhattan["fuel_Nm3"] > 0.0
