"""Ctrl-C at any moment of a command's life (its imports, the kernels' load or
compile, the run) is exit 130 and one line, never a traceback. (Not the first
~0.1 s: the interpreter's own start-up, before the first line of the project runs.)"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


@pytest.mark.parametrize("after_s", [0.15, 0.3, 0.6, 1.0, 2.0, 4.0])
def test_ctrl_c_during_start_up_is_exit_130_without_a_traceback(tmp_path: Path,
                                                                after_s: float) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "sim", "--out", str(tmp_path / "run"),
         "--duration", "3600", "--no-plots"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(after_s)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    # 130, or ended by the SIGINT itself after its one line (Python re-raises SIGINT on
    # its way out when the interrupt ends the interpreter): a shell sees 130 either way
    assert proc.returncode in (130, -signal.SIGINT), (proc.returncode, err)
    assert "Traceback" not in err and "interrupted" in err, err
    assert len(err.strip().splitlines()) <= 2, err  # a progress line at most beside it
