"""XCP on CAN in the closed loop (simulated time, real frames on the SIL's bus).

A calibration value written by XCP DOWNLOAD at standstill is in force from the
TCU's next step on exactly as the same value in a YAML the run started with; the
DOWNLOAD is refused while the vehicle moves; a DAQ list on the 10 ms event carries
the values the TCU sent in its own frames that step.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from ecu.calibration import load_calibration
from ecu.xcp_map import objects
from plant_emulator.drivers import PedalTrace
from plant_emulator.params import load_vehicle_params
from tests.xcp_master import ScriptedMaster, connect, daq_list, download, set_mta
from tools.sim.sil import SilConfig, SilResult, run_sil

PARAMS = load_vehicle_params()
OBJECTS = {o.name: o for o in objects()}
DURATION_S = 6.0
#: the TCU answers a command at its next tick: written at tick 102, in force at 103
WRITE_TICK = 102


def _driver() -> PedalTrace:
    """Braked standstill for 2 s (the TCU in RUN from 0.4 s), then 40 % pedal."""
    return PedalTrace(np.array([0.0, 2.0, 2.5, DURATION_S]), np.array([0.0, 0.0, 40.0, 40.0]),
                      np.array([30.0, 30.0, 0.0, 0.0]))


def _run(calibration_path: Path | None = None,
         master: ScriptedMaster | None = None) -> SilResult:
    return run_sil(PARAMS, _driver(), load_calibration(calibration_path),
                   SilConfig(duration_s=DURATION_S), frame_filter=master)


def _write(name: str, raw: int, tick: int = WRITE_TICK) -> ScriptedMaster:
    o = OBJECTS[name]
    return ScriptedMaster({tick - 2: [connect()], tick - 1: [set_mta(o.address)],
                           tick: [download(raw.to_bytes(o.size, "little", signed=o.lo < 0))]})


def _columns_from(result: SilResult, tick: int) -> dict[str, np.ndarray]:
    return {k: v[tick:] for k, v in result.columns.items() if k != "reference_speed_kmh"}


def test_a_downloaded_gain_acts_from_the_next_step_as_the_same_gain_in_the_yaml(
        tmp_path: Path) -> None:
    yaml = tmp_path / "kp.yaml"
    yaml.write_text("pi: {kp_q8: 384}\n")
    master = _write("pi.kp_q8", 384)
    by_xcp, by_yaml, shipped = _run(master=master), _run(yaml), _run()
    assert master.at(WRITE_TICK + 1) == [b"\xff"]  # the DOWNLOAD's positive response
    assert by_xcp.tcu is not None and by_xcp.tcu.calibration.pi.kp_q8 == 384
    first = WRITE_TICK + 1
    a, b, c = (_columns_from(r, first) for r in (by_xcp, by_yaml, shipped))
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    # the gain matters once the pedal moves: the run without the write differs
    assert any(not np.array_equal(a[name], c[name]) for name in a)
    # and before the write the run was the shipped calibration's
    for name, values in by_xcp.columns.items():
        np.testing.assert_array_equal(values[:first], shipped.columns[name][:first],
                                      err_msg=name)
    assert by_xcp.tcu.rx.counts.unknown_id == 0


def test_a_download_while_the_vehicle_moves_is_refused_and_changes_nothing() -> None:
    moving = 400  # 4 s: 40 % pedal since 2.5 s
    master = _write("pi.kp_q8", 384, tick=moving)
    result, shipped = _run(master=master), _run()
    assert master.at(moving + 1) == [b"\xfe\x25"]  # ERR_ACCESS_LOCKED
    assert result.columns["tcu_vehicle_speed_kmh"][moving] > 0
    for name, values in result.columns.items():
        np.testing.assert_array_equal(values, shipped.columns[name], err_msg=name)


@pytest.mark.parametrize(("name", "raw", "error"), [
    ("pi.kp_q8", 4097, 0x22),            # above the key's limit (0 .. 4096)
    ("ratio.min_raw", 4714, 0x22),       # the loader's cross-check: min_raw < max_raw
    ("cal.engine_limit_rpm", 3000, 0x23),  # derived from two keys: write protected
    ("TargetEngineSpeed", 3000, 0x23),   # a measurement
])
def test_a_download_the_yaml_loader_would_refuse_is_refused(name: str, raw: int,
                                                            error: int) -> None:
    master = _write(name, raw)
    result = _run(master=master)
    assert master.at(WRITE_TICK + 1) == [bytes((0xFE, error))]
    assert result.tcu is not None and result.tcu.xcp.downloads == 0


def test_a_daq_list_on_the_10ms_event_carries_what_the_tcu_sent_that_step() -> None:
    names = ("TargetEngineSpeed", "RatioCommand", "TcuState")
    entries = [(OBJECTS[n].address, OBJECTS[n].size) for n in names]
    setup = [connect(), *daq_list(entries)]
    master = ScriptedMaster({10 + k: [packet] for k, packet in enumerate(setup)})
    result = _run(master=master)
    started = 10 + len(setup)  # the START_STOP_SYNCH answered here, the first DTO with it
    dtos = [(t, p) for t, p in master.responses if t >= started and p[0] == 0]
    assert len(dtos) == round(DURATION_S * 100) + 1 - started
    c = result.columns
    for t, packet in dtos:
        assert len(packet) == 1 + 2 + 2 + 1
        target, ratio, state = struct.unpack_from("<HHB", packet, 1)
        assert target == round(c["target_engine_speed_rpm"][t])
        assert ratio == round(c["ratio_command"][t] * 1000)
        assert state == c["tcu_state"][t]
    assert len({p for _, p in dtos}) > 10  # the values move with the drive


def test_a_download_is_in_force_in_the_step_right_after_its_command() -> None:
    """ControlMode is the calibration's engine_request.control_mode, sent every step:
    the command at tick 102 is answered, and in force, at 103, not before."""
    master = _write("engine_request.control_mode", 1)
    mode = _run(master=master).columns["control_mode"]
    first = WRITE_TICK + 1
    assert master.at(first) == [b"\xff"]
    assert set(mode[:first]) == {0} and set(mode[first:]) == {1}


def test_xcp_frames_in_bus_log_are_neither_unknown_nor_rejected_by_the_decoder(
        tmp_path: Path) -> None:
    from tools.analysis.analyze import decode_log
    from tools.logio.decode import rejection_totals

    log = tmp_path / "bus.log"
    o = OBJECTS["TargetEngineSpeed"]
    setup = daq_list([(o.address, 2)])
    master = ScriptedMaster({10: [connect()], 11: setup})
    result = run_sil(PARAMS, _driver(), load_calibration(), SilConfig(duration_s=1.0),
                     log_path=log, frame_filter=master)
    lines = log.read_text().splitlines()
    assert sum(" 7F0#" in line for line in lines) == 1 + len(setup)
    assert sum(" 7F1#" in line for line in lines) == len(master.responses) > 80
    decoded, report = decode_log(log)
    assert report.unknown_id_frames == 0
    assert set(rejection_totals(decoded).values()) == {0}
    assert result.tcu is not None and result.tcu.rx.counts.rejected == 0
    assert result.plant_node.rx.counts.rejected == 0
