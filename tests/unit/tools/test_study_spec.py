"""Study files: strict checking, expansion into cases, case keys, the Pareto front and the
trade-off figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cvtbase.errors import ConfigError
from tools.cli import main
from tools.metrics.summary import (
    LAUNCH_STEP_S,
    PHASES,
    TIPIN_SPEED_KMH,
    TIPIN_STEP_S,
    TIPIN_TO_PCT,
    launch_key,
    phase_budget,
    static_optimum,
    time_to_speed_s,
    tipin_driver,
    tipin_figures,
    tradeoff_figures,
)
from tools.sim.study import (
    case_key,
    load_study,
    pareto_front,
    study_from_mapping,
    tradeoff_columns,
    tradeoff_label,
)

ROOT = Path(__file__).resolve().parents[3]
EXAMPLE = ROOT / "examples" / "study_tradeoff.yaml"


def load_study_text(text: str):  # type: ignore[no-untyped-def]
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "s.yaml"
        path.write_text(text)
        return load_study(path)


def study(tmp_path: Path, text: str):  # type: ignore[no-untyped-def]
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return load_study(path)


def test_the_shipped_study_is_4_cycles_by_2_vehicles_by_5_p_with_the_overdrive_widened() -> None:
    from plant_emulator.params import load_vehicle_params

    s = load_study(EXAMPLE)
    assert len(s.cases) == 40
    assert len({c["key"] for c in s.cases}) == 40
    assert {c["params"]["drive"] for c in s.cases} == {"manhattan_bus", "cbd_bus", "nycc",
                                                       "new_york_bus"}
    over = [c for c in s.cases if c["params"]["vehicle"] == "overdrive"]
    table = [c for c in s.cases if c["params"]["vehicle"] == "table1"]
    assert len(over) == len(table) == 20
    assert {c["vehicle_data"]["cvt"]["ratio_min"] for c in over} == {0.5}
    assert {c["calibration_data"]["ratio"]["min_raw"] for c in over} == {500}
    assert {c["calibration_data"]["ratio"]["min_raw"] for c in table} == {974}
    params = load_vehicle_params("overdrive")
    assert (params.cvt.ratio_min, params.cvt.ratio_max) == (0.5, 4.714)
    assert s.tradeoff_launch_pedal_pct == 50.0
    # its trade-off is fuel against the tip-in, where the lines differ (not the launch)
    assert s.tradeoff_performance == "tipin"
    assert tradeoff_columns(s) == ("fuel_g_per_wheel_kWh", "tipin_time_5_kmh_s")
    assert "tip-in" in tradeoff_label(s)
    default = load_study_text("cycles: [nycc]\n")
    assert tradeoff_columns(default) == ("fuel_g_per_wheel_kWh", launch_key(50.0))


def test_case_keys_follow_content_and_version_not_order(tmp_path: Path) -> None:
    a = study(tmp_path, "cycles: [nycc]\np: [0, 1]\n")
    b = study(tmp_path, "cycles: [nycc]\np: [1, 0]\n")
    assert {c["key"] for c in a.cases} == {c["key"] for c in b.cases}
    case = dict(a.cases[0])
    assert case_key(case, case["version"]) == case["key"]
    assert case_key(case, "9.9.9") != case["key"]
    vehicle = tmp_path / "v.yaml"
    vehicle.write_text((ROOT / "plant_emulator" / "vehicle_table1.yaml").read_text())
    c1 = study(tmp_path, f"cycles: [nycc]\nvehicles: [{vehicle}]\n").cases[0]["key"]
    vehicle.write_text(vehicle.read_text().replace("mass_kg: 9930.0", "mass_kg: 9000.0"))
    c2 = study(tmp_path, f"cycles: [nycc]\nvehicles: [{vehicle}]\n").cases[0]["key"]
    assert c1 != c2  # the file's content, not its name, makes the case


def test_calibration_axis_sets_single_values_and_the_at_has_no_p(tmp_path: Path) -> None:
    s = study(tmp_path, "cycles: [nycc]\ncalibrations: [default, {name: fast, set: "
              "{probability.horizon_ms: 50000, pi.kp_q8: 256}}]\np: [0, sporty]\n"
              "transmissions: [cvt, at]\n")
    cvt = [c for c in s.cases if c["transmission"] == "cvt"]
    at = [c for c in s.cases if c["transmission"] == "at"]
    assert len(cvt) == 4 and len(at) == 1  # the AT ignores p and calibration: one case
    fast = [c for c in cvt if c["params"]["calibration"] == "fast"]
    assert {c["calibration_data"]["pi"]["kp_q8"] for c in fast} == {256}
    assert {c["calibration_data"]["probability"]["horizon_ms"] for c in fast} == {50000}
    modes = {(c["params"]["p"], c["force_mode"], c["probability_raw"]) for c in cvt}
    assert modes == {("0", 0, 0), ("sporty", 2, -1)}


@pytest.mark.parametrize("text, message", [
    ("cycles: [nycc]\nspeed: 3\n", r"s\.yaml: unknown key 'speed'"),
    ("cycles: [nycc]\np: [1.5]\n", r"s\.yaml: key 'p\[0\]': value 1.5 must lie within 0 .. 1"),
    ("cycles: [nycc]\np: [fast]\n", r"key 'p\[0\]': 'fast' is not a probability"),
    ("cycles: [nowhere]\n", r"key 'cycles\[0\]': 'nowhere' is not a CSV path nor a built-in"),
    ("cycles: [nycc]\ndurations: [-1]\n", r"key 'durations\[0\]': value -1 must be > 0"),
    ("cycles: [nycc]\ntransmissions: [dct]\n", r"key 'transmissions\[0\]': 'dct' is not one"),
    ("cycles: [nycc]\nfaults: ['melt@1-2']\n", r"key 'faults\[0\]'"),
    ("cycles: [nycc]\ncalibrations: [{set: {pi.kp_q8: -3}}]\n",
     r"s\.yaml: calibrations\[0\]\.set: key 'pi\.kp_q8'"),
    ("cycles: [nycc]\nvehicles: [{path: table1, calibration: {ratio: {min_raw: 0}}}]\n",
     r"vehicle's calibration\): key 'ratio\.min_raw'"),
    ("p: [0]\n", r"give at least one drive"),
    ("cycles: [nycc]\ncases: [{cycle: nycc}]\n", r"key 'cycles': give either the axes or"),
    ("cases: [{cycle: nycc, pedal: x.csv}]\n", r"key 'cases\[0\]': give exactly one of"),
    ("cycles: [nycc]\nvehicles: [bus.yaml]\n", r"'bus.yaml': no such file, and not a built-in"),
    ("cycles: [nycc]\ntradeoff_performance: speed\n",
     r"key 'tradeoff_performance': expected one of launch, tipin, got 'speed'"),
    ("cycles: [nycc]\nlaunch_pedal_pct: []\ntradeoff_performance: tipin\n",
     r"key 'tradeoff_performance': the tip-in runs with the launches"),
])
def test_bad_studies_are_one_line_naming_file_and_key(tmp_path: Path, text: str,
                                                      message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        study(tmp_path, text)


def test_a_bad_study_exits_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                           ) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("cycles: [nycc]\np: [2]\n")
    assert main(["study", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "p[0]" in err[0]


def test_explicit_cases_list(tmp_path: Path) -> None:
    pedal = tmp_path / "pedal.csv"
    pedal.write_text("time_s,pedal_pct\n0,0\n10,40\n")
    s = study(tmp_path, "cases:\n  - {cycle: nycc, p: 0.5, duration: 30}\n"
              "  - {pedal: pedal.csv, p: economy}\n")
    assert [(c["params"]["drive"], c["params"]["p"], c["duration_s"]) for c in s.cases] == [
        ("nycc", "0.5", 30.0), ("pedal", "economy", None)]
    assert s.cases[1]["drive_kind"] == "pedal"


def test_pareto_front_keeps_the_points_nothing_beats_in_both() -> None:
    x = np.array([1.0, 2.0, 3.0, 2.0, 1.0, np.nan, 0.5])
    y = np.array([5.0, 3.0, 1.0, 4.0, 5.0, 0.0, 9.0])
    # (2, 4) is beaten by (2, 3); the duplicate (1, 5) points are both on it; NaN never
    assert pareto_front(x, y).tolist() == [True, True, True, False, True, False, True]


def test_tradeoff_figures_from_known_columns() -> None:
    from plant_emulator.engine import Engine
    from plant_emulator.params import load_vehicle_params

    params = load_vehicle_params()
    t = np.arange(0.0, 20.0, 0.01)
    # 3 km/h per s from the launch's step: 30 km/h 10 s after it
    v = np.clip((t - LAUNCH_STEP_S) * 3.0, 0.0, None)
    cols = {"time_s": t, "vehicle_speed_kmh": v, "pedal_pct": np.full(t.size, 50.0),
            "engine_speed_rpm": np.full(t.size, 1500.0), "engine_torque_nm": np.full(t.size, 92.0),
            "ratio": np.full(t.size, 2.0), "wheel_force_n": np.full(t.size, 1000.0),
            "fuel_rate_gps": np.full(t.size, 2.0)}
    figures = tradeoff_figures({"fuel_g": 50.0, "wheel_energy_pos_kWh": 0.25}, cols, params,
                               {50.0: cols})
    assert figures["fuel_g_per_wheel_kWh"] == pytest.approx(200.0)
    engine_kwh = 92.0 * 1500.0 * np.pi / 30.0 * 20.0 / 3.6e6
    assert figures["engine_energy_pos_kWh"] == pytest.approx(engine_kwh, rel=1e-3)
    assert figures["engine_g_per_kWh"] == pytest.approx(50.0 / engine_kwh, rel=1e-3)
    driven = np.count_nonzero(v > 0.0) * 0.01  # the wheels drive while the bus moves
    assert figures["traction_fuel_g_per_wheel_kWh"] == pytest.approx(2.0 * driven / 0.25)
    assert figures["actual_ratio_at_min_share"] == 0.0  # 2.0: inside 0.974 .. 4.714
    assert figures[launch_key(50.0)] == pytest.approx(10.0, abs=0.011)
    body = params.vehicle
    full = Engine(params.engine).full_load_torque_nm(1500.0)
    expected = (full - 92.0) * 2.0 * body.final_drive_ratio / body.tyre_radius_m / body.mass_kg
    assert figures["accel_reserve_mean_mps2"] == pytest.approx(expected, rel=1e-6)
    never = {"time_s": t, "vehicle_speed_kmh": np.zeros(t.size)}
    assert np.isnan(time_to_speed_s(never))
    assert np.isnan(tradeoff_figures({"fuel_g": 1.0, "wheel_energy_pos_kWh": 0.0}, never | {
        "pedal_pct": np.zeros(t.size)}, params, {})["fuel_g_per_wheel_kWh"])


def test_phase_budget_splits_time_fuel_and_engine_work_by_phase() -> None:
    from plant_emulator.engine import Engine
    from plant_emulator.params import load_vehicle_params

    params = load_vehicle_params()
    t = np.arange(0.0, 40.0, 0.01)  # 10 s each: standing, part pedal, full pedal, coasting
    phase = (t // 10.0).astype(int)
    pedal = np.choose(phase, [0.0, 30.0, params.driver.full_pedal_pct, 0.0])
    speed = np.choose(phase, [0.0, 10.0, 20.0, 15.0])
    torque = np.choose(phase, [20.0, 180.0, 350.0, -40.0])
    fuel = np.choose(phase, [0.4, 2.0, 5.0, 0.1])
    cols = {"time_s": t, "pedal_pct": pedal, "vehicle_speed_kmh": speed,
            "engine_speed_rpm": np.full(t.size, 1300.0), "engine_torque_nm": torque,
            "fuel_rate_gps": fuel}
    out = phase_budget(cols, params)
    for name, (tq, g) in zip(("standing", "part_pedal", "full_pedal", "coasting"),
                             ((20.0, 0.4), (180.0, 2.0), (350.0, 5.0), (-40.0, 0.1)), strict=True):
        assert out[f"phase_{name}_s"] == pytest.approx(10.0)
        assert out[f"phase_{name}_fuel_g"] == pytest.approx(10.0 * g)
        kwh = max(tq, 0.0) * 1300.0 * np.pi / 30.0 * 10.0 / 3.6e6
        assert out[f"phase_{name}_engine_kWh"] == pytest.approx(kwh)
        if kwh:
            assert out[f"phase_{name}_engine_g_per_kWh"] == pytest.approx(10.0 * g / kwh)
        else:
            assert np.isnan(out[f"phase_{name}_engine_g_per_kWh"])
    assert sum(out[f"phase_{name}_s"] for name in PHASES) == pytest.approx(40.0)
    full = Engine(params.engine).full_load_torque_nm(1300.0)
    assert out["part_pedal_engine_load_median"] == pytest.approx(180.0 / full, rel=1e-3)


def _locked_drive(n_out: float, power_w: float, engine_rpm: float, fuel_gps: float,
                  seconds: float = 10.0) -> dict[str, np.ndarray]:
    t = np.arange(0.0, seconds, 0.01)
    full = np.ones(t.size)
    ratio = engine_rpm / n_out
    return {"time_s": t, "fuel_rate_gps": fuel_gps * full, "engine_speed_rpm": engine_rpm * full,
            "turbine_speed_rpm": engine_rpm * full, "output_speed_rpm": n_out * full,
            "trans_output_torque_nm": power_w / (n_out * np.pi / 30.0) * full,
            "wheel_force_n": 5000.0 * full, "vehicle_speed_kmh": 36.0 * full,
            "ratio": ratio * full}


@pytest.mark.parametrize("vehicle", ["table1", "overdrive"])
def test_static_optimum_is_the_least_fuel_over_the_reachable_engine_speeds(vehicle: str) -> None:
    from plant_emulator.engine import Engine
    from plant_emulator.params import load_vehicle_params

    params = load_vehicle_params(vehicle)
    engine, cvt = Engine(params.engine), params.cvt
    n_out, power = 1400.0, 20e3  # 20 kW out at 1400 rpm output speed (~20 km/h)
    # by brute force: every 10 rpm the ratio range reaches, the torque that power needs
    least = min(
        f for n in np.arange(params.engine.idle_speed_rpm, params.engine.governor_speed_rpm + 1, 10.0)
        if cvt.ratio_min * n_out <= n <= cvt.ratio_max * n_out
        for f in [engine.fuel_rate_gps(float(n), power / (cvt.efficiency * n * np.pi / 30.0)
                                       + cvt.oil_pump_torque_nm)]
        if not np.isnan(f))
    cols = _locked_drive(n_out, power, 2000.0, least + 0.5)  # burnt 0.5 g/s more than that
    out = static_optimum(cols, params, "cvt")
    assert out["optimum_fuel_g"] == pytest.approx(10.0 * least, rel=2e-3)
    assert out["optimum_excess_pct"] == pytest.approx(100.0 * 0.5 / least, rel=1e-2)
    assert out["optimum_covered_share"] == pytest.approx(1.0)
    wheel_kwh = 5000.0 * 10.0 * 10.0 / 3.6e6
    assert out["optimum_fuel_g_per_wheel_kWh"] == pytest.approx(10.0 * least / wheel_kwh, rel=2e-3)
    # the plant's total and wheel work when given
    given = static_optimum(cols, params, "cvt", fuel_g=100.0, wheel_energy_kwh=0.5)
    assert given["optimum_fuel_g"] == pytest.approx(100.0 - 10.0 * 0.5, rel=2e-3)
    assert given["optimum_fuel_g_per_wheel_kWh"] == pytest.approx(
        given["optimum_fuel_g"] / 0.5)
    if vehicle == "table1":  # at the 0.974 floor only 1364 rpm and up are reachable here
        assert least == pytest.approx(engine.fuel_rate_gps(
            1370.0, power / (cvt.efficiency * 1370.0 * np.pi / 30.0) + cvt.oil_pump_torque_nm))
    # of the excess, the choice of speed: the same power at the run's 2000 rpm, steady
    at_own = engine.fuel_rate_gps(2000.0, power / (cvt.efficiency * 2000.0 * np.pi / 30.0)
                                  + cvt.oil_pump_torque_nm)
    assert out["optimum_speed_choice_pct"] == pytest.approx(100.0 * (at_own - least) / least,
                                                            rel=1e-2)
    # a sample burning less than that (its engine slowing, feeding the wheels from its
    # inertia) is charged the whole power all the same: the inertia is nil both ways
    cheap = static_optimum(_locked_drive(n_out, power, 2000.0, 0.5 * least), params, "cvt")
    assert cheap["optimum_fuel_g"] == pytest.approx(10.0 * least, rel=2e-3)
    assert cheap["optimum_excess_pct"] == pytest.approx(-50.0, rel=1e-2)


def test_static_optimum_keeps_what_no_ratio_changes() -> None:
    from plant_emulator.params import load_vehicle_params

    params = load_vehicle_params()
    slipping = _locked_drive(1400.0, 20e3, 2000.0, 3.0)
    slipping["turbine_speed_rpm"] = slipping["turbine_speed_rpm"] - 100.0  # converter open
    braking = _locked_drive(1400.0, -20e3, 1500.0, 0.2)
    for cols in (slipping, braking):
        out = static_optimum(cols, params, "cvt")
        assert out["optimum_fuel_g"] == pytest.approx(float(np.sum(cols["fuel_rate_gps"])) * 0.01)
        assert out["optimum_excess_pct"] == pytest.approx(0.0)
        assert out["optimum_covered_share"] == 0.0
    # 60 kW at 300 rpm output (~4 km/h): the top ratio reaches 1414 rpm only, where full
    # load gives 58 kW: no speed serves it, the sample keeps its fuel
    slow = static_optimum(_locked_drive(300.0, 60e3, 1400.0, 6.0), params, "cvt")
    assert slow["optimum_fuel_g"] == pytest.approx(60.0)
    assert slow["optimum_covered_share"] == 0.0
    at = static_optimum(_locked_drive(1400.0, 20e3, 2000.0, 3.0), params, "at")
    assert all(np.isnan(v) for v in at.values())


def test_the_sweep_says_economy_against_sporty_in_a_line_per_drive() -> None:
    from tools.sim.sweep import tradeoff_lines, tradeoff_summary

    def row(kind: str, p: float | None, fuel: float, km: float) -> dict[str, object]:
        return {"drive_kind": kind, "vehicle": "overdrive", "probability": p,
                "control": "coordinated" if p is not None else "-",
                "fuel_g_per_wheel_kWh": fuel, "traction_fuel_g_per_wheel_kWh": fuel,
                "engine_g_per_kWh": 250.0, "wheel_energy_pos_kWh": 3.0, "fuel_g_per_km": km,
                "optimum_excess_pct": 2.3, "optimum_speed_choice_pct": 0.8}

    rows = [row("cycle", 0.0, 342.1, 318.9), row("cycle", 1.0, 370.0, 347.2),
            row("cycle", None, 366.7, 342.7), row("pedal", 0.0, 327.0, 294.4)]
    lines = tradeoff_lines(tradeoff_summary(rows))
    # the fixed pedal has no sporty run here: no line for it
    assert lines == ["cycle, overdrive, coordinated: economy against sporty -7.5 % fuel per positive wheel "
                     "kWh (-8.2 % per km), against the map -6.7 %; 2.3 % above its drive's "
                     "static optimum, 0.8 % of it its choice of engine speed"], lines


def test_sweep_as_a_study_keeps_its_flags_and_rejects_bad_durations(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from tools.sim.scenario import resolve_csv
    from tools.sim.sweep import sweep_study

    s = sweep_study([0.0, 0.5], resolve_csv("nycc"), None, None, 20.0,
                    controls=("coordinated",))
    # the values of p, then the plain CVT map (no TCU, no calibration)
    assert [c["params"]["p"] for c in s.cases] == ["0", "0.5", "map"]
    assert [c["use_tcu"] for c in s.cases] == [True, True, False]
    # by default both control modes, the map once (it has no TCU to lead the engine)
    both = sweep_study([0.0, 0.5], resolve_csv("nycc"), None, None, 20.0)
    assert [(c["params"]["control"], c["params"]["p"]) for c in both.cases] == [
        ("coordinated", "0"), ("coordinated", "0.5"), ("-", "map"),
        ("ratio-only", "0"), ("ratio-only", "0.5")]
    assert {c["duration_s"] for c in s.cases} == {20.0}
    for bad in ("-1", "0", "x"):
        assert main(["sweep", "--duration", bad, "--out", str(tmp_path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--duration" in err[0]
    with pytest.raises(ConfigError):
        study_from_mapping({"cycles": ["nycc"], "durations": [-1]}, "x", tmp_path)


def test_tipin_figures_from_known_columns() -> None:
    t = np.arange(0.0, 50.0, 0.01)
    # 27 km/h until the step, then 2.5 km/h per s: +5 km/h 2 s after it
    v = np.where(t < TIPIN_STEP_S, 27.0, 27.0 + 2.5 * (t - TIPIN_STEP_S))
    force = np.where(t < TIPIN_STEP_S, 1500.0, 6000.0)
    cols = {"time_s": t, "vehicle_speed_kmh": v, "wheel_force_n": force,
            "engine_speed_rpm": np.where(t < TIPIN_STEP_S, 1600.0, 2300.0),
            "pedal_pct": np.where(t < TIPIN_STEP_S, 12.0, 60.0)}
    out = tipin_figures(cols)
    assert out["tipin_speed_kmh"] == pytest.approx(27.0)
    assert out["tipin_engine_speed_rpm"] == pytest.approx(1600.0)  # just before the step
    assert out["tipin_time_5_kmh_s"] == pytest.approx(2.0, abs=0.011)
    mean_v = 27.0 + 2.5 * 0.5  # over the first second
    assert out["tipin_wheel_power_1s_kW"] == pytest.approx(6000.0 * mean_v / 3.6 / 1000.0,
                                                           rel=2e-3)
    slow = cols | {"vehicle_speed_kmh": np.full(t.size, 27.0)}
    assert np.isnan(tipin_figures(slow)["tipin_time_5_kmh_s"])
    assert out["tipin_pedal_pct"] == pytest.approx(12.0)
    # the run's driver holds the speed, then the scripted pedal: from any speed
    from plant_emulator.params import load_vehicle_params

    params = load_vehicle_params()
    assert tipin_driver(params).command(TIPIN_STEP_S - 5.0, TIPIN_SPEED_KMH)[0] < \
        TIPIN_TO_PCT / 2
    assert tipin_driver(params).command(TIPIN_STEP_S, 40.0) == (TIPIN_TO_PCT, 0.0)


def test_the_controls_axis_sets_the_control_mode_over_each_calibration(tmp_path: Path) -> None:
    s = study(tmp_path, "cycles: [nycc]\ncalibrations: [default, {name: slow, set: "
              "{pi.kp_q8: 100}}]\ncontrols: [coordinated, ratio-only, calibration]\n"
              "p: [0]\n")
    got = {(c["params"]["calibration"], c["params"]["control"]):
           c["calibration_data"]["engine_request"]["control_mode"] for c in s.cases}
    # "calibration" keeps the calibration's own mode (shipped: coordinated): the same
    # case as coordinated, kept once
    assert got == {("default", "coordinated"): 0, ("default", "ratio-only"): 1,
                   ("slow", "coordinated"): 0, ("slow", "ratio-only"): 1}
    assert {c["calibration_data"]["pi"]["kp_q8"] for c in s.cases
            if c["params"]["calibration"] == "slow"} == {100}
    one = study(tmp_path, "cases:\n  - {cycle: nycc, control: ratio-only}\n")
    assert one.cases[0]["params"]["control"] == "ratio-only"
    with pytest.raises(ConfigError, match=r"key 'controls\[0\]': 'paper' is not one of "
                       "coordinated, ratio-only, calibration"):
        study(tmp_path, "cycles: [nycc]\ncontrols: [paper]\n")
