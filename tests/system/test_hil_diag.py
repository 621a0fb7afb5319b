"""A bench run with a tester on its bus: ``cvtbench hil`` on a python-can-remote
server of the test's own, ``--fault silence@...`` applied by the plant process in
real time, and udsoncan's client (over can-isotp) and ``cvtbench diag`` watching
the TCU's DTCs being set, confirmed, passing again and cleared while hil runs."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from tests.conftest import machine
from tools.rt import diag
from tools.rt.procs import start, stop

pytestmark = pytest.mark.realtime

LOST = {0xD10000, 0xD10100, 0xD10200}  # PLANT_Driver, PLANT_Powertrain, PLANT_Status lost
#: the alive-counter DTC: when the host stalls the bench (its vCPUs stopped for tens of
#: ms: docs/BENCHMARKS.md, "HIL timing"), frames come late, are refused as ``stale``
#: (an alive-counter error, docs/FAULTS.md) and the DTC is confirmed, as it must be.
#: Seen in 3 runs in a row once, each with deadline misses and 1-7 stale frames; the
#: test allows it only with stale frames in the run's summary
STALL = {0xD20100}
FAILED, CONFIRMED = 0x01, 0x08


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "tools.cli", *args]


def _dtcs(client: diag.Client, mask: int) -> dict[int, int]:
    response = client.get_dtc_by_status_mask(mask)
    return {d.id: d.status.get_byte_as_int() for d in response.service_data.dtcs}


def _until(what: str, check, timeout_s: float):  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        got = check()
        if got:
            return got
        time.sleep(0.1)
    raise AssertionError(f"no {what} within {timeout_s:.0f} s")


def test_a_bench_run_shows_a_dtc_set_confirmed_and_cleared_to_a_tester(
        tmp_path: Path, remote_bus: str) -> None:
    bus = ["-i", "remote", "-c", remote_bus]
    out = tmp_path / "hil"
    with machine(exclusive=True):
        hil = start("hil", _cli("hil", *bus, "--out", str(out), "--duration", "16",
                                "--cycle", "manhattan_bus", "--fault", "silence@5-7",
                                "--no-plots", "--quiet", "--start-timeout", "120"),
                    tmp_path, capture_stdout=True)
        try:
            tester_bus = can.Bus(interface="remote", channel=remote_bus)
            try:
                with diag.open_client(tester_bus, timeout_s=3.0) as client:
                    def state() -> int | None:
                        try:
                            raw = client.read_data_by_identifier(0x0104).service_data.values
                        except Exception:  # the TCU not on the bus yet: no answer
                            return None
                        return raw[0x0104][0] == 1 or None  # RUN

                    _until("TCU in RUN", state, 150)
                    # the TCU started before the plant, which hil gives its start-up
                    # time: no plant message was lost then
                    assert _dtcs(client, CONFIRMED) == {}
                    # the plant's frames stop at 5 s (its time): every plant message
                    # lost (PLANT_Status, at 100 ms, last), confirmed
                    def lost() -> dict[int, int] | None:
                        failed = {k: v for k, v in _dtcs(client, FAILED).items() if k in LOST}
                        return failed if set(failed) == LOST else None

                    failed = _until("every plant message lost", lost, 30)
                    for status in failed.values():
                        assert status & 0x2F == 0x2F  # failed, this cycle, pending, confirmed
                    # frames back at 7 s: the tests pass again, the DTCs stay confirmed
                    _until("the tests passing again",
                           lambda: not set(_dtcs(client, FAILED)) & LOST, 30)
                    confirmed = _dtcs(client, CONFIRMED)
                    assert LOST <= set(confirmed) <= LOST | STALL, confirmed
                    assert all(not s & FAILED for s in confirmed.values())
            finally:
                tester_bus.shutdown()
            # the command-line tester on the same bench: the snapshot, then the clear
            read = subprocess.run(_cli("diag", *bus, "read-dtc", "--mask", "0x08", "--snapshot"),
                                  capture_output=True, text=True, timeout=60)
            assert read.returncode == 0, read.stderr
            assert read.stdout.startswith(f"{len(confirmed)} DTC(s) with status mask 0x08"), \
                read.stdout
            assert "D10200 status 0x2E" in read.stdout, read.stdout
            assert "snapshot 1: DD00 time" in read.stdout
            clear = subprocess.run(_cli("diag", *bus, "clear-dtc"),
                                   capture_output=True, text=True, timeout=60)
            assert clear.returncode == 0 and "cleared DTC group FFFFFF" in clear.stdout
            after = subprocess.run(_cli("diag", *bus, "read-dtc", "--mask", "0x08"),
                                   capture_output=True, text=True, timeout=60)
            assert after.stdout.startswith("0 DTC(s)"), after.stdout
            code = hil.proc.wait(timeout=120)
        finally:
            stop(hil)
    assert code == 0, (out / "summary.json").read_text() if (out / "summary.json").exists() \
        else code
    summary = json.loads((out / "summary.json").read_text())
    assert summary["hil_problem"] is None
    assert summary["tcu_ticks_DEGRADED"] > 0  # the silence
    assert summary["tcu_deadline_misses"] <= 5
    assert summary["tcu_tick_time_p99_us"] > 0  # the TCU's tick timed in every cycle
    if set(confirmed) & STALL:  # only where frames came late (stale)
        assert summary["tcu_rx_stale"] > 0, summary
    memory = json.loads((out / "dtc.json").read_text())
    for number in LOST:  # cleared, then passing: nothing confirmed at the run's end
        status = memory["dtcs"][f"{number:06X}"]["status"]
        assert not status & CONFIRMED, (number, status)
