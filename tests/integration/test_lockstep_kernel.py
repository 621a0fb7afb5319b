"""The lock-step lane's compiled ticks (:mod:`tools.sim.lockstep_kernel`): its log lines
are the recorder's, it takes every plain tick of a run, and a tick that is not plain is
put back and run in Python with the same bytes as python-can's virtual bus gives."""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dbc.receive import ST_LAST_COUNTER
from ecu.calibration import load_calibration
from ecu.node import EcuNode
from plant_emulator.drivers import CycleFollower, PedalTrace
from plant_emulator.node import PlantNode
from plant_emulator.params import load_vehicle_params
from tools.logio.recorder import SIM_EPOCH_S
from tools.sim import sil as sil_module
from tools.sim.fault_kernel import I_HELD
from tools.sim.lockstep_kernel import LockstepTicks, put_seconds
from tools.sim.scenario import builtin_cycles
from tools.sim.sil import SilConfig, SilResult, run_sil


def formatted(x: float) -> str:
    buf = np.zeros(64, dtype=np.uint8)
    end = put_seconds(buf, 0, x)
    return buf[:end].tobytes().decode("ascii")


def test_the_seconds_are_formatted_as_python_formats_them() -> None:
    rng = random.Random(3)
    values = [SIM_EPOCH_S + k / 1e6 * 10_000 for k in range(0, 200_000, 7)]  # a run's ticks
    values += [rng.uniform(2.0 ** 20, 2.0 ** 40) for _ in range(20_000)]
    values += [float(2 ** 20), 2.0 ** 40 - 0.4, 999_999.9999996 + 2 ** 20, SIM_EPOCH_S + 0.9999995]
    # exact ties at the sixth decimal (x = n + m / 2**32 with m * 10**6 half-way): half
    # to even, as Python's formatting rounds the exact binary value
    ties = [n + m / 2.0 ** 32 for n in (2 ** 20, SIM_EPOCH_S)
            for m in range(1 << 25, 1 << 32, 1 << 26)]
    assert all((round((x % 1) * 2 ** 32) * 10 ** 6) % (1 << 32) == 1 << 31 for x in ties)
    values += ties
    wrong = [(x, formatted(x), f"{x:f}") for x in values if formatted(x) != f"{x:f}"]
    assert not wrong, wrong[:5]


def _run(bus: str, tmp_path: Path, driver: Any, duration_s: float,
         progress: Any = None, **config: Any) -> tuple[SilResult, bytes]:
    log = tmp_path / f"{bus}.log"
    result = run_sil(load_vehicle_params(), driver, load_calibration(),
                     SilConfig(duration_s=duration_s, bus=bus, **config), log_path=log,
                     progress=progress)
    return result, log.read_bytes()


def _columns(result: SilResult) -> dict[str, np.ndarray]:
    return {name: np.asarray(result.columns[name]) for name in result.columns}


def test_a_plain_run_is_compiled_from_its_second_tick_on(tmp_path: Path) -> None:
    params = load_vehicle_params()
    cycle = CycleFollower.from_csv(builtin_cycles()["manhattan_bus"], params)
    result, _ = _run("lockstep", tmp_path, cycle, 30.0)
    assert result.compiled_ticks == 3000 and result.compiled_calls_undone == 0
    # a driver asked every plant step (a pedal trace) too
    pedal = PedalTrace(np.array([0.0, 2.0, 2.5, 8.0]), np.array([0.0, 10.0, 60.0, 60.0]))
    result, _ = _run("lockstep", tmp_path, pedal, 8.0)
    assert result.compiled_ticks == 800


def _cycle() -> CycleFollower:
    return CycleFollower.from_csv(builtin_cycles()["manhattan_bus"], load_vehicle_params())


def _pedal() -> PedalTrace:  # asked every plant step: driven 1 ms at a time in Python
    return PedalTrace(np.array([0.0, 2.0, 2.5, 20.0]), np.array([0.0, 10.0, 60.0, 35.0]))


@pytest.mark.parametrize("bus", ["virtual", "lockstep"])
@pytest.mark.parametrize("make_driver", [_cycle, _pedal], ids=["cycle", "pedal"])
@pytest.mark.parametrize("receiver", ["plant", "tcu", "tcu_secoc"])
def test_a_tick_that_is_not_plain_is_put_back_and_run_in_python(
        receiver: str, bus: str, make_driver: Any, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """At three points of the run a receiver is made to see the other node's next frame
    jump its counter (a rejected frame). The compiled call counts it as the receiver
    does; with SecOC such a tick at the TCU is not plain (the frame's authenticator is
    then missing), so the call is put back and that tick runs in Python. Both lanes do
    the same at the same ticks (the progress calls), so their bytes and counts must
    agree."""
    config = {"secoc_key": KEY} if receiver == "tcu_secoc" else {}
    nodes: list[Any] = []
    node_class = PlantNode if receiver == "plant" else EcuNode
    message = "TCU_Command" if receiver == "plant" else "PLANT_Driver"

    class Recorded(node_class):  # type: ignore[misc, valid-type]
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            nodes.append(self)

    monkeypatch.setattr(sil_module, node_class.__name__, Recorded)
    calls = [0]

    def progress(_fraction: float) -> None:
        calls[0] += 1
        if calls[0] in (5, 20, 47):
            st = nodes[-1].rx.slot(message).st
            st[ST_LAST_COUNTER] = (st[ST_LAST_COUNTER] + 8) % 16

    result, log = _run(bus, tmp_path, make_driver(), 20.0, progress, **config)
    counts = nodes[-1].rx.counts
    assert counts.counter >= 3
    other_bus = "virtual" if bus == "lockstep" else "lockstep"
    nodes.clear()
    calls[0] = 0
    other, other_log = _run(other_bus, tmp_path, make_driver(), 20.0, progress, **config)
    assert nodes[-1].rx.counts == counts
    assert log == other_log
    ours, theirs = _columns(result), _columns(other)
    assert ours.keys() == theirs.keys()
    assert all(np.array_equal(ours[k], theirs[k], equal_nan=True) for k in ours)
    lockstep = result if bus == "lockstep" else other
    if config:  # (the frames after a jump come at another phase: stale, for a while)
        assert lockstep.compiled_calls_undone >= 3
        assert lockstep.compiled_ticks >= 1500
    else:
        assert lockstep.compiled_calls_undone == 0
        assert lockstep.compiled_ticks >= 2000 - 3  # (a pedal trace's first ticks)


def test_a_call_starts_only_at_a_tick(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Between two ticks (a driver asked every plant step, after a tick that was not
    plain: run_sil drives it 1 ms at a time) no call may start: its ticks would fall
    off the 10 ms grid."""
    made: list[LockstepTicks] = []
    plain_init = LockstepTicks.__init__

    def recorded(self: LockstepTicks, *args: Any) -> None:
        plain_init(self, *args)
        made.append(self)

    monkeypatch.setattr(LockstepTicks, "__init__", recorded)
    _run("lockstep", tmp_path, _pedal(), 2.0)
    ticks = made[-1]
    before = ticks.ticks_run
    assert ticks.run(2_000_000 + 1000, 5) == 0 and ticks.ticks_run == before
    ticks.log.recorder = None  # (the run's log is closed: its lines stay in the buffer)
    assert ticks.run(2_000_000, 5) == 5


#: every fault kind in a window of its own, 3 s apart: the ticks between run compiled
SPREAD_FAULTS = ["drop@2-3:0.3", "delay@6-6.4:30", "crc@9-9.2", "counter@12-12.2",
                 "range@15-15.2", "dlc@18-18.2", "babble@21-21.4:400", "silence@24-24.3",
                 "value@27-27.4:OutputSpeed=0", "stuck@30-30.4:VehicleSpeed",
                 "scale@33-33.4:EngineSpeed=0.6", "replay@36-36.4:1.0",
                 "spoof@39-39.5:PLANT_Driver.PedalPosition=90"]


def test_a_fault_filter_s_quiet_ticks_are_compiled(tmp_path: Path) -> None:
    """With faults, the ticks when none is in reach run in the compiled call, the others
    through the filter in Python: the bytes, the columns and the filter's counts are
    the virtual lane's, and most ticks are compiled."""
    counts: dict[str, int] = {}
    runs = _both(tmp_path, 42.0, faults=SPREAD_FAULTS, seed=5, counts=counts)
    assert all(counts.values()), counts
    (virtual, _), (lockstep, _) = runs["virtual"], runs["lockstep"]
    # (calls again after the spoof of a plant message, its second sender's hold passed)
    assert lockstep.compiled_ticks >= 3400, lockstep.compiled_ticks
    assert virtual.compiled_ticks == 0


KEY = bytes(range(16))


def _both(tmp_path: Path, duration_s: float, suffix: str = "log",
          faults: list[str] | None = None, seed: int = 1,
          counts: dict[str, int] | None = None,
          **config: Any) -> dict[str, tuple[SilResult, bytes]]:
    """The same run on both lanes (with ``faults``, each its own filter of ``seed``):
    the logs, the columns, the receive counts and the filters' counts (into ``counts``
    if given) must agree; each lane's (result, log bytes)."""
    from tools.sim.faults import parse_faults

    runs = {}
    filtered: dict[str, dict[str, int]] = {}
    for bus in ("virtual", "lockstep"):
        log = tmp_path / f"{bus}.{suffix}"
        injector = parse_faults(faults, seed=seed) if faults else None
        result = run_sil(load_vehicle_params(), _cycle(), load_calibration(),
                         SilConfig(duration_s=duration_s, bus=bus, **config), log_path=log,
                         frame_filter=injector)
        runs[bus] = (result, log.read_bytes())
        filtered[bus] = dict(injector.counts) if injector is not None else {}
    (virtual, v_log), (lockstep, l_log) = runs["virtual"], runs["lockstep"]
    assert v_log == l_log
    assert filtered["virtual"] == filtered["lockstep"]
    if counts is not None:
        counts.update(filtered["lockstep"])
    ours, theirs = _columns(lockstep), _columns(virtual)
    assert ours.keys() == theirs.keys()
    assert all(np.array_equal(ours[k], theirs[k], equal_nan=True) for k in ours)
    for node in ("tcu", "plant_node"):
        if getattr(virtual, node) is not None:
            assert getattr(virtual, node).rx.counts == getattr(lockstep, node).rx.counts
    return runs


def test_a_secoc_run_is_compiled_its_authenticators_signed_and_verified_after_each_call(
        tmp_path: Path) -> None:
    """With SecOC every tick is compiled but the first; each call's authenticators are
    signed and verified after it by the nodes' own SecOC (the MAC is the cryptography
    package's): the log (the authenticators' bytes too), the columns and the receive
    counts are the virtual lane's, and the receivers accepted every freshness value the
    senders sent."""
    runs = _both(tmp_path, 30.0, secoc_key=KEY)
    lockstep, log = runs["lockstep"]
    assert lockstep.compiled_ticks == 3000 and lockstep.compiled_calls_undone == 0
    assert lockstep.tcu is not None
    # the plant's frames and the TCU's, each followed by its authenticator
    lines = log.decode().splitlines()
    codec = lockstep.tcu.codec
    names = {codec.message(n).frame_id: n for n in
             ("PLANT_Driver", "PLANT_DriverAuth", "TCU_Command", "TCU_CommandAuth")}
    seen = [names.get(int(line.split()[2].split("#")[0], 16)) for line in lines]
    assert seen.count("PLANT_DriverAuth") == seen.count("PLANT_Driver") == 3001
    assert seen.count("TCU_CommandAuth") == seen.count("TCU_Command") == 3001
    for rx, senders in ((lockstep.tcu.rx, lockstep.plant_node.secoc),
                        (lockstep.plant_node.rx, lockstep.tcu.secoc)):
        assert rx.counts.auth_missing == rx.counts.auth_mac == rx.counts.auth_freshness == 0
        assert senders is not None
        for frame_id, slot in rx.slots.items():
            if slot.secured:
                assert slot.last_fv == senders._tx_fv[frame_id] > 0
                assert not slot.pending


def test_an_authenticator_failing_after_a_call_puts_the_call_back(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Part-way through the run the plant signs with another key than the TCU's: from then
    on every plant frame fails its authentication.  On the lock-step lane the check after
    the next call fails, the call is put back (and the nodes' SecOC state with it) and the
    run goes on in Python; both lanes give the same bytes and counts."""
    from dbc import secoc as secoc_module

    made: list[secoc_module.SecOc] = []

    def recorded(key: bytes, codec: Any) -> secoc_module.SecOc:
        made.append(secoc_module.SecOc(key, codec))
        return made[-1]

    monkeypatch.setattr(sil_module, "SecOc", recorded)
    calls = [0]

    def progress(_fraction: float) -> None:
        calls[0] += 1
        if calls[0] == 5:  # the plant's (made first) from now on with another key
            made[-2]._base = secoc_module._cmac(bytes(16))

    runs = {}
    for bus in ("virtual", "lockstep"):
        made.clear()
        calls[0] = 0
        log = tmp_path / f"{bus}.log"
        result = run_sil(load_vehicle_params(), _cycle(), load_calibration(),
                         SilConfig(duration_s=20.0, bus=bus, secoc_key=KEY), log_path=log,
                         progress=progress)
        runs[bus] = (result, log.read_bytes())
    (virtual, v_log), (lockstep, l_log) = runs["virtual"], runs["lockstep"]
    assert v_log == l_log
    assert lockstep.tcu is not None and virtual.tcu is not None
    assert lockstep.tcu.rx.counts == virtual.tcu.rx.counts
    assert lockstep.tcu.rx.counts.auth_mac > 300
    ours, theirs = _columns(lockstep), _columns(virtual)
    assert all(np.array_equal(ours[k], theirs[k], equal_nan=True) for k in ours)
    assert lockstep.compiled_calls_undone == 1
    assert 0 < lockstep.compiled_ticks < 1000


def test_a_bench_mode_run_is_compiled_while_no_bench_frame_is_fresh(tmp_path: Path) -> None:
    """Bench mode with no tester: no TESTER_Bench frame arrives, TCU_Status says BenchMode,
    and every tick but the first is compiled, with the virtual lane's bytes."""
    runs = _both(tmp_path, 10.0, bench_mode=True)
    lockstep, log = runs["lockstep"]
    assert lockstep.compiled_ticks == 1000
    assert lockstep.tcu is not None and lockstep.tcu.bench_mode


DIAG_SCRIPT = """\
0.5   22 F1 90
1.0   10 03
1.2   27 01
1.3   27 02 KEY
1.5   2F 01 03 03 02
9.0   19 02 08
15.0  3E 80
21.5  22 01 03
"""


def _testers(tmp_path: Path) -> dict[str, dict[str, Any]]:
    from tools.sim.diag_script import read_diag_script

    script = tmp_path / "diag.txt"
    script.write_text(DIAG_SCRIPT)

    def session(client: Any, tester: Any) -> None:
        client.read_data_by_identifier(0xF190)
        tester.sleep(6.0)
        client.change_session(3)
        client.unlock_security_access(1)
        tester.sleep(8.0)
        client.tester_present()

    return {"script": {"diag_script": read_diag_script(script)},
            "udsoncan": {"uds_session": session, "uds_session_start_s": 2.0}}


@pytest.mark.parametrize("kind", ["script", "udsoncan"])
def test_a_tester_s_quiet_ticks_are_compiled(kind: str, tmp_path: Path) -> None:
    """With a tester on the bus, the ticks while it waits (for its next request's time, an
    unanswered request's timeout, the end of its session's sleep) and the TCU's
    diagnostic server is idle (the default session again after S3) run in the compiled
    call; the exchanges, the bytes and the columns are the virtual lane's."""
    runs = _both(tmp_path, 30.0, **_testers(tmp_path)[kind])
    (virtual, _), (lockstep, _) = runs["virtual"], runs["lockstep"]
    exchanges = [[(e.time_s, e.request, e.response) for e in r.diag.exchanges]
                 for r in (virtual, lockstep)]
    assert exchanges[0] == exchanges[1]
    assert sum(1 for *_, response in exchanges[0] if response) >= 5  # (3E 80: none)
    # (the extended session's S3 and the requests' own ticks in Python)
    assert 1800 <= lockstep.compiled_ticks < 3000, lockstep.compiled_ticks


@pytest.mark.parametrize("config", [{"use_tcu": False}, {"transmission": "at"}],
                         ids=["no_tcu", "at"])
def test_the_plant_alone_is_compiled_from_its_second_tick_on(
        config: dict[str, Any], tmp_path: Path) -> None:
    """No TCU on the bus (the CVT on its own map, the automatic): every tick but the first
    runs in the plant's compiled call (:class:`tools.sim.lockstep_kernel.PlantTicks`),
    with the virtual lane's bytes and columns; with a fault, its quiet ticks."""
    runs = _both(tmp_path, 30.0, **config)
    lockstep, log = runs["lockstep"]
    assert lockstep.tcu is None and lockstep.compiled_ticks == 3000
    assert log.count(b"\n") > 6000
    faulted = _both(tmp_path, 30.0, faults=[
        "crc@10-12", "drop@20-22:0.5", "silence@25-26", "babble@28-28.5:200"], seed=3,
        **config)
    # (the faults' windows compiled too)
    assert faulted["lockstep"][0].compiled_ticks == 3000


def test_loss_faults_are_applied_in_the_compiled_call(tmp_path: Path) -> None:
    """Silence and drop windows (overlapping, a drop of every fifth frame for 10 s) run
    in the compiled call: the frames taken are the filter's, lost at the TCU as on the
    virtual bus; the filter's draws taken ahead are put back, so a babble fault after
    them draws the same frames. The bytes, the columns, the receive counts and the
    filter's counts are the virtual lane's; only the ticks around the babble and a
    silence's timeouts run in Python."""
    counts: dict[str, int] = {}
    runs = _both(tmp_path, 20.0, faults=["drop@2-12:0.2", "silence@6-6.3", "drop@11-14:0.5",
                                         "babble@16-16.3:300"], seed=11, counts=counts)
    assert counts["drop"] > 400 and counts["silence"] >= 50 and counts["babble"] > 50
    lockstep, _ = runs["lockstep"]
    assert lockstep.tcu is not None and lockstep.tcu.rx.counts.lost_frames > 300
    assert lockstep.compiled_ticks >= 1850, lockstep.compiled_ticks


@pytest.mark.parametrize("spoof", [
    "spoof@3-3.5:PLANT_Driver.PedalPosition=90",
    "spoof@3-3.5:TCU_EngineRequest.EngineTorqueRequest=800,EngineRequestActive=1"],
    ids=["plant_message", "tcu_message"])
def test_a_spoofer_s_ticks_are_compiled_and_so_are_the_nodes_holds_after_it(
        spoof: str, tmp_path: Path) -> None:
    """A spoofer's frames make a node see a second sender: the TCU DEGRADED with an ID
    conflict, the plant trusting no engine request, each for a second after the last
    one. Every tick is compiled, the third sender's frames too (spoof_tick), and the
    nodes' strangers, holds, reports and counts are the virtual lane's, as are the
    bytes and the columns."""
    runs = _both(tmp_path, 20.0, faults=[spoof], seed=2)
    lockstep, _ = runs["lockstep"]
    assert lockstep.tcu is not None
    seen = (lockstep.tcu.rx.conflict_last_s if spoof.startswith("spoof@3-3.5:PLANT")
            else lockstep.plant_node.rx.conflict_last_s)
    assert seen is not None and 3.0 <= seen <= 3.6
    virtual, _ = runs["virtual"]

    def seen_by(run: SilResult) -> tuple[Any, ...]:
        assert run.tcu is not None
        return (run.tcu.id_conflict_reported_s, run.plant_node.untrusted_ticks,
                run.plant_node.untrusted_first_s,
                *((rx.own_id_first_s, rx.own_id_last_s, rx.early_first_s, rx.early_last_s,
                   rx.conflict_first_s, rx.conflict_last_s, rx.last_reject)
                  for rx in (run.tcu.rx, run.plant_node.rx)))

    assert seen_by(lockstep) == seen_by(virtual)
    assert lockstep.compiled_ticks == 2000 and lockstep.compiled_calls_undone == 0


@pytest.mark.parametrize("suffix", ["asc", "blf"])
@pytest.mark.parametrize("secoc", [False, True], ids=["plain", "secoc"])
def test_a_python_can_writer_s_log_is_compiled_too(suffix: str, secoc: bool,
                                                   tmp_path: Path) -> None:
    """With a python-can writer's log (asc, blf) the call keeps the frames it sent and
    hands them to the recorder after it, as the node would have sent them (with SecOC
    their authenticators' bytes put in after signing): the file is the virtual lane's,
    and every tick but the first is compiled."""
    config: dict[str, Any] = {"secoc_key": KEY} if secoc else {}
    runs = _both(tmp_path, 10.0, suffix, **config)
    lockstep, log = runs["lockstep"]
    assert lockstep.compiled_ticks == 1000 and len(log) > 10_000
    assert lockstep.frames_logged == runs["virtual"][0].frames_logged > 5000


def test_a_scripted_tester_s_quiet_ticks_end_before_its_next_step() -> None:
    """The tick a step is due at is not quiet (poll sends it then), nor any while the
    layer is busy; an unanswered request keeps the tester waiting until P2* ran out."""
    from tools.sim.diag_script import DiagStep, DiagTester

    tester = DiagTester((DiagStep(1.0, bytes.fromhex("22F190"), False),))
    assert tester.quiet_ticks(0, 10_000, 1000) == 99      # ticks 0.01 .. 0.99
    assert tester.quiet_ticks(0, 10_000, 50) == 50
    assert tester.quiet_ticks(990_000, 10_000, 1000) == 0  # the next tick is 1.00
    assert tester.poll(1.0)  # the request's single frame
    assert tester._open is not None
    # its frame sent, the layer idle again: waiting until 1.0 + 6 s has passed
    assert tester.quiet_ticks(1_000_000, 10_000, 10_000) == 600
    tester._rx.append(object())  # type: ignore[arg-type]  # a frame heard: not quiet
    assert tester.quiet_ticks(1_000_000, 10_000, 10_000) == 0


@pytest.mark.parametrize("t_us", [0, 990_000, 1_990_000, 2_000_000, 2_010_000, 6_000_000])
def test_quiet_ticks_end_before_a_fault_s_first_tick(t_us: int) -> None:
    """:meth:`FaultInjector.quiet_ticks` counts the ticks before the first one at which
    a fault is active, as ``Fault.active`` decides it; a replay fault's reach back is
    kept from before its start, a delayed frame waiting stops every call."""
    from tools.sim.faults import REPLAY_LEAD_S, parse_faults

    injector = parse_faults(["crc@2-2.5", "replay@5-5.5:0.7"])
    assert injector is not None
    got = injector.quiet_ticks(t_us, 10_000, 10_000)
    ticks = [(t_us + k * 10_000) / 1e6 for k in range(1, 10_001)]
    reach = [(f.start_s - (0.7 + REPLAY_LEAD_S if f.kind == "replay" else 0.0), f.end_s)
             for f in injector.faults]
    first = next((k for k, now in enumerate(ticks) if any(a <= now < b for a, b in reach)),
                 10_000)
    assert got == first
    assert injector.quiet_ticks(t_us, 10_000, 3) == min(first, 3)
    injector.ints[I_HELD] = 1  # (a frame held back by a delay)
    assert injector.quiet_ticks(t_us, 10_000, 10_000) == 0
    assert injector.call_ticks(t_us, 10_000, 10_000) == 10_000  # (the call holds it too)


def test_monitor_periods_skipped_after_a_call_are_those_that_change_nothing(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The periods a call's replay skips (from its third on, the same flags, a settled
    DTC memory) leave the DTC memory as running every one does: faults confirm DTCs,
    which then heal, between long plain stretches."""
    from ecu import dtc as dtcm
    from tools.sim.faults import parse_faults

    def records(repeats: bool) -> tuple[Any, int]:
        if not repeats:
            monkeypatch.setattr(dtcm.DtcMemory, "repeats", lambda self, ticks=10: False)
        injector = parse_faults(["silence@5-7", "crc@20-23", "value@40-44:OutputSpeed=0"])
        result = run_sil(load_vehicle_params(), _cycle(), load_calibration(),
                         SilConfig(duration_s=90.0, bus="lockstep"), frame_filter=injector)
        monkeypatch.undo()
        assert result.tcu is not None
        memory = result.tcu.dtc
        return ({n: (r.status, r.fdc, r.occurrences, r.ageing, r.snapshot)
                 for n, r in memory.records.items()}, memory._version)

    skipped, full = records(True), records(False)
    assert skipped == full
    confirmed = [n for n, r in skipped[0].items() if r[2] > 0]
    assert len(confirmed) >= 2, skipped[0]
