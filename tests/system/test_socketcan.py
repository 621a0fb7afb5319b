"""The SocketCAN path, on a real vcan0: python-can ``socketcan``, candump, ``setup_vcan.sh``,
``cvtbench hil`` on vcan0 (plant, TCU, recorder as processes; candump beside them), and the bus going down and up under a running plant and TCU
(``cvtbench plant`` and ``cvtbench ecu`` as processes, started as hil starts its nodes).

Runs where the kernel has AF_CAN and vcan0 is up (``sudo tools/setup_vcan.sh``, or inside
``tools/vcan_vm.sh``); skipped elsewhere with that reason.  With
``CVTBENCH_REQUIRE_SOCKETCAN=1`` (set by ``tools/vcan_vm.sh`` in its guest) a missing
SocketCAN is a failure, not a skip.

Timing: under ``tools/vcan_vm.sh`` with software emulation (``VCAN_VM_ACCEL=tcg``)
Python runs about ten times slower, so start-up waits and the frame-count floors are
relaxed there (:data:`SLOW`); what the frames say (IDs, CRCs, TCU states) is checked the
same everywhere.
"""

from __future__ import annotations

import collections
import contextlib
import io
import itertools
import json
import os
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import can
import pytest

from tools.rt import procs
from tools.rt.hil import socketcan_available

ROOT = Path(__file__).resolve().parents[2]
DBC = ROOT / "dbc" / "cvtbench.dbc"
REQUIRED = os.environ.get("CVTBENCH_REQUIRE_SOCKETCAN", "") not in ("", "0")
#: software-emulated guest (tools/vcan_vm.sh under TCG): about 10x slower Python
SLOW = os.environ.get("VCAN_VM_ACCEL") == "tcg"
#: seconds a node process may take to import, load its kernels and print "running"
START_S = 240.0 if SLOW else 20.0
#: the link test: the TCU starts once this many of the plant's PLANT_Powertrain frames in
#: a row came on its 10 ms schedule (within ON_TIME_S of 10 ms apart): emulated, a
#: plant's first seconds run late, and the TCU takes each message's counter phase from
#: its first 0.5 s of frames (dbc/receive.py ACQUIRE_S)
ON_TIME_FRAMES = 50
ON_TIME_S = 0.004
TCU_STATES = {0: "INIT", 1: "RUN", 2: "DEGRADED", 3: "LIMP_HOME"}
HAVE = socketcan_available("vcan0")

pytestmark = [
    pytest.mark.socketcan,
    pytest.mark.skipif(
        not HAVE and not REQUIRED,
        reason="no SocketCAN here: the kernel has no AF_CAN or vcan0 is not up "
        "(run tools/setup_vcan.sh on a machine with vcan, or tools/vcan_vm.sh)",
    ),
]


@pytest.fixture(autouse=True)
def _socketcan_required() -> None:
    if not HAVE:
        pytest.fail("CVTBENCH_REQUIRE_SOCKETCAN is set but vcan0 is not usable here")


def _codec():  # type: ignore[no-untyped-def]
    import cantools

    return cantools.database.load_file(str(DBC))


def _tcu_state_reader(db) -> Any:  # type: ignore[no-untyped-def]
    """``read(msg)``: a TCU_Command's TcuState by name, from its bits as the DBC places
    them. The link test reads every TCU_Command (100 a second) on the guest's one
    emulated CPU beside both nodes: a full cantools decode each (1-2 ms there) is load
    that makes the nodes late. The first frame is checked against cantools' decode."""
    signal = db.get_message_by_name("TCU_Command").get_signal_by_name("TcuState")
    assert signal.byte_order == "little_endian" and not signal.is_signed
    shift, mask = signal.start, (1 << signal.length) - 1
    names = {value: str(name) for value, name in signal.choices.items()}
    checked: list[bool] = []

    def read(msg: can.Message) -> str:
        state = names[int.from_bytes(msg.data, "little") >> shift & mask]
        if not checked:
            assert state == str(db.decode_message(msg.arbitration_id, msg.data)["TcuState"])
            checked.append(True)
        return state

    return read


def _node(name: str, workdir: Path, *args: str) -> procs.Child:
    """``cvtbench plant`` or ``cvtbench ecu`` (``name`` "tcu") on vcan0, running (its ready
    line read), started as hil
    starts its nodes (:mod:`tools.rt.procs`): forked from this process once their
    modules and kernels are loaded here (:mod:`tools.rt.preload`), where this process
    runs no other thread; a new interpreter otherwise. Under emulation a new
    interpreter took 15-20 s of imports per node on the guest's one CPU."""
    from tools.cli import main
    from tools.rt.preload import preload_nodes

    command = "ecu" if name == "tcu" else name
    argv = procs.python_module("tools.cli", command, "--interface", "socketcan",
                               "--channel", "vcan0", *args,
                               "--stats-json", str(workdir / f"{name}.json"))
    started = time.monotonic()
    threads = threading.active_count()
    if procs.fork_start_method() and threads == 1:
        preload_s = preload_nodes()
        child = procs.start_forked(name, argv, workdir, capture_stdout=True,
                                   entries={"tools.cli": main})
        how = f"forked (preload {preload_s:.1f} s)"
    else:
        child = procs.start(name, argv, workdir, capture_stdout=True)
        names = [t.name for t in threading.enumerate()]
        how = f"a new interpreter (threads here: {names})"
    try:
        _wait_line(child, "running", START_S)
    except BaseException:
        procs.kill_group(child)
        raise
    print(f"{name}: running {time.monotonic() - started:.1f} s after its start, {how}")
    return child


def _wait_line(child: procs.Child, text: str, timeout_s: float) -> None:
    """Read the node's stdout until a line containing ``text``."""
    try:
        procs.wait_for_output(child, text, timeout_s)
    except RuntimeError as exc:
        raise AssertionError(f"{child.argv}: no {text!r} within {timeout_s:.0f} s: "
                             f"{exc}") from None


def _stop(child: procs.Child, timeout_s: float = 60.0) -> int:
    if child.proc.poll() is None:
        child.proc.send_signal(signal.SIGINT)
    try:
        return child.proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        procs.kill_group(child)
        raise


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True)


# -- the kernel's SocketCAN, python-can, setup_vcan.sh ------------------------------------


def test_python_can_socketcan_sends_and_receives_on_vcan0() -> None:
    a = can.Bus(interface="socketcan", channel="vcan0", receive_own_messages=True)
    b = can.Bus(interface="socketcan", channel="vcan0")
    try:
        sent = can.Message(arbitration_id=0x123, data=bytes(range(8)), is_extended_id=False)
        a.send(sent)
        for bus in (b, a):  # the other socket, and our own (receive_own_messages)
            got = bus.recv(5.0)
            assert got is not None
            assert got.arbitration_id == 0x123 and bytes(got.data) == bytes(range(8))
            assert got.channel == "vcan0"
    finally:
        a.shutdown()
        b.shutdown()


@pytest.mark.skipif(os.geteuid() != 0 and not REQUIRED, reason="creating an interface needs root")
def test_setup_vcan_creates_and_brings_up_an_interface() -> None:
    name = "vcan9"
    subprocess.run(["ip", "link", "del", name], capture_output=True)
    try:
        done = subprocess.run([str(ROOT / "tools" / "setup_vcan.sh"), name],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        assert f"{name} is up" in done.stderr
        shown = subprocess.run(["ip", "-details", "link", "show", name],
                               capture_output=True, text=True, check=True).stdout
        assert "vcan" in shown.split("\n", 2)[-1] and ",UP" in shown
        assert socketcan_available(name)
        # run again on the existing interface: still 0, nothing created twice
        again = subprocess.run([str(ROOT / "tools" / "setup_vcan.sh"), name],
                               capture_output=True, text=True, timeout=60)
        assert again.returncode == 0, again.stderr
    finally:
        subprocess.run(["ip", "link", "del", name], capture_output=True)
    assert not socketcan_available(name)


# -- cvtbench hil on vcan0, recorded twice: by hil's recorder and by candump ---------------


def test_hil_on_vcan0_records_a_log_that_candump_tools_and_cantools_read(
    tmp_path: Path,
) -> None:
    from tools.cli import main

    out = tmp_path / "hil"
    candump_log = tmp_path / "candump.log"
    with candump_log.open("w") as f:
        # line-buffered: nothing is left in candump's stdio buffer when it is stopped;
        # a large kernel queue (-r, root) and its drops reported (-d: DROPCOUNT lines)
        candump = subprocess.Popen(["stdbuf", "-oL", "candump", "-L", "-d", "-r",
                                    str(8 * 1024 * 1024), "vcan0"], stdout=f)
    try:
        _wait_until_candump_listens(candump_log)
        duration = "8" if SLOW else "5"
        code = main(["hil", "--out", str(out), "--duration", duration,
                     "--interface", "socketcan", "--channel", "vcan0",
                     "--start-timeout", str(START_S), "--no-plots"])
    finally:
        time.sleep(0.5)
        candump.send_signal(signal.SIGINT)
        candump.wait(timeout=10)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["hil_interface"] == "socketcan" and summary["hil_channel"] == "vcan0"
    problem = summary["hil_problem"]
    if SLOW and problem is not None and "fell behind" in problem:
        # under software emulation a node cannot keep a 10 ms schedule: hil says so
        # and fails (never a success it was not); what it recorded is checked all the same
        assert code == 1, problem
    else:
        assert code == 0 and problem is None, problem
    print("hil timing:", {k: v for k, v in summary.items()
                          if k.startswith(("tcu_", "plant_", "deadline", "hil_"))})

    bus_log = (out / "bus.log").read_text().splitlines()
    assert bus_log and all(" vcan0 " in line for line in bus_log)

    # can-utils reads it
    long = subprocess.run(["log2long"], input="\n".join(bus_log) + "\n",
                          capture_output=True, text=True, check=True).stdout
    assert "vcan0" in long and len(long.splitlines()) == len(bus_log)

    # cantools reads it (its own candump log parser, as `cantools decode` uses it, here
    # in this process: under emulation a second Python start costs 20 s) and decodes
    # every frame; the TCU is in RUN after start-up and at the end
    decoded = _cantools_decode(bus_log)
    assert len(decoded) == len(bus_log)
    names = {line.split(" :: ", 1)[1].split("(", 1)[0] for line in decoded}
    assert names == {"PLANT_Driver", "PLANT_Powertrain", "PLANT_Status", "TCU_Command",
                     "TCU_Target", "TCU_EngineRequest", "TCU_Status",
                     "TCU_RxErrors"}, names  # every frame decodes
    states = [line.split("TcuState: ", 1)[1].split(",")[0].strip()
              for line in decoded if "TCU_Command(" in line]
    assert len(states) > 100, decoded[:5]
    assert states[0] == "INIT" and "RUN" in states, states[:20]
    # the TCU's state while the plant's frames were on the bus (the TCU starts first and
    # is in INIT until they come; under emulation the plant can end before the TCU is
    # stopped, and without inputs the TCU is DEGRADED, as it must be)
    stamps = [float(line.split()[0].strip("()")) for line in bus_log]
    plant_at = [t for t, line in zip(stamps, bus_log, strict=True) if " 111#" in line]
    tcu_at = [t for t, line in zip(stamps, bus_log, strict=True) if " 0A0#" in line]
    print("hil timeline (s from the first frame): TCU", round(tcu_at[0] - stamps[0], 1),
          "-", round(tcu_at[-1] - stamps[0], 1), ", plant", round(plant_at[0] - stamps[0], 1),
          "-", round(plant_at[-1] - stamps[0], 1))
    # hil stopped the plant after its duration (the plant's own limit is 30 s later),
    # counted from the plant's first frame (hil runs above its children's priority: at
    # theirs or below, on the one-CPU guest, its 50 ms sleep lasted 15-45 s)
    assert plant_at[-1] - plant_at[0] < float(duration) + 25.0, (plant_at[0], plant_at[-1])
    with_plant = [state for t, state in zip(tcu_at, states, strict=True)
                  if plant_at[0] <= t <= plant_at[-1]]
    after_start = with_plant[with_plant.index("RUN"):]
    share = after_start.count("RUN") / len(after_start)
    print(f"hil TCU states while the plant ran, after the first RUN: {share:.1%} RUN of "
          f"{len(after_start)} frames,",
          {s: after_start.count(s) for s in TCU_STATES.values() if s in after_start})
    assert "LIMP_HOME" not in states
    if SLOW:
        # emulated: the nodes miss deadlines (the share of RUN went from 41 to 100 % with
        # the host's load), the plant's frames come late now and then and the TCU goes
        # DEGRADED until they are fresh again, as it must; what must not happen is
        # DEGRADED with nothing wrong on the bus: every RUN -> DEGRADED follows a silence
        # of the plant (no frame for more than its 45 ms timeout, less one cycle of
        # jitter) or of the TCU itself (a stalled step) within the half second before
        on_bus = _unexplained_degraded(tcu_at, states, plant_at, plant_at[-1],
                                       _accepted_on_time(bus_log))
        print("DEGRADED onsets with nothing on the bus before them:", on_bus)
        # ... then the TCU's own view of each (ecu --stats-json, tools/rt/degraded.py):
        # frames its checks refused, frames it read late, a tick it ran late, a
        # plausibility check or a stranger; what none of these explains is a fault
        records = json.loads((out / "tcu_stats.json").read_text())["degraded_onsets"]
        unexplained = []
        for t in on_bus:
            record = _tcu_record(records["onsets"], t)
            print("  the TCU's view at", t, ":", record)
            if record is None or not _tcu_explains(record):
                unexplained.append(t)
        assert not unexplained, unexplained
    else:
        assert states[-1] == "RUN" and share > 0.95, (share, states[-20:])

    # candump, a separate process, saw both nodes' frames with the same contents and
    # the same kernel timestamps: neither lost a frame the other has (candump may only
    # lack as many as it reported dropped; the recorder none)
    text = candump_log.read_text().splitlines()
    drops = sum(int(line.split()[2]) for line in text if line.startswith("DROPCOUNT:"))
    dumped = [line for line in text if line.strip() and not line.startswith("DROPCOUNT:")]
    ids = {line.split()[2].split("#")[0] for line in dumped}
    assert {"110", "111", "0A0", "0A1"} <= ids, ids
    rec = _frames(bus_log)
    dump = _frames(dumped)
    only_logged = _unmatched(rec, dump)
    assert len(only_logged) <= drops, (drops, only_logged[:20])
    first, last = min(rec)[0], max(rec)[0]
    in_window = [f for f in dump if first - 1 <= f[0] <= last + 1]
    only_dumped = _unmatched(in_window, rec)
    print(f"candump: {len(dump)} frames ({drops} dropped), recorder {len(rec)}; "
          f"{len(in_window)} in the recording's span")
    assert not only_dumped, sorted(only_dumped)[:20]  # the recorder lost none
    # the plant's 10 ms frames at their rate: duration / 10 ms each, less the cycles a
    # slow guest skips (deadline misses, counted in the summary)
    counts = {i: sum(1 for line in dumped if f" {i}#" in line) for i in ("110", "111")}
    floor = (0.5 if SLOW else 0.9) * float(duration) * 100
    print("candump frames per plant ID:", counts, "floor", floor)
    assert min(counts.values()) >= floor, counts


def _cantools_decode(bus_log: list[str]) -> list[str]:
    """Each candump line as ``cantools decode --single-line`` prints it: the frame, then
    `` :: Message(Signal: value, ...)``, read by cantools' own log parser."""
    from cantools.logreader import Parser

    db = _codec()
    out = []
    for line in bus_log:
        frame = Parser().parse(line)
        assert frame is not None, line
        message = db.get_message_by_frame_id(frame.frame_id)
        signals = message.decode(frame.data)
        units = {signal.name: signal.unit for signal in message.signals}
        text = ", ".join(f"{name}: {value}" + (f" {units[name]}" if units[name] else "")
                         for name, value in signals.items())
        out.append(f"{line} :: {message.name}({text})")
    return out


def _accepted_on_time(bus_log: list[str]) -> list[list[float]]:
    """The kernel stamps of the frames of each message the TCU requires that its own
    receive checks (dbc/receive.py, as ecu/node.py builds them) accept when fed the
    recorded frames the moment the kernel stamped them: what the bus itself gave the
    TCU, apart from when its process read it. Under emulation a late plant tick right
    before an on-time one sends two frames of a message less than half a cycle apart,
    and the TCU rejects the second (``early``: it locks onto one sender per message):
    a gap in these, not in the frames on the bus."""
    from dbc.codec import default_codec
    from dbc.receive import Receiver
    from ecu.node import PLANT_MESSAGES, REQUIRED

    codec = default_codec()
    rx = Receiver(codec, "TCU", required=REQUIRED, exclusive=PLANT_MESSAGES)
    accepted: dict[int, list[float]] = {codec.message(name).frame_id: [] for name in REQUIRED}
    for line in bus_log:
        stamp, _, frame = line.split()[:3]
        t = float(stamp.strip("()"))
        frame_id, data = int(frame.split("#")[0], 16), frame.split("#")[1]
        if frame_id in rx.slots and rx.receive(frame_id, bytes.fromhex(data), t,
                                               arrival_s=t) is not None \
                and frame_id in accepted:
            accepted[frame_id].append(t)
    return list(accepted.values())


def _unexplained_degraded(tcu_at: list[float], states: list[str], plant_at: list[float],
                          plant_end: float, accepted: list[list[float]],
                          silence_s: float = 0.035, window_s: float = 0.5) -> list[float]:
    """The times of the TCU's RUN -> DEGRADED changes while the plant ran that no
    silence of more than ``silence_s`` preceded within ``window_s``: in the plant's or
    the TCU's frames on the bus (a stalled node), or in the frames of a required
    message the TCU's checks accept on time (``accepted``: frames rejected as early)."""
    def silences(stamps: list[float]) -> list[tuple[float, float]]:
        return [(a, b) for a, b in itertools.pairwise(stamps) if b - a > silence_s]

    quiet = silences(plant_at) + silences(tcu_at)
    for stamps in accepted:
        quiet += silences(stamps)
    out = []
    for (_, s0), (t, s1) in itertools.pairwise(zip(tcu_at, states, strict=True)):
        if s0 == "RUN" and s1 == "DEGRADED" and t <= plant_end:
            # a silence that began before the change and had not ended half a second before
            if not any(a < t and b >= t - window_s for a, b in quiet):
                out.append(round(t, 3))
    return out


def _tcu_record(onsets: list[dict[str, Any]], t: float, within_s: float = 0.3
                ) -> dict[str, Any] | None:
    """The TCU's record of its onset nearest the bus's ``t`` (its TCU_Command's kernel
    stamp; the record's ``wall_s`` is the same clock, taken right after the tick)."""
    near = [r for r in onsets if abs(r["wall_s"] - t) <= within_s]
    return min(near, key=lambda r: abs(r["wall_s"] - t)) if near else None


def _tcu_explains(record: dict[str, Any], late_s: float = 0.035) -> bool:
    """The TCU's own cause of a DEGRADED onset: a plausibility check or a stranger
    (named), or its inputs stale because its checks refused frames (counted), it read
    them late, or it ran its tick late (each more than ``late_s``)."""
    causes = record["causes"]
    if any(c != "inputs" for c in causes):
        return True
    lags = [m["read_lag_ms"] or 0.0 for m in record["messages"].values()]
    return (record["rejected_before"] > 0 or record["tick_late_ms"] > late_s * 1000.0
            or max(lags, default=0.0) > late_s * 1000.0)


def _wait_until_candump_listens(log: Path) -> None:
    """Send marker frames (ID 0x7FF, not in the DBC) until candump has written one: its
    socket is open before the first frame of the run."""
    with can.Bus(interface="socketcan", channel="vcan0") as bus:
        deadline = time.monotonic() + START_S
        while "7FF#" not in log.read_text():
            assert time.monotonic() < deadline, "candump did not start"
            bus.send(can.Message(arbitration_id=0x7FF, data=b"\x01", is_extended_id=False))
            time.sleep(0.2)


def _frames(lines: list[str]) -> list[tuple[int, str]]:
    """candump -L lines as (kernel timestamp in microseconds, ID#DATA)."""
    out = []
    for line in lines:
        stamp, _, frame = line.split()[:3]
        out.append((round(float(stamp.strip("()")) * 1e6), frame))
    return out


def _unmatched(a: list[tuple[int, str]], b: list[tuple[int, str]]) -> list[tuple[int, str]]:
    """The frames of ``a`` that ``b`` lacks: same ID#DATA, a timestamp within 2 us (the
    two writers round the kernel's stamp to microseconds each their own way)."""
    left: dict[str, list[int]] = collections.defaultdict(list)
    for t, frame in b:
        left[frame].append(t)
    missing = []
    for frame, stamps in itertools.groupby(sorted(a, key=lambda f: (f[1], f[0])),
                                           key=lambda f: f[1]):
        pool = sorted(left.get(frame, []))
        j = 0
        for t, _ in stamps:
            while j < len(pool) and pool[j] < t - 2:
                j += 1
            if j < len(pool) and abs(pool[j] - t) <= 2:
                j += 1
            else:
                missing.append((t, frame))
    return sorted(missing)


# -- the bus going down and up under a running plant and TCU ---------------------------------


def _wait_plant_on_schedule(timeout_s: float) -> float:
    """Wait until :data:`ON_TIME_FRAMES` PLANT_Powertrain frames in a row came 10 ms apart
    (within :data:`ON_TIME_S`, by the kernel's timestamps); return the seconds waited."""
    start = time.monotonic()
    with can.Bus(interface="socketcan", channel="vcan0",
                 can_filters=[{"can_id": 0x111, "can_mask": 0x7FF, "extended": False}]) as bus:
        last: float | None = None
        run = 0
        while run < ON_TIME_FRAMES:
            waited = time.monotonic() - start
            assert waited < timeout_s, f"the plant's frames not on schedule within {timeout_s:g} s"
            msg = bus.recv(0.5)
            if msg is None or msg.arbitration_id != 0x111:
                continue
            on_time = last is not None and abs(msg.timestamp - last - 0.010) <= ON_TIME_S
            run = run + 1 if on_time else 0
            last = msg.timestamp
    waited = time.monotonic() - start
    print(f"the plant's frames on schedule after {waited:.1f} s")
    return waited


def _diag_session_on_vcan0() -> list[str]:
    """A tester on vcan0 (udsoncan's client over can-isotp, then ``cvtbench diag``):
    the TCU's identity and state, the DTCs the link's going down confirmed (every
    plant message lost) with a snapshot, cleared; what the tester printed."""
    from ecu import uds  # the tester's side: imported where the guest runs it
    from tools.rt import diag

    # an emulated TCU answers at its (late) next tick: measured in the guest, a VIN read
    # took 1.5-1.9 s, the DTC read with its snapshots 7 s (one request after another)
    timeout_s = 30.0 if SLOW else 2.0
    # the tester hears the TCU's responses alone (a kernel filter: on the one emulated CPU
    # a socket that wakes for every frame of the bus takes time from the nodes)
    with can.Bus(interface="socketcan", channel="vcan0",
                 can_filters=diag.RESPONSE_FILTERS) as bus, \
            diag.open_client(bus, timeout_s=timeout_s) as client:
        vin = client.read_data_by_identifier(uds.DID_VIN).service_data.values[uds.DID_VIN]
        assert vin == uds.vehicle_id("table1").encode()
        client.change_session(3)  # extended
        lines = diag.read_dtcs(client, 0x08, snapshot=True)
        assert any(line.startswith("D10200 ") for line in lines), lines
        assert any("snapshot 1: DD00 time" in line for line in lines), lines
        lines += diag.clear_dtcs(client, 0xFFFFFF)
        client.change_session(1)
    # the command as a user runs it, here in this process (under emulation a new
    # interpreter costs 15-20 s of imports on the guest's one CPU)
    from tools.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["diag", "-i", "socketcan", "-c", "vcan0", "--timeout", f"{timeout_s:g}",
                     "read-did", "vin", "tcu-state"])
    assert code == 0, err.getvalue()
    assert f"F190 vin = {vin.decode()}" in out.getvalue(), out.getvalue()
    return lines + out.getvalue().splitlines()



def test_vcan0_down_makes_the_tcu_degraded_and_the_plant_notice_then_recovers(
    tmp_path: Path,
) -> None:
    if os.geteuid() != 0 and not REQUIRED:
        pytest.skip("ip link set down/up needs root")
    tcu_state = _tcu_state_reader(_codec())
    plant = _node("plant", tmp_path, "--duration", "600")
    tcu: procs.Child | None = None
    # the TCU's TCU_Command alone (a kernel filter, as the tester's below)
    listener = can.Bus(interface="socketcan", channel="vcan0",
                       can_filters=[{"can_id": 0xA0, "can_mask": 0x7FF, "extended": False}])
    phases: dict[str, list[str]] = {"before": [], "after": []}

    def watch(phase: str, seconds: float, until: str | None = None) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                msg = listener.recv(0.1)
            except can.CanOperationError:
                continue  # ENETDOWN while the link is down
            if msg is not None and msg.arbitration_id == 0xA0:
                phases[phase].append(tcu_state(msg))
                if until is not None and phases[phase][-1] == until:
                    return

    try:
        # the plant first, on its schedule before the TCU starts: the TCU takes each
        # message's counter phase from its first 0.5 s of frames (dbc/receive.py,
        # ACQUIRE_S), and under emulation a plant started beside it sent late for
        # longer than that (one CI guest run: the TCU took the late phase, refused the
        # on-time frames after it as stale, 35468 of them, and held RUN for one tick).
        # An event, not a fixed wait: its frames on time for a while
        _wait_plant_on_schedule(START_S)
        tcu = _node("tcu", tmp_path)
        watch("before", 60.0 if SLOW else 10.0, until="RUN")
        assert phases["before"] and phases["before"][-1] == "RUN", phases["before"][-20:]
        watch("before", 1.0)

        _ip("link", "set", "down", "vcan0")
        time.sleep(1.5)  # > degraded_hold_ms: the TCU gives up the last command
        _ip("link", "set", "up", "vcan0")
        # frames the TCU queued before the link went down may come out first, still RUN:
        # wait for DEGRADED, then for RUN
        watch("after", 60.0 if SLOW else 10.0, until="DEGRADED")
        # under emulation the plant's frames come late by more than the stale check's
        # tolerance for long spells (one guest run: 3322 of 8832 frames refused as
        # stale, the TCU's degraded_onsets naming them): RUN comes back once they come
        # on time again, which took over 60 s once
        watch("after", 150.0 if SLOW else 10.0, until="RUN")
        watch("after", 1.0)
        assert tcu.proc.poll() is None and plant.proc.poll() is None, \
            "a node died with the link"
        dtc_lines = _diag_session_on_vcan0()
        print("diagnostic session on vcan0:", *dtc_lines, sep="\n  ")
    finally:
        subprocess.run(["ip", "link", "set", "up", "vcan0"], capture_output=True)
        listener.shutdown()
        codes = [_stop(p) for p in (tcu, plant) if p is not None]
    assert tcu is not None and len(codes) == 2
    for code, name in zip(codes, ("tcu", "plant"), strict=True):
        # under software emulation a node may fall behind its 10 ms schedule: it says so
        # in its stats and exits 1, never 0 as if it had kept it
        behind = json.loads((tmp_path / f"{name}.json").read_text()).get("fell_behind")
        assert code == (1 if SLOW and behind else 0), (name, code, behind)

    after = phases["after"]
    tcu_stats = json.loads((tmp_path / "tcu.json").read_text())
    plant_stats = json.loads((tmp_path / "plant.json").read_text())
    print("link down/up:", {"tcu_state_ticks": tcu_stats["state_ticks"],
                            "tcu_rx": tcu_stats["rx"], "plant_rx": plant_stats["rx"],
                            "tcu_send_errors": tcu_stats["send_errors"],
                            "plant_send_errors": plant_stats["send_errors"],
                            "tcu_receive_errors": tcu_stats["receive_errors"],
                            "plant_receive_errors": plant_stats["receive_errors"]})
    # the TCU's own view of each RUN -> DEGRADED (tools/rt/degraded.py)
    for record in tcu_stats["degraded_onsets"]["onsets"]:
        print("  the TCU's view of an onset:", record)
    # after the link comes back, the TCU reports DEGRADED, then qualifies back to RUN
    print("link down/up: TCU states after the link came back:",
          [(s, len(list(g))) for s, g in itertools.groupby(after)])
    # (frames the TCU queued before the link went down may come out first, still RUN)
    assert "DEGRADED" in after, after[:10]
    assert "RUN" in after[after.index("DEGRADED"):], after[:10]
    assert "LIMP_HOME" not in after
    if not SLOW:  # emulated, stale plant frames make the TCU DEGRADED now and then
        assert after[-1] == "RUN", after[-10:]

    assert tcu_stats["state_ticks"]["DEGRADED"] > 0
    assert tcu_stats["rx"]["timeouts"] > 0       # the TCU saw its inputs go stale
    # both saw the link go: their sends into the downed link were refused (ENETDOWN),
    # counted in their stats, and neither process died. The socket's one ENETDOWN error
    # report goes to whichever call comes first: a receive (counted as a receive error)
    # or a send (the kernel's sock_alloc_send_skb takes it), so either may count it
    for stats in (tcu_stats, plant_stats):
        assert stats["send_errors"] > 0, stats

