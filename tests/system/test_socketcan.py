"""The SocketCAN path, on a real vcan0. Runs where the kernel has AF_CAN and vcan0 is up
(``sudo tools/setup_vcan.sh``); skipped elsewhere with that reason."""

from __future__ import annotations

import subprocess
import sys
import time

import can
import pytest

from tools.rt.hil import socketcan_available

pytestmark = [
    pytest.mark.socketcan,
    pytest.mark.skipif(
        not socketcan_available("vcan0"),
        reason="no SocketCAN here: the kernel has no AF_CAN or vcan0 is not up "
        "(run tools/setup_vcan.sh on a machine with vcan)",
    ),
]


def test_plant_sends_its_frames_on_vcan0() -> None:
    listener = can.Bus(interface="socketcan", channel="vcan0")
    proc = subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "plant", "--interface", "socketcan",
         "--channel", "vcan0", "--duration", "2", "--no-tcu"],
    )
    seen: dict[int, int] = {}
    end = time.monotonic() + 4
    while time.monotonic() < end:
        msg = listener.recv(0.1)
        if msg is not None:
            seen[msg.arbitration_id] = seen.get(msg.arbitration_id, 0) + 1
    proc.wait(timeout=10)
    listener.shutdown()
    assert proc.returncode == 0
    assert seen.get(0x110, 0) > 150 and seen.get(0x111, 0) > 150


def test_hil_defaults_to_vcan0_where_socketcan_exists(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tools.cli import main

    assert main(["hil", "--out", str(tmp_path), "--duration", "5"]) == 0
    import json

    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["hil_interface"] == "socketcan"
