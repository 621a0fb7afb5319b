"""pyxcp as the XCP master against the TCU's slave, in real time on a python-can
``virtual`` bus: the TCU and a braked, standing plant each ticked by their 10 ms
rate timer (:class:`tools.rt.realtime.NodeLoop`, as ``cvtbench ecu`` / ``plant``
run them) in threads of this process; pyxcp talks on the same channel with its own
CAN transport (python-can's ``virtual`` interface, docs/XCP.md).

Real time by nature (pyxcp blocks for each response, which the TCU gives at its next
tick): ``@pytest.mark.realtime``.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from can.interfaces.virtual import VirtualBus

from cvtbase.timing import CONTROL_PERIOD_MS, CONTROL_PERIOD_S
from dbc.codec import default_codec
from ecu.calibration import load_calibration
from ecu.node import EcuNode
from ecu.xcp_map import objects
from plant_emulator.node import PlantNode
from plant_emulator.params import load_vehicle_params
from plant_emulator.plant import Plant
from tools.rt.realtime import NodeLoop

pytestmark = pytest.mark.realtime

pyxcp_config = pytest.importorskip("pyxcp.config")
pyxcp_master = pytest.importorskip("pyxcp.master")
pyxcp_transport = pytest.importorskip("pyxcp.transport")
pyxcp_types = pytest.importorskip("pyxcp.types")

OBJECTS = {o.name: o for o in objects()}
RUN, DEGRADED = 1, 2


class DaqFrames(pyxcp_transport.FrameAcquisitionPolicy):  # type: ignore[misc, name-defined]
    """pyxcp's frame policy that keeps the DAQ packets it receives."""

    def __init__(self) -> None:
        super().__init__(filtered_out=None)
        self.daq: list[bytes] = []

    def feed(self, category: Any, counter: int, timestamp: int, payload: bytes) -> None:
        if category == pyxcp_transport.FrameCategory.DAQ:
            self.daq.append(bytes(payload))

    def finalize(self) -> None:
        pass


class Bench:
    """The TCU and a standing plant on one virtual channel, each in its NodeLoop."""

    def __init__(self, channel: str) -> None:
        codec = default_codec()
        params = load_vehicle_params()
        self.plant = Plant(params, "cvt")
        self.plant.reset()
        self.plant.brake_pct = 30.0
        self.plant_node = PlantNode(self.plant, codec)
        self.tcu = EcuNode(codec, load_calibration())
        self.buses = [VirtualBus(channel=channel), VirtualBus(channel=channel)]
        substeps = round(CONTROL_PERIOD_S / params.sim.dt_s)
        dt_s = params.sim.dt_s

        def plant_tick(now_s: float, cycle: int) -> list[Any]:
            frames = self.plant_node.frames_due(cycle * CONTROL_PERIOD_MS, now_s)
            self.plant_node.apply_inputs(now_s)
            self.plant.advance(substeps, dt_s)
            return frames

        self.plant.advance(0, dt_s)  # compile before the clock starts
        self.loops = [NodeLoop(self.buses[0], CONTROL_PERIOD_S, plant_tick,
                               self.plant_node.on_frame),
                      NodeLoop(self.buses[1], CONTROL_PERIOD_S,
                               lambda now_s, cycle: self.tcu.tick(now_s), self.tcu.on_frame)]
        self.threads = [threading.Thread(target=loop.run, daemon=True) for loop in self.loops]

    def __enter__(self) -> Bench:
        for t in self.threads:
            t.start()
        return self

    def __exit__(self, *exc: object) -> None:
        for loop in self.loops:
            loop.stopped = True
        for t in self.threads:
            t.join(5.0)
        for bus in self.buses:
            bus.shutdown()


@pytest.fixture
def bench(whole_machine: None) -> Iterator[tuple[Bench, Any, DaqFrames]]:
    channel = f"cvtbench-xcp-{os.getpid()}"
    app = pyxcp_config.create_application_from_config(
        {"Transport": {"CAN": {"interface": "virtual", "channel": channel,
                               "can_id_master": 0x7F0, "can_id_slave": 0x7F1}},
         # an error response raises XcpResponseError (not pyxcp's retry handling)
         "General": {"disable_error_handling": True}},
        log_level=logging.ERROR)
    policy = DaqFrames()
    with Bench(channel) as b, pyxcp_master.Master("can", config=app, policy=policy) as xm:
        yield b, xm, policy


def _value(xm: Any, name: str) -> int:
    o = OBJECTS[name]
    return int.from_bytes(xm.shortUpload(o.size, o.address), "little", signed=o.lo < 0)


def _until_run(xm: Any) -> None:
    end = time.monotonic() + 5.0
    while _value(xm, "TcuState") != RUN:
        assert time.monotonic() < end, "the TCU never reached RUN"


def test_pyxcp_connects_identifies_and_reads_every_calibration_value(bench: Any) -> None:
    b, xm, _ = bench
    response = xm.connect()
    assert response.resource.calpag and response.resource.daq
    assert (response.maxCto, response.maxDto) == (8, 8)
    assert str(response.commModeBasic.byteOrder) == "INTEL"
    assert xm.getStatus().sessionStatus.daqRunning is False
    assert xm.getCommModeInfo() is not None
    assert xm.identifier(0) == "cvtbench TCU"
    assert xm.identifier(1) == "cvtbench_tcu"
    _until_run(xm)
    calv = b.tcu.core.calv
    for o in objects():
        if o.vector == "cal":  # constant while nothing writes: read exactly
            raw = int.from_bytes(xm.shortUpload(o.size, o.address), "little", signed=o.lo < 0)
            assert raw == int(calv[o.index]), o.name
    xm.setMta(OBJECTS["pi.kp_q8"].address)
    assert xm.upload(2) == int(calv[OBJECTS["pi.kp_q8"].index]).to_bytes(2, "little")
    assert _value(xm, "VehicleSpeed") == 0
    xm.disconnect()


def test_pyxcp_downloads_a_gain_within_its_limits_and_is_refused_beyond(bench: Any) -> None:
    b, xm, _ = bench
    xm.connect()
    _until_run(xm)
    kp = OBJECTS["pi.kp_q8"]
    xm.setMta(kp.address)
    xm.download((300).to_bytes(2, "little"))
    assert b.tcu.calibration.pi.kp_q8 == 300 and _value(xm, "pi.kp_q8") == 300
    xm.setMta(kp.address)
    with pytest.raises(pyxcp_types.XcpResponseError) as refused:
        xm.download((4097).to_bytes(2, "little"))
    assert str(refused.value.get_error_code()) == "ERR_OUT_OF_RANGE"
    limit = OBJECTS["cal.engine_limit_rpm"]
    xm.setMta(limit.address)
    with pytest.raises(pyxcp_types.XcpResponseError) as protected:
        xm.download((9000).to_bytes(limit.size, "little"))
    assert str(protected.value.get_error_code()) == "ERR_WRITE_PROTECTED"
    assert b.tcu.calibration.pi.kp_q8 == 300
    xm.disconnect()


def test_pyxcp_runs_a_daq_list_on_the_10ms_event(bench: Any) -> None:
    b, xm, policy = bench
    xm.connect()
    _until_run(xm)
    info = xm.getDaqProcessorInfo()
    assert info.maxEventChannel == 1
    names = ("TcuState", "RatioCommand", "VehicleSpeed")
    xm.freeDaq()
    xm.allocDaq(1)
    xm.allocOdt(0, 1)
    xm.allocOdtEntry(0, 0, len(names))
    xm.setDaqPtr(0, 0, 0)
    for name in names:
        xm.writeDaq(0xFF, OBJECTS[name].size, 0, OBJECTS[name].address)
    xm.setDaqListMode(0x00, 0, 0, 1, 0)
    xm.startStopDaqList(0x02, 0)
    xm.startStopSynch(0x01)
    time.sleep(1.0)
    xm.startStopSynch(0x00)
    samples = list(policy.daq)
    # about one DTO per 10 ms for the second (the rate timers' own jitter aside)
    assert 50 <= len(samples) <= 110, len(samples)
    ratio = b.tcu.calibration.ratio
    for packet in samples:
        assert packet[0] == 0 and len(packet) == 1 + 1 + 2 + 2
        state, command, speed = packet[1], *np.frombuffer(packet[2:], dtype="<u2")
        # RUN, or DEGRADED after a plant frame held back by a host stall: the TCU's
        # state as it sent it, at a standstill
        assert state in (RUN, DEGRADED) and speed == 0, packet.hex()
        assert ratio.min_raw <= command <= ratio.max_raw
    xm.disconnect()
