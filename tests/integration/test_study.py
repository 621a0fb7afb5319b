"""``cvtbench study``: cases as Dask tasks, stored as they finish, resumable, failures kept."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest

from tools.cli import main
from tools.metrics.summary import TIPIN_DURATION_S, TIPIN_SPEED_KMH
from tools.sim.study import ResultStore, load_study, run_cases, write_outputs

ROOT = Path(__file__).resolve().parents[2]


def bad_step_vehicle(tmp_path: Path) -> Path:
    """A valid vehicle file whose plant step does not divide the 10 ms tick: the YAML
    checks pass, the run fails (in the worker)."""
    path = tmp_path / "bad_step.yaml"
    text = (ROOT / "plant_emulator" / "vehicle_table1.yaml").read_text()
    path.write_text(text.replace("dt_s: 0.001 ", "dt_s: 0.003 "))
    return path


def write_study(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "study.yaml"
    path.write_text(text)
    return path


@pytest.mark.slow  # a long run: its own CI step (-m slow)
def test_study_writes_table_plot_and_report_and_keeps_a_failing_case(tmp_path: Path) -> None:
    bad = bad_step_vehicle(tmp_path)
    path = write_study(tmp_path, f"name: small\ncycles: [manhattan_bus]\n"
                       f"vehicles: [table1, {bad}]\np: [0, 1]\ndurations: [15]\n"
                       "launch_pedal_pct: [50]\n")
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 1
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert len(rows) == 4
    good = [r for r in rows if r["vehicle"] == "table1"]
    failed = [r for r in rows if r["vehicle"] == "bad_step"]
    assert [r["status"] for r in good] == ["ok", "ok"]
    assert [r["status"] for r in failed] == ["error", "error"]
    assert all("must divide 10 ms" in r["error"] for r in failed)
    for r in good:
        assert float(r["duration_s"]) == pytest.approx(15.0)
        assert float(r["simulated_s"]) == pytest.approx(15.0 + 60.0 + TIPIN_DURATION_S)
        # the tip-in from the speed the driver held
        assert abs(float(r["tipin_speed_kmh"]) - TIPIN_SPEED_KMH) < 1.0
        assert float(r["tipin_time_5_kmh_s"]) > 1.0
        assert float(r["fuel_g"]) > 0 and float(r["fuel_g_per_wheel_kWh"]) > 0
        assert float(r["time_0_30_kmh_s_pedal_50"]) > 5.0
        assert r["worker"].startswith("tcp://127.0.0.1:")
        assert r["frames_logged"] == "0"  # no bus.log
        assert r["pareto"] in ("True", "False")
    assert {r["p"] for r in good} == {"0", "1"}
    assert not list((out / "cases").glob("*/bus.log"))
    report = (out / "report.md").read_text()
    assert "2 finished, 2 failed" in report and "must divide 10 ms" in report
    assert (out / "tradeoff.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(out / "results.parquet")
    assert table.num_rows == 4 and "fuel_g_per_wheel_kWh" in table.column_names


def test_interrupted_study_resumes_without_redoing_finished_cases(tmp_path: Path) -> None:
    path = write_study(tmp_path, "cycles: [nycc]\np: [0, 0.5, 1]\ndurations: [10]\n"
                       "launch_pedal_pct: []\nwrite: [signals]\n")  # no launches: quicker
    study = load_study(path)
    out = tmp_path / "out"
    store = ResultStore(out)

    def ctrl_c_after_first(stats: Any, eta: float | None) -> None:
        raise KeyboardInterrupt  # as Ctrl-C arriving while the client waits

    first = run_cases(study.cases, store, workers=1, processes=False,
                      progress=ctrl_c_after_first)
    assert first.interrupted and first.done == 1
    done = [c["key"] for c in study.cases if store.finished(c["key"])]
    assert len(done) == 1
    stamp = {key: store.path(key).stat().st_mtime_ns for key in done}
    rows = write_outputs(study, out, store, first, plots=False)
    assert len(rows) == 1  # the results so far are a table
    assert (out / "cases" / done[0] / "signals.csv").is_file()  # asked for
    second = run_cases(study.cases, store, workers=1, processes=False)
    assert (second.skipped, second.done, second.failed) == (1, 2, 0)
    assert {key: store.path(key).stat().st_mtime_ns for key in done} == stamp
    assert all(store.finished(c["key"]) for c in study.cases)
    third = run_cases(study.cases, store, workers=1, processes=False)
    assert (third.skipped, third.done) == (3, 0)
    record = json.loads(store.path(done[0]).read_text())
    assert record["status"] == "ok" and record["params"]["drive"] == "nycc"


def test_the_overdrive_vehicle_brings_its_tcu_ratio_limit() -> None:
    """The built-in overdrive vehicle's TCU commands into its 0.5 .. 0.974 overdrive (the
    ratio limits follow the vehicle); a vehicle entry's calibration can still narrow them."""
    from tools.sim.study import study_from_mapping
    from tools.sim.study_case import run_case

    study = study_from_mapping({
        "cycles": ["manhattan_bus"], "p": [0], "durations": [200], "launch_pedal_pct": [],
        "vehicles": ["overdrive",
                     {"name": "as_shipped", "path": "overdrive",
                      "calibration": {"ratio": {"min_raw": 974}}}],
        "trace": {"every_s": 0.1, "columns": ["ratio", "ratio_command"]}}, "test", ROOT)
    low = {}
    for case in study.cases:
        result = run_case(case)
        assert result["status"] == "ok", result["error"]
        low[case["params"]["vehicle"]] = min(result["trace"]["ratio_command"])
    assert low["overdrive"] < 0.6
    assert low["as_shipped"] == pytest.approx(0.974)


def _profiler_enabled() -> bool:
    import dask

    return bool(dask.config.get("distributed.worker.profile.enabled"))


@pytest.mark.parametrize("profile", [False, True])
def test_local_workers_run_the_profiler_only_when_asked(profile: bool) -> None:
    from tools.sim.study import open_client

    client, cluster = open_client(None, 1, processes=True, profile=profile)
    try:
        assert list(client.run(_profiler_enabled).values()) == [profile]
    finally:
        client.close()
        cluster.close()


def test_cases_run_on_the_lockstep_lane_by_default_with_the_virtual_bus_s_results() -> None:
    """A study's cases run on the lock-step lane unless told (``bus`` in the file,
    ``--bus``); the row names the lane, and the same case on python-can's virtual bus
    gives the same figures (the case key is the same: the lane is not a choice of the
    study's results)."""
    from tools.sim.study import lane_text, study_from_mapping
    from tools.sim.study_case import run_case

    data = {"cycles": ["nycc"], "p": [0.5], "durations": [20], "launch_pedal_pct": [],
            "faults": ["crc@5-6"]}
    default = study_from_mapping(dict(data), "test", ROOT)
    virtual = study_from_mapping(dict(data, bus="virtual"), "test", ROOT)
    flag = study_from_mapping(dict(data, bus="virtual"), "test", ROOT, bus="lockstep")
    assert default.bus == flag.bus == "lockstep" and virtual.bus == "virtual"
    assert "lock-step" in lane_text(default.bus)
    assert default.cases[0]["key"] == virtual.cases[0]["key"]
    rows = [run_case(study.cases[0]) for study in (default, virtual)]
    assert [r["status"] for r in rows] == ["ok", "ok"], [r["error"] for r in rows]
    assert [r["row"]["bus"] for r in rows] == ["lockstep", "virtual"]
    timing = ("bus", "wall_time_s", "real_time_factor", "case_wall_time_s", "worker")
    lock, virt = ({k: v for k, v in r["row"].items() if k not in timing} for r in rows)
    # (as JSON: NaN figures compare equal there)
    assert json.dumps(lock, sort_keys=True) == json.dumps(virt, sort_keys=True)
    assert lock["fuel_g"] > 0 and lock["faults_injected_crc"] > 0
    with pytest.raises(Exception, match="bus"):
        study_from_mapping(dict(data, bus="can0"), "test", ROOT)
