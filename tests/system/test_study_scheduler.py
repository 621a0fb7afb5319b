"""A study on a Dask cluster started by hand: one ``dask scheduler`` and two
``dask worker`` processes on 127.0.0.1, the study through ``--scheduler``; the
results table names the two workers that ran the cases."""

from __future__ import annotations

import csv
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def dask_command() -> list[str]:
    script = Path(sys.executable).with_name("dask")
    return [str(script)] if script.exists() else [shutil.which("dask") or "dask"]


def wait_for_workers(address: str, n: int, timeout_s: float = 60.0) -> None:
    from distributed import Client

    with Client(address, timeout="20s") as client:
        client.wait_for_workers(n, timeout=timeout_s)


@pytest.mark.slow  # a long run: its own CI step (-m slow)
def test_study_runs_on_a_scheduler_and_two_workers_started_by_hand(tmp_path: Path) -> None:
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    logs = tmp_path / "logs"
    logs.mkdir()
    started: list[subprocess.Popen[bytes]] = []

    def start(name: str, *args: str) -> None:
        log = (logs / f"{name}.log").open("wb")
        started.append(subprocess.Popen([*dask_command(), *args], env=env, cwd=tmp_path,
                                        stdout=log, stderr=subprocess.STDOUT))

    try:
        start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(port),
              "--no-dashboard")
        for i in range(2):
            start(f"worker{i}", "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                  "--no-dashboard", "--name", f"w{i}")
        deadline = time.monotonic() + 60.0
        while True:  # the scheduler takes a moment to listen
            try:
                wait_for_workers(address, 2)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        study = tmp_path / "study.yaml"
        study.write_text("name: cluster\ncycles: [nycc]\np: [0, 0.25, 0.75, 1]\n"
                         "durations: [20]\nlaunch_pedal_pct: [50]\n")
        out = tmp_path / "out"
        run = subprocess.run([sys.executable, "-m", "tools.cli", "study", str(study), "--out",
                              str(out), "--scheduler", address], env=env, cwd=ROOT,
                             capture_output=True, text=True, timeout=180)
        assert run.returncode == 0, run.stderr
        assert f"scheduler {address}" in run.stderr
        rows = list(csv.DictReader((out / "results.csv").open()))
        assert [r["status"] for r in rows] == ["ok"] * 4
        workers = {r["worker"] for r in rows}
        assert len(workers) == 2, workers  # both workers ran cases
        assert all(w.startswith("tcp://127.0.0.1:") for w in workers)
        assert "on 2 worker(s)" in (out / "report.md").read_text()
    finally:
        for proc in reversed(started):  # only what this test started
            proc.terminate()
        for proc in reversed(started):
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
