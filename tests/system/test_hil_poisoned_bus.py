"""A client that sends malformed frames to the bus server during a ``hil`` run spoils
nothing: the frames are refused to it, the TCU stays in RUN, the recording goes on to
the end and hil succeeds."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import machine
from tests.unit.tools.test_bus_server_clients import POISON, RawClient
from tools.rt.procs import python_module, start, stop, wait_for_output

pytestmark = pytest.mark.realtime


def test_poison_frames_during_a_hil_run_change_nothing(tmp_path: Path) -> None:
    server = start("bus-server", python_module("tools.cli", "bus-server", "--port", "0"),
                   tmp_path, capture_stdout=True)
    try:
        url = wait_for_output(server, "serving", 60).split(" on ", 1)[1].split()[0]
        port = int(url.rsplit(":", 1)[1].strip("/"))
        out = tmp_path / "hil"
        with machine(exclusive=True):
            hil = subprocess.Popen(
                [sys.executable, "-m", "tools.cli", "hil", "--out", str(out), "--duration", "8",
                 "--cycle", "manhattan_bus", "-i", "remote", "-c", url, "--no-plots",
                 "--quiet", "--start-timeout", "120"],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            # once the plant is on the bus (its frames reach us), poison it every 0.2 s
            deadline = time.monotonic() + 150
            raw = RawClient(port)
            refused = 0
            try:
                while hil.poll() is None and time.monotonic() < deadline:
                    raw.send_json({"type": "message",
                                   "payload": POISON[refused % len(POISON)]})
                    while True:  # the bus's frames, then the refusal
                        event = raw.read_json()
                        if event["type"] == "error":
                            refused += 1
                            break
                    time.sleep(0.2)
            finally:
                raw.close()
            _, err = hil.communicate(timeout=120)
        assert hil.returncode == 0, err
        assert refused > 20
        summary = json.loads((out / "summary.json").read_text())
        assert summary["hil_problem"] is None
        assert summary.get("tcu_ticks_DEGRADED", 0) == 0
    finally:
        stop(server)
    assert "Traceback" not in server.stderr_path.read_text()
