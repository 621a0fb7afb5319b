"""The plant's physics, the drivers, the frames and the SIL samples: one source,
compiled (numba) and interpreted (the same functions as plain Python, in a
subprocess with ``NUMBA_DISABLE_JIT=1``).

Tolerance: none. The compiled code runs the same arithmetic as the
interpreted source, so the traces must be bit-identical, which is tighter
than any stated tolerance (1e-6 km/h would do for the users).
"""

from __future__ import annotations

import copy
import hashlib
import io
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest
from can.interfaces.virtual import VirtualBus

from cvtbase.jit import COMPILED
from ecu.calibration import load_calibration
from plant_emulator import physics
from plant_emulator.drivers import CycleFollower, PedalTrace
from plant_emulator.params import load_vehicle_params
from plant_emulator.plant import Plant
from plant_emulator.run import simulate, summary
from tools.logio.recorder import SIM_EPOCH_S, CandumpRecorder
from tools.sim.scenario import resolve_csv
from tools.sim.sil import SilConfig, SilFrame, run_sil

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def params():
    return load_vehicle_params()


def _cycle(params):
    return CycleFollower.from_csv(resolve_csv("manhattan_bus"), params)


def _digest(*arrays: object) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes())
    return h.hexdigest()


def _held_plant_digest(transmission: str) -> str:
    """A plant driven through ratio commands, grade, brake and neutral, 10 steps a call."""
    plant = Plant(load_vehicle_params(), transmission)
    states = []
    for tick in range(1500):
        plant.pedal_pct = 40.0 + 40.0 * math.sin(tick / 200.0)
        plant.brake_pct = 30.0 if 900 <= tick < 950 else 0.0
        plant.ratio_command = None if tick < 300 else 1.0 + 3.0 * abs(math.sin(tick / 300.0))
        plant.grade_pct = 4.0 if tick > 500 else 0.0
        plant.neutral = 1250 <= tick < 1350
        plant.advance(10)
        states.append(plant.state.copy())
    return _digest(np.array(states))


def _simulate_digest(transmission: str, duration_s: float) -> str:
    params = load_vehicle_params()
    driver = _cycle(params)
    trace = simulate(params, driver, transmission, duration_s=duration_s)
    return _digest(*trace.columns.values(), [trace.fuel_g, trace.distance_m],
                   driver.full_pedal_time_s, driver.state)


def _sil_digest(duration_s: float) -> str:
    params = load_vehicle_params()
    result = run_sil(params, _cycle(params), load_calibration(),
                     SilConfig(duration_s=duration_s))
    return _digest(*result.columns.values(), result.plant.state)


def digests() -> dict[str, str]:
    """What :func:`test_compiled_equals_interpreted` compares across the two runs."""
    return {
        "held_cvt": _held_plant_digest("cvt"),
        "held_at": _held_plant_digest("at"),
        "simulate_cvt": _simulate_digest("cvt", 120.0),
        "simulate_at": _simulate_digest("at", 120.0),
        "sil": _sil_digest(20.0),
    }


@pytest.mark.slow  # a long run: its own CI step (-m slow)
@pytest.mark.skipif(not COMPILED, reason="numba not installed or disabled")
def test_compiled_equals_interpreted() -> None:
    """The same source run compiled here and interpreted in a subprocess
    (NUMBA_DISABLE_JIT=1): plant, drivers, simulate() and the SIL, bit for bit."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    proc = subprocess.run([sys.executable, "-c", "import json, tests.equivalence.test_plant_compiled as t; "
                           "print(json.dumps(t.digests()))"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    interpreted = json.loads(proc.stdout.strip().splitlines()[-1])
    assert digests() == interpreted


def test_the_compiled_functions_are_the_plain_ones_compiled() -> None:
    """The step functions are numba dispatchers over this module's source (or that
    source itself, interpreted); py_func of one step equals the compiled step."""
    if not COMPILED:
        assert not hasattr(physics.advance, "py_func")
        return
    params = load_vehicle_params()
    for transmission in ("cvt", "at"):
        a, b = Plant(params, transmission), Plant(params, transmission)
        for plant in (a, b):
            plant.pedal_pct = 80.0
            plant.advance(3000)
        for _ in range(200):
            physics.advance(a.state, a.data, 1)
            physics.advance.py_func(b.state, b.data, 1)
            assert np.array_equal(a.state, b.state)


@pytest.mark.parametrize("transmission", ["cvt", "at"])
def test_simulate_progress_chunks_do_not_change_the_trace(params, transmission):
    """simulate() resumed from progress chunks: the same trace, totals, driver
    bookkeeping and summary as one uninterrupted call."""
    ref_driver, driver = _cycle(params), _cycle(params)
    reference = simulate(params, ref_driver, transmission)
    calls: list[float] = []
    chunked = simulate(params, driver, transmission, progress=calls.append)
    for name, column in reference.columns.items():
        assert np.array_equal(column, chunked.columns[name]), name
    assert (chunked.fuel_g, chunked.distance_m, chunked.wheel_energy_pos_j, chunked.extra) == \
        (reference.fuel_g, reference.distance_m, reference.wheel_energy_pos_j, reference.extra)
    assert len(ref_driver.full_pedal_time_s) > 0
    assert np.array_equal(driver.state, ref_driver.state)
    assert summary(chunked, driver) == summary(reference, ref_driver)
    assert len(calls) >= 100 and calls == sorted(calls) and calls[-1] == 1.0
    # the driver keeps going from where the run left it
    t, v = chunked.time_s[-1], chunked["vehicle_speed_kmh"][-1]
    assert driver.command(t + 0.01, v) == ref_driver.command(t + 0.01, v)


def _by_hand(params, driver, transmission, duration_s, dt_s):
    """simulate()'s definition from the public API: the driver asked every update
    period, the plant stepped one step at a time, a sample every 10 ms."""
    plant = Plant(params, transmission, dt_s)
    n_steps = int(round(duration_s / dt_s))
    drive_every = max(1, int(round(params.driver.update_period_s / dt_s)))
    sample_every = max(1, int(round(0.01 / dt_s)))
    rows = []
    for k in range(n_steps + 1):
        if k % drive_every == 0:
            plant.pedal_pct, plant.brake_pct = driver.command(plant.time_s,
                                                              plant.vehicle_speed_kmh)
        if k % sample_every == 0:
            rows.append((k * dt_s, plant.pedal_pct, plant.brake_pct, plant.vehicle_speed_kmh,
                         plant.ratio, plant.gear, plant.fuel_rate_gps, plant.distance_m,
                         float(plant.lockup_engaged)))
        if k < n_steps:
            plant.step()
    return np.array(rows), plant


def _assert_simulate_is_by_hand(params, make_driver, transmission, duration_s, dt_s):
    ref_driver, driver = make_driver(), make_driver()
    trace = simulate(params, driver, transmission, duration_s, dt_s)
    got, plant = _by_hand(params, ref_driver, transmission, duration_s, dt_s)
    for j, name in enumerate(("time_s", "pedal_pct", "brake_pct", "vehicle_speed_kmh",
                              "ratio", "gear", "fuel_rate_gps", "distance_m",
                              "lockup_engaged")):
        assert np.array_equal(trace[name], got[:, j]), name
    assert trace.fuel_g == plant.fuel_g
    assert trace.wheel_energy_pos_j == plant.wheel_energy_pos_j
    assert driver.full_pedal_time_s == ref_driver.full_pedal_time_s
    assert np.array_equal(driver.state, ref_driver.state)


@pytest.mark.parametrize("dt_s, duration_s", [(0.0005, 40.0), (0.001, 30.004), (0.003, 60.0)])
def test_simulate_equals_the_driver_and_plant_stepped_by_hand(params, dt_s, duration_s):
    for transmission in ("cvt", "at"):
        _assert_simulate_is_by_hand(params, lambda: _cycle(params), transmission, duration_s,
                                    dt_s)


def test_pedal_trace_in_simulate_equals_its_commands_by_hand(params):
    times = np.array([0.0, 2.0, 3.0, 20.0, 21.5, 30.0, 31.0, 45.0])
    pedal = np.array([0.0, 0.0, 70.0, 100.0, 0.0, 0.0, 40.0, 40.0])
    brake = np.array([10.0, 0.0, 0.0, 0.0, 0.0, 60.0, 0.0, 0.0])
    for transmission in ("cvt", "at"):
        _assert_simulate_is_by_hand(params, lambda: PedalTrace(times, pedal, brake),
                                    transmission, 50.0, 0.001)


def test_advance_equals_steps_and_zero_steps_change_nothing(params):
    for transmission in ("cvt", "at"):
        a, b = Plant(params, transmission), Plant(params, transmission)
        for tick in range(600):
            for plant in (a, b):
                plant.pedal_pct = 40.0 + 40.0 * math.sin(tick / 50.0)
                plant.ratio_command = None if tick < 100 else 1.0 + abs(math.sin(tick / 70.0))
                plant.neutral = 500 <= tick < 550
            for _ in range(10):
                a.step()
            b.advance(10)
            assert np.array_equal(a.state, b.state), tick
        before = a.state.copy()
        a.advance(0)
        assert np.array_equal(a.state, before)


def test_pedal_trace_keeps_its_per_step_command_in_the_sil(params, tmp_path):
    """A driver without a 10 ms update period is asked every plant step: the same
    bus log as a Python driver object doing the same."""
    times, pedal = np.array([0.0, 2.0, 3.0, 8.0]), np.array([0.0, 0.0, 70.0, 70.0])

    class Wrapped:  # not a plant_emulator.drivers.Driver: run_sil calls command()
        def __init__(self) -> None:
            self.trace = PedalTrace(times, pedal)
            self.duration_s = self.trace.duration_s

        def command(self, time_s: float, speed: float) -> tuple[float, float]:
            return self.trace.command(time_s, speed)

    logs = []
    for driver in (PedalTrace(times, pedal), Wrapped()):
        log = tmp_path / f"bus_{len(logs)}.log"
        run_sil(params, driver, load_calibration(), SilConfig(duration_s=8.0), log_path=log)
        logs.append(log.read_bytes())
    assert len(logs[0]) > 0 and logs[0] == logs[1]


def _messages() -> list[can.Message]:
    out = []
    for i, ts in enumerate((0.0, 0.0, 0.01, 0.02, 1234.5678915, 0.005)):
        out.append(can.Message(timestamp=ts, arbitration_id=0x100 + i, is_extended_id=False,
                               data=bytes(range(i + 1)), is_rx=True, channel="x"))
    out.append(can.Message(timestamp=2.0, arbitration_id=0x7FF, is_extended_id=False, data=b""))
    out.append(can.Message(timestamp=2.0, arbitration_id=0x1ABCDE, is_extended_id=True,
                           data=b"\x01\x02"))
    out.append(can.Message(timestamp=2.0, arbitration_id=0x123, is_extended_id=False,
                           is_remote_frame=True, dlc=4))
    out.append(can.Message(timestamp=2.5, arbitration_id=0x123, is_extended_id=False,
                           data=b"\xff", is_rx=False))
    return out


@pytest.mark.parametrize("offset_s", [0.0, SIM_EPOCH_S], ids=["as_stamped", "sim_epoch"])
def test_recorder_lines_are_byte_identical_to_canutils_log_writer(tmp_path, offset_s):
    """Our recorder writes python-can's CanutilsLogWriter lines, byte for byte; with the
    sim's epoch, those of the frames shifted by it."""
    path = tmp_path / "ours.log"
    recorder = CandumpRecorder(path, time_offset_s=offset_s)
    for msg in _messages():
        recorder.write(copy.copy(msg))
    recorder.stop()
    expected = io.StringIO()
    writer = can.CanutilsLogWriter(expected, channel="vcan0")
    for msg in _messages():
        msg = copy.copy(msg)
        msg.channel = "vcan0"
        if msg.timestamp is not None:
            msg.timestamp += offset_s
        writer.on_message_received(msg)
    assert path.read_text() == expected.getvalue()


def test_a_sil_frame_goes_to_every_receiver_as_sent():
    """python-can's virtual bus deep-copies a frame for each receiver: a SilFrame's copy
    is the frame itself (no node changes a frame once sent: tests/integration/
    test_bus_lanes.py), with the fields the bus sets on it and nothing else changed."""
    frame = SilFrame(timestamp=1.5, arbitration_id=0x123, is_extended_id=False,
                     data=b"\x01\x02\x03")
    assert copy.deepcopy(frame) is frame
    sender = VirtualBus(channel="sil-frame-test", preserve_timestamps=True)
    receiver = VirtualBus(channel="sil-frame-test", preserve_timestamps=True)
    try:
        sender.send(frame)
        got = receiver.recv(0)
    finally:
        sender.shutdown()
        receiver.shutdown()
    assert got is frame
    assert (got.timestamp, got.arbitration_id, bytes(got.data), got.is_rx) == \
        (1.5, 0x123, b"\x01\x02\x03", True)


@pytest.mark.parametrize("data", [b"", b"\x01\x02\x03", bytearray(8), None])
def test_sil_frame_constructor_sets_what_can_message_sets(data):
    slots = [s for cls in can.Message.__mro__ for s in getattr(cls, "__slots__", ())]
    for kwargs in ({}, {"channel": "x", "is_rx": False}):
        mine = SilFrame(timestamp=2.5, arbitration_id=0x110, is_extended_id=False, data=data,
                        **kwargs)
        theirs = can.Message(timestamp=2.5, arbitration_id=0x110, is_extended_id=False,
                             data=data, **kwargs)
        assert {s: getattr(mine, s) for s in slots} == {s: getattr(theirs, s) for s in slots}
        assert type(mine.data) is bytearray and (mine.data is data) == (theirs.data is data)


@pytest.mark.skipif(not COMPILED, reason="numba not installed or disabled")
def test_kernel_cache_is_stamped_over_every_kernel_module() -> None:
    """A kernel's cached machine code includes its callees from other modules
    (run.run_driven inlines physics.advance): its cache entry must go stale when
    any kernel module changes, not only its own file."""
    import numba
    from numba.core import caching

    from cvtbase import jit as jit_module
    from plant_emulator import run

    locator = caching.CacheImpl._locator_classes[0]
    mine = locator.from_function(run.run_driven.py_func, run.__file__)
    assert mine is not None
    assert mine.get_source_stamp() == jit_module._kernel_sources_stamp()
    assert locator.from_function(numba.njit.__call__, numba.__file__) is None
