"""``cvtbench sim`` puts real frames on the bus and records a real candump log."""

from __future__ import annotations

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
                times.append(msg.timestamp - SIM_EPOCH_S)  # the log's time from 2000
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
