"""A bench nobody can poison: ``cvtbench hil`` on a bus server of the test's own
while a hand-written WebSocket client sends it every malformed message the
server refuses (:data:`tests.unit.tools.test_bus_server_clients.POISON`), starts a
1 kHz periodic flood and disconnects, and another connects and never reads.  The
run is unharmed: hil exits 0, the TCU never leaves RUN, the recording has no gap,
and the poisoner got one refusal per message."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import urlparse

import can
import pytest

from dbc.codec import default_codec
from tests.conftest import machine
from tests.unit.tools.test_bus_server_clients import POISON, RawClient
from tools.logio.logs import read_log

pytestmark = pytest.mark.realtime


def test_poison_from_another_client_does_not_touch_a_hil_run(
        tmp_path: Path, remote_bus: str) -> None:
    port = int(urlparse(remote_bus).port or 0)
    out = tmp_path / "hil"
    with machine(exclusive=True):
        hil = subprocess.Popen(
            [sys.executable, "-m", "tools.cli", "hil", "-i", "remote", "-c", remote_bus,
             "--out", str(out), "--duration", "12", "--cycle", "manhattan_bus",
             "--no-plots", "--quiet", "--start-timeout", "120"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            # the run under way: two seconds of the TCU's commands seen on the bus
            command = default_codec().message("TCU_Command").frame_id
            seen = 0
            deadline = time.monotonic() + 150
            with can.Bus(interface="remote", channel=remote_bus) as listener:
                while seen < 200:
                    assert hil.poll() is None, hil.stderr.read() if hil.stderr else hil.returncode
                    assert time.monotonic() < deadline, "no TCU commands on the bus"
                    msg = listener.recv(0.5)
                    seen += msg is not None and msg.arbitration_id == command
            silent = RawClient(port)  # connected, never reads again
            poisoner = RawClient(port)
            refusals = 0
            for payload in POISON:
                poisoner.send_json({"type": "message", "payload": payload})
                reply = poisoner.read_json()
                while reply["type"] == "message":  # the bus's own frames reach it too
                    reply = poisoner.read_json()
                refusals += reply["type"] == "error" and reply["payload"].startswith("refused: ")
            poisoner.close()
            flooder = RawClient(port)
            flooder.send_json({"type": "periodic_start", "payload": {
                "msg": {"arbitration_id": 0x123, "data": [1]}, "period": 0.001}})
            time.sleep(0.5)
            flooder.close()  # its flood ends with it
            _, err = hil.communicate(timeout=180)
            silent.close()
        finally:
            if hil.poll() is None:
                hil.kill()
                hil.wait()
    assert refusals == len(POISON)
    assert hil.returncode == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["hil_problem"] is None
    assert summary.get("tcu_ticks_DEGRADED", 0) == 0, summary
    frames, _ = read_log(out / "bus.log")
    stamps = frames.timestamp_s[frames.arbitration_id == command]
    assert stamps.size > 900  # 12 s at 10 ms, less the start
    # the 1 kHz flood of 0x123 (an ID the DBC does not have) ran for its 0.5 s and
    # stopped with its connection (else 10 s more of it: 10,000 frames)
    flood = sum(" 123#" in line for line in (out / "bus.log").read_text().splitlines())
    assert 100 < flood < 2_000, (flood, (out / "bus.log").read_text().splitlines()[-3:],
                                 sorted({line.split()[2].split("#")[0] for line in
                                         (out / "bus.log").read_text().splitlines()}))
