"""Drivers: pedal trace and cycle follower, and their CSV errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cvtbase.errors import CsvError
from plant_emulator.drivers import CycleFollower, PedalTrace
from plant_emulator.params import load_vehicle_params

MANHATTAN = Path(__file__).resolve().parents[3] / "plant_emulator" / "cycles" / "manhattan_bus.csv"


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_pedal_trace_interpolates_pedal_and_brake(tmp_path: Path) -> None:
    trace = PedalTrace.from_csv(write(tmp_path, "p.csv", "time_s,pedal_pct,brake_pct\n0,0,0\n10,50,20\n"))
    assert trace.duration_s == 10.0
    assert trace.command(5.0, 0.0) == pytest.approx((25.0, 10.0))
    assert trace.command(2.5, 0.0) == pytest.approx((12.5, 5.0))  # backwards in time works too
    assert trace.command(99.0, 0.0) == pytest.approx((50.0, 20.0))


def test_pedal_trace_brake_column_is_optional(tmp_path: Path) -> None:
    trace = PedalTrace.from_csv(write(tmp_path, "p.csv", "time_s,pedal_pct\n0,10\n1,30\n"))
    assert trace.command(0.5, 0.0) == pytest.approx((20.0, 0.0))


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("time_s,throttle\n0,1\n", "line 1: missing column 'pedal_pct'"),
        ("time_s,pedal_pct\n0,1\n1,abc\n", "line 3: column 'pedal_pct': expected a number"),
        ("time_s,pedal_pct\n0,1\n2,1\n1,1\n", "line 4: column 'time_s' goes backwards"),
        ("time_s,pedal_pct\n0,1\n1,120\n", "column 'pedal_pct': value 120 outside 0..100"),
    ],
)
def test_bad_pedal_csv_raises_one_line_error_naming_file_and_place(tmp_path: Path, text: str, where: str) -> None:
    path = write(tmp_path, "bad.csv", text)
    with pytest.raises(CsvError) as info:
        PedalTrace.from_csv(path)
    message = str(info.value)
    assert str(path) in message and where in message and "\n" not in message


def test_cycle_follower_keeps_the_cycle_arrays_untouched() -> None:
    raw = np.loadtxt(MANHATTAN, delimiter=",", skiprows=1)
    cycle = CycleFollower.from_csv(MANHATTAN, load_vehicle_params())
    assert np.array_equal(cycle.time_s, raw[:, 0]) and np.array_equal(cycle.speed_kmh, raw[:, 1])
    assert cycle.duration_s == raw[-1, 0]


def test_cycle_follower_holds_the_brake_at_stops_and_presses_pedal_to_launch() -> None:
    params = load_vehicle_params()
    cycle = CycleFollower(np.array([0.0, 5.0, 10.0, 20.0]), np.array([0.0, 0.0, 20.0, 20.0]), params)
    assert cycle.command(0.0, 0.0) == (0.0, params.driver.standstill_brake_pct)
    pedal, brake = cycle.command(5.0, 0.0)  # looking ahead: the cycle starts moving
    assert pedal > 0.0 and brake == 0.0


def test_cycle_follower_brakes_when_too_fast_and_updates_every_10_ms() -> None:
    params = load_vehicle_params()
    cycle = CycleFollower(np.array([0.0, 100.0]), np.array([20.0, 20.0]), params)
    pedal, brake = cycle.command(10.0, 30.0)
    assert pedal == 0.0 and brake > 0.0
    assert cycle.command(10.005, 10.0) == (pedal, brake)  # held until the next update
    assert cycle.command(10.011, 10.0)[0] > 0.0


def test_cycle_follower_logs_full_pedal_moments() -> None:
    params = load_vehicle_params()
    cycle = CycleFollower(np.array([0.0, 100.0]), np.array([40.0, 40.0]), params)
    cycle.command(1.0, 0.0)  # far behind: floors it
    assert cycle.full_pedal_time_s == [1.0]


def test_cycle_csv_with_missing_speed_column_is_rejected(tmp_path: Path) -> None:
    path = write(tmp_path, "c.csv", "time_s,speed_mph\n0,1\n")
    with pytest.raises(CsvError, match="missing column 'speed_kmh'"):
        CycleFollower.from_csv(path, load_vehicle_params())
