"""The DBC holds SPEC contract 1 and the E2E layout on every periodic frame."""

from __future__ import annotations

import cantools
import pytest

from dbc import dbc_path, load_database

CONTRACT = {
    "PLANT": {
        "PedalPosition": "%",
        "BrakePosition": "%",
        "VehicleSpeed": "km/h",
        "EngineSpeed": "rpm",
        "ActualRatio": "",
    },
    "TCU": {
        "RatioCommand": "",
        "TargetEngineSpeed": "rpm",
        "TargetProbability": "",
        "DriveMode": "",
        "TcuState": "",
    },
}


def _signal(db: cantools.database.Database, name: str) -> tuple:
    for msg in db.messages:
        for sig in msg.signals:
            if sig.name == name:
                return msg, sig
    raise AssertionError(f"signal {name} missing")


def test_dbc_loads_strictly_from_the_installed_package() -> None:
    assert dbc_path().is_file()
    db = cantools.database.load_file(str(dbc_path()), strict=True)
    assert {n.name for n in db.nodes} == {"PLANT", "TCU", "TESTER"}


@pytest.mark.parametrize(
    "sender,name,unit", [(s, n, u) for s, sigs in CONTRACT.items() for n, u in sigs.items()]
)
def test_every_contract_signal_is_sent_by_its_node_with_its_unit(
    sender: str, name: str, unit: str
) -> None:
    msg, sig = _signal(load_database(), name)
    assert sender in msg.senders
    assert (sig.unit or "") == unit


def test_value_tables_of_drive_mode_and_tcu_state() -> None:
    db = load_database()
    _, mode = _signal(db, "DriveMode")
    assert {int(k): str(v) for k, v in mode.choices.items()} == {
        0: "NONE",
        1: "ECONOMY",
        2: "SPORTY",
    }
    _, state = _signal(db, "TcuState")
    assert {"INIT", "RUN", "DEGRADED"} <= {str(v) for v in state.choices.values()}


def test_contract_ranges_cover_the_physical_ranges() -> None:
    db = load_database()
    for name, lo, hi in [
        ("PedalPosition", 0, 100),
        ("BrakePosition", 0, 100),
        ("TargetProbability", 0, 1),
        ("ActualRatio", 0.974, 4.714),
        ("RatioCommand", 0.974, 4.714),
    ]:
        _, sig = _signal(db, name)
        assert sig.minimum <= lo and sig.maximum >= hi, name


def test_every_periodic_frame_has_counter_crc_and_cycle_time() -> None:
    db = load_database()
    for msg in db.messages:
        if msg.send_type == "OnEvent":  # the diagnostic and XCP frames, checked below
            continue
        assert msg.cycle_time, f"{msg.name} has no GenMsgCycleTime"
        names = {s.name for s in msg.signals}
        assert f"{msg.name}_Counter" in names and f"{msg.name}_CRC" in names, msg.name
        crc = msg.get_signal_by_name(f"{msg.name}_CRC")
        counter = msg.get_signal_by_name(f"{msg.name}_Counter")
        assert (crc.start, crc.length) == (0, 8)
        assert (counter.start, counter.length) == (8, 4)


def test_fast_frames_run_at_the_control_period() -> None:
    """The DBC's GenMsgCycleTime is the bus's truth; the bench's one control period
    (:mod:`cvtbase.timing`) must agree with it: the frames the TCU step packs, the
    plant's fast frames and their authenticators every period, the others a whole
    number of periods."""
    from cvtbase.timing import CONTROL_PERIOD_MS
    from dbc.secoc import SECURED
    from ecu.node import STEP_FRAMES
    from plant_emulator.node import FRAMES

    db = load_database()
    fast = {*STEP_FRAMES, *(name for name, _ in FRAMES[:2])}
    fast |= {SECURED[name] for name in fast if name in SECURED}
    for name in sorted(fast):
        assert db.get_message_by_name(name).cycle_time == CONTROL_PERIOD_MS, name
    for msg in db.messages:
        assert (msg.cycle_time or 0) % CONTROL_PERIOD_MS == 0, msg.name
    assert {m.name for m in db.messages if m.cycle_time == CONTROL_PERIOD_MS} == fast


def test_status_and_tester_frames_exist() -> None:
    db = load_database()
    status = db.get_message_by_name("TCU_Status")
    assert status.cycle_time == 100
    assert "LoopOverrunCount" in {s.name for s in status.signals}
    errors = db.get_message_by_name("TCU_RxErrors")
    assert {"RxCrcErrorCount", "RxCounterErrorCount", "RxUnknownIdCount"} <= {
        s.name for s in errors.signals
    }
    tester = db.get_message_by_name("TESTER_Bench")
    assert "TESTER" in tester.senders
    assert {"ForceMode", "ProbabilityOverride", "LimpHomeRequest"} <= {
        s.name for s in tester.signals
    }


def test_every_frame_id_is_used_once() -> None:
    """Read from the DBC's text: cantools only warns on a repeated ID (the later message
    replaces the earlier in its ID lookup), so two messages on one ID would pass."""
    import re

    text = dbc_path().read_text(encoding="utf-8")
    ids = [int(x) for x in re.findall(r"^BO_ (\d+) ", text, flags=re.M)]
    assert len(ids) == len(set(ids)), sorted(i for i in ids if ids.count(i) > 1)
    cycle_ids = [int(x) for x in re.findall(r'^BA_ "GenMsgCycleTime" BO_ (\d+) ', text,
                                            flags=re.M)]
    assert len(cycle_ids) == len(set(cycle_ids)) and set(cycle_ids) <= set(ids)
    commented = [int(x) for x in re.findall(r"^CM_ BO_ (\d+) ", text, flags=re.M)]
    assert len(commented) == len(set(commented)) and set(commented) <= set(ids)
    db = load_database()
    assert len({m.frame_id for m in db.messages}) == len(db.messages) == len(ids)


def test_diagnostic_frames_are_the_uds_ids_on_event_without_e2e() -> None:
    """UDS over ISO-TP (docs/DIAGNOSTICS.md): 0x7E1 physical request, 0x7E9 response,
    0x7DF functional request; 8 bytes, the PCI byte first, then 7 payload bytes, no
    CRC or counter, sent on event only."""
    db = load_database()
    expected = {"DIAG_TcuRequest": (0x7E1, "TESTER"), "DIAG_TcuResponse": (0x7E9, "TCU"),
                "DIAG_FunctionalRequest": (0x7DF, "TESTER")}
    on_event = {m.name for m in db.messages if m.send_type == "OnEvent"}
    assert on_event == set(expected) | {"XCP_Command", "XCP_Response"}
    for name, (frame_id, sender) in expected.items():
        msg = db.get_message_by_name(name)
        assert (msg.frame_id, msg.length, msg.senders, msg.is_extended_frame) == \
            (frame_id, 8, [sender], False)
        assert not msg.cycle_time
        names = {s.name for s in msg.signals}
        assert names == {f"{name}_PCI", *(f"{name}_Byte{k}" for k in range(1, 8))}


def test_xcp_frames_are_on_event_without_e2e() -> None:
    """XCP on CAN (docs/XCP.md): master -> TCU on 0x7F0, TCU -> master on 0x7F1, sent on
    request (no cycle time), without the periodic frames' counter and CRC (XCP's own
    protocol frames them), the first byte the command code or the response's PID."""
    db = load_database()
    events = {m.name: m for m in db.messages
              if m.send_type == "OnEvent" and m.name.startswith("XCP_")}
    assert set(events) == {"XCP_Command", "XCP_Response"}
    command, response = events["XCP_Command"], events["XCP_Response"]
    assert (command.frame_id, command.senders, command.receivers) == (0x7F0, ["TESTER"], {"TCU"})
    assert (response.frame_id, response.senders, response.receivers) == (
        0x7F1, ["TCU"], {"TESTER"})
    for msg in events.values():
        assert not msg.cycle_time
        assert [(s.start, s.length) for s in msg.signals] == [(0, 8), (8, 56)]
