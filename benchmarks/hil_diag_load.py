"""What a tester on the bench costs the TCU: ``cvtbench hil`` with nobody else on the
bus against the same run with a UDS tester polling live DIDs every 10 ms and an XCP
master running a 10 ms DAQ list, alternating.

A python-can-remote server (``cvtbench bus-server``) is started here and given to
each hil run (``-i remote -c URL``), so a third and fourth client can join: a
udsoncan client over can-isotp reading the engine speed, ratio and TCU state DIDs
(0x0100, 0x0101, 0x0104) as fast as the TCU answers (one request per 10 ms at
most), and pyxcp connected to the TCU's XCP slave with one DAQ list of four
measurements (one ODT) on the 10 ms event.  For each run prints, from hil's summary.json,
the TCU's tick time (its step, packing and diagnostics: ``tcu_tick_time_*``, wall
us per 10 ms cycle, over every cycle), its tick with the sends (``tcu_work_time``),
overruns and deadline misses, and what the tester got (UDS responses per second,
DAQ packets per second).  Usage::

    python benchmarks/hil_diag_load.py [--duration 30] [--rounds 2]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import can

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ecu.xcp_map import objects  # noqa: E402
from tools.rt import diag  # noqa: E402
from tools.rt.procs import python_module, start, stop, wait_for_output  # noqa: E402

#: one ODT: 7 bytes after the PID in an 8-byte DTO
DAQ_NAMES = ("TcuState", "RatioCommand", "VehicleSpeed", "EngineSpeed")
LIVE_DIDS = [0x0100, 0x0101, 0x0104]


class Tester:
    """The UDS poller and the XCP DAQ master, each in a thread of its own."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.stopped = threading.Event()
        self.uds_responses = 0
        self.uds_errors = 0
        self.daq_packets = 0
        self.xcp_problem: str | None = None
        self.started_s = 0.0
        self.threads = [threading.Thread(target=self._uds, daemon=True),
                        threading.Thread(target=self._xcp, daemon=True)]

    def start(self) -> None:
        self.started_s = time.monotonic()
        for t in self.threads:
            t.start()

    def stop(self) -> float:
        self.stopped.set()
        for t in self.threads:
            t.join(10.0)
        return time.monotonic() - self.started_s

    def _uds(self) -> None:
        bus = can.Bus(interface="remote", channel=self.url)
        try:
            with diag.open_client(bus, timeout_s=1.0) as client:
                while not self.stopped.is_set():
                    t0 = time.monotonic()
                    try:
                        client.read_data_by_identifier(LIVE_DIDS)
                        self.uds_responses += 1
                    except Exception:  # no TCU yet, or a timeout: counted
                        self.uds_errors += 1
                    rest = 0.010 - (time.monotonic() - t0)
                    if rest > 0:
                        time.sleep(rest)
        finally:
            bus.shutdown()

    def _xcp(self) -> None:
        from pyxcp import config, master, transport  # the benchmark's XCP master

        outer = self

        class Daq(transport.FrameAcquisitionPolicy):  # type: ignore[misc]
            def __init__(self) -> None:
                super().__init__(filtered_out=None)

            def feed(self, category: Any, counter: int, timestamp: int, payload: bytes) -> None:
                if category == transport.FrameCategory.DAQ:
                    outer.daq_packets += 1

            def finalize(self) -> None:
                pass

        bus = can.Bus(interface="remote", channel=self.url)
        app = config.create_application_from_config(
            {"Transport": {"CAN": {"interface": "remote", "channel": self.url,
                                   "can_id_master": 0x7F0, "can_id_slave": 0x7F1}},
             "General": {"disable_error_handling": True}}, log_level=logging.ERROR)
        by_name = {o.name: o for o in objects()}
        try:
            with master.Master("can", config=app, policy=Daq(),
                               transport_layer_interface=bus) as xm:
                while not self.stopped.is_set():  # until the TCU answers
                    try:
                        xm.connect()
                        break
                    except Exception:
                        time.sleep(0.5)
                else:
                    return
                xm.freeDaq()
                xm.allocDaq(1)
                xm.allocOdt(0, 1)
                xm.allocOdtEntry(0, 0, len(DAQ_NAMES))
                xm.setDaqPtr(0, 0, 0)
                for name in DAQ_NAMES:
                    xm.writeDaq(0xFF, by_name[name].size, 0, by_name[name].address)
                xm.setDaqListMode(0x00, 0, 0, 1, 0)
                xm.startStopDaqList(0x02, 0)
                xm.startStopSynch(0x01)
                self.stopped.wait()
                # the run is over by now: the TCU (and its slave) may be gone already
                with contextlib.suppress(Exception):
                    xm.startStopSynch(0x00)
                    xm.disconnect()
        except Exception as exc:  # reported with the run's figures
            self.xcp_problem = f"{type(exc).__name__}: {exc}"
        finally:
            bus.shutdown()


def run_hil(url: str, out: Path, duration_s: float, tester: Tester | None) -> dict[str, Any]:
    command = [sys.executable, "-m", "tools.cli", "hil", "-i", "remote", "-c", url,
               "--out", str(out), "--duration", str(duration_s), "--no-plots", "--quiet",
               "--start-timeout", "120"]
    proc = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    if tester is not None:
        tester.start()
    _, err = proc.communicate(timeout=duration_s + 240)
    took = tester.stop() if tester is not None else 0.0
    # the rates over the run on the bus (hil's duration), not the start-up before it
    took = min(took, duration_s) if took else took
    if proc.returncode != 0:
        print(f"  hil exit code {proc.returncode}: {err.strip()[-300:]}")
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
    if tester is not None:
        summary["uds_per_s"] = tester.uds_responses / took
        summary["daq_per_s"] = tester.daq_packets / took
        summary["xcp_problem"] = tester.xcp_problem
    return summary


def line(label: str, s: dict[str, Any]) -> str:
    extra = "" if "uds_per_s" not in s else (
        f"; tester: {s['uds_per_s']:.0f} UDS responses/s, {s['daq_per_s']:.0f} DAQ packets/s"
        + (f" (XCP: {s['xcp_problem']})" if s.get("xcp_problem") else ""))
    return (f"{label}: TCU tick p50 {s.get('tcu_tick_time_p50_us')} us, p99 "
            f"{s.get('tcu_tick_time_p99_us')} us, p99.9 {s.get('tcu_tick_time_p999_us')} us, "
            f"max {s.get('tcu_tick_time_max_us')} us; with sends p99 "
            f"{s.get('tcu_work_time_p99_us')} us; overruns {s.get('tcu_overruns')}, deadline "
            f"misses {s.get('tcu_deadline_misses')}, hil_problem {s.get('hil_problem')}{extra}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=30.0, help="seconds per hil run")
    parser.add_argument("--rounds", type=int, default=2, help="idle/tester pairs")
    args = parser.parse_args()
    results: dict[str, list[dict[str, Any]]] = {"idle": [], "tester": []}
    with tempfile.TemporaryDirectory() as tmp:
        server = start("bus-server", python_module("tools.cli", "bus-server", "--port", "0"),
                       Path(tmp), capture_stdout=True)
        try:
            url = wait_for_output(server, "serving", 20).split(" on ", 1)[1].split()[0]
            for r in range(args.rounds):
                for label in ("idle", "tester"):
                    out = Path(tmp) / f"{label}{r}"
                    s = run_hil(url, out, args.duration,
                                Tester(url) if label == "tester" else None)
                    results[label].append(s)
                    print(line(f"round {r + 1} {label}", s), flush=True)
        finally:
            stop(server)
    print()
    for label, runs in results.items():
        p99 = [s["tcu_tick_time_p99_us"] for s in runs if s.get("tcu_tick_time_p99_us")]
        mx = [s["tcu_tick_time_max_us"] for s in runs if s.get("tcu_tick_time_max_us")]
        misses = sum(s.get("tcu_deadline_misses", 0) for s in runs)
        print(f"{label}: TCU tick p99 median {statistics.median(p99):.0f} us "
              f"(runs {', '.join(f'{v:.0f}' for v in p99)}), max {max(mx):.0f} us, "
              f"deadline misses {misses} in {len(runs)} runs of {args.duration:g} s")
    if results["idle"] and results["tester"]:
        a = statistics.median(s["tcu_tick_time_p99_us"] for s in results["tester"])
        b = statistics.median(s["tcu_tick_time_p99_us"] for s in results["idle"])
        print(f"tester / idle TCU tick p99: {a / b:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
