"""The compiled plant kernel (Plant.advance, and the whole-run kernel with the
driver that simulate() uses) against the Python reference (Plant.step and the
drivers' command()).

Tolerance: none. The kernel does the reference's arithmetic operation for
operation, so the traces must be bit-identical (``np.array_equal``), which is
tighter than any stated tolerance (1e-6 km/h would do for the users).
"""

from __future__ import annotations

import copy
import io
import math

import can
import numpy as np
import pytest

from ecu.calibration import load_calibration
from plant_emulator import kernel
from plant_emulator.drivers import CycleFollower, PedalTrace
from plant_emulator.params import load_vehicle_params
from plant_emulator.plant import HeldRun, Plant
from plant_emulator.run import simulate, summary
from tools.sim.scenario import resolve_csv
from tools.sim.sil import CandumpRecorder, SilConfig, SilFrame, run_sil

pytestmark = pytest.mark.skipif(not kernel.AVAILABLE, reason="numba not installed")


@pytest.fixture(scope="module")
def params():
    return load_vehicle_params()


def _cycle(params):
    return CycleFollower.from_csv(resolve_csv("manhattan_bus"), params)


@pytest.mark.parametrize("transmission", ["cvt", "at"])
def test_kernel_trace_is_bit_identical_to_python_step_on_manhattan_bus(params, transmission):
    reference = simulate(params, _cycle(params), transmission, kernel=False)
    compiled = simulate(params, _cycle(params), transmission, kernel=True)
    for name, column in reference.columns.items():
        assert np.array_equal(column, compiled.columns[name]), name
    assert compiled.fuel_g == reference.fuel_g
    assert compiled.distance_m == reference.distance_m
    assert compiled.wheel_energy_pos_j == reference.wheel_energy_pos_j


def _driver_state(driver):
    names = ("full_pedal_time_s", "_integral", "_next_update", "_last_time", "_out", "_hint",
             "_hint_ahead")
    return {n: getattr(driver, n) for n in names if hasattr(driver, n)}


def _assert_same_trace(reference, compiled):
    assert reference.columns.keys() == compiled.columns.keys()
    for name, column in reference.columns.items():
        assert np.array_equal(column, compiled.columns[name]), name
    assert compiled.fuel_g == reference.fuel_g
    assert compiled.distance_m == reference.distance_m
    assert compiled.wheel_energy_pos_j == reference.wheel_energy_pos_j
    assert compiled.extra == reference.extra


@pytest.mark.parametrize("transmission", ["cvt", "at"])
def test_compiled_driver_run_is_bit_identical_to_python_on_manhattan_bus(params, transmission):
    """The whole-run kernel (driver in compiled code) against the pure-Python loop:
    trace, totals, the driver's bookkeeping (full-pedal times, PI state) and the
    summary figures (cannot-follow included) all equal."""
    ref_driver, driver = _cycle(params), _cycle(params)
    reference = simulate(params, ref_driver, transmission, kernel=False)
    calls: list[float] = []
    compiled = simulate(params, driver, transmission, kernel=True, progress=calls.append)
    _assert_same_trace(reference, compiled)
    assert len(ref_driver.full_pedal_time_s) > 0
    assert _driver_state(driver) == _driver_state(ref_driver)
    assert summary(compiled, driver) == summary(reference, ref_driver)
    assert len(calls) >= 100 and calls == sorted(calls) and calls[-1] == 1.0
    # the driver keeps going from where the compiled run left it
    t, v = compiled.time_s[-1], compiled["vehicle_speed_kmh"][-1]
    assert driver.command(t + 0.01, v) == ref_driver.command(t + 0.01, v)


@pytest.mark.parametrize("dt_s, duration_s", [(0.0005, 40.0), (0.001, 30.004), (0.003, 60.0)])
def test_compiled_driver_run_other_steps_and_durations(params, dt_s, duration_s):
    for transmission in ("cvt", "at"):
        ref_driver, driver = _cycle(params), _cycle(params)
        reference = simulate(params, ref_driver, transmission, duration_s, dt_s, kernel=False)
        compiled = simulate(params, driver, transmission, duration_s, dt_s)
        _assert_same_trace(reference, compiled)
        assert _driver_state(driver) == _driver_state(ref_driver)


def test_compiled_pedal_trace_run_is_bit_identical(params):
    times = np.array([0.0, 2.0, 3.0, 20.0, 21.5, 30.0, 31.0, 45.0])
    pedal = np.array([0.0, 0.0, 70.0, 100.0, 0.0, 0.0, 40.0, 40.0])
    brake = np.array([10.0, 0.0, 0.0, 0.0, 0.0, 60.0, 0.0, 0.0])
    for transmission in ("cvt", "at"):
        ref_driver, driver = PedalTrace(times, pedal, brake), PedalTrace(times, pedal, brake)
        reference = simulate(params, ref_driver, transmission, duration_s=50.0, kernel=False)
        compiled = simulate(params, driver, transmission, duration_s=50.0)
        _assert_same_trace(reference, compiled)
        assert driver._hint == ref_driver._hint


def test_simulate_without_numba_falls_back_to_the_python_loop(params, monkeypatch):
    reference = simulate(params, _cycle(params), "at", duration_s=20.0, kernel=False)
    monkeypatch.setattr(kernel, "AVAILABLE", False)
    driver = _cycle(params)
    fallback = simulate(params, driver, "at", duration_s=20.0)
    _assert_same_trace(reference, fallback)


def _attributes(plant: Plant) -> dict[str, object]:
    return {k: v for k, v in vars(plant).items()
            if not k.startswith("_kernel") and isinstance(v, float | int | bool | tuple)}


def test_advance_equals_step_with_ratio_command_grade_and_neutral(params):
    a, b = Plant(params, "cvt"), Plant(params, "cvt")
    for tick in range(3000):
        for plant in (a, b):
            plant.pedal_pct = 40.0 + 40.0 * math.sin(tick / 200.0)
            plant.brake_pct = 30.0 if 1800 <= tick < 1900 else 0.0
            plant.ratio_command = None if tick < 500 else 1.0 + 3.0 * abs(math.sin(tick / 300.0))
            plant.grade_pct = 4.0 if tick > 1000 else 0.0
            plant.neutral = 2500 <= tick < 2700
        for _ in range(10):
            a.step()
        b.advance(10)
        assert _attributes(a) == _attributes(b), tick


PUBLIC_OUTPUTS = ("time_s", "vehicle_speed_kmh", "engine_speed_rpm", "turbine_speed_rpm",
                  "output_speed_rpm", "ratio", "gear", "engine_torque_nm",
                  "trans_output_torque_nm", "fuel_rate_gps", "wheel_force_n", "accel_mps2",
                  "distance_m", "fuel_g", "wheel_energy_pos_j")


@pytest.mark.parametrize("transmission", ["cvt", "at"])
def test_held_run_equals_advance_calls(params, transmission):
    a, b = Plant(params, transmission), Plant(params, transmission)
    held = b.held_run()
    for tick in range(3000):
        for plant in (a, b):
            plant.pedal_pct = 40.0 + 40.0 * math.sin(tick / 200.0)
            plant.brake_pct = 30.0 if 1800 <= tick < 1900 else 0.0
            plant.ratio_command = None if tick < 500 else 1.0 + 3.0 * abs(math.sin(tick / 300.0))
            plant.grade_pct = 4.0 if tick > 1000 else 0.0
            plant.neutral = 2500 <= tick < 2700
        a.advance(10)
        held.advance(10)
        # the public outputs are current at every call, the rest at close()
        assert [getattr(a, k) for k in PUBLIC_OUTPUTS] == [getattr(b, k) for k in PUBLIC_OUTPUTS]
        assert type(b.gear) is int
    held.close()
    assert _attributes(a) == _attributes(b)
    held.close()  # idempotent
    assert _attributes(a) == _attributes(b)


def test_held_run_with_the_compiled_driver_equals_python_driver_and_advance(params,
                                                                            monkeypatch):
    monkeypatch.setattr(HeldRun, "FULL_TIMES_CHUNK", 7)  # many flushes of full-pedal times
    a, b = Plant(params, "cvt"), Plant(params, "cvt")
    driver_a, driver_b = _cycle(params), _cycle(params)
    held = b.held_run()
    assert held.attach_driver(driver_b)
    for tick in range(30000):
        t = tick / 100
        ratio = None if tick < 300 else 0.9 + 2.0 * abs(math.sin(tick / 500.0))
        a.ratio_command = b.ratio_command = ratio
        a.pedal_pct, a.brake_pct = driver_a.command(t, a.vehicle_speed_kmh)
        a.advance(10)
        held.drive(t, 10)
        assert [getattr(a, k) for k in PUBLIC_OUTPUTS + ("pedal_pct", "brake_pct")] == \
            [getattr(b, k) for k in PUBLIC_OUTPUTS + ("pedal_pct", "brake_pct")], tick
    held.close()
    assert _attributes(a) == _attributes(b)
    assert len(driver_a.full_pedal_time_s) > 7
    assert _driver_state(driver_a) == _driver_state(driver_b)


def test_attach_driver_only_takes_a_cycle_follower(params):
    plant = Plant(params, "cvt")
    held = plant.held_run()
    trace = PedalTrace(np.array([0.0, 1.0]), np.array([10.0, 10.0]))
    assert not held.attach_driver(trace)

    class Custom(CycleFollower):
        pass

    assert not held.attach_driver(Custom(np.array([0.0, 9.0]), np.array([0.0, 9.0]), params))
    held.close()


def test_held_run_without_numba_is_advance(params, monkeypatch):
    monkeypatch.setattr(kernel, "AVAILABLE", False)
    a, b = Plant(params, "cvt"), Plant(params, "cvt")
    held = b.held_run()
    for plant in (a, b):
        plant.pedal_pct = 60.0
    for _ in range(100):
        for _ in range(10):
            a.step()
        held.advance(10)
    held.close()
    assert _attributes(a) == _attributes(b)


def test_advance_zero_steps_changes_nothing(params):
    plant = Plant(params, "at")
    plant.pedal_pct = 50.0
    plant.advance(500)
    before = _attributes(plant)
    plant.advance(0)
    assert _attributes(plant) == before


def test_pedal_trace_keeps_its_per_step_command_in_the_sil(params, tmp_path):
    trace = PedalTrace(np.array([0.0, 2.0, 3.0, 8.0]), np.array([0.0, 0.0, 70.0, 70.0]))
    config = SilConfig(duration_s=8.0)
    logs = []
    for use_kernel in (False, True):
        config.plant_kernel = use_kernel
        log = tmp_path / f"bus_{use_kernel}.log"
        run_sil(params, trace, load_calibration(), config, log_path=log)
        logs.append(log.read_bytes())
    assert logs[0] == logs[1]


def test_sil_bus_log_is_byte_identical_with_kernel_and_python_plant(params, tmp_path):
    logs = []
    for use_kernel in (False, True):
        log = tmp_path / f"bus_{use_kernel}.log"
        run_sil(params, _cycle(params), load_calibration(),
                SilConfig(duration_s=150.0, plant_kernel=use_kernel), log_path=log)
        logs.append(log.read_bytes())
    assert len(logs[0]) > 0
    assert logs[0] == logs[1]


def test_sil_columns_are_identical_with_compiled_and_python_sampling(params, tmp_path):
    results = []
    for use_kernel in (True, False):
        results.append(run_sil(params, _cycle(params), load_calibration(),
                               SilConfig(duration_s=90.0, plant_kernel=use_kernel),
                               log_path=tmp_path / f"bus_{use_kernel}.log"))
    compiled, python = results
    assert compiled.tcu is not None and compiled.tcu.compiled is not None
    # the nodes' counters and receive state end the same (written back from arrays)
    for attr in ("_fast_counter", "_counters", "tcu_commanding"):
        assert getattr(compiled.plant_node, attr) == getattr(python.plant_node, attr), attr
    assert compiled.plant_node.rx.counts == python.plant_node.rx.counts
    assert compiled.columns.keys() == python.columns.keys()
    assert len(compiled.columns["time_s"]) == 9001
    for name, column in python.columns.items():
        assert np.array_equal(compiled.columns[name], column), name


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


def test_recorder_lines_are_byte_identical_to_canutils_log_writer(tmp_path):
    path = tmp_path / "ours.log"
    recorder = CandumpRecorder(path)
    for msg in _messages():
        recorder.write(copy.copy(msg))
    recorder.stop()
    expected = io.StringIO()
    writer = can.CanutilsLogWriter(expected, channel="vcan0")
    for msg in _messages():
        msg = copy.copy(msg)
        msg.channel = "vcan0"
        writer.on_message_received(msg)
    assert path.read_text() == expected.getvalue()


def test_sil_frame_deep_copy_is_an_equal_independent_message():
    frame = SilFrame(timestamp=1.5, arbitration_id=0x123, is_extended_id=False,
                     data=b"\x01\x02\x03", channel="c", is_rx=False)
    dup = copy.deepcopy(frame)
    assert isinstance(dup, can.Message)
    assert dup.equals(copy.deepcopy(can.Message.__copy__(frame)), timestamp_delta=0.0)
    assert dup.is_rx == frame.is_rx and dup.channel == frame.channel
    dup.data[0] = 0xFF
    assert frame.data[0] == 0x01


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
