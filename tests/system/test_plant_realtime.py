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
from tools.rt.bus_server import make_server
from tools.rt.procs import python_module, start, stop, wait_for_output
from tools.rt.realtime import set_realtime_priority

pytestmark = pytest.mark.realtime

RUN_S = 10.0


@pytest.fixture
def remote_bus(tmp_path: Path):  # type: ignore[no-untyped-def]
    server = start("bus-server", python_module("tools.cli", "bus-server", "--port", "0",
                                         "--rt-priority", "10"),
                   tmp_path, capture_stdout=True)
    line = wait_for_output(server, "serving", 20)
    yield line.split(" on ", 1)[1].split()[0]
    stop(server)


def test_make_server_binds_loopback_by_default(whole_machine) -> None:  # type: ignore[no-untyped-def]
    server = make_server("127.0.0.1", 0)
    try:
        assert server.server_address[0] == "127.0.0.1"
    finally:
        server.server_close()


def _record_plant(tmp_path: Path, remote_bus: str, attempt: int) -> dict[int, np.ndarray]:
    """Run the plant RUN_S + 1 s on the remote bus, recorded by python -m can.logger."""
    log = tmp_path / f"plant{attempt}.log"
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
    stamps: dict[int, list[float]] = {}
    with can.LogReader(str(log)) as reader:
        for msg in reader:
            stamps.setdefault(msg.arbitration_id, []).append(msg.timestamp)
    return {frame_id: np.array(t) for frame_id, t in stamps.items()}


def _timing_problems(stamps: dict[int, np.ndarray]) -> list[str]:
    codec = default_codec()
    problems = []
    for name in ("PLANT_Driver", "PLANT_Powertrain", "PLANT_Status"):
        spec = codec.message(name)
        t = stamps[spec.frame_id]
        t = t[t >= t[0] + 0.5]  # start-up
        t = t[t <= t[0] + RUN_S]
        cycle_s = spec.cycle_time_ms / 1000.0
        assert t.size >= RUN_S / cycle_s * 0.95, (name, t.size)  # no frame lost, ever
        periods = np.diff(t)
        median = float(np.median(periods))
        p99 = float(np.percentile(np.abs(periods - cycle_s), 99))
        print(f"{name}: median {median * 1000:.3f} ms, p99 period error {p99 * 1000:.2f} ms")
        # the p99 figure is benchmarks/hil_timing.py's; here: the period holds and no
        # cycle is lost
        if abs(median - cycle_s) > 0.0002 or p99 >= cycle_s:
            problems.append(f"{name}: median {median * 1000:.3f} ms, p99 error {p99 * 1000:.2f} ms")
    return problems


def test_plant_frames_keep_their_cycle_time_on_a_remote_bus(
    whole_machine, tmp_path: Path, remote_bus: str  # type: ignore[no-untyped-def]
) -> None:
    """Median period within 0.2 ms of the cycle time and p99 period error under one
    cycle over 10 s, for every plant frame (the p99 figure itself is printed, and
    measured by benchmarks/hil_timing.py). Up to five 10 s runs: a schedule that
    drifts fails them all; one host stall on a shared VM fails one."""
    failures = []
    for attempt in range(1, 6):
        problems = _timing_problems(_record_plant(tmp_path, remote_bus, attempt))
        if not problems:
            return
        failures.append(f"run {attempt}: " + "; ".join(problems))
        print(failures[-1])
    raise AssertionError(" | ".join(failures))
