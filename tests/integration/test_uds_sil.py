"""UDS in the closed loop (the SIL, simulated time): a scripted tester on the
virtual bus unlocks the TCU, forces the drive mode and p and writes a
calibration value while the bus drives Manhattan; the engine stays within its
limits throughout, the forcing ends at the S3 timeout, the frames are in bus.log."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ecu import uds
from ecu.calibration import load_calibration
from plant_emulator.drivers import CycleFollower
from plant_emulator.params import load_vehicle_params
from tools.logio.logs import read_log
from tools.sim.diag_script import read_diag_script
from tools.sim.scenario import builtin_cycles
from tools.sim.sil import SilConfig, run_sil

CAL = load_calibration()
PARAMS = load_vehicle_params()
SCRIPT = """\
# TIME  REQUEST
1.0   22 F1 90           # VIN
2.0   10 03              # extended session
2.1   27 01              # seed
2.2   27 02 KEY          # key
3.0   2F 01 03 03 02     # force sporty
3.1   2F 01 02 03 03 E8  # force p = 1.000
4.0   2E FD 00 00 00 00 96
4.5   2E FD 00 00 00 27 10   # 10000: beyond the key's limit
8.0   3E 00
12.0  3E 00              # then silence: S3 ends the session at 17 s
18.0  22 F1 86           # the active session: default again
30.0  22 01 03
"""


def test_scripted_tester_forces_mode_and_p_then_s3_releases(tmp_path: Path) -> None:
    script = tmp_path / "diag.txt"
    script.write_text(SCRIPT)
    steps = read_diag_script(script)
    assert steps[3].with_key and len(steps) == 12
    driver = CycleFollower.from_csv(builtin_cycles()["manhattan_bus"], PARAMS)
    log = tmp_path / "bus.log"
    result = run_sil(PARAMS, driver, CAL, SilConfig(duration_s=32.0, diag_script=steps),
                     log_path=log)
    assert result.diag is not None and result.tcu is not None
    ex = {e.request.hex().upper(): e.response for e in result.diag.exchanges}
    assert ex["22F190"] == b"\x62\xf1\x90" + uds.vehicle_id("table1").encode()
    assert ex["1003"][:2] == b"\x50\x03"
    key_exchange = result.diag.exchanges[3]
    assert key_exchange.response == b"\x67\x02"
    assert ex["2F01030302"] == b"\x6f\x01\x03\x03\x02"
    assert ex["2EFD0000000096"] == b"\x6e\xfd\x00"
    assert ex["2EFD0000002710"] == bytes((0x7F, 0x2E, uds.NRC_OUT_OF_RANGE))
    assert ex["220103"][:3] == b"\x62\x01\x03"
    assert result.tcu.calibration.classifier.rise_threshold_raw == 0x96
    cols = result.columns
    t, mode, p = cols["time_s"], cols["drive_mode"], cols["target_probability"]
    forced = (t >= 3.2) & (t < 16.9)
    assert np.all(mode[forced] == 2) and np.all(p[(t >= 3.2) & (t < 16.9)] == 1.0)
    # S3 (5 s after the last request at 12 s): the classifier's own again
    assert result.tcu.uds.session == uds.DEFAULT_SESSION
    assert result.tcu.uds.io_force_mode is None and result.tcu.uds.io_probability_raw is None
    assert ex["22F186"] == b"\x62\xf1\x86\x01"
    assert result.tcu.inputs.force_mode == 0 and result.tcu.inputs.probability_override_raw == -1
    # whatever was forced, the engine stayed within its limits
    assert cols["engine_speed_rpm"].max() <= PARAMS.engine.governor_speed_rpm
    cmd = cols["ratio_command"]
    assert 0.974 <= cmd.min() and cmd.max() <= 4.714
    # the exchange is on the bus: requests, flow control and responses
    frames = read_log(log)[0]
    ids = set(frames.arbitration_id.tolist())
    assert {uds.PHYSICAL_ID, uds.RESPONSE_ID} <= ids
    # the diagnostic frames are not rejections at the TCU
    assert result.tcu.rx.counts.unknown_id == 0 and result.tcu.rx.counts.length == 0


def test_a_silence_confirms_the_lost_messages_and_not_engine_protection() -> None:
    """After a silence the protection window reopens at its rate and clamps the
    set-point for a while: the fail-safe reaction to the silence, reported by the
    lost-message DTCs, not as P1710 (tested after 5 s in RUN); a drive without
    faults confirms nothing."""
    from tools.sim.simulate import simulate

    confirmed = {}
    for faults in ((), ("silence@5-7",)):
        dtcs = simulate(cycle="manhattan_bus", duration=20.0, faults=list(faults)).dtc
        assert dtcs is not None
        confirmed[faults] = {number for number, record in dtcs["dtcs"].items()
                             if record["status"] & 0x08}
    assert confirmed[()] == set()
    assert confirmed[("silence@5-7",)] == {"D10000", "D10100", "D10200"}


def test_udsoncan_client_lock_step_in_the_closed_loop(tmp_path: Path) -> None:
    """udsoncan's own Client (its services, its response handling, its security
    access) against the TCU in the SIL, over can-isotp frames on the virtual bus,
    lock-step: its waits are simulated time, so the run is deterministic."""
    from udsoncan.exceptions import NegativeResponseException

    from tools.sim.simulate import simulate

    seen: dict[str, object] = {}

    def session(client, tester) -> None:  # type: ignore[no-untyped-def]
        seen["vin"] = client.read_data_by_identifier(uds.DID_VIN).service_data.values[
            uds.DID_VIN]
        client.change_session(3)
        client.unlock_security_access(1)
        seen["unlocked_at"] = tester.now_s
        client.io_control(0x0103, control_param=3, values=[2])  # force sporty
        tester.sleep(3.0)  # simulated: the loop runs on
        seen["mode"] = client.read_data_by_identifier(0x0103).service_data.values[0x0103]
        try:
            client.change_session(2)  # programming: refused
        except NegativeResponseException as exc:
            seen["programming_nrc"] = exc.response.code
        client.tester_present()
        seen["done_at"] = tester.now_s

    runs = [simulate(cycle="manhattan_bus", duration=12.0, uds_session=session,
                     uds_session_start_s=1.0) for _ in range(2)]
    assert seen["vin"] == b"CVTBTABLE10000000"
    assert seen["mode"] == b"\x02"
    assert seen["programming_nrc"] == 0x12
    assert 1.0 < float(seen["unlocked_at"]) < 1.3  # a few ticks per request
    assert 4.0 < float(seen["done_at"]) < 4.5      # the 3 s sleep in simulated time
    ex = runs[0].diag_exchanges
    assert ex is not None and ex[0].request == b"\x22\xf1\x90"
    assert all(e.response for e in ex), ex
    # the TCU obeyed: sporty from the forcing on (DriveMode 2), and the same bytes twice
    mode = runs[0].signals["drive_mode"]
    t = runs[0].signals["time_s"]
    assert set(mode[(t > 2.0) & (t < 4.0)].tolist()) == {2}
    assert [(e.time_s, e.request, e.response) for e in ex] == \
        [(e.time_s, e.request, e.response) for e in runs[1].diag_exchanges]


def test_a_uds_session_that_fails_ends_the_run_with_its_error() -> None:
    import pytest

    from cvtbase.errors import InputError
    from tools.sim.simulate import simulate

    def session(client, tester) -> None:  # type: ignore[no-untyped-def]
        tester.sleep(0.5)
        raise ValueError("the tester's own check failed")

    with pytest.raises(ValueError, match="the tester's own check failed"):
        simulate(cycle="manhattan_bus", duration=5.0, uds_session=session)
    with pytest.raises(InputError, match="uds_session: a function"):
        simulate(cycle="manhattan_bus", duration=1.0, uds_session="22 F1 90")  # type: ignore[arg-type]
