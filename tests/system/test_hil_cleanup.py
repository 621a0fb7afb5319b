"""Issue 12, case 7: ``cvtbench hil`` leaves no process behind and a complete
``bus.log`` whatever signals arrive when: a SIGINT while it stops its children,
and two signals 0.05-0.3 s apart.  Wall-clock by nature (4 processes)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tools.logio.logs import read_log

pytestmark = pytest.mark.realtime


def _descendants(pid: int) -> set[int]:
    """Every process whose parent chain leads to ``pid`` (from /proc)."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
                parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
    found: set[int] = set()
    frontier = {pid}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def _exists(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


class Hil:
    def __init__(self, out: Path, duration_s: float, start: str = "fork") -> None:
        """``start``: how hil starts its children (``CVTBENCH_HIL_START``)."""
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tools.cli", "hil", "--out", str(out), "--duration",
             str(duration_s), "--rt-priority", "0"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            env={**os.environ, "CVTBENCH_HIL_START": start},
        )
        self.running = threading.Event()
        self.stderr: list[str] = []
        self.seen: set[int] = set()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.stderr.append(line)
            if line.startswith("hil: running"):
                self.seen |= _descendants(self.proc.pid)
                self.running.set()

    def wait_running(self) -> float:
        assert self.running.wait(60), "".join(self.stderr)
        return time.monotonic()


def _check_clean(hil: Hil, out: Path) -> None:
    hil.proc.communicate(timeout=90)
    assert hil.proc.returncode == 130, "".join(hil.stderr)
    assert len(hil.seen) >= 4, hil.seen  # bus server, recorder, TCU, plant
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline and any(_exists(p) for p in hil.seen):
        time.sleep(0.05)
    assert not [p for p in hil.seen if _exists(p)], "processes left behind"
    log = out / "bus.log"
    size = log.stat().st_size
    time.sleep(0.5)
    assert log.stat().st_size == size, "something still appends to bus.log"
    assert log.read_bytes().endswith(b"\n")
    frames, report = read_log(log)
    assert len(frames) > 100 and not report.warnings and not report.bad_lines
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["hil_interrupted"] is True
    assert not [p.name for p in out.iterdir() if p.name.startswith(".") and
                p.name != ".cvtbench-outputs"]


@pytest.mark.parametrize("gap_s", [0.05, 0.15, 0.3])
def test_two_signals_apart_leave_nothing_running(tmp_path: Path, whole_machine, gap_s) -> None:  # type: ignore[no-untyped-def]
    hil = Hil(tmp_path, 60)
    hil.wait_running()
    time.sleep(2.0)
    hil.proc.send_signal(signal.SIGINT)
    time.sleep(gap_s)
    hil.proc.send_signal(signal.SIGTERM if gap_s > 0.1 else signal.SIGINT)
    _check_clean(hil, tmp_path)


def test_sigint_while_stopping_after_the_run_leaves_nothing_running(tmp_path: Path, whole_machine) -> None:  # type: ignore[no-untyped-def]
    # children started as new interpreters: each takes 0.6-0.8 s to end (the
    # interpreter's teardown), a window the signals below fall into; forked children
    # end in about 0.07 s, before them
    hil = Hil(tmp_path, 3, start="exec")
    start = hil.wait_running()
    # the run ends 3 s after "running"; hil is then stopping the TCU and the plant
    time.sleep(max(0.0, start + 3.0 + 0.3 - time.monotonic()))
    hil.proc.send_signal(signal.SIGINT)
    time.sleep(0.1)
    hil.proc.send_signal(signal.SIGINT)
    _check_clean(hil, tmp_path)


def test_children_do_not_get_the_terminals_ctrl_c(tmp_path: Path, whole_machine) -> None:  # type: ignore[no-untyped-def]
    """A Ctrl-C at a terminal goes to the whole foreground process group: only
    hil may get it, so it stops the children in its order."""
    hil = Hil(tmp_path, 60)
    hil.wait_running()
    own_group = os.getpgid(hil.proc.pid)
    assert all(os.getpgid(p) != own_group for p in hil.seen if _exists(p))
    hil.proc.send_signal(signal.SIGINT)
    _check_clean(hil, tmp_path)


def test_a_signal_after_the_stop_leaves_exit_code_and_summary_agreeing(tmp_path: Path, whole_machine) -> None:  # type: ignore[no-untyped-def]
    """A SIGINT while hil writes its summary and plots (the children already stopped: a
    forked child ends in about 0.07 s) does not cut the run: exit 0 and
    ``"interrupted": false``; should it come while hil is still stopping, 130 and
    true. Either way the two agree and nothing is left running."""
    hil = Hil(tmp_path, 3)
    start = hil.wait_running()
    time.sleep(max(0.0, start + 3.0 + 0.6 - time.monotonic()))
    hil.proc.send_signal(signal.SIGINT)
    hil.proc.communicate(timeout=90)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert hil.proc.returncode in (0, 130), "".join(hil.stderr)
    assert (hil.proc.returncode == 130) == summary["interrupted"], (hil.proc.returncode,
                                                                   summary["interrupted"])
    assert summary["hil_start_method"] == "fork"
    assert not [p for p in hil.seen if _exists(p)], "processes left behind"


def test_hil_called_beside_another_thread_starts_new_interpreters(tmp_path: Path) -> None:
    """The API in a process that runs other threads (a notebook's kernel has several):
    a fork takes the calling thread alone, so hil starts its children as new
    interpreters there, and says so."""
    script = (
        "import sys, threading\n"
        "from tools.cli import main\n"
        "threading.Thread(target=threading.Event().wait, daemon=True).start()\n"
        f"sys.exit(main(['hil', '--out', {str(tmp_path / 'run')!r}, '--duration', '2',\n"
        "                '--rt-priority', '0', '--no-plots']))\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120, env={k: v for k, v in os.environ.items()
                                            if k != "CVTBENCH_HIL_START"})
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["hil_start_method"] == "exec", summary["hil_start_method"]
    if done.returncode != 0:
        # hil judged the run by its timing and found the TCU DEGRADED or a node behind
        # its schedule: the host stalls both vCPUs for tens of ms in most minutes
        # (docs/BENCHMARKS.md, "HIL timing"; seen once in CI in a run this short). That
        # is only allowed with the stall's traces in the summary; the start method, what
        # this test is for, is recorded either way
        assert "DEGRADED with no fault asked" in done.stderr or "fell behind" in done.stderr, \
            done.stderr
        counted = ("_deadline_misses", "_lost_frames", "tcu_rx_stale", "plant_rx_stale")
        traces = {k: v for k, v in summary.items()
                  if (k.endswith(counted) and v)
                  or (k.endswith("_max_lateness_s") and v is not None and v > 0.02)}
        assert traces, (done.stderr, {k: v for k, v in summary.items()
                                      if "late" in k or "miss" in k or "lost" in k})
