"""``cvtbench plant`` in real time on a python-can-remote bus, recorded by a separate
``python -m can.logger`` process: every plant frame keeps its DBC cycle time.

This is a real-time test by nature (10 s of wall time): the schedule is what is measured.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np
import pytest

from dbc.codec import default_codec
from tools.commands.bus_server import make_server
from tools.procs import python_module, start, stop, wait_for_output
from tools.realtime import set_realtime_priority

pytestmark = pytest.mark.realtime

RUN_S = 10.0


@pytest.fixture
def remote_bus(tmp_path: Path):  # type: ignore[no-untyped-def]
    server = start("bus-server", python_module("tools.cli", "bus-server", "--port", "0"),
                   tmp_path, capture_stdout=True)
    line = wait_for_output(server, "serving", 20)
    set_realtime_priority(10, server.pid)
    yield line.split(" on ", 1)[1].split()[0]
    stop(server)


def test_make_server_binds_loopback_by_default(whole_machine) -> None:  # type: ignore[no-untyped-def]
    server = make_server("127.0.0.1", 0)
    try:
        assert server.server_address[0] == "127.0.0.1"
    finally:
        server.server_close()


def test_plant_frames_keep_their_cycle_time_on_a_remote_bus(
    whole_machine, tmp_path: Path, remote_bus: str  # type: ignore[no-untyped-def]
) -> None:
    log = tmp_path / "plant.log"
    logger = start("logger", python_module("can.logger", "-i", "remote", "-c", remote_bus,
                                           "-f", str(log)), tmp_path, capture_stdout=True)
    set_realtime_priority(10, logger.pid)
    wait_for_output(logger, "Connected", 20)
    plant = subprocess.run(
        [sys.executable, "-m", "tools.cli", "plant", "--interface", "remote", "--channel",
         remote_bus, "--cycle", "manhattan_bus", "--duration", str(RUN_S + 1.0),
         "--rt-priority", "10"],
        capture_output=True, text=True, timeout=60,
    )
    time.sleep(0.3)
    stop(logger)
    assert plant.returncode == 0, plant.stderr
    codec = default_codec()
    stamps: dict[int, list[float]] = {}
    with can.LogReader(str(log)) as reader:
        for msg in reader:
            stamps.setdefault(msg.arbitration_id, []).append(msg.timestamp)
    for name in ("PLANT_Driver", "PLANT_Powertrain", "PLANT_Status"):
        spec = codec.message(name)
        t = np.array(stamps[spec.frame_id])
        t = t[t >= t[0] + 0.5]  # start-up
        t = t[t <= t[0] + RUN_S]
        cycle_s = spec.cycle_time_ms / 1000.0
        assert t.size >= RUN_S / cycle_s * 0.95, (name, t.size)
        periods = np.diff(t)
        assert abs(np.median(periods) - cycle_s) <= 0.0002, (name, np.median(periods))
        p99 = np.percentile(np.abs(periods - cycle_s), 99)
        assert p99 < 0.002, (name, p99)
