"""The TCU in the loop, through real DBC frames on a virtual bus, in simulated time."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cvtbase.csvio import read_columns
from ecu.calibration import load_calibration

DATA = Path(__file__).resolve().parents[1] / "data"
STEADY_50 = str(DATA / "steady_50.csv")
TIP_IN = str(DATA / "tip_in.csv")
SPORTY, ECONOMY = 2, 1
RUN, DEGRADED = 1, 2
COLUMNS = (
    "time_s", "vehicle_speed_kmh", "engine_speed_rpm", "turbine_speed_rpm", "ratio",
    "ratio_command", "target_ratio",
    "target_engine_speed_rpm", "sporty_engine_speed_rpm", "economy_engine_speed_rpm",
    "target_probability", "drive_mode", "tcu_state",
)


def _cols(out: Path) -> dict[str, np.ndarray]:
    return read_columns(out / "signals.csv", COLUMNS)


SETPOINT_RATE = load_calibration().ratio.target_rate_limit_raw_per_step / 1000.0


def _off_limits(cols: dict[str, np.ndarray]) -> np.ndarray:
    return (cols["ratio"] > 1.0) & (cols["ratio"] < 4.65) & (cols["vehicle_speed_kmh"] > 3.0)


def _ratio_free(cols: dict[str, np.ndarray]) -> np.ndarray:
    """The ratio sets the engine speed and is on none of its limits: inside its range,
    its set-point not held by the rate limit, and the torque converter locked (while it
    slips, the converter and not the ratio sets the engine speed)."""
    moving = np.abs(np.diff(cols["target_ratio"], prepend=cols["target_ratio"][0]))
    locked = np.abs(cols["engine_speed_rpm"] - cols["turbine_speed_rpm"]) < 5.0
    return _off_limits(cols) & (moving < SETPOINT_RATE - 0.0005) & locked


def test_sporty_runs_the_engine_300_rpm_faster_than_economy_on_a_steady_50_pct_pedal(
    sim_run,
) -> None:  # type: ignore[no-untyped-def]
    sporty = _cols(sim_run("--pedal", STEADY_50, "--mode", "sporty", "--probability", "1")[0])
    economy = _cols(sim_run("--pedal", STEADY_50, "--mode", "economy", "--probability", "0")[0])
    both = _ratio_free(sporty) & _ratio_free(economy)
    assert np.count_nonzero(both) >= 50  # at least 0.5 s of acceleration with the ratio free
    assert np.all(np.diff(sporty["vehicle_speed_kmh"][both]) >= 0)  # accelerating
    gap = sporty["engine_speed_rpm"][both] - economy["engine_speed_rpm"][both]
    assert np.min(gap) >= 300.0, f"smallest gap {np.min(gap):.0f} rpm"


def test_probability_half_puts_the_target_midway_between_the_lines(sim_run) -> None:  # type: ignore[no-untyped-def]
    half = _cols(sim_run("--pedal", STEADY_50, "--probability", "0.5")[0])
    sporty = _cols(sim_run("--pedal", STEADY_50, "--mode", "sporty", "--probability", "1")[0])
    economy = _cols(sim_run("--pedal", STEADY_50, "--mode", "economy", "--probability", "0")[0])
    assert np.all(half["target_probability"] == 0.5)
    midway = (half["sporty_engine_speed_rpm"] + half["economy_engine_speed_rpm"]) / 2
    assert np.max(np.abs(half["target_engine_speed_rpm"] - midway)) <= 1.0
    steady = half["time_s"] > 5.0
    assert np.all(np.abs(half["target_engine_speed_rpm"][steady]
                         - (sporty["target_engine_speed_rpm"][steady]
                            + economy["target_engine_speed_rpm"][steady]) / 2) <= 1.0)
    # where the ratio sets the engine speed (off its limits, the converter locked: in
    # the launch's slip the converter does, the same for every p)
    ok = _off_limits(half) & _off_limits(sporty) & _off_limits(economy)
    for cols in (half, sporty, economy):
        ok &= np.abs(cols["engine_speed_rpm"] - cols["turbine_speed_rpm"]) < 5.0
    assert np.count_nonzero(ok) > 100
    engine = half["engine_speed_rpm"][ok]
    assert np.all(engine < sporty["engine_speed_rpm"][ok])
    assert np.all(engine > economy["engine_speed_rpm"][ok])


def test_ratio_tracking_rmse_below_0_05_outside_launch(sim_run) -> None:  # type: ignore[no-untyped-def]
    for args in (("--pedal", STEADY_50, "--mode", "sporty", "--probability", "1"),
                 ("--pedal", STEADY_50, "--mode", "economy", "--probability", "0")):
        _, summary = sim_run(*args)
        assert summary["ratio_tracking_rmse"] < 0.05, (args, summary["ratio_tracking_rmse"])


@pytest.mark.slow  # a long run: its own CI step (-m slow)
def test_ratio_tracking_on_a_cycle_off_and_on_the_set_points_ramps(sim_run) -> None:  # type: ignore[no-untyped-def]
    """On a cycle the set-point ramps at the actuator's own 3 /s whenever the line
    moves (about 30 % of the driving on Manhattan with the sporty line rising from
    idle), and on a ramp the actuator's 0.1 s lag trails it by up to 3 /s x 0.1 s =
    0.3: the loop's own error is the one off the ramps."""
    out, summary = sim_run("--cycle", "manhattan_bus")
    cols = _cols(out)
    driving = (cols["tcu_state"] == RUN) & (cols["vehicle_speed_kmh"] >= 5.0)
    error = cols["target_ratio"] - cols["ratio"]
    assert np.sqrt(np.mean(error[driving] ** 2)) == pytest.approx(
        summary["ratio_tracking_rmse"], abs=0.005)
    ramp = np.abs(np.gradient(cols["target_ratio"], cols["time_s"])) > 0.5
    assert np.sqrt(np.mean(error[driving & ~ramp] ** 2)) < 0.06
    assert np.sqrt(np.mean(error[driving & ramp] ** 2)) < 0.3


@pytest.mark.slow  # a long run: its own CI step (-m slow)
def test_on_manhattan_bus_economy_burns_less_and_sporty_reaches_30_kmh_sooner(sim_run) -> None:  # type: ignore[no-untyped-def]
    sporty_out, sporty = sim_run("--cycle", "manhattan_bus", "--mode", "sporty", "--probability", "1")
    economy_out, economy = sim_run("--cycle", "manhattan_bus", "--mode", "economy", "--probability", "0")
    assert economy["fuel_g"] < sporty["fuel_g"]

    def first_30(out: Path) -> float:
        cols = _cols(out)
        return float(cols["time_s"][np.nonzero(cols["vehicle_speed_kmh"] >= 30.0)[0][0]])

    assert first_30(sporty_out) < first_30(economy_out)


def test_tip_in_selects_sporty_within_one_window_then_steady_pedal_brings_economy(
    sim_run,
) -> None:  # type: ignore[no-untyped-def]
    cols = _cols(sim_run("--pedal", TIP_IN)[0])
    t, mode, p = cols["time_s"], cols["drive_mode"], cols["target_probability"]
    before = (t > 10.0) & (t < 20.0)
    assert np.all(mode[before] == ECONOMY)  # steady 30 % cruise
    after = t >= 20.0
    first_sporty = t[after][np.nonzero(mode[after] == SPORTY)[0][0]]
    assert first_sporty <= 20.3 + 3.0
    later = t >= first_sporty
    first_economy = t[later][np.nonzero(mode[later] == ECONOMY)[0][0]]
    assert first_economy >= first_sporty + 3.0  # the dwell
    assert first_economy <= first_sporty + 6.5  # steady 70 % for 3 s after the dwell
    # p, the share of SPORTY over a 2 min horizon, follows: up while SPORTY, down once
    # ECONOMY, by about block / horizon x (share - p) a second
    i_sporty = np.searchsorted(t, first_sporty)
    i_economy = np.searchsorted(t, first_economy)
    assert p[i_economy - 1] > p[i_sporty] + 0.005
    assert p[-1] < p[i_economy] - 0.005


def test_input_loss_degrades_within_5_cycles_and_recovers(sim_run) -> None:  # type: ignore[no-untyped-def]
    out, summary = sim_run("--cycle", "cbd_bus", "--duration", "60", "--fault", "silence@30-31")
    cols = _cols(out)
    t, state, cmd = cols["time_s"], cols["tcu_state"], cols["ratio_command"]
    assert np.all(state[(t > 5) & (t < 30)] == RUN)
    degraded = t[state == DEGRADED]
    assert degraded.size and degraded[0] <= 30.0 + 0.050 + 1e-9
    assert np.all(state[(t >= degraded[0]) & (t < 31.0)] == DEGRADED)
    back = t[(t > 31.0) & (state == RUN)]
    assert back.size and back[0] <= 31.0 + 0.5
    assert np.all((cmd >= 0.974) & (cmd <= 4.714))
    rate = load_calibration().ratio.rate_limit_raw_per_step / 1000.0
    assert np.max(np.abs(np.diff(cmd))) <= rate + 1e-9  # the rate limit per 10 ms
    assert summary["rx_timeouts"] >= 2
