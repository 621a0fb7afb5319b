"""The TCU's UDS server through real ISO-TP frames on python-can's virtual bus.

In simulated time: the tester side is can-isotp's own transport layer (the
non-threaded logic, stepped with the TCU's ticks) and its requests and
responses are coded by udsoncan's service classes; the TCU is the
:class:`ecu.node.EcuNode` ticked every 10 ms of simulated time.  The
wall-clock test with udsoncan's threaded client is in ``test_uds_realtime.py``.
"""

from __future__ import annotations

import itertools
import json
import random
from pathlib import Path

import can
import isotp
import pytest
from udsoncan import Response
from udsoncan.services import (
    ClearDiagnosticInformation,
    DiagnosticSessionControl,
    ReadDTCInformation,
    TesterPresent,
)

from dbc.codec import default_codec
from ecu import dtc as dtcm
from ecu import uds
from ecu.calibration import load_calibration
from ecu.layout import OUT
from ecu.node import EcuNode

CODEC = default_codec()
_channels = itertools.count()


class Bench:
    """A TCU and a tester on one virtual bus channel, in simulated time."""

    def __init__(self, dtc_file: Path | None = None, bench_mode: bool = False,
                 first_timeout_s: float = 1.0) -> None:
        channel = f"uds-{next(_channels)}"
        self.tcu_bus = can.Bus(interface="virtual", channel=channel)
        self.tester_bus = can.Bus(interface="virtual", channel=channel)
        self.memory = dtcm.DtcMemory.load(dtc_file)
        self.node = EcuNode(CODEC, load_calibration(), dtc_memory=self.memory,
                            bench_mode=bench_mode, first_timeout_s=first_timeout_s,
                            identity=uds.Identity(software_version="9.9.9", vin="CVTBTABLE10000000"),
                            seeds=random.Random(7))
        self.now = 0.0
        self.tp = isotp.TransportLayerLogic(
            rxfn=lambda timeout: self._tester_rx(),
            txfn=lambda m: self.tester_bus.send(can.Message(
                arbitration_id=m.arbitration_id, data=m.data, is_extended_id=False)),
            address=isotp.Address(isotp.AddressingMode.Normal_11bits, txid=uds.PHYSICAL_ID,
                                  rxid=uds.RESPONSE_ID),
            params={"tx_padding": 0xCC, "blocksize": 0, "stmin": 0})
        self.sent: list[can.Message] = []

    def _tester_rx(self) -> isotp.CanMessage | None:
        msg = self.tester_bus.recv(0)
        if msg is None:
            return None
        return isotp.CanMessage(arbitration_id=msg.arbitration_id, data=msg.data)

    def close(self) -> None:
        self.tcu_bus.shutdown()
        self.tester_bus.shutdown()

    def tick(self, n: int = 1) -> None:
        for _ in range(n):
            self.tp.process()
            while (msg := self.tcu_bus.recv(0)) is not None:
                self.node.on_frame(msg, self.now)
            for frame in self.node.tick(self.now):
                if frame.arbitration_id == uds.RESPONSE_ID:
                    self.tcu_bus.send(frame)
                    self.sent.append(frame)
            self.tp.process()
            self.now = round(self.now + 0.01, 2)

    def request(self, payload: bytes, ticks: int = 30) -> bytes:
        """Send ``payload``; the first final response (pending ones skipped)."""
        self.tp.send(payload)
        for _ in range(ticks):
            self.tick()
            while self.tp.available():
                data = bytes(self.tp.recv())
                if data[:1] == b"\x7f" and data[2:3] == b"\x78":
                    continue
                return data
        raise AssertionError(f"no response to {payload.hex()}")

    def functional(self, payload: bytes) -> None:
        data = bytes((len(payload),)) + payload
        self.tester_bus.send(can.Message(arbitration_id=uds.FUNCTIONAL_ID, is_extended_id=False,
                                         data=data.ljust(8, b"\xcc")))

    def unlock(self) -> None:
        assert self.request(b"\x10\x03")[:2] == b"\x50\x03"
        seed = self.request(b"\x27\x01")[2:]
        assert self.request(b"\x27\x02" + uds.security_key(seed)) == b"\x67\x02"


@pytest.fixture
def bench() -> Bench:
    b = Bench()
    b.tick(5)
    yield b
    b.close()


def nrc(response: bytes) -> int | None:
    return response[2] if response[:1] == b"\x7f" else None


def test_identification_and_live_dids(bench: Bench) -> None:
    assert bench.request(b"\x22\xf1\x87") == b"\x62\xf1\x87" + uds.PART_NUMBER.encode()
    assert bench.request(b"\x22\xf1\x89") == b"\x62\xf1\x89" + b"9.9.9"
    response = bench.request(b"\x22\xf1\x90\x01\x04")  # two at once: VIN, TCU state
    assert response == b"\x62\xf1\x90CVTBTABLE10000000\x01\x04" + bytes(
        (int(bench.node.core.out[OUT.tcu_state]),))
    digest = bench.request(b"\x22\xfd\x80")[3:]
    assert digest == uds.calibration_hash(bench.node.core.calv) and len(digest) == 32
    # a long response went out as first + consecutive frames, padded to 8 bytes
    assert {f.data[0] >> 4 for f in bench.sent} >= {1, 2}
    assert all(len(f.data) == 8 for f in bench.sent)
    # diagnostic frames are not unknown IDs to the TCU
    assert bench.node.rx.counts.unknown_id == 0


def test_negative_responses(bench: Bench) -> None:
    assert nrc(bench.request(b"\x31\x01\x02\x03")) == uds.NRC_SERVICE_NOT_SUPPORTED
    assert nrc(bench.request(b"\x22\x12\x34")) == uds.NRC_OUT_OF_RANGE
    assert nrc(bench.request(b"\x22\xf1")) == uds.NRC_INCORRECT_LENGTH
    assert nrc(bench.request(b"\x10\x02")) == uds.NRC_SUBFUNCTION_NOT_SUPPORTED  # programming
    assert nrc(bench.request(b"\x2e\xfd\x00\x00\x00\x00\x64")) == uds.NRC_SERVICE_NOT_IN_SESSION
    assert nrc(bench.request(b"\x27\x01")) == uds.NRC_SUBFUNCTION_NOT_IN_SESSION
    assert nrc(bench.request(b"\x19\x42\xff")) == uds.NRC_SUBFUNCTION_NOT_SUPPORTED
    assert bench.request(b"\x10\x03")[:2] == b"\x50\x03"
    assert nrc(bench.request(b"\x2e\xfd\x00\x00\x00\x00\x64")) == uds.NRC_SECURITY_ACCESS_DENIED
    assert nrc(bench.request(b"\x2f\x01\x03\x03\x02")) == uds.NRC_SECURITY_ACCESS_DENIED
    assert nrc(bench.request(b"\x27\x02\x00\x00\x00\x00")) == uds.NRC_REQUEST_SEQUENCE_ERROR


def test_session_control_and_tester_present_coded_by_udsoncan(bench: Bench) -> None:
    req = DiagnosticSessionControl.make_request(DiagnosticSessionControl.Session.extendedDiagnosticSession)
    response = Response.from_payload(bench.request(req.get_payload()))
    parsed = DiagnosticSessionControl.interpret_response(response)
    assert response.positive and parsed.service_data.session_echo == 3
    assert parsed.service_data.p2_server_max == pytest.approx(uds.P2_MS / 1000)
    assert bench.request(b"\x22\xf1\x86") == b"\x62\xf1\x86\x03"
    present = TesterPresent.make_request()
    assert Response.from_payload(bench.request(present.get_payload())).positive
    # S3: 5 s without a request -> default session
    bench.tick(round(uds.S3_S / 0.01) + 20)
    assert bench.node.uds.session == uds.DEFAULT_SESSION
    assert bench.request(b"\x22\xf1\x86") == b"\x62\xf1\x86\x01"


def test_security_attempts_are_limited_with_a_delay(bench: Bench) -> None:
    assert bench.request(b"\x10\x03")[:2] == b"\x50\x03"
    for attempt in range(uds.SECURITY_ATTEMPTS):
        bench.request(b"\x27\x01")
        code = nrc(bench.request(b"\x27\x02\xde\xad\xbe\xef"))
        expected = uds.NRC_EXCEEDED_ATTEMPTS if attempt == uds.SECURITY_ATTEMPTS - 1 \
            else uds.NRC_INVALID_KEY
        assert code == expected
    assert nrc(bench.request(b"\x27\x01")) == uds.NRC_DELAY_NOT_EXPIRED
    for _ in range(3):  # TesterPresent keeps the session through the delay
        bench.tick(round(uds.SECURITY_DELAY_S / 3 / 0.01))
        bench.request(b"\x3e\x00")
    seed = bench.request(b"\x27\x01")[2:]
    assert len(seed) == 4 and seed != b"\0\0\0\0"
    assert bench.request(b"\x27\x02" + uds.security_key(seed)) == b"\x67\x02"


def test_calibration_write_is_bounded_and_pending_first(bench: Bench) -> None:
    bench.unlock()
    cal = bench.node.calibration
    assert bench.request(b"\x2e\xfd\x00" + (150).to_bytes(4, "big")) == b"\x6e\xfd\x00"
    assert any(f.data[:4] == bytes((0x03, 0x7F, 0x2E, 0x78)) for f in bench.sent)
    assert bench.node.calibration.classifier.rise_threshold_raw == 150
    assert bench.node.calibration is not cal
    assert bench.request(b"\x22\xfd\x00") == b"\x62\xfd\x00" + (150).to_bytes(4, "big")
    # outside the key's limits (0..1000), and against a cross-check: refused, unchanged
    assert nrc(bench.request(b"\x2e\xfd\x00" + (5000).to_bytes(4, "big"))) == uds.NRC_OUT_OF_RANGE
    assert nrc(bench.request(b"\x2e\xfd\x00" + (-1).to_bytes(4, "big", signed=True))) \
        == uds.NRC_OUT_OF_RANGE
    assert bench.node.calibration.classifier.rise_threshold_raw == 150
    assert nrc(bench.request(b"\x2e\xf1\x90" + b"X" * 17)) == uds.NRC_OUT_OF_RANGE


def test_io_control_forces_mode_until_the_session_ends(bench: Bench) -> None:
    bench.unlock()
    response = bench.request(b"\x2f\x01\x03\x03\x02")  # drive mode: sporty
    assert response == b"\x6f\x01\x03\x03\x02"
    bench.tick(3)
    assert bench.node.inputs.force_mode == 2
    assert nrc(bench.request(b"\x2f\x01\x03\x03\x07")) == uds.NRC_OUT_OF_RANGE
    assert bench.request(b"\x2f\x01\x02\x03" + (250).to_bytes(2, "big"))[:4] == b"\x6f\x01\x02\x03"
    bench.tick(2)
    assert bench.node.inputs.probability_override_raw == 250
    # S3 timeout: released
    bench.tick(round(uds.S3_S / 0.01) + 20)
    assert bench.node.inputs.force_mode == 0
    assert bench.node.inputs.probability_override_raw == -1


def test_dtcs_from_lost_frames_with_snapshot_clear_and_functional(bench: Bench) -> None:
    bench.tick(200)  # 2 s with no plant: every plant message lost
    count = bench.request(b"\x19\x01\x08")
    assert count[:4] == b"\x59\x01\x7f\x01" and int.from_bytes(count[4:6], "big") == 3
    response = Response.from_payload(bench.request(b"\x19\x02\x08"))
    parsed = ReadDTCInformation.interpret_response(
        response, ReadDTCInformation.Subfunction.reportDTCByStatusMask)
    numbers = {d.id: d.status.get_byte_as_int() for d in parsed.service_data.dtcs}
    assert set(numbers) == {0xD10000, 0xD10100, 0xD10200}
    for status in numbers.values():
        assert status & 0x2F == 0x2F  # failed, this cycle, pending, confirmed, since clear
    snap = bench.request(b"\x19\x04\xd1\x00\x00\x01")
    assert snap[:7] == b"\x59\x04\xd1\x00\x00" + bytes((numbers[0xD10000],)) + b"\x01"
    assert snap[7] == len(dtcm.SNAPSHOT_DIDS) and snap[8:10] == b"\xdd\x00"
    time_ms = int.from_bytes(snap[10:14], "big")
    assert 900 <= time_ms <= 1500  # set a monitor period or two after the first second
    clear = ClearDiagnosticInformation.make_request(0xFFFFFF)
    assert bench.request(clear.get_payload()) == b"\x54"
    assert bench.request(b"\x19\x01\x08")[4:6] == b"\x00\x00"
    assert nrc(bench.request(b"\x14\x12\x34\x56")) == uds.NRC_OUT_OF_RANGE
    # functional TesterPresent: answered on 0x7E9; an unknown service functionally: silence
    before = len(bench.sent)
    bench.functional(b"\x3e\x00")
    bench.tick(2)
    assert [bytes(f.data[:3]) for f in bench.sent[before:]] == [b"\x02\x7e\x00"]
    bench.functional(b"\x31\x01")
    bench.tick(3)
    assert len(bench.sent) == before + 1


def test_a_plant_not_yet_started_is_lost_only_after_the_first_timeout() -> None:
    """hil starts the TCU before the plant and gives it the plant's start-up time
    (``ecu --first-timeout``): no plant message is lost before it runs out."""
    bench = Bench(first_timeout_s=4.0)
    try:
        bench.tick(380)  # 3.8 s with no plant: not yet lost
        assert bench.request(b"\x19\x01\x09")[4:6] == b"\x00\x00"
        bench.tick(300)  # past 4 s (and the debounce): every plant message lost
        assert int.from_bytes(bench.request(b"\x19\x01\x09")[4:6], "big") == 3
    finally:
        bench.close()


def test_reset_restarts_the_step_and_the_operation_cycle(bench: Bench) -> None:
    cycle = bench.memory.operation_cycle
    bench.tick(50)
    assert bench.request(b"\x11\x01") == b"\x51\x01"
    bench.tick(2)
    assert bench.memory.operation_cycle == cycle + 1
    assert bench.node.uptime_s(bench.now) < 0.1


def test_memory_survives_a_restart_and_ages(tmp_path: Path) -> None:
    path = tmp_path / "dtc.json"
    bench = Bench(path)
    try:
        bench.tick(200)
        bench.node.close(bench.now)
    finally:
        bench.close()
    data = json.loads(path.read_text())
    assert data["operation_cycle"] == 1
    assert data["dtcs"]["D10000"]["status"] & 0x2F == 0x2F
    assert data["dtcs"]["D10000"]["snapshot"]["tcu_state"] in (0, 2)
    memory = dtcm.DtcMemory.load(path)  # the next start: a new operation cycle
    record = memory.records[0xD10000]
    assert memory.operation_cycle == 2
    assert record.status & dtcm.CONFIRMED and record.status & dtcm.PENDING
    assert not record.status & dtcm.TEST_FAILED_THIS_CYCLE
    # cycles in which its test passes: pending goes at the next start, confirmed ages out
    passed = dtcm.Monitors(failed={"timeout_PLANT_Driver": False}, snapshot={})
    for cycle in range(dtcm.AGEING_CYCLES):
        memory.update(passed, ticks=40)
        memory.start_cycle()
        if cycle == 0:
            assert not memory.records[0xD10000].status & dtcm.PENDING
            assert memory.records[0xD10000].status & dtcm.CONFIRMED
    assert not memory.records[0xD10000].status & dtcm.CONFIRMED
    assert memory.records[0xD10000].snapshot is None
    memory.save()
    assert not list(tmp_path.glob(".dtc.json.*"))  # written atomically, no leftovers


def test_a_bad_memory_file_is_one_clear_error(tmp_path: Path) -> None:
    from cvtbase.errors import InputError

    path = tmp_path / "dtc.json"
    path.write_text("{not json")
    with pytest.raises(InputError, match="not a readable DTC memory file"):
        dtcm.DtcMemory.load(path)
    path.write_text('{"format": 1, "dtcs": {"D10000": {"status": "x"}}}')
    with pytest.raises(InputError, match="not a DTC record"):
        dtcm.DtcMemory.load(path)


def test_debounce_counts_ticks_both_ways() -> None:
    memory = dtcm.DtcMemory()
    spec = dtcm.BY_NUMBER[0xD10000]  # 20 ticks
    failing = dtcm.Monitors(failed={spec.monitor: True}, snapshot={"time_ms": 5})
    passing = dtcm.Monitors(failed={spec.monitor: False}, snapshot={})
    memory.update(failing)
    assert not memory.records[spec.number].status & dtcm.TEST_FAILED  # 10 of 20 ticks
    memory.update(passing)  # a pass restarts it
    memory.update(failing)
    assert not memory.records[spec.number].status & dtcm.TEST_FAILED
    memory.update(failing)
    record = memory.records[spec.number]
    assert record.status & dtcm.TEST_FAILED and record.snapshot == {"record": 1, "time_ms": 5}
    memory.update(passing)
    assert record.status & dtcm.TEST_FAILED
    memory.update(passing)
    assert not record.status & dtcm.TEST_FAILED and record.status & dtcm.CONFIRMED


def test_a_diagnostic_exchange_keeps_the_bench_frame_and_io_control_wins() -> None:
    from tools.rt.tester import BenchRequest, bench_frame

    bench = Bench(bench_mode=True)
    try:
        counter = 0

        def bench_tick(n: int) -> None:
            nonlocal counter
            for k in range(n):
                if k % 10 == 0:  # TESTER_Bench every 100 ms: economy
                    counter += 1
                    bench.tester_bus.send(bench_frame(CODEC, BenchRequest("economy"), counter,
                                                      bench.now))
                bench.tick()

        bench_tick(20)
        assert bench.node.inputs.force_mode == 1
        bench.tp.send(b"\x22\xf1\x90")  # an exchange under way: the bench frame holds
        for _ in range(3):
            bench_tick(1)
            assert bench.node.inputs.force_mode == 1
        bench_tick(5)
        assert bench.tp.available() and bytes(bench.tp.recv())[:3] == b"\x62\xf1\x90"
        bench.unlock()
        bench.request(b"\x2f\x01\x03\x03\x02")
        bench_tick(2)
        assert bench.node.inputs.force_mode == 2  # I/O control over the bench frame
        bench.request(b"\x2f\x01\x03\x00")  # returned: the bench frame again
        bench_tick(2)
        assert bench.node.inputs.force_mode == 1
    finally:
        bench.close()
