"""Limits on big work (faults, babble, study cases) and the quick looks at it
(``study`` / ``sweep`` ``--limit``, ``--duration``, ``--dry-run``): a refusal is one line
naming the limit, exit 2, before anything runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from cvtbase.errors import ConfigError, InputError
from tools.cli import main
from tools.sim.faults import (
    MAX_BABBLE_FRAMES,
    MAX_FAULTS,
    check_fault_limits,
    parse_fault,
    parse_faults,
)
from tools.sim.study import (
    MAX_STUDY_CASES,
    STUDY_RATE_SIM_S_PER_S,
    case_simulated_s,
    dry_run_lines,
    load_study,
)

#: 4 x 11 x 10 x 3 x 2 x 2 x 5 = 26,400 cases
BIG_STUDY = """\
cycles: [manhattan_bus, nycc, cbd_bus, new_york_bus]
p: [0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
durations: [10, 20, 30, 40, 50, 60, 70, 80, 90, 100]
drivers: [calm, normal, aggressive]
controls: [coordinated, ratio-only]
transmissions: [cvt, at]
faults: [none, "drop@1-2:0.1", "crc@1-2", "dlc@1-2", "silence@1-2"]
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "study.yaml"
    path.write_text(text)
    return path


def test_too_many_faults_is_refused_naming_the_limit() -> None:
    texts = [f"crc@{i}-{i + 1}" for i in range(MAX_FAULTS + 1)]
    with pytest.raises(InputError, match=f"more than the limit of {MAX_FAULTS}"):
        parse_faults(texts)
    assert parse_faults(texts[:MAX_FAULTS]) is not None


def test_babble_together_over_the_bus_rate_is_refused() -> None:
    # 2000 babble faults of 20 Hz each at once: 40 kHz, each alone allowed
    faults = [parse_fault("babble@1-2:20") for _ in range(50)]
    check_fault_limits(faults)  # 1 kHz together: fine
    many = [parse_fault("babble@1-2:500") for _ in range(41)]
    with pytest.raises(InputError, match="together .* over the limit of 20000 Hz"):
        check_fault_limits(many)
    # the same rates one after the other do not add up
    apart = [parse_fault(f"babble@{i}-{i + 1}:500") for i in range(41)]
    check_fault_limits(apart)


def test_babble_frames_in_all_are_limited_within_the_run() -> None:
    long = [parse_fault("babble@0-86400:1000")]  # 86 million frames in a day
    with pytest.raises(InputError, match=f"over the limit of {MAX_BABBLE_FRAMES:,} babble"):
        check_fault_limits(long)
    check_fault_limits(long, duration_s=60.0)  # a 60 s run has 60,000 of them
    check_fault_limits(long, frames=False)  # not looked at until the run's length is known


def test_cli_refuses_too_many_faults_with_one_line(capsys: pytest.CaptureFixture[str],
                                                   tmp_path: Path) -> None:
    args = ["sim", "--out", str(tmp_path / "out"), "--duration", "10", "--quiet"]
    for i in range(MAX_FAULTS + 1):
        args += ["--fault", f"babble@{i * 0.01:.2f}-100:10"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"limit of {MAX_FAULTS}" in err[0], err
    assert not (tmp_path / "out").exists()
    assert main(["sim", "--out", str(tmp_path / "out"), "--duration", "60", "--quiet",
                 "--fault", "babble@0-60:20000", "--fault", "babble@0-60:20000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "over the limit of 20000 Hz" in err[0], err


def test_a_study_over_the_case_limit_is_refused_before_expanding(tmp_path: Path) -> None:
    path = write(tmp_path, BIG_STUDY)
    with pytest.raises(ConfigError, match=f"26,400 cases, over the limit of "
                                          f"{MAX_STUDY_CASES:,} cases"):
        load_study(path)
    study = load_study(path, limit=7)
    assert len(study.cases) == 7
    # the first cases of the product, the last axis (durations) fastest
    assert [c["duration_s"] for c in study.cases] == [10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0]


def test_explicit_case_list_is_limited_too(tmp_path: Path) -> None:
    entries = "".join(f"  - {{cycle: nycc, p: {i / 10:g}}}\n" for i in range(10))
    study = load_study(write(tmp_path, "cases:\n" + entries), limit=3)
    assert [c["params"]["p"] for c in study.cases] == ["0", "0.1", "0.2"]


def test_study_duration_cuts_every_drive(tmp_path: Path) -> None:
    path = write(tmp_path, "cycles: [nycc]\ndurations: [full, 20, 300]\nlaunch_pedal_pct: []\n")
    full = load_study(path)
    assert [c["duration_s"] for c in full.cases] == [None, 20.0, 300.0]
    cut = load_study(path, duration_s=30.0)
    # full and 300 s both become 30 s: one case
    assert [c["duration_s"] for c in cut.cases] == [30.0, 20.0]
    assert [case_simulated_s(c) for c in cut.cases] == [30.0, 20.0]
    assert case_simulated_s(full.cases[0]) == pytest.approx(full.cases[0]["drive_duration_s"])


def test_dry_run_lines_count_the_cases_and_estimate(tmp_path: Path) -> None:
    path = write(tmp_path, "cycles: [nycc]\np: [0, 1]\ndurations: [100]\n"
                           "launch_pedal_pct: [50]\n")
    study = load_study(path)
    lines = dry_run_lines(study, None, workers=1)
    assert len(lines) == 3 and all("to run" in line for line in lines[:2])
    # each case: 100 s drive + a 60 s launch + the 45 s tip-in
    assert "2 cases, 2 to run on the lock-step lane (--bus lockstep): 410 s simulated" \
        in lines[-1]
    rate = STUDY_RATE_SIM_S_PER_S["lockstep"]
    assert f"about {410 / rate + 2 * 0.025:.0f} s on 1 worker" in lines[-1]
    virtual = dry_run_lines(load_study(path, bus="virtual"), None, workers=1)
    rate = STUDY_RATE_SIM_S_PER_S["virtual"]
    assert "python-can's virtual bus" in virtual[-1]
    assert f"about {410 / rate + 2 * 0.025:.0f} s on 1 worker" in virtual[-1]


def test_study_dry_run_cli_runs_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                        ) -> None:
    out = tmp_path / "out"
    path = write(tmp_path, BIG_STUDY)
    assert main(["study", str(path), "--dry-run", "--limit", "3", "--duration", "25",
                 "--out", str(out)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 4 and lines[-1].startswith("3 cases, 3 to run")
    # durations 10, 20, 30 cut at 25
    assert [line.split("duration=")[1].split()[0] for line in lines[:3]] == ["10.0", "20.0",
                                                                             "25.0"]
    assert not out.exists()
    assert main(["study", str(path), "--dry-run", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"limit of {MAX_STUDY_CASES:,} cases" in err[0]
    assert main(["study", str(path), "--limit", "0"]) == 2
    assert "--limit" in capsys.readouterr().err


def test_sweep_dry_run_cli_runs_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                        ) -> None:
    out = tmp_path / "sweep"
    assert main(["sweep", "--dry-run", "--limit", "3", "--duration", "20", "--out", str(out),
                 "--no-fixed-pedal", "--control", "coordinated"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 4 and lines[-1].startswith("3 cases, 3 to run")
    assert not out.exists()
