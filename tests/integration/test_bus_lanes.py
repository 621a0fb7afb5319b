"""The lock-step lane (``bus="lockstep"``) and python-can's virtual bus give the same
outputs: bus.log in every format, signals.csv, summary.json apart from the timing
keys (and ``bus`` itself), dtc.json, the diagnostic exchanges.

Each case runs ``simulate`` twice, once per lane, over what the lanes could treat
differently: drives and driver styles, both vehicles, both control modes and no
TCU, every fault kind (a third sender too), SecOC, a scripted UDS tester and
udsoncan's client, an XCP master, every log format python-can writes here.
The golden scenarios are checked on the lock-step lane too
(``tests/system/test_golden.py``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from can.interfaces.virtual import VirtualBus

from tools.sim.sil import LockstepBus
from tools.sim.simulate import simulate

#: summary keys that are not the run's result: its wall-clock timing and the lane
NOT_RESULTS = ("wall_time_s", "real_time_factor", "bus")
DIAG_SCRIPT = """\
0.5   22 F1 90
0.8   10 03
1.0   27 01
1.1   27 02 KEY
1.5   2F 01 03 03 02
2.0   19 02 08
2.5   22 01 03
"""
KEY = bytes(range(16))
#: every fault kind, each in a window of its own (spoof of both directions)
ALL_FAULTS = ["drop@1-2:0.3", "delay@2.2-2.6:30", "crc@2.8-3", "counter@3.2-3.4",
              "range@3.6-3.8", "dlc@4-4.2", "babble@4.4-4.8:400", "silence@5-5.3",
              "value@5.6-6:OutputSpeed=0", "stuck@6.2-6.6:VehicleSpeed",
              "scale@6.8-7.2:EngineSpeed=0.6", "replay@7.4-7.8:1.0",
              "spoof@8-8.5:TCU_EngineRequest.EngineTorqueRequest=800,EngineRequestActive=1",
              "spoof@8.7-9:PLANT_Driver.PedalPosition=90", "spoof@9.2-9.5:2.0"]

CASES: dict[str, dict[str, Any]] = {
    "cycle_normal": {"cycle": "manhattan_bus", "duration": 12.0},
    "cycle_aggressive_overdrive_ratio_only": {
        "cycle": "nycc", "duration": 12.0, "driver": "aggressive",
        "vehicle": "overdrive", "control": "ratio-only"},
    "cycle_calm_p": {"cycle": "cbd_bus", "duration": 10.0, "driver": "calm",
                     "probability": 0.3},
    "pedal_sporty": {"pedal": "tests/data/tip_in.csv", "duration": 8.0, "mode": "sporty"},
    "every_fault": {"cycle": "manhattan_bus", "duration": 10.0, "faults": ALL_FAULTS,
                    "seed": 7},
    "every_fault_secoc": {"cycle": "manhattan_bus", "duration": 10.0, "faults": ALL_FAULTS,
                          "secoc_key": KEY},
    "no_tcu": {"pedal": "tests/data/steady_50.csv", "duration": 6.0, "tcu": False},
    "at": {"cycle": "manhattan_bus", "duration": 8.0, "transmission": "at"},
}

ROOT = Path(__file__).resolve().parents[2]


def _resolved(kwargs: dict[str, Any]) -> dict[str, Any]:
    out = dict(kwargs)
    if isinstance(out.get("pedal"), str):
        out["pedal"] = str(ROOT / out["pedal"])
    return out


def _run(bus: str, out: Path, log_format: str = "log", **kwargs: Any) -> dict[str, Any]:
    """The files of one run (bytes) and its summary without :data:`NOT_RESULTS`."""
    result = simulate(bus=bus, log_format=log_format, command=["lanes"], **_resolved(kwargs))
    result.write(out, plots=False)
    files = {p.name: p.read_bytes() for p in sorted(out.iterdir())
             if p.name != "summary.json"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["bus"] == bus
    exchanges = [(e.time_s, e.request, e.response) for e in result.diag_exchanges or ()]
    return {"files": files, "exchanges": exchanges,
            "summary": {k: v for k, v in summary.items() if k not in NOT_RESULTS}}


def _same(tmp_path: Path, log_format: str = "log", **kwargs: Any) -> dict[str, Any]:
    virtual = _run("virtual", tmp_path / "virtual", log_format, **kwargs)
    lockstep = _run("lockstep", tmp_path / "lockstep", log_format, **kwargs)
    assert sorted(virtual["files"]) == sorted(lockstep["files"])
    differ = [name for name, data in virtual["files"].items()
              if lockstep["files"][name] != data]
    assert not differ, f"the lanes' {', '.join(differ)} differ"
    keys = sorted(set(virtual["summary"]) ^ set(lockstep["summary"]))
    assert not keys, keys
    values = [k for k, v in virtual["summary"].items() if lockstep["summary"][k] != v]
    assert not values, {k: (virtual["summary"][k], lockstep["summary"][k]) for k in values}
    assert virtual["exchanges"] == lockstep["exchanges"]
    return virtual


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_lanes_give_the_same_outputs(name: str, tmp_path: Path) -> None:
    got = _same(tmp_path, **CASES[name])
    assert got["files"]["bus.log"] and got["files"]["signals.csv"]
    if name.startswith("every_fault"):
        counts = {k: v for k, v in got["summary"].items() if k.startswith("faults_injected_")}
        # every kind really happened in the run compared (not a quiet run)
        assert counts and all(v > 0 for v in counts.values()), counts


@pytest.mark.parametrize("log_format", ["asc", "blf"])
def test_every_log_format_is_the_same(log_format: str, tmp_path: Path) -> None:
    got = _same(tmp_path, log_format, cycle="manhattan_bus", duration=4.0,
                faults=["babble@1-2:300", "crc@2-2.5"])
    assert f"bus.{log_format}" in got["files"]


def test_a_scripted_tester_and_a_udsoncan_session(tmp_path: Path) -> None:
    script = tmp_path / "diag.txt"
    script.write_text(DIAG_SCRIPT)
    got = _same(tmp_path / "script", cycle="manhattan_bus", duration=4.0, diag_script=script)
    assert len(got["exchanges"]) == 7 and all(r for _, _, r in got["exchanges"])

    def session(client: Any, tester: Any) -> None:
        client.read_data_by_identifier(0xF190)
        client.change_session(3)
        client.unlock_security_access(1)
        tester.sleep(0.5)
        client.tester_present()

    got = _same(tmp_path / "session", cycle="manhattan_bus", duration=4.0,
                uds_session=session, uds_session_start_s=1.0)
    assert len(got["exchanges"]) >= 4


def _frame(msg: Any) -> tuple[Any, ...]:
    return (msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame, bytes(msg.data),
            msg.dlc)


@pytest.mark.parametrize("bus", ["virtual", "lockstep"])
def test_no_frame_changes_once_sent(bus: str, tmp_path: Path,
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """Both lanes hand every receiver the sender's frame object (the virtual bus's
    per-receiver deep copy of a SilFrame is the frame itself): that is only sound
    while nobody changes a frame after its send. Every frame sent in runs with
    every fault kind (a third sender too), SecOC, a scripted tester and udsoncan's
    client is kept with its fields at the send and compared with them at the end."""
    sent: list[tuple[Any, tuple[Any, ...]]] = []
    lane = VirtualBus if bus == "virtual" else LockstepBus
    send = lane.send

    def recording_send(self: Any, msg: Any, *args: Any) -> None:
        sent.append((msg, _frame(msg)))
        send(self, msg, *args)

    monkeypatch.setattr(lane, "send", recording_send)
    script = tmp_path / "diag.txt"
    script.write_text(DIAG_SCRIPT)

    def session(client: Any, tester: Any) -> None:
        client.read_data_by_identifier(0xF190)
        client.change_session(3)
        client.unlock_security_access(1)

    runs = [dict(CASES["every_fault"], duration=10.0),
            dict(CASES["every_fault_secoc"], duration=10.0),
            {"cycle": "manhattan_bus", "duration": 3.0, "diag_script": script},
            {"cycle": "manhattan_bus", "duration": 3.0, "uds_session": session,
             "uds_session_start_s": 1.0}]
    for k, kwargs in enumerate(runs):
        simulate(bus=bus, command=["lanes"], **_resolved(kwargs)).write(
            tmp_path / f"run{k}", plots=False)
    assert len(sent) > 5000
    changed = [(k, fields, _frame(msg)) for k, (msg, fields) in enumerate(sent)
               if _frame(msg) != fields]
    assert not changed, changed[:5]
