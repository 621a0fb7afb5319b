"""The TESTER_Bench frame: obeyed only by a TCU started in bench mode, and only while fresh.
Frames go through a python-can virtual bus, packed and checked by the DBC codec."""

from __future__ import annotations

import itertools

import can
import pytest

from dbc.codec import default_codec
from ecu.calibration import load_calibration
from ecu.node import EcuNode
from tests.plausible import engine_speed_raw, vehicle_speed_raw

CODEC = default_codec()
SPORTY, ECONOMY = 2, 1
RUN, LIMP_HOME = 1, 3
_channels = itertools.count()


class BenchRig:
    """A plant stand-in and a tester sending real frames to an EcuNode over a virtual bus."""

    def __init__(self, bench_mode: bool) -> None:
        channel = f"bench-test-{next(_channels)}"
        self.tx = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
        self.rx = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
        self.node = EcuNode(CODEC, load_calibration(), bench_mode=bench_mode)
        self.counter = 0
        self.counters: dict[str, int] = {}
        self.t = 0.0

    def close(self) -> None:
        self.tx.shutdown()
        self.rx.shutdown()

    def _send(self, name: str, raws: list[int]) -> None:
        spec = CODEC.message(name)
        counter = self.counters.get(name, -1) + 1  # one alive counter per message
        self.counters[name] = counter
        self.tx.send(can.Message(arbitration_id=spec.frame_id, is_extended_id=False,
                                 timestamp=self.t, data=CODEC.pack_raw(spec, raws, counter)))

    def run(self, seconds: float, tester: list[int] | None) -> None:
        for _ in range(round(seconds / 0.01)):
            # 30 % pedal, output 1000 rpm (14.5 km/h); the actual ratio follows the command
            ratio = self.node.outputs.ratio_command_raw if self.counter else 4714
            self._send("PLANT_Driver", [300, 0, vehicle_speed_raw(4000)])
            self._send("PLANT_Powertrain", [engine_speed_raw(ratio, 4000), ratio, 4000, 0, 0])
            if tester is not None and self.counter % 10 == 0:
                self._send("TESTER_Bench", tester)
            while (msg := self.rx.recv(0)) is not None:
                self.node.on_frame(msg, msg.timestamp)
            self.node.tick(self.t)
            self.counter += 1
            self.t += 0.01


@pytest.fixture
def rig_factory():  # type: ignore[no-untyped-def]
    rigs: list[BenchRig] = []

    def make(bench_mode: bool) -> BenchRig:
        rigs.append(BenchRig(bench_mode))
        return rigs[-1]

    yield make
    for rig in rigs:
        rig.close()


def test_bench_mode_obeys_force_mode_and_probability(rig_factory) -> None:  # type: ignore[no-untyped-def]
    rig = rig_factory(True)
    rig.run(1.0, [SPORTY, 1, 250, 0])
    assert rig.node.outputs.drive_mode == SPORTY
    assert rig.node.outputs.target_probability_raw == 250


def test_without_bench_mode_the_tester_frame_is_ignored(rig_factory) -> None:  # type: ignore[no-untyped-def]
    rig = rig_factory(False)
    rig.run(1.0, [SPORTY, 1, 250, 1])
    assert rig.node.outputs.drive_mode != SPORTY
    assert rig.node.outputs.target_probability_raw != 250
    assert rig.node.outputs.tcu_state == RUN


def test_limp_home_request_in_bench_mode_ramps_to_the_safe_ratio(rig_factory) -> None:  # type: ignore[no-untyped-def]
    rig = rig_factory(True)
    rig.run(1.0, None)
    assert rig.node.outputs.tcu_state == RUN
    rig.run(3.0, [0, 0, 0, 1])
    assert rig.node.outputs.tcu_state == LIMP_HOME
    assert rig.node.outputs.ratio_command_raw == load_calibration().states.safe_ratio_raw


def test_overrides_end_when_the_tester_frame_times_out(rig_factory) -> None:  # type: ignore[no-untyped-def]
    rig = rig_factory(True)
    rig.run(1.0, [SPORTY, 1, 250, 0])
    assert rig.node.outputs.target_probability_raw == 250
    rig.run(1.0, None)  # tester gone: 450 ms timeout at 100 ms cycle
    assert rig.node.inputs.probability_override_raw == -1
    assert rig.node.inputs.force_mode == 0
