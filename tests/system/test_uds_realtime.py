"""udsoncan's own (threaded, wall-clock) client against ``cvtbench ecu`` in real
time, on a python-can-remote bus (``cvtbench bus-server``), and ``cvtbench diag``
as a tester on the same bus; the DTC memory file survives the TCU's restart."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from ecu import uds
from tools.rt import diag
from tools.rt.procs import start, stop, wait_for_output
from tools.rt.realtime import END_OF_RUN_SIGNAL

pytestmark = pytest.mark.realtime


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "tools.cli", *args]


def _diag(bus: list[str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(_cli("diag", *bus, *args), capture_output=True, text=True, timeout=60)


def test_udsoncan_client_and_cvtbench_diag_against_cvtbench_ecu(
    tmp_path: Path, remote_bus: str, whole_machine: None,
) -> None:
    bus = ["-i", "remote", "-c", remote_bus]
    dtc_file = tmp_path / "dtc.json"
    ecu = start("ecu", _cli("ecu", *bus, "--vehicle", "overdrive", "--duration", "120",
                            "--dtc-file", str(dtc_file), "--stats-json",
                            str(tmp_path / "tcu.json")), tmp_path, capture_stdout=True)
    try:
        wait_for_output(ecu, "running", 30)
        tester_bus = can.Bus(interface="remote", channel=remote_bus)
        try:
            with diag.open_client(tester_bus, timeout_s=3.0) as client:
                values = client.read_data_by_identifier(uds.DID_VIN).service_data.values
                assert values[uds.DID_VIN] == uds.vehicle_id("overdrive").encode()
                version = client.read_data_by_identifier(uds.DID_SOFTWARE_VERSION)
                assert version.service_data.values[uds.DID_SOFTWARE_VERSION] != b"unknown"
                diag.unlock(client)
                client.write_data_by_identifier(0xFD00, 120)
                got = client.read_data_by_identifier(0xFD00).service_data.values[0xFD00]
                assert int.from_bytes(got, "big", signed=True) == 120
                # no plant on the bus: its messages are lost, confirmed after a second
                # (and the debounce) of the TCU's own time
                while True:
                    up = client.read_data_by_identifier(0xDD00).service_data.values[0xDD00]
                    if int.from_bytes(up, "big") >= 1500:
                        break
                    time.sleep(0.2)
                lines = diag.read_dtcs(client, 0x08, snapshot=True)
                assert lines[0].startswith("3 DTC(s)"), lines
                assert any("U1100-00" in line for line in lines)
                assert any("snapshot 1: DD00 time" in line for line in lines)
        finally:
            tester_bus.shutdown()
        # the command-line tester on the same TCU
        read = _diag(bus, "read-did", "vin", "tcu-state", "engine-speed")
        assert read.returncode == 0, read.stderr
        assert "F190 vin = CVTBOVERDRIVE0000" in read.stdout
        programming = _diag(bus, "session", "programming")
        assert programming.returncode == 1
        assert "negative response 0x12" in programming.stderr
        unknown = _diag(bus, "read-did", "1234")
        assert unknown.returncode == 1 and "0x31" in unknown.stderr
        bad = _diag(bus, "read-did", "nonsense")
        assert bad.returncode == 2 and "Traceback" not in bad.stderr
        io = _diag(bus, "io-control", "mode", "sporty", "--hold", "1")
        assert io.returncode == 0, io.stderr
        assert "held 1 s, control returned" in io.stdout
        clear = _diag(bus, "clear-dtc")
        assert clear.returncode == 0 and "cleared DTC group FFFFFF" in clear.stdout
        # still no plant: the lost message fails again and is confirmed after its
        # debounce (waited for as the TCU reports it, not for a fixed time)
        deadline = time.monotonic() + 30
        while True:
            listed = _diag(bus, "read-dtc", "--mask", "08")  # confirmed
            assert listed.returncode == 0, listed.stderr
            if any(line.startswith("D10000 status") for line in listed.stdout.splitlines()):
                break
            assert time.monotonic() < deadline, listed.stdout
            time.sleep(0.2)
        # the end-of-run request, as hil ends its nodes: a normal end, memory written
        assert stop(ecu, end_signal=END_OF_RUN_SIGNAL) == 0
    finally:
        stop(ecu)
    # the TCU's own count of the session: its stats name what it was asked and refused
    served = json.loads((tmp_path / "tcu.json").read_text())["diag"]
    assert served["requests"] >= 12 and served["frames"] >= served["requests"], served
    assert served["negative"] >= 2, served  # the programming session and DID 0x1234
    data = json.loads(dtc_file.read_text())
    assert data["operation_cycle"] == 1
    # cleared, then lost again (still no plant): failed and confirmed in the file too
    assert data["dtcs"]["D10000"]["status"] & 0x09 == 0x09
