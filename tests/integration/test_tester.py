"""``cvtbench tester``: TESTER_Bench frames a TCU in bench mode accepts and obeys.

The command runs in this process on python-can's virtual bus; a second node
of the same bus receives its frames, which are then fed, 100 ms apart (their
DBC cycle), with plant frames every 10 ms, to a TCU in bench mode in
simulated time.
"""

from __future__ import annotations

import itertools

import can
import pytest
from can.interfaces.virtual import VirtualBus

from dbc.codec import default_codec
from ecu.calibration import load_calibration
from ecu.node import EcuNode
from tools.cli import main

CODEC = default_codec()
SPORTY, ECONOMY = 2, 1
RUN, LIMP_HOME = 1, 3
_channels = itertools.count()


def _tester(channel: str, *flags: str) -> list[can.Message]:
    """The frames ``cvtbench tester -i virtual -c CHANNEL FLAGS`` puts on the bus."""
    listener = VirtualBus(channel=channel)
    try:
        assert main(["tester", "-i", "virtual", "-c", channel, *flags]) == 0
        frames = []
        while (msg := listener.recv(0)) is not None:
            frames.append(msg)
        return frames
    finally:
        listener.shutdown()


def _tcu_with(tester_frames: list[can.Message], bench_mode: bool = True,
              seconds: float | None = None) -> EcuNode:
    """A bench-mode TCU fed plant frames every 10 ms and the tester's frames every 100 ms
    (for as long as they last, or ``seconds``)."""
    if seconds is None:
        seconds = 0.1 * len(tester_frames)
    node = EcuNode(CODEC, load_calibration(), bench_mode=bench_mode)
    counters: dict[str, int] = {}

    def plant(name: str, raws: list[int], t: float) -> None:
        spec = CODEC.message(name)
        counters[name] = counters.get(name, -1) + 1
        node.on_frame(can.Message(arbitration_id=spec.frame_id, is_extended_id=False,
                                  data=CODEC.pack_raw(spec, raws, counters[name] % 16)), t)

    queue = list(tester_frames)
    # a plausible plant (the TCU cross-checks it): 30 % pedal, output 1000 rpm at
    # 14.48 km/h (69.06 rpm per km/h), the ratio following the command at once and
    # the engine at ratio x output speed
    ratio_raw = 1500
    for k in range(round(seconds / 0.01)):
        t = k * 0.01
        plant("PLANT_Driver", [300, 0, 1448], t)
        plant("PLANT_Powertrain", [ratio_raw, ratio_raw, 4000, 0, 0], t)
        if k % 10 == 0 and queue:
            node.on_frame(queue.pop(0), t)
        node.tick(t)
        if node.outputs.ratio_command_raw:
            ratio_raw = node.outputs.ratio_command_raw
    return node


def test_tester_frames_are_accepted_and_set_mode_and_p() -> None:
    frames = _tester(f"tester-{next(_channels)}", "--mode", "sporty", "--probability", "0.25",
                     "--count", "15", "--period", "0.001")
    assert len(frames) == 15
    assert {m.arbitration_id for m in frames} == {CODEC.message("TESTER_Bench").frame_id}
    counters = [m.data[1] & 0x0F for m in frames]
    assert all((b - a) % 16 == 1 for a, b in itertools.pairwise(counters))
    node = _tcu_with(frames)
    c = node.rx.counts
    assert (c.crc, c.counter, c.range, c.length) == (0, 0, 0, 0)
    assert c.accepted == 15 + 2 * 150
    assert node.outputs.drive_mode == SPORTY
    assert node.outputs.target_probability_raw == 250
    assert node.outputs.tcu_state == RUN


def test_tester_limp_home_and_economy() -> None:
    frames = _tester(f"tester-{next(_channels)}", "--mode", "economy", "--limp-home",
                     "--count", "15", "--period", "0.001", "--counter", "14")
    assert [m.data[1] & 0x0F for m in frames[:3]] == [14, 15, 0]
    node = _tcu_with(frames)
    assert node.rx.counts.rejected == 0
    assert node.outputs.tcu_state == LIMP_HOME


def test_without_bench_mode_the_tcu_ignores_the_tester() -> None:
    frames = _tester(f"tester-{next(_channels)}", "--mode", "sporty", "--probability", "0.25",
                     "--count", "15", "--period", "0.001")
    node = _tcu_with(frames, bench_mode=False)
    assert node.outputs.target_probability_raw != 250


def test_a_single_frame_is_obeyed_while_fresh_450_ms() -> None:
    frames = _tester(f"tester-{next(_channels)}", "--probability", "0.9")
    assert len(frames) == 1
    node = _tcu_with(frames, seconds=0.45)
    assert node.outputs.target_probability_raw == 900
    assert node.rx.counts.rejected == 0
    assert node.rx.is_fresh("TESTER_Bench", 0.45)
    assert not node.rx.is_fresh("TESTER_Bench", 0.46)


@pytest.mark.parametrize("flags", [
    ("--probability", "1.5"), ("--probability", "x"), ("--mode", "fast"), ("--count", "0"),
    ("--period", "0"), ("--counter", "16"), ("--duration", "1"),
    ("--count", "2", "--duration", "1", "--period", "0.1"),
])
def test_bad_values_are_one_line_and_exit_2(flags: tuple[str, ...],
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tester", "-i", "virtual", "-c", f"tester-{next(_channels)}", *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cvtbench tester: error:") and "\n" not in err
