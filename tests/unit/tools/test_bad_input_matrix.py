"""Every subcommand: bad input gives one readable line, exit 2, and no partial outputs."""

from __future__ import annotations

from pathlib import Path

import pytest

from tools.cli import main

CASES = {
    "missing file": "missing.csv",
    "empty file": "",
    "wrong header": "t,speed\n0,0\n1,1\n",
    "non-numeric": "time_s,pedal_pct,speed_kmh\n0,0,0\n1,abc,abc\n",
    "time backwards": "time_s,pedal_pct,speed_kmh\n0,0,0\n2,10,10\n1,10,10\n",
}
BAD_CALIBRATION = "lines:\n  pedal_breakpoints_raw: [0, 1000]\n"
BAD_VEHICLE = "vehicle:\n  mass_kg: -5\n"


def _file(tmp_path: Path, name: str, text: str | None) -> str:
    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    return str(path)


def _check(capsys: pytest.CaptureFixture[str], argv: list[str], out: Path | None) -> str:
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, (argv, code, err)
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    if out is not None and out.exists():
        leftovers = [p for p in out.rglob("*") if p.is_file()]
        assert not leftovers, leftovers
    return err


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("flag", ["--pedal", "--cycle"])
def test_sim_bad_csv(tmp_path, capsys, case, flag) -> None:  # type: ignore[no-untyped-def]
    text = None if case == "missing file" else CASES[case]
    path = _file(tmp_path, "in.csv", text)
    out = tmp_path / "out"
    err = _check(capsys, ["sim", "--out", str(out), flag, path, "--duration", "1"], out)
    assert "in.csv" in err


@pytest.mark.parametrize("command", ["sim", "hil", "plant"])
def test_bad_vehicle_yaml_names_the_key(tmp_path, capsys, command) -> None:  # type: ignore[no-untyped-def]
    path = _file(tmp_path, "vehicle.yaml", BAD_VEHICLE)
    out = tmp_path / "out"
    argv = [command, "--vehicle", path, "--duration", "1"]
    if command in ("sim", "hil"):
        argv += ["--out", str(out)]
    else:
        argv += ["--interface", "virtual", "--channel", "x"]
    err = _check(capsys, argv, out)
    assert "vehicle.yaml" in err


@pytest.mark.parametrize("command", ["sim", "ecu", "hil", "sweep"])
def test_bad_calibration_names_the_file(tmp_path, capsys, command) -> None:  # type: ignore[no-untyped-def]
    path = _file(tmp_path, "cal.yaml", BAD_CALIBRATION)
    out = tmp_path / "out"
    argv = [command, "--calibration", path]
    if command in ("sim", "hil", "sweep"):
        argv += ["--out", str(out), "--duration", "1"]
    if command == "ecu":
        argv += ["--interface", "virtual", "--channel", "x", "--duration", "0.1"]
    err = _check(capsys, argv, out)
    assert "cal.yaml" in err


@pytest.mark.parametrize("argv", [
    ["sim", "--out", "{out}", "--transmission", "dct"],
    ["sim", "--out", "{out}", "--mode", "fast"],
    ["sim", "--out", "{out}", "--probability", "1.5"],
    ["sim", "--out", "{out}", "--duration", "-3"],
    ["sim", "--out", "{out}", "--cycle", "no_such_cycle"],
    ["sim", "--out", "{out}", "--transmission", "at", "--mode", "sporty"],
    ["sweep", "--out", "{out}", "--probability", "0,x"],
    ["sweep", "--out", "{out}", "--probability", "0,2"],
    ["ecu", "--interface", "nosuchbus", "--channel", "x", "--duration", "0.1"],
    ["plant", "--interface", "socketcan"],
    ["hil", "--out", "{out}", "--interface", "virtual"],
])
def test_unknown_or_bad_flag_values(tmp_path, capsys, argv) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "out"
    _check(capsys, [a.replace("{out}", str(out)) for a in argv], out)


def test_debug_shows_the_traceback_before_or_after_the_subcommand(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from cvtbase.errors import CsvError

    for argv in (["--debug", "sim"], ["sim", "--debug"]):
        with pytest.raises(CsvError):
            main([*argv, "--out", str(tmp_path / "o"), "--pedal", str(tmp_path / "none.csv")])
