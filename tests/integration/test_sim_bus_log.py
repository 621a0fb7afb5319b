"""``cvtbench sim`` puts real frames on the bus and records a real candump log."""

from __future__ import annotations

import json
import shutil
import subprocess

import can
import numpy as np
import pytest

from cvtbase.csvio import read_columns
from dbc import load_database
from tools.logio.recorder import SIM_EPOCH_S


@pytest.mark.parametrize("variant", [("--transmission", "at"), ("--no-tcu",), ()])
def test_bus_log_is_read_by_python_can_and_vehicle_speed_matches_signals_csv(
    sim_run, variant
) -> None:  # type: ignore[no-untyped-def]
    out, _ = sim_run("--cycle", "cbd_bus", "--duration", "40", *variant)
    db = load_database()
    times, speeds = [], []
    n = 0
    with can.LogReader(str(out / "bus.log")) as reader:
        for msg in reader:
            n += 1
            if msg.arbitration_id == 0x110:
                times.append(round(msg.timestamp - SIM_EPOCH_S, 6))  # the log's time is from 2000
                speeds.append(db.decode_message(0x110, msg.data)["VehicleSpeed"])
    assert n > 8000
    cols = read_columns(out / "signals.csv", ("time_s", "vehicle_speed_kmh"))
    logged = np.interp(cols["time_s"], np.array(times), np.array(speeds))
    assert np.max(np.abs(logged - cols["vehicle_speed_kmh"])) <= 0.005 + 1e-9  # resolution 0.01


def test_bus_log_is_a_candump_log_for_can_utils(sim_run) -> None:  # type: ignore[no-untyped-def]
    if shutil.which("log2long") is None:
        pytest.skip("can-utils not installed (apt-get install can-utils)")
    out, _ = sim_run("--cycle", "cbd_bus", "--duration", "40")
    text = (out / "bus.log").read_text()
    result = subprocess.run(["log2long"], input=text, capture_output=True, text=True, check=True)
    lines = result.stdout.strip().splitlines()
    assert len(lines) == len(text.strip().splitlines())
    assert "vcan0" in lines[0] and "[8]" in lines[0]


def test_tcu_frames_only_with_the_tcu(sim_run) -> None:  # type: ignore[no-untyped-def]
    ids = {}
    for variant in (("--no-tcu",), ()):
        out, _ = sim_run("--cycle", "cbd_bus", "--duration", "40", *variant)
        with can.LogReader(str(out / "bus.log")) as reader:
            ids[variant] = {msg.arbitration_id for msg in reader}
    assert 0xA0 not in ids[("--no-tcu",)]
    assert {0xA0, 0xA1, 0x110, 0x111, 0x310, 0x3A0, 0x3A1} <= ids[()]


def test_rerun_gives_a_byte_identical_bus_log(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tools.cli import main

    logs = []
    for name in ("a", "b"):
        out = tmp_path / name
        assert main(["sim", "--out", str(out), "--cycle", "cbd_bus", "--duration", "30",
                     "--no-plots", "--quiet"]) == 0
        logs.append((out / "bus.log").read_bytes())
    assert logs[0] == logs[1] and len(logs[0]) > 100_000


def test_recorder_tap_writes_what_a_listening_node_receives(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from dbc.codec import default_codec
    from tools.logio.recorder import CandumpRecorder

    codec = default_codec()
    sender = can.Bus(interface="virtual", channel="tap-test", preserve_timestamps=True)
    listener = can.Bus(interface="virtual", channel="tap-test", preserve_timestamps=True)
    heard = CandumpRecorder(tmp_path / "listener.log")
    tapped = CandumpRecorder(tmp_path / "tap.log")
    try:
        for k in range(50):
            spec = codec.by_id[sorted(codec.by_id)[k % len(codec.by_id)]]
            raws = [(k * 7 + i) % (s.raw_max + 1) for i, s in enumerate(spec.signals)]
            for data in (codec.pack_raw(spec, raws, k), bytes(range(k % 9))):
                msg = can.Message(timestamp=k * 0.01, arbitration_id=spec.frame_id,
                                  is_extended_id=False, data=data)
                sender.send(msg)
                tapped.write_sent(msg)
                heard.write(listener.recv(0))
    finally:
        heard.stop()
        tapped.stop()
        sender.shutdown()
        listener.shutdown()
    listened = (tmp_path / "listener.log").read_bytes()
    assert listened == (tmp_path / "tap.log").read_bytes()
    assert listened.count(b"\n") == 100


# -- --log-format, --no-log, --no-csv ------------------------------------------------
FORMAT_ARGS = ("--cycle", "cbd_bus", "--duration", "20", "--fault", "crc@5-6")
#: a timestamp's resolution in each format (asc: 6 decimals; blf: 10 µs or 1 ns ticks;
#: mf4: float seconds), plus a double's rounding at 2000-01-01 (~1.2e-7 s)
RESOLUTION_S = {"asc": 1e-6 + 3e-7, "blf": 1e-5 + 3e-7, "mf4": 1e-6 + 3e-7}


#: from the DBC: the messages whose sender is the TCU node
TCU_SENDS = {m.frame_id for m in load_database().messages if m.senders == ["TCU"]}


def _needs(log_format: str) -> None:
    if log_format == "mf4":
        pytest.importorskip("asammdf", reason="--log-format mf4 needs asammdf "
                            "(pip install 'cvtbench[mf4]')")


def _frames(path) -> list[can.Message]:  # type: ignore[no-untyped-def]
    kwargs = {"relative_timestamp": False} if path.suffix == ".asc" else {}
    with can.LogReader(str(path), **kwargs) as reader:
        return list(reader)


@pytest.mark.parametrize("log_format", ["blf", "asc", "mf4"])
def test_every_log_format_holds_the_frames_of_the_candump_log(sim_run, log_format) -> None:  # type: ignore[no-untyped-def]
    _needs(log_format)
    ref_dir, ref_summary = sim_run(*FORMAT_ARGS)
    out, summary = sim_run(*FORMAT_ARGS, "--log-format", log_format)
    assert not (out / "bus.log").exists()
    assert (out / "signals.csv").read_bytes() == (ref_dir / "signals.csv").read_bytes()
    ref = _frames(ref_dir / "bus.log")
    got = _frames(out / f"bus.{log_format}")
    assert len(got) == len(ref) > 8000
    assert {m.is_rx for m in got} == {True, False}
    assert ref[0].timestamp == SIM_EPOCH_S
    for a, b in zip(ref, got, strict=True):
        assert (b.arbitration_id, bytes(b.data), b.dlc, b.is_extended_id, b.is_remote_frame,
                b.is_error_frame) == \
            (a.arbitration_id, bytes(a.data), a.dlc, a.is_extended_id, a.is_remote_frame,
             a.is_error_frame)
        # candump -L marks every frame received; the formats with a direction mark
        # the TCU's messages (the DBC's, sender TCU) sent
        assert a.is_rx is True
        assert b.is_rx is (b.arbitration_id not in TCU_SENDS), b
        assert abs(b.timestamp - a.timestamp) <= RESOLUTION_S[log_format], (a, b)


@pytest.mark.parametrize("log_format", ["blf", "asc", "mf4"])
def test_analyze_and_replay_read_every_log_format(sim_run, tmp_path, log_format) -> None:  # type: ignore[no-untyped-def]
    from tools.cli import main

    _needs(log_format)
    ref_dir, _ = sim_run(*FORMAT_ARGS)
    out, _ = sim_run(*FORMAT_ARGS, "--log-format", log_format)
    summaries = []
    for log in (ref_dir / "bus.log", out / f"bus.{log_format}"):
        dest = tmp_path / log.suffix.lstrip(".")
        assert main(["analyze", str(log), "--out", str(dest), "--no-plots"]) == 0
        summaries.append(json.loads((dest / "summary.json").read_text()))
        assert main(["replay", str(log), "--out", str(dest / "replay"), "--no-plots"]) == 0
        record = json.loads((dest / "replay" / "replay.json").read_text())
        assert record["agrees"] is True and record["ticks"] == 2001
    keys = ("frames_decoded", "e2e_rejected", "unknown_id_frames")
    assert {k: summaries[1][k] for k in keys} == {k: summaries[0][k] for k in keys}
    for key in ("distance_km", "fuel_g"):  # integrals over time: the formats' own resolution
        assert summaries[1][key] == pytest.approx(summaries[0][key], rel=1e-6)
    assert summaries[0]["e2e_rejected"] > 0  # the crc fault's frames, rejected in both
    assert summaries[1]["duration_s"] == pytest.approx(summaries[0]["duration_s"], abs=1e-4)


def test_the_same_run_gives_the_same_asc_and_blf(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tools.cli import main

    for log_format in ("asc", "blf"):
        files = []
        for name in ("a", "b"):
            out = tmp_path / f"{log_format}{name}"
            assert main(["sim", "--out", str(out), "--duration", "5", "--no-plots", "--quiet",
                         "--log-format", log_format]) == 0
            files.append((out / f"bus.{log_format}").read_bytes())
        assert files[0] == files[1]
    text = (tmp_path / "asca" / "bus.asc").read_text().splitlines()
    assert text[0].startswith("date Sat Jan 01 00:00:00") and text[0].endswith("2000")


def test_no_log_and_no_csv(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tools.cli import main

    out = tmp_path / "quiet"
    assert main(["sim", "--out", str(out), "--duration", "20", "--no-plots", "--quiet",
                 "--no-log", "--no-csv"]) == 0
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == \
        ["calibration.yaml", "cannot_follow.csv", "dtc.json", "summary.json"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["distance_km"] > 0


def test_mf4_without_asammdf_is_one_line(tmp_path, monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    import sys

    from tools.cli import main

    monkeypatch.setitem(sys.modules, "asammdf", None)  # as if not installed: ImportError
    assert main(["sim", "--out", str(tmp_path / "m"), "--duration", "1", "--log-format",
                 "mf4"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "cvtbench sim: error: --log-format mf4 needs asammdf " \
        "(pip install 'cvtbench[mf4]')"
    assert not (tmp_path / "m").exists()
