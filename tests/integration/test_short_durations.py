"""The shortest duration every command takes works, and anything shorter is one line
and exit 2 (no command fails on a run of a few cycles)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cvtbase.bounds import MIN_DURATION_S
from tools.cli import main

SHORT = f"{MIN_DURATION_S:g}"


def _commands(tmp: Path) -> dict[str, list[str]]:
    return {
        "sim": ["sim", "--out", str(tmp / "sim"), "--no-plots"],
        "compare": ["compare", "--out", str(tmp / "compare"), "--cycle", "manhattan_bus"],
        "plant": ["plant", "-i", "virtual", "-c", "short-plant"],
        "ecu": ["ecu", "-i", "virtual", "-c", "short-ecu"],
        "tester": ["tester", "-i", "virtual", "-c", "short-tester", "--period", "0.01"],
    }


@pytest.mark.parametrize("name", ["sim", "compare", "plant", "ecu", "tester"])
def test_the_shortest_duration_runs(tmp_path: Path, name: str,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*_commands(tmp_path)[name], "--duration", SHORT]) == 0, \
        capsys.readouterr().err


@pytest.mark.parametrize("name", ["sim", "compare", "plant", "ecu", "tester"])
@pytest.mark.parametrize("value", ["0.01", "0", "-1", "nan", "inf", "1e308"])
def test_a_shorter_or_odd_duration_is_one_line(tmp_path: Path, name: str, value: str,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*_commands(tmp_path)[name], "--duration", value]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--duration" in err, err


def test_hil_refuses_a_duration_too_short_in_one_line(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["hil", "--out", str(tmp_path / "hil"), "--duration", "0.01"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
