"""The Python API (``cvtbench``): choices as keyword arguments, results in memory,
clear errors naming the argument, self-describing runs that replay uses, the
version, and the one-line result every command prints."""

from __future__ import annotations

import hashlib
import json
import re
from importlib import metadata
from pathlib import Path

import can
import numpy as np
import pytest

import cvtbench
from cvtbase.csvio import read_columns
from ecu.calibration import load_calibration
from tools.cli import main

ROOT = Path(__file__).resolve().parents[2]
TIP_IN = ROOT / "tests" / "data" / "tip_in.csv"


@pytest.fixture(scope="module")
def tip_in() -> cvtbench.SimulationResult:
    return cvtbench.simulate(pedal=str(TIP_IN), duration=10, calibration={"pi.kp_q8": 256})


def test_a_pedal_as_arrays_runs_the_same_as_its_csv(tip_in: cvtbench.SimulationResult) -> None:
    cols = read_columns(TIP_IN, ("time_s", "pedal_pct"), ("brake_pct",))
    for given in (cols, (cols["time_s"], cols["pedal_pct"])):
        again = cvtbench.simulate(pedal=given, duration=10, calibration={"pi": {"kp_q8": 256}})
        assert again.signals.keys() == tip_in.signals.keys()
        for name, column in tip_in.signals.items():
            np.testing.assert_array_equal(again.signals[name], column, err_msg=name)
        drive = again.summary
        assert drive["run_drive_name"] == "<arrays>" and drive["run_drive_path"] is None
        assert len(drive["run_drive_sha256"]) == 64
        assert drive["run_drive_samples"] == cols["time_s"].size
        assert again.summary["run_calibration_yaml_sha256"] == \
            tip_in.summary["run_calibration_yaml_sha256"]
    assert tip_in.summary["run_drive_sha256"] == hashlib.sha256(
        TIP_IN.read_bytes()).hexdigest()
    assert tip_in.summary["run_drive_samples"] is None


def test_the_summary_records_the_run(tip_in: cvtbench.SimulationResult) -> None:
    run = tip_in.summary
    assert run["run_version"] == cvtbench.__version__
    assert run["run_command"] == (f"cvtbench.simulate(pedal={str(TIP_IN)!r}, "
                                  "calibration={'pi.kp_q8': 256}, duration=10)")
    assert (run["run_calibration_source"], run["run_calibration_path"],
            run["run_calibration_sha256"]) == ("overrides", None, None)
    # the complete calibration, overrides applied: in memory and in calibration.yaml
    assert tip_in.calibration is not None and tip_in.calibration["pi"]["kp_q8"] == 256
    assert set(tip_in.calibration) == {"classifier", "probability", "ratio", "pi", "states",
                                       "engine", "engine_request", "plausibility",
                                       "neutral_at_stop", "lines"}
    assert run["run_vehicle_name"] == "table1"
    assert (run["run_transmission"], run["run_tcu"], run["run_mode"],
            run["run_probability"]) == ("cvt", True, "auto", None)
    assert (run["run_seed"], run["run_duration_s"], run["run_dt_s"], run["run_faults"]) == \
        (1, 10.0, 0.001, "")
    # the summary is JSON as written: no NaN, no numpy scalars, no tuples
    assert json.loads(json.dumps(tip_in.summary, allow_nan=False)) == tip_in.summary


def test_frames_are_the_bus_log_frame_for_frame(tip_in: cvtbench.SimulationResult,
                                                tmp_path: Path) -> None:
    names = tip_in.write(tmp_path / "run", plots=False)
    assert names == ["bus.log", "calibration.yaml", "dtc.json", "signals.csv", "summary.json"]
    assert hashlib.sha256((tmp_path / "run" / "calibration.yaml").read_bytes()).hexdigest() \
        == tip_in.summary["run_calibration_yaml_sha256"]
    assert load_calibration(tmp_path / "run" / "calibration.yaml").pi.kp_q8 == 256
    frames = tip_in.frames
    assert len(frames) == tip_in.summary["frames_logged"] > 0
    with can.LogReader(str(tmp_path / "run" / "bus.log")) as reader:
        logged = list(reader)
    messages = frames.as_messages()
    assert len(logged) == len(messages)
    for mine, theirs in zip(messages, logged, strict=True):
        assert (mine.timestamp, mine.arbitration_id, bytes(mine.data)) == \
            (theirs.timestamp, theirs.arbitration_id, bytes(theirs.data))
    assert len(cvtbench.load_log(tmp_path / "run" / "bus.log")) == len(frames)


def test_replay_rebuilds_the_tcu_with_the_recorded_calibration(
        tip_in: cvtbench.SimulationResult, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    tip_in.write(tmp_path / "run", plots=False)
    log = str(tmp_path / "run" / "bus.log")
    assert main(["replay", log, "--out", str(tmp_path / "r1")]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert f"calibration the run's, from {tmp_path / 'run' / 'calibration.yaml'}" in first, \
        first
    # the shipped calibration is not the one the run used: the replay says so
    shipped = str(ROOT / "ecu" / "calibration_default.yaml")
    assert main(["replay", log, "--calibration", shipped, "--out", str(tmp_path / "r2")]) == 1
    assert not cvtbench.replay(log, calibration=shipped).agrees
    assert cvtbench.replay(log, calibration={"pi": {"kp_q8": 256}}).agrees


@pytest.mark.parametrize(("kwargs", "named"), [
    ({"cycle": "no_such_cycle"}, "cycle: no_such_cycle"),
    ({"cycle": "nycc", "pedal": str(TIP_IN)}, "cycle or pedal"),
    ({"cycle": {"time_s": [0, 1]}}, "cycle: missing column 'speed_kmh'"),
    ({"cycle": ([0, 1, 1], [0, 5, 5])}, "cycle: time_s goes backwards"),
    ({"pedal": ([0, 1], [0, 150])}, "pedal: column 'pedal_pct'"),
    ({"pedal": 42}, "pedal: expected"),
    ({"mode": "fast"}, "mode: expected"),
    ({"probability": 1.5}, "probability: expected"),
    ({"transmission": "dct"}, "transmission: expected"),
    ({"transmission": "at", "mode": "sporty"}, "need the TCU"),
    ({"tcu": False, "calibration": {"pi.kp_q8": 1}}, "calibration is for the TCU"),
    ({"calibration": {"pi.kp_q8": -1}}, "calibration (overrides): key 'pi.kp_q8'"),
    ({"calibration": {"nope": 1}}, "calibration (overrides): unknown key 'nope'"),
    ({"calibration": 3}, "calibration: expected"),
    ({"vehicle": "missing.yaml"}, "vehicle: missing.yaml: no such file"),
    ({"faults": ["melt@1-2"]}, "unknown kind 'melt'"),
    ({"faults": [object()]}, "faults: expected"),
    ({"seed": "one"}, "seed: expected an integer"),
    ({"duration": 0}, "duration: 0 s is outside"),
    ({"dt": 0.003}, "dt: expected a step"),
])
def test_a_bad_argument_is_an_input_error_naming_it(kwargs: dict[str, object],
                                                    named: str) -> None:
    with pytest.raises(cvtbench.InputError) as caught:
        cvtbench.simulate(**kwargs)  # type: ignore[arg-type]
    assert named in str(caught.value), str(caught.value)
    assert "\n" not in str(caught.value)


def test_faults_as_objects_are_recorded_in_the_cli_syntax() -> None:
    run = cvtbench.simulate(pedal=str(TIP_IN), duration=2, seed=7,
                            faults=[cvtbench.Fault("drop", 0.5, 1.5, 0.5), "crc@1-1.2"])
    assert run.summary["run_faults"] == "drop@0.5-1.5:0.5 crc@1-1.2"
    assert run.summary["run_seed"] == 7
    assert run.summary["lost_frames"] > 0 and run.summary["invalid_frames_crc"] > 0


def test_version_comes_from_the_metadata_else_pyproject(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import tomllib

    from tools.version import project_version

    expected = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"cvtbench {cvtbench.__version__}\n"

    def not_installed(name: str) -> str:
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "version", not_installed)
    assert project_version() == expected


@pytest.mark.slow  # a long run: its own CI step (-m slow)
def test_every_command_that_writes_prints_one_result_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sim = tmp_path / "sim"
    commands = {
        "sim": ["sim", "--out", str(sim), "--pedal", str(TIP_IN), "--duration", "5", "--quiet"],
        "analyze": ["analyze", str(sim / "bus.log"), "--out", str(tmp_path / "a")],
        "replay": ["replay", str(sim / "bus.log"), "--out", str(tmp_path / "r")],
        "compare": ["compare", "--pedal", str(TIP_IN), "--duration", "5", "--out",
                    str(tmp_path / "c")],
        "calibrate": ["calibrate", "--out", str(tmp_path / "lines.yaml")],
    }
    for name, argv in commands.items():
        assert main(argv) == 0, name
        last = capsys.readouterr().out.splitlines()[-1]
        assert last.startswith(f"{name}: wrote {tmp_path}"), last
        assert re.search(r" in \d+\.\d s(;|$)", last), last
    out = (tmp_path / "sim")
    assert main(["sim", "--out", str(out), "--pedal", str(TIP_IN), "--duration", "5",
                 "--quiet"]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert line.startswith(f"sim: wrote {out} (bus.log, calibration.yaml, dtc.json, signals.csv, summary.json, 3 plots) in ")
