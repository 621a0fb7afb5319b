"""The TCU's XCP slave (ecu/xcp.py): commands, errors, the address map, DOWNLOAD as
the YAML loader.  The slave on a TCU state whose last inputs the test sets (standing
or moving); the closed loop over the bus: tests/integration/test_xcp_sil.py."""

from __future__ import annotations

import dataclasses
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dbc.codec import default_codec
from ecu.calibration import Calibration, load_calibration
from ecu.core import TcuState, new_state
from ecu.layout import CAL_VECTOR, IN, MEM, TABLES, calibration_vector
from ecu.node import EcuNode
from ecu.xcp import XcpSlave
from ecu.xcp_map import CAL_BASE, ID_BASE, MEM_BASE, objects
from tests.xcp_master import connect, daq_list, disconnect, download, set_mta, short_upload, upload

OK = b"\xff"
CAL = load_calibration()
OBJECTS = {o.name: o for o in objects(CAL)}


class Tcu:
    """A TCU state with the slave on it; ``standing``: its last inputs valid at 0 km/h."""

    def __init__(self, standing: bool = True) -> None:
        self.core: TcuState = new_state(CAL)
        self.calibration: Calibration = CAL
        inputs = self.core.mem[MEM.inputs:MEM.outputs]
        inputs[IN.inputs_valid] = 1
        inputs[IN.vehicle_speed_raw] = 0 if standing else 1500
        inputs[IN.output_speed_raw] = 0 if standing else 3000
        self.xcp = XcpSlave(lambda: (self.core.mem, self.core.calv, self.calibration),
                            self._install, "cvtbench TCU")

    def _install(self, calibration: Calibration, calv: np.ndarray) -> None:
        self.calibration = self.core.cal = calibration
        self.core.calv[:] = calv

    def ask(self, *packets: bytes) -> list[bytes]:
        for p in packets:
            self.xcp.command(p)
        return self.xcp.serve()

    def write(self, name: str, raw: int) -> bytes:
        o = OBJECTS[name]
        return self.ask(set_mta(o.address),
                        download(raw.to_bytes(o.size, "little", signed=o.lo < 0)))[1]


def connected(standing: bool = True) -> Tcu:
    tcu = Tcu(standing)
    assert tcu.ask(connect())[0][0] == 0xFF
    return tcu


def test_connect_reports_cal_daq_intel_bytes_and_8_byte_packets() -> None:
    tcu = Tcu()
    assert tcu.ask(connect()) == [bytes((0xFF, 0x05, 0x80, 8, 8, 0, 1, 1))]


def test_a_slave_not_connected_answers_nothing_but_connect() -> None:
    tcu = Tcu()
    assert tcu.ask(short_upload(1, MEM_BASE), bytes((0xFD,))) == []
    tcu.ask(connect())
    assert tcu.ask(disconnect()) == [OK]
    assert tcu.ask(bytes((0xFD,))) == []


def test_get_status_get_comm_mode_info_and_an_unknown_command() -> None:
    tcu = connected()
    assert tcu.ask(bytes((0xFD,))) == [bytes((0xFF, 0, 0, 0, 0, 0))]
    assert tcu.ask(bytes((0xFB,))) == [bytes((0xFF, 0, 0, 0, 0, 0, 0, 0x10))]
    assert tcu.ask(bytes((0xC0, 0x01))) == [b"\xfe\x20"]  # ERR_CMD_UNKNOWN
    assert tcu.ask(bytes((0xF6, 0))) == [b"\xfe\x21"]  # SET_MTA too short: ERR_CMD_SYNTAX


def test_get_id_points_the_mta_at_the_identification() -> None:
    tcu = connected()
    response = tcu.ask(bytes((0xFA, 0)))[0]
    length = struct.unpack_from("<I", response, 4)[0]
    assert response[:2] == bytes((0xFF, 0)) and length == len(b"cvtbench TCU")
    parts = tcu.ask(upload(7), upload(length - 7))
    assert b"".join(p[1:] for p in parts) == b"cvtbench TCU"
    assert tcu.ask(bytes((0xFA, 1)), short_upload(7, ID_BASE))[1] == b"\xffcvtbenc"


def test_upload_reads_the_cells_where_the_map_says() -> None:
    tcu = connected()
    mem, calv = tcu.core.mem, tcu.core.calv
    mem[MEM.outputs + 2] = 2345  # TargetEngineSpeed
    o = OBJECTS["TargetEngineSpeed"]
    assert o.address == MEM_BASE + 8 * (MEM.outputs + 2)
    assert tcu.ask(short_upload(2, o.address)) == [OK + struct.pack("<H", 2345)]
    kp = OBJECTS["pi.kp_q8"]
    assert tcu.ask(set_mta(kp.address), upload(2)) == [OK, OK + struct.pack("<H", CAL.pi.kp_q8)]
    assert calv[(kp.address - CAL_BASE) // 8] == CAL.pi.kp_q8
    # every byte of a cell (int64, little-endian), across cells, within a region
    assert tcu.ask(short_upload(7, CAL_BASE + 4))[0] == OK + calv.view(np.uint8)[4:11].tobytes()


@pytest.mark.parametrize("address", [MEM_BASE - 1, CAL_BASE + 8 * (CAL_VECTOR.tables + len(TABLES)
                                                                * CAL.lines.points),
                                     0x0, 0xFFFF_FFF0, ID_BASE])
def test_upload_outside_the_regions_is_out_of_range(address: int) -> None:
    tcu = connected()
    assert tcu.ask(short_upload(4, address)) == [b"\xfe\x22"]


def test_upload_of_more_than_7_bytes_is_out_of_range() -> None:
    tcu = connected()
    assert tcu.ask(set_mta(MEM_BASE), upload(8))[1] == b"\xfe\x22"


def test_download_writes_the_raw_int_the_yaml_holds_and_recomputes_derived_cells() -> None:
    tcu = connected()
    assert tcu.write("pi.kp_q8", 256) == OK
    assert tcu.calibration == dataclasses.replace(CAL, pi=dataclasses.replace(CAL.pi, kp_q8=256))
    # a cell derived linearly from its key (dwell_ms in steps): written in steps, the
    # key set to steps x 10 ms
    assert tcu.write("classifier.dwell_ms", 150) == OK
    assert tcu.calibration.classifier.dwell_ms == 1500
    # the set-point rate in 1/16 rpm per step: tipout's rate (never above it) follows
    assert tcu.write("ratio.target_engine_rate_rpm_per_s", 40) == OK  # 250 rpm/s
    assert tcu.calibration.ratio.target_engine_rate_rpm_per_s == 250
    assert tcu.calibration.ratio.tipout_engine_rate_q4_per_step == 40  # was 48 (300 rpm/s)
    np.testing.assert_array_equal(tcu.core.calv, calibration_vector(tcu.calibration))
    assert tcu.xcp.downloads == 3


def test_a_table_element_is_written_and_an_unordered_breakpoint_refused() -> None:
    tcu = connected()
    rpm = CAL.lines.sporty_engine_speed_rpm[3] + 10
    assert tcu.write("lines.sporty_engine_speed_rpm[3]", rpm) == OK
    assert tcu.calibration.lines.sporty_engine_speed_rpm[3] == rpm
    assert tcu.write("lines.pedal_breakpoints_raw[3]",
                     CAL.lines.pedal_breakpoints_raw[5]) == b"\xfe\x22"


@pytest.mark.parametrize(("name", "raw"), [
    ("pi.kp_q8", 4097), ("pi.kp_q8", -1 & 0xFFFF),
    ("ratio.max_raw", 900),                 # below min_raw
    ("classifier.window_ms", 200),          # resizes the classifier's queues: a restart
    ("classifier.rise_time_ms", 400),       # rise_time_ms above window_ms
    ("ratio.target_engine_rate_rpm_per_s", 0),  # 0 rpm/s: below the key's 10
])
def test_download_refuses_what_the_loader_refuses_or_a_restart_needs(name: str, raw: int) -> None:
    tcu = connected()
    before = tcu.core.calv.copy()
    assert tcu.write(name, raw) == b"\xfe\x22"
    assert tcu.calibration is CAL
    np.testing.assert_array_equal(tcu.core.calv, before)


def test_download_is_write_protected_outside_the_calibration_values() -> None:
    tcu = connected()
    for name in ("TargetEngineSpeed", "cal.engine_limit_rpm", "cal.queue_capacity"):
        assert tcu.write(name, 1) == b"\xfe\x23", name
    kp = OBJECTS["pi.kp_q8"]
    assert tcu.ask(set_mta(kp.address + 1), download(b"\x01"))[1] == b"\xfe\x23"  # mid-cell
    assert tcu.ask(set_mta(kp.address), download(b"\x01\x00\x00"))[1] == b"\xfe\x22"  # 3 bytes


def test_download_is_locked_while_moving_or_without_valid_inputs() -> None:
    tcu = connected(standing=False)
    assert tcu.write("pi.kp_q8", 256) == b"\xfe\x25"
    tcu.core.mem[MEM.inputs + IN.vehicle_speed_raw] = 0
    tcu.core.mem[MEM.inputs + IN.output_speed_raw] = 0
    tcu.core.mem[MEM.inputs + IN.inputs_valid] = 0
    assert tcu.write("pi.kp_q8", 256) == b"\xfe\x25"
    assert tcu.calibration is CAL and tcu.xcp.refused == 2


def test_daq_samples_its_odt_at_each_event_and_stops() -> None:
    tcu = connected()
    o = OBJECTS["TargetEngineSpeed"]
    responses = tcu.ask(*daq_list([(o.address, 2)]))
    assert all(r[0] == 0xFF for r in responses) and tcu.xcp.daq_running
    assert tcu.ask(bytes((0xFD,)))[0][1] & 0x40  # GET_STATUS: DAQ running
    tcu.core.mem[MEM.outputs + 2] = 1234
    assert tcu.xcp.sample() == [bytes((0,)) + struct.pack("<H", 1234)]
    tcu.ask(bytes((0xDD, 0x00)))  # stop all
    assert not tcu.xcp.daq_running and tcu.xcp.sample() == []


def test_an_odt_over_7_bytes_is_a_daq_config_error() -> None:
    tcu = connected()
    o = OBJECTS["TargetEngineSpeed"]
    responses = tcu.ask(*daq_list([(o.address, 4), (o.address, 4)]))
    assert b"\xfe\x2a" in responses


def test_the_node_routes_xcp_frames_to_the_slave_not_the_receive_checks() -> None:
    node = EcuNode(default_codec(), CAL)
    node.receive(0x7F0, connect(), 0.0)
    frames = node.tick(0.0)
    assert [bytes(f.data) for f in frames if f.arbitration_id == 0x7F1] == [
        bytes((0xFF, 0x05, 0x80, 8, 8, 0, 1, 1))]
    assert node.rx.counts.rejected == 0 and node.rx.counts.ignored == 0
    # nothing asked: nothing sent on 0x7F1
    assert not [f for f in node.tick(0.01) if f.arbitration_id == 0x7F1]


def test_derived_cells_match_the_loader_after_a_download_of_every_writable_value() -> None:
    """Each characteristic written with its own value back: accepted at standstill,
    and the vector the loader's (nothing derived drifts)."""
    tcu = connected()
    for o in objects(CAL):
        if o.kind != "CHARACTERISTIC":
            continue
        raw = int(tcu.core.calv[o.index])
        assert tcu.write(o.name, raw) == OK, o.name
    np.testing.assert_array_equal(tcu.core.calv, calibration_vector(CAL))
    assert tcu.calibration == CAL


@settings(max_examples=300, deadline=None)
@given(packets=st.lists(st.binary(min_size=0, max_size=8), max_size=40),
       codes=st.lists(st.sampled_from(sorted({p[0] for p in [
           connect(), disconnect(), set_mta(0), upload(1), short_upload(1, 0), download(b"\0"),
           *daq_list([(MEM_BASE, 1)])]} | {0xFD, 0xFB, 0xFA, 0xDA, 0xD9, 0xD7, 0xDF})),
           max_size=40))
def test_any_packets_get_one_short_answer_each_and_never_raise(
        packets: list[bytes], codes: list[int]) -> None:
    """Random packets, and random packets under the implemented command codes, to a
    connected slave (standing: downloads unlocked): each is answered by one packet of
    at most 8 bytes, a response or an error; DAQ packets stay within 8 bytes."""
    tcu = connected()
    for k, code in enumerate(codes):
        if k < len(packets):
            packets.append(bytes((code,)) + packets[k][1:])
    for p in packets:
        out = tcu.ask(p)
        if p and tcu.xcp.connected:
            assert len(out) == 1 and out[0][0] in (0xFF, 0xFE) and len(out[0]) <= 8, p.hex()
        for dto in tcu.xcp.sample():
            assert len(dto) <= 8
    ratio = tcu.calibration.ratio
    assert ratio.min_raw < ratio.max_raw  # whatever was written, the loader accepted it
