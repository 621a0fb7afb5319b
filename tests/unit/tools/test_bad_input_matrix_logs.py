"""compare, calibrate, replay and analyze: bad input gives one readable line naming the
file, exit 2, and no partial outputs (no new file anywhere under the test folder)."""

from __future__ import annotations

import json
import os
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from dbc import dbc_path
from tools.cli import main

SIM_ARGS = ("--duration", "20")  # the same run as test_replay / test_analyze (session cache)

PEDAL_CASES = {
    "missing file": None,
    "empty file": "",
    "wrong header": "t,pedal\n0,0\n1,1\n",
    "non-numeric": "time_s,pedal_pct\n0,0\n1,abc\n",
    "time backwards": "time_s,pedal_pct\n0,0\n2,10\n1,10\n",
}
GOOD_PEDAL = "time_s,pedal_pct\n0,0\n1,20\n2,20\n"
BAD_VEHICLE = "vehicle:\n  mass_kg: -5\n"
BAD_CALIBRATION = "lines:\n  pedal_breakpoints_raw: [0, 1000]\n"
BASE_CASES = {
    "missing file": None,
    "empty file": "",
    "not a mapping": "- 1\n- 2\n",
    "not YAML": "classifier: [unclosed\n",
    "missing keys": BAD_CALIBRATION,
    "wrong value": "classifier: {window_ms: abc}\n",
}
LOG_CASES: dict[str, tuple[str, bytes | None, str]] = {
    "missing log": ("in.log", None, "no such file"),
    "empty log": ("in.log", b"", "no CAN frames"),
    "garbage log": ("in.log", b"\x89PNG\r\n\x1a\n\x00\x00garbage\xff\n", "line 1"),
    "garbage .blf": ("in.blf", b"\x00\x01garbage" * 50, "in.blf"),
    "garbage .asc": ("in.asc", b"date \xff\x00\nbegin\n 1.0 1 zz Rx d 9 00\n", "in.asc"),
    "a folder": ("in.log", None, "folder"),
    "only unknown IDs": ("in.log", b"(0.000000) vcan0 7FF#00\n", "no frame of the DBC"),
}


def _file(folder: Path, name: str, text: str | bytes | None) -> Path:
    path = folder / name
    if isinstance(text, str):
        path.write_text(text)
    elif isinstance(text, bytes):
        path.write_bytes(text)
    return path


def _files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file()}


def _check(capsys: pytest.CaptureFixture[str], root: Path, argv: list[str | Path],
           names: str | None) -> str:
    """Exit 2, one stderr line naming ``names`` (if given), no new file under ``root``."""
    before = _files(root)
    capsys.readouterr()
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err.strip()
    assert code == 2, (argv, code, err)
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err and "internal error" not in err, err
    if names is not None:
        assert names in err, err
    assert _files(root) == before, sorted(_files(root) - before)
    return err


def _shipped_dbc_with(tmp_path: Path, name: str, edit: Callable[[str], str]) -> Path:
    return _file(tmp_path, name, edit(dbc_path().read_text()))


# -- compare -----------------------------------------------------------------------
@pytest.mark.parametrize("case", list(PEDAL_CASES))
def test_compare_bad_pedal_csv(tmp_path: Path, capsys, case: str) -> None:  # type: ignore[no-untyped-def]
    pedal = _file(tmp_path, "pedal.csv", PEDAL_CASES[case])
    _check(capsys, tmp_path, ["compare", "--pedal", pedal, "--out", tmp_path / "out"], "pedal.csv")


@pytest.mark.parametrize("text", [BAD_VEHICLE, None, "vehicle: [1\n"], ids=["bad key", "missing", "not YAML"])
def test_compare_bad_vehicle(tmp_path: Path, capsys, text: str | None) -> None:  # type: ignore[no-untyped-def]
    pedal = _file(tmp_path, "pedal.csv", GOOD_PEDAL)
    vehicle = _file(tmp_path, "vehicle.yaml", text)
    _check(capsys, tmp_path,
           ["compare", "--pedal", pedal, "--vehicle", vehicle, "--out", tmp_path / "out"],
           "vehicle.yaml")


@pytest.mark.parametrize("extra", [["--duration", "-1"], ["--dt", "1"], ["--out", "{file}"]])
def test_compare_bad_flag_values(tmp_path: Path, capsys, extra: list[str]) -> None:  # type: ignore[no-untyped-def]
    pedal = _file(tmp_path, "pedal.csv", GOOD_PEDAL)
    argv = ["compare", "--pedal", str(pedal), "--out", str(tmp_path / "out"), *extra]
    _check(capsys, tmp_path, [a.replace("{file}", str(pedal)) for a in argv], None)


# -- calibrate ---------------------------------------------------------------------
@pytest.mark.parametrize("text", [BAD_VEHICLE, None], ids=["bad key", "missing"])
def test_calibrate_bad_vehicle(tmp_path: Path, capsys, text: str | None) -> None:  # type: ignore[no-untyped-def]
    vehicle = _file(tmp_path, "vehicle.yaml", text)
    _check(capsys, tmp_path,
           ["calibrate", "--vehicle", vehicle, "--out", tmp_path / "cal.yaml"], "vehicle.yaml")


@pytest.mark.parametrize("case", list(BASE_CASES))
def test_calibrate_bad_base_calibration(tmp_path: Path, capsys, case: str) -> None:  # type: ignore[no-untyped-def]
    base = _file(tmp_path, "base.yaml", BASE_CASES[case])
    _check(capsys, tmp_path,
           ["calibrate", "--base", base, "--out", tmp_path / "cal.yaml"], "base.yaml")


@pytest.mark.parametrize("where", ["missing folder", "a folder", "read-only folder"])
def test_calibrate_unwritable_out(tmp_path: Path, capsys, where: str) -> None:  # type: ignore[no-untyped-def]
    if where == "missing folder":
        out = tmp_path / "no_such_dir" / "cal.yaml"
    elif where == "a folder":
        out = tmp_path / "cal.yaml"
        out.mkdir()
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes into read-only folders")
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        out = locked / "cal.yaml"
    _check(capsys, tmp_path, ["calibrate", "--out", out], "cal.yaml")


def test_calibrate_unwritable_plot_writes_no_calibration(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("matplotlib")
    plot = tmp_path / "no_such_dir" / "fig8.png"
    _check(capsys, tmp_path, ["calibrate", "--out", tmp_path / "cal.yaml", "--plot", plot],
           "fig8.png")


# -- replay and analyze: the log -----------------------------------------------------
@pytest.mark.parametrize("command", ["replay", "analyze"])
@pytest.mark.parametrize("case", list(LOG_CASES))
def test_bad_log(tmp_path: Path, capsys, command: str, case: str) -> None:  # type: ignore[no-untyped-def]
    name, content, expected = LOG_CASES[case]
    log = _file(tmp_path, name, content)
    if case == "a folder":
        log.mkdir()
    if command == "replay" and case == "only unknown IDs":
        expected = "no TCU_Command"
    err = _check(capsys, tmp_path, [command, log], expected)  # default --out beside the log
    assert name in err


@pytest.fixture
def sim_log(sim_run, tmp_path: Path) -> Path:  # type: ignore[no-untyped-def]
    sim_dir, _ = sim_run(*SIM_ARGS)
    (tmp_path / "rec").mkdir()
    return Path(shutil.copy(sim_dir / "bus.log", tmp_path / "rec" / "bus.log"))


@pytest.mark.parametrize("command", ["replay", "analyze"])
@pytest.mark.parametrize("line", [2, 500, -2])
def test_malformed_middle_line_names_file_and_line(  # type: ignore[no-untyped-def]
    tmp_path: Path, capsys, sim_log: Path, command: str, line: int
) -> None:
    lines = sim_log.read_text().splitlines(keepends=True)
    number = line if line > 0 else len(lines) + 1 + line
    lines[number - 1] = "(9.990000) vcan0 0A0#12345\n"
    sim_log.write_text("".join(lines))
    err = _check(capsys, tmp_path, [command, sim_log, "--no-plots"], f"line {number}")
    assert "bus.log" in err


@pytest.mark.parametrize("text", [BAD_CALIBRATION, None, "ratio: {min_raw: -x}\n"],
                         ids=["missing keys", "missing", "bad value"])
def test_replay_bad_calibration(tmp_path: Path, capsys, sim_log: Path, text: str | None) -> None:  # type: ignore[no-untyped-def]
    cal = _file(tmp_path, "cal.yaml", text)
    _check(capsys, tmp_path, ["replay", sim_log, "--calibration", cal], "cal.yaml")


# -- replay and analyze: --dbc ---------------------------------------------------------
def _drop_signal(name: str) -> Callable[[str], str]:
    return lambda text: "".join(line for line in text.splitlines(keepends=True)
                                if not line.startswith(f" SG_ {name} "))


BAD_DBCS: dict[str, str | Callable[[str], str] | None] = {
    "missing": None,
    "empty": "",
    "garbage": "\x00\xff garbage \x0c\x1c form feed\r\nBO_ 1 X: 8\n",
    "no messages": 'VERSION ""\n',
    "Motorola signal": lambda text: text.replace("TransmissionType : 58|1@1+",
                                                 "TransmissionType : 58|1@0+"),
    "overlapping signals": lambda text: text.replace("DriveMode : 41|2@1+", "DriveMode : 40|2@1+"),
    "duplicate signal": lambda text: text.replace(" SG_ Gear :", " SG_ EngineSpeed :"),
}


@pytest.mark.parametrize("command", ["replay", "analyze"])
@pytest.mark.parametrize("case", list(BAD_DBCS))
def test_bad_dbc_names_the_dbc(tmp_path: Path, capsys, sim_log: Path, command: str, case: str) -> None:  # type: ignore[no-untyped-def]
    content = BAD_DBCS[case]
    if content is not None and not isinstance(content, str):
        dbc = _shipped_dbc_with(tmp_path, "vendor.dbc", content)
    else:
        dbc = _file(tmp_path, "vendor.dbc", content)
    _check(capsys, tmp_path, [command, sim_log, "--dbc", dbc, "--no-plots"], "vendor.dbc")


@pytest.mark.parametrize("edit", [
    _drop_signal("BrakePosition"),
    lambda text: text.replace("BO_ 161 TCU_Target:", "BO_ 161 TCU_Target2:"),
    lambda text: re.sub(r'"" TCU\n', '"" TESTER\n', text),  # TCU receives nothing
], ids=["signal missing", "message missing", "TCU receives nothing"])
def test_replay_dbc_without_the_tcu_layout_is_a_user_error(  # type: ignore[no-untyped-def]
    tmp_path: Path, capsys, sim_log: Path, edit
) -> None:
    dbc = _shipped_dbc_with(tmp_path, "old.dbc", edit)
    err = _check(capsys, tmp_path, ["replay", sim_log, "--dbc", dbc], "old.dbc")
    assert "layout the TCU needs" in err


def test_analyze_dbc_without_any_logged_message_names_the_log(  # type: ignore[no-untyped-def]
    tmp_path: Path, capsys, sim_log: Path
) -> None:
    dbc = _file(tmp_path, "other.dbc", 'VERSION ""\n\nBU_: A\n\nBO_ 1 Other: 8 A\n'
                ' SG_ Thing : 0|8@1+ (1,0) [0|255] "" A\n')
    _check(capsys, tmp_path, ["analyze", sim_log, "--dbc", dbc], "bus.log")


def test_a_log_without_grid_frames_names_the_log(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """PLANT_Status only (decodable, but nothing to build the 10 ms grid on)."""
    log = _file(tmp_path, "status.log", b"(0.000000) vcan0 310#0000000000000000\n")
    _check(capsys, tmp_path, ["analyze", log], "status.log")
    _check(capsys, tmp_path, ["replay", log], "status.log")


# -- replay and analyze: flags -----------------------------------------------------------
@pytest.mark.parametrize("argv", [
    ["replay", "{log}", "--mode", "fast"],
    ["replay", "{log}", "--probability", "2"],
    ["replay", "{log}", "--probability", "x"],
    ["replay", "{log}", "--tolerance", "Nope=1"],
    ["replay", "{log}", "--tolerance", "RatioCommand=x"],
    ["replay", "{log}", "--tolerance", "RatioCommand=-1"],
    ["replay", "{log}", "--out", "{log}"],
    ["replay", "{log}", "--dbc"],
    ["replay", "{log}", "--bogus"],
    ["analyze", "{log}", "--out", "{log}"],
    ["analyze", "{log}", "--dbc"],
    ["analyze", "{log}", "--bogus"],
    ["analyze"],
])
def test_unknown_or_bad_flag_values(tmp_path: Path, capsys, sim_log: Path, argv: list[str]) -> None:  # type: ignore[no-untyped-def]
    _check(capsys, tmp_path, [a.replace("{log}", str(sim_log)) for a in argv], None)


def test_replay_bad_summary_beside_the_log_names_it(tmp_path: Path, capsys, sim_log: Path) -> None:  # type: ignore[no-untyped-def]
    (sim_log.parent / "summary.json").write_text(json.dumps({"force_mode": 7}))
    _check(capsys, tmp_path, ["replay", sim_log], "summary.json")


# -- --dbc with a good DBC ----------------------------------------------------------------
def test_replay_with_the_shipped_dbc_given_explicitly_is_bit_exact(  # type: ignore[no-untyped-def]
    tmp_path: Path, capsys, sim_log: Path
) -> None:
    dbc = Path(shutil.copy(dbc_path(), tmp_path / "copy.dbc"))
    out = tmp_path / "r"
    assert main(["replay", str(sim_log), "--dbc", str(dbc), "--out", str(out), "--no-plots"]) == 0
    record = json.loads((out / "replay.json").read_text())
    assert record["agrees"] and record["dbc"] == str(dbc)


def test_analyze_with_an_older_dbc_skips_its_missing_messages_as_unknown_ids(  # type: ignore[no-untyped-def]
    tmp_path: Path, capsys, sim_log: Path
) -> None:
    """An older DBC without PLANT_Status and with PLANT_Driver lacking VehicleSpeed: the
    frames of PLANT_Status count as unknown IDs, the metrics needing them are left out."""
    def older(text: str) -> str:
        text = _drop_signal("VehicleSpeed")(text)
        return re.sub(r"BO_ 784 PLANT_Status:.*?\n\n", "", text, flags=re.S)

    dbc = _shipped_dbc_with(tmp_path, "older.dbc", older)
    status_frames = sum(" 310#" in line for line in sim_log.read_text().splitlines())
    assert status_frames > 0
    out = tmp_path / "a"
    base = ["analyze", str(sim_log), "--no-plots", "--out"]
    assert main([*base, str(tmp_path / "default")]) == 0
    assert main([*base, str(out), "--dbc", str(dbc)]) == 0
    default = json.loads((tmp_path / "default" / "summary.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    assert summary["unknown_id_frames"] == default["unknown_id_frames"] + status_frames
    assert "fuel_g" in default and "fuel_g" not in summary
    assert "distance_km" in default and "distance_km" not in summary
    assert summary["frames_decoded"] == default["frames_decoded"] - status_frames
