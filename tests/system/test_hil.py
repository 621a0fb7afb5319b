"""``cvtbench hil``: plant and TCU as two processes in real time on a python-can-remote
bus (no SocketCAN here), recorded by a third. Real-time by nature: ~20 s of wall time each."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dbc.codec import default_codec
from tests.conftest import machine
from tests.flat import nested_values
from tests.timed import attempts
from tools.logio.logs import read_log

pytestmark = pytest.mark.realtime

RUN_S = 20.0
TCU_COMMAND = 0xA0
RUN = 1


def _children(pid: int) -> dict[int, str]:
    """pid -> name and command line of the direct children of ``pid`` (from /proc): a
    child hil forked (tools.rt.procs.start_forked) has hil's command line and its own
    name, ``cvtbench-plant`` and so on."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid == pid:
                comm = (entry / "comm").read_text().strip()
                cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
                out[int(entry.name)] = f"[{comm}] {cmdline}"
        except (OSError, ValueError, IndexError):
            continue
    return out


def _hil(out: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "hil", "--out", str(out), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


def _wait_for_child(proc: subprocess.Popen[str], word: str, timeout_s: float = 30.0) -> int:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        for pid, cmd in _children(proc.pid).items():
            if (f" {word} " in f"{cmd} " and "tools.cli" in cmd and " hil " not in cmd) \
                    or cmd.startswith(f"[{('cvtbench-' + word)[:15]}]"):
                return pid
        time.sleep(0.1)
    raise AssertionError(f"no {word} child of hil")


def _log_is_complete(path: Path) -> np.ndarray:
    text = path.read_text()
    assert text.endswith("\n")
    frames, report = read_log(path)  # raises on any malformed line
    assert not report.warnings
    return frames.arbitration_id


@pytest.fixture(scope="module")
def hil_run(tmp_path_factory: pytest.TempPathFactory, pytestconfig: pytest.Config) -> Path:
    """One 20 s HIL run, which the tests below judge. A run that failed on its timing
    (hil's exit code for a node behind its schedule or the TCU DEGRADED), missed a
    deadline or lost a cycle is run again (up to tests.timed.ATTEMPTS runs) only when
    hil's own watch saw the host pause a CPU during it (summary.json's ``host_pauses``):
    any other failure, or one with no such pause, is the tests' to report at once."""

    def run(attempt: int) -> tuple[Path, int, str]:
        out = tmp_path_factory.mktemp(f"hil{attempt}")
        with machine(exclusive=True):
            proc = _hil(out, "--duration", str(RUN_S), "--cycle", "manhattan_bus")
            _, stderr = proc.communicate(timeout=RUN_S + 90)
        return out, proc.returncode, stderr

    def judge(result: tuple[Path, int, str]) -> str | None:
        out, code, stderr = result
        if code != 0:
            timing = "fell behind" in stderr or "DEGRADED with no fault asked" in stderr
            return f"exit code {code}: {stderr.strip().splitlines()[-1:]}" if timing else None
        summary = json.loads((out / "summary.json").read_text())
        if summary["tcu_deadline_misses"]:
            return f"{summary['tcu_deadline_misses']} deadline misses"
        if max(summary[f"timing_{name}_p99_jitter_ms"]
               for name in ("TCU_Command", "PLANT_Driver")) >= 10.0:
            return "a p99 period error of a cycle or more"
        return None

    def host_paused(result: tuple[Path, int, str]) -> bool:
        summary = result[0] / "summary.json"
        return summary.exists() and bool(json.loads(summary.read_text()).get("host_pauses"))

    out, code, stderr = attempts(pytestconfig, run, judge, host_paused)
    assert code == 0, stderr
    return out


#: the tests of the module's one run: that run is judged, and run again, by its fixture
of_the_run = pytest.mark.flaky(reruns=0)


@of_the_run
def test_hil_writes_log_signals_and_summary(hil_run: Path) -> None:
    for name in ("bus.log", "signals.csv", "summary.json"):
        assert (hil_run / name).is_file(), name
    summary = json.loads((hil_run / "summary.json").read_text())
    assert nested_values(summary) == {}  # flat, SPEC contract 3
    assert summary["hil_interface"] == "remote"
    assert summary["hil_channel"].startswith("ws://127.0.0.1:")
    # what the host did meanwhile (a watcher on each of the 2 CPUs here)
    if summary["host_watch"] != "watched":  # (only where real-time scheduling is refused)
        assert summary["host_watch"].startswith("no permission"), summary["host_watch"]
    else:
        assert summary["host_pauses"] >= 0 and summary["host_pauses_without_steal"] >= 0
        assert (summary["host_pauses"] == 0) == (summary["host_pause_max_ms"] < 20.0)
    assert summary["duration_s"] > RUN_S - 3
    assert summary["distance_km"] > 0.01
    # the run describes itself like a sim run: run_* keys and the TCU's calibration
    assert summary["run_command"].startswith("cvtbench hil --out")
    assert (summary["run_drive_kind"], summary["run_vehicle_name"], summary["run_tcu"]) == (
        "cycle", "table1", True)
    assert summary["run_version"] and len(summary["run_drive_sha256"]) == 64
    import hashlib

    cal = (hil_run / "calibration.yaml").read_bytes()
    assert summary["run_calibration_yaml_sha256"] == hashlib.sha256(cal).hexdigest()


@of_the_run
def test_a_run_to_its_end_is_not_interrupted_in_any_file(hil_run: Path) -> None:
    """One notion of "interrupted" (Ctrl-C or SIGTERM cut the run): hil ends its
    nodes with their end-of-run request, not with SIGINT."""
    summary = json.loads((hil_run / "summary.json").read_text())
    assert summary["interrupted"] is False and summary["hil_interrupted"] is False
    for name in ("tcu_stats.json", "plant_stats.json"):
        assert json.loads((hil_run / name).read_text())["interrupted"] is False, name


@of_the_run
def test_hil_draws_the_plots_sim_draws_from_its_recording(hil_run: Path) -> None:
    """overview.png, tracking.png and engine_map.png, as sim writes them, drawn from
    the signals decoded from hil's own bus.log (docs/OUTPUTS.md)."""
    listed = (hil_run / ".cvtbench-outputs").read_text().split()
    for name in ("overview.png", "tracking.png", "engine_map.png"):
        data = (hil_run / name).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n"), name
        assert len(data) > 20_000, name  # a figure, not an empty canvas
        assert name in listed, name


@of_the_run
def test_hil_tcu_stays_in_run_after_start_up_without_deadline_misses(hil_run: Path) -> None:
    summary = json.loads((hil_run / "summary.json").read_text())
    assert summary["tcu_deadline_misses"] == 0
    frames, _ = read_log(hil_run / "bus.log")
    codec = default_codec()
    spec = codec.by_id[TCU_COMMAND]
    index = spec.index("TcuState")
    rows = frames.data[frames.arbitration_id == TCU_COMMAND]
    state = np.array([codec.unpack_raw(spec, bytes(row))[index] for row in rows])
    first_run = int(np.argmax(state == RUN))
    assert state[first_run] == RUN
    assert np.all(state[first_run:] == RUN)
    # in RUN within 1 s of the plant's first frames (the TCU cannot be before them:
    # how soon the plant's process is up is the machine's, bounded loosely below)
    times = frames.timestamp_s[frames.arbitration_id == TCU_COMMAND]
    plant = frames.timestamp_s[np.isin(frames.arbitration_id, [
        codec.message(name).frame_id for name in ("PLANT_Driver", "PLANT_Powertrain")])]
    assert plant.size and times[first_run] - plant.min() < 1.0, times[first_run] - plant.min()
    assert plant.min() - times[0] < 10.0  # the plant up within 10 s of the TCU


@of_the_run
def test_hil_tcu_frames_keep_their_cycle_time(hil_run: Path) -> None:
    """The 10 ms frames keep their period (median) and no cycle is lost (p99 period
    error under a cycle). The p99 figure itself is printed here and measured by
    benchmarks/hil_timing.py (docs/BENCHMARKS.md): a timing figure, not an assert."""
    summary = json.loads((hil_run / "summary.json").read_text())
    for name in ("TCU_Command", "PLANT_Driver"):
        print(f"{name}: median {summary[f'timing_{name}_median_period_ms']:.3f} ms, "
              f"p99 period error {summary[f'timing_{name}_p99_jitter_ms']:.2f} ms")
        assert abs(summary[f"timing_{name}_median_period_ms"] - 10.0) < 0.2
        assert summary[f"timing_{name}_p99_jitter_ms"] < 10.0


def test_killed_plant_is_reported_and_the_log_is_complete(tmp_path: Path, whole_machine) -> None:  # type: ignore[no-untyped-def]
    proc = _hil(tmp_path, "--duration", "60")
    plant = _wait_for_child(proc, "plant")
    time.sleep(4.0)
    os.kill(plant, signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert "plant process died (signal 9)" in stderr
    assert len(stderr.strip().splitlines()) <= 3
    ids = _log_is_complete(tmp_path / "bus.log")
    assert np.count_nonzero(ids == 0x110) > 200
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "plant process died" in summary["hil_problem"]
    assert summary["interrupted"] is False  # cut by a child's death, not by Ctrl-C
    assert json.loads((tmp_path / "tcu_stats.json").read_text())["interrupted"] is False
    assert not _children(proc.pid)


def test_sigterm_stops_everything_and_leaves_a_closed_log(tmp_path: Path, whole_machine) -> None:  # type: ignore[no-untyped-def]
    """Also: --no-plots draws none (the run without it draws them: above)."""
    proc = _hil(tmp_path, "--duration", "60", "--no-plots")
    _wait_for_child(proc, "plant")
    time.sleep(3.0)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130
    ids = _log_is_complete(tmp_path / "bus.log")
    assert np.count_nonzero(ids == TCU_COMMAND) > 100
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["hil_interrupted"] is True and summary["interrupted"] is True
    for name in ("tcu_stats.json", "plant_stats.json"):
        assert json.loads((tmp_path / name).read_text())["interrupted"] is True, name
    assert not list(tmp_path.glob("*.png"))


@of_the_run
def test_hil_tcu_reports_its_loop_timing_in_tcu_status(hil_run: Path) -> None:
    summary = json.loads((hil_run / "summary.json").read_text())
    frames, _ = read_log(hil_run / "bus.log")
    codec = default_codec()
    spec = codec.message("TCU_Status")
    rows = frames.data[frames.arbitration_id == spec.frame_id]
    assert len(rows) > RUN_S * 10 * 0.9
    last = codec.unpack_raw(spec, bytes(rows[-1]))
    overruns = last[spec.index("LoopOverrunCount")]
    misses = last[spec.index("DeadlineMissCount")]
    assert overruns <= summary["tcu_overruns"]
    assert misses <= summary["tcu_deadline_misses"]
