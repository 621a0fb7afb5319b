"""Faults on the bench: ``hil --fault`` has the plant process apply the fault to its
frames in real time, and the TCU's recording shows it reacting and recovering."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dbc.codec import default_codec
from tests.conftest import machine
from tools.logio.logs import read_log

pytestmark = pytest.mark.realtime

RUN, DEGRADED = 1, 2


def test_a_silence_fault_has_the_tcu_degraded_in_its_window_and_recovering(
        tmp_path: Path) -> None:
    out = tmp_path / "hil"
    with machine(exclusive=True):
        proc = subprocess.run(
            [sys.executable, "-m", "tools.cli", "hil", "--out", str(out), "--duration", "8",
             "--cycle", "manhattan_bus", "--fault", "silence@3-4", "--no-plots", "--quiet",
             "--start-timeout", "120"],
            capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["hil_problem"] is None
    assert summary["run_faults"] == "silence@3-4" or "silence@3-4" in str(summary["run_faults"])
    assert summary["plant_fault_silence_frames"] > 50  # 1 s of the plant's frames
    assert summary["tcu_ticks_DEGRADED"] > 0
    codec = default_codec()
    frames, _ = read_log(out / "bus.log")
    command = codec.message("TCU_Command")
    index = command.index("TcuState")
    mine = frames.arbitration_id == command.frame_id
    t = frames.timestamp_s[mine]
    state = np.array([codec.unpack_raw(command, bytes(row))[index]
                      for row in frames.data[mine]])
    plant = frames.timestamp_s[frames.arbitration_id == codec.message("PLANT_Driver").frame_id]
    rel = t - plant.min()  # the run's time: from the plant's first frame
    degraded = rel[state == DEGRADED]
    assert degraded.size, "the TCU never went DEGRADED"
    # DEGRADED only from the silence on (its inputs stale 45..100 ms in), and it ends
    # after the plant's frames come back (the degraded hold), RUN again to the end
    assert 3.0 <= degraded.min() <= 3.5, degraded.min()
    assert degraded.max() <= 6.0, degraded.max()
    late = state[rel > 6.5]
    assert late.size and np.all(late == RUN)
    gap = np.diff(plant)
    assert gap.max() > 0.9  # the plant's frames did stop for the fault's second
