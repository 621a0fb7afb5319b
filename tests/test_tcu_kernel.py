"""The compiled TCU step (ecu.kernel) equals ecu.core.step at every step.

Both run on the same input sequences (hypothesis: inputs over the full raw
range of their DBC signals, validity flapping, overrides, forced modes,
limp-home requests; calibrations anywhere in their declared bounds) and on
a pedal trace through every state; every output and every state variable
(including the classifier's rolling queues and the lead's ring) must be
equal after every step.  And the SIL's bus.log is byte-identical with the
compiled and the Python step.
"""

from __future__ import annotations

import dataclasses
import random

import numpy as np
import pytest
from hypothesis import given, settings
from test_tcu_int32 import calibration_strategy, sequence_strategy

from dbc.codec import default_codec
from ecu import classifier, core, fixed, kernel
from ecu.calibration import Calibration, load_calibration
from ecu.core import TcuInputs, TcuOutputs, TcuState, new_state, step
from ecu.node import EcuNode
from plant_emulator.drivers import CycleFollower
from plant_emulator.params import load_vehicle_params
from tools.sim.scenario import resolve_csv
from tools.sim.sil import SilConfig, run_sil

pytestmark = pytest.mark.skipif(not kernel.AVAILABLE, reason="numba is not installed")
CAL = load_calibration()


def _state_tuple(state: TcuState) -> tuple[object, ...]:
    cs = state.classifier
    queues = []
    for q in (cs.window_min, cs.window_max, cs.rise_min):
        # only the live part of a ring is state; the rest is stale buffer
        live = [(q.steps[(q.head + k) % q.capacity], q.values[(q.head + k) % q.capacity])
                for k in range(q.size)]
        queues.append((q.capacity, q.size, live))
    plain = {f.name: getattr(state, f.name) for f in dataclasses.fields(state)
             if f.name != "classifier"}
    return (plain, cs.sample_counter, cs.window_fill, cs.rise_age, cs.dwell_age, queues)


def _run_both(cal: Calibration, sequence: list[tuple[TcuInputs, int]]) -> int:
    state = new_state(cal)
    compiled = kernel.CompiledStep(cal, new_state(cal))
    out_py, out_nb = TcuOutputs(), TcuOutputs()
    n = 0
    for inputs, repeat in sequence:
        for _ in range(repeat):
            step(state, inputs, cal, out_py)
            compiled.run(inputs, out_nb)
            assert out_nb == out_py, n
            n += 1
        assert _state_tuple(compiled.state()) == _state_tuple(state), n
    return n


def test_constants_equal_the_python_modules() -> None:
    assert (kernel.INIT, kernel.RUN, kernel.DEGRADED, kernel.LIMP_HOME) == (
        core.INIT, core.RUN, core.DEGRADED, core.LIMP_HOME)
    assert (kernel.MODE_NONE, kernel.MODE_ECONOMY, kernel.MODE_SPORTY) == (
        classifier.MODE_NONE, classifier.MODE_ECONOMY, classifier.MODE_SPORTY)
    assert kernel.Q16_ONE == fixed.Q16_ONE and kernel.COUNTER_MASK == fixed.COUNTER_MASK
    assert (kernel.RATIO_PER_RPM_PER_OUTPUT_RAW, kernel.RATIO_RAW_MAX,
            kernel.OUTPUT_SPEED_RAW_MAX, kernel.PEDAL_RAW_MAX, kernel.PROBABILITY_RAW_ONE,
            kernel.N_HISTORY) == (
        core.RATIO_PER_RPM_PER_OUTPUT_RAW, core.RATIO_RAW_MAX, core.OUTPUT_SPEED_RAW_MAX,
        core.PEDAL_RAW_MAX, core.PROBABILITY_RAW_ONE, core.LEAD_HISTORY)


@settings(max_examples=120, deadline=None)
@given(cal=calibration_strategy(), sequence=sequence_strategy)
def test_compiled_step_equals_python_step_on_random_sequences(
    cal: Calibration, sequence: list[tuple[TcuInputs, int]]
) -> None:
    _run_both(cal, sequence)


def test_compiled_step_equals_python_step_on_a_driven_pedal_trace() -> None:
    """10 minutes of pedal moves, dropouts, overrides and limp home, step by step."""
    rng = random.Random(11)
    sequence = []
    pedal, speed = 0, 0
    for k in range(600):
        pedal = max(0, min(1000, pedal + rng.choice([-150, -40, 0, 0, 30, 120, 250])))
        speed = max(0, min(40000, speed + (pedal - 300) * 4))
        inputs = TcuInputs(
            pedal_raw=pedal, brake_raw=0 if pedal else 200, vehicle_speed_raw=speed // 16,
            engine_speed_raw=800 + pedal * 2, actual_ratio_raw=rng.randint(400, 2900),
            output_speed_raw=speed, inputs_valid=k % 37 not in (5, 6, 7),
            force_mode=2 if 200 <= k < 230 else (1 if 300 <= k < 320 else 0),
            probability_override_raw=500 if 400 <= k < 420 else -1,
            limp_home_request=450 <= k < 470)
        sequence.append((inputs, rng.randint(1, 200)))
    steps = _run_both(CAL, sequence)
    assert steps > 50_000


def test_state_round_trips_through_the_arrays() -> None:
    state = new_state(CAL)
    out = TcuOutputs()
    for k in range(900):
        step(state, TcuInputs(pedal_raw=(k * 37) % 1000, output_speed_raw=4000,
                              actual_ratio_raw=1500, inputs_valid=True), CAL, out)
    compiled = kernel.CompiledStep(CAL, state)
    assert _state_tuple(compiled.state()) == _state_tuple(state)
    assert compiled.mem.dtype == np.int64


def test_node_uses_the_compiled_step_and_falls_back_without_numba(monkeypatch) -> None:
    codec = default_codec()
    assert EcuNode(codec, CAL).compiled is not None
    assert EcuNode(codec, CAL, compiled=False).compiled is None
    monkeypatch.setattr(kernel, "AVAILABLE", False)
    assert EcuNode(codec, CAL).compiled is None


def test_sil_bus_log_is_byte_identical_with_compiled_and_python_step(tmp_path, monkeypatch):
    params = load_vehicle_params()
    cycle = resolve_csv("manhattan_bus")
    logs = []
    for use_kernel in (True, False):
        monkeypatch.setattr(kernel, "AVAILABLE", use_kernel)
        log = tmp_path / f"bus_{use_kernel}.log"
        result = run_sil(params, CycleFollower.from_csv(cycle, params), CAL,
                         SilConfig(duration_s=120.0), log_path=log)
        assert result.tcu is not None and (result.tcu.compiled is not None) == use_kernel
        logs.append(log.read_bytes())
    assert len(logs[0]) > 100_000
    assert logs[0] == logs[1]
