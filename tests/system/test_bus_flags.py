"""python-can's bus flags on the real-time commands, on a python-can-remote bus
(``cvtbench bus-server``): ``ecu -i remote -c ws://...``, the tester obeyed by
a bench-mode TCU through the server, and ``hil`` on that bus recording
``bus.blf``.  Real time by nature (processes on a wall clock)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import can
import pytest

from dbc.codec import default_codec
from tools.rt.procs import start, stop, wait_for_output

pytestmark = pytest.mark.realtime


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "tools.cli", *args]


def test_ecu_with_short_flags_on_the_remote_bus_obeys_the_tester(
    tmp_path: Path, remote_bus: str, whole_machine: None,
) -> None:
    stats = tmp_path / "tcu.json"
    bus = ["-i", "remote", "-c", remote_bus]
    ecu = start("ecu", _cli("ecu", *bus, "--bench", "--duration", "6", "--stats-json",
                            str(stats)), tmp_path, capture_stdout=True)
    plant = start("plant", _cli("plant", *bus, "--cycle", "manhattan_bus", "--duration", "6"),
                  tmp_path, capture_stdout=True)
    try:
        assert "ecu: running on remote ws://127.0.0.1:" in wait_for_output(ecu, "running", 30)
        wait_for_output(plant, "running", 30)
        listener = can.Bus(interface="remote", channel=remote_bus)  # as any python-can tool
        try:
            tester = subprocess.run(
                _cli("tester", *bus, "--mode", "sporty", "--probability", "0.25",
                     "--period", "0.1", "--duration", "2.5"),
                capture_output=True, text=True, timeout=60)
            assert tester.returncode == 0, tester.stderr
            assert "TESTER_Bench frame(s) sent" in tester.stdout
            frames = []
            while (msg := listener.recv(0.5)) is not None:
                frames.append(msg)
        finally:
            listener.shutdown()
        assert ecu.proc.wait(timeout=30) == 0
    finally:
        stop(ecu)
        stop(plant)
    codec = default_codec()
    command, target = codec.message("TCU_Command"), codec.message("TCU_Target")
    assert sum(m.arbitration_id == command.frame_id for m in frames) > 100
    rx = json.loads(stats.read_text())["rx"]
    assert (rx["crc"], rx["counter"], rx["range"], rx["length"]) == (0, 0, 0, 0)
    # the override as the TCU sends it: sporty, p = 0.25 while the tester ran
    modes = [codec.unpack_raw(command, m.data)[command.index("DriveMode")]
             for m in frames if m.arbitration_id == command.frame_id]
    p = [codec.unpack_raw(target, m.data)[target.index("TargetProbability")]
         for m in frames if m.arbitration_id == target.frame_id]
    assert modes.count(2) > 100  # SPORTY for about the tester's 2.5 s
    assert p.count(250) > 100


@pytest.mark.parametrize("log_format", ["blf", "mf4"])
def test_hil_on_a_given_remote_bus_records_blf_or_mf4(
    tmp_path: Path, remote_bus: str, whole_machine: None, log_format: str,
) -> None:
    if log_format == "mf4":
        # (hil and its recorder keep python-can's MF4 support only for mf4:
        # cvtbase.startup; the others start without it)
        pytest.importorskip("asammdf")
    out = tmp_path / "hil"
    proc = subprocess.run(_cli("hil", "--out", str(out), "-i", "remote", "-c", remote_bus,
                               "--log-format", log_format, "--duration", "6",
                               "--cycle", "manhattan_bus"),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["hil_interface"] == "remote" and summary["hil_channel"] == remote_bus
    assert summary["log_file"] == f"bus.{log_format}" and not (out / "bus.log").exists()
    with can.LogReader(str(out / f"bus.{log_format}")) as reader:
        ids = [m.arbitration_id for m in reader]
    assert ids.count(0xA0) > 300 and ids.count(0x110) > 300
    assert summary["frames_decoded"] > 1000
