"""The TCU on the bus: received frames -> step inputs, step outputs -> TCU frames.

No clock and no bus here (the runner owns both).  Every 10 ms the runner
calls :meth:`EcuNode.tick`: supervision decides input validity (both
``PLANT_Driver`` and ``PLANT_Powertrain`` received, neither lost for 100 ms,
not both stale for 45 ms: see :mod:`dbc.receive`),
the last accepted raw values go into the pure :func:`ecu.core.step`, and
its outputs are packed into ``TCU_Command`` and ``TCU_Target`` (every tick)
and ``TCU_Status`` / ``TCU_RxErrors`` (every 100 ms).

Overrides: ``force_mode`` / ``probability_raw`` given at start (command-line
``--mode`` / ``--probability``) always apply; the ``TESTER_Bench`` frame is
obeyed only with ``bench_mode`` and only while it is fresh.
"""

from __future__ import annotations

import can

from dbc.codec import Codec, MessageSpec
from dbc.receive import Receiver
from ecu import kernel
from ecu.calibration import Calibration
from ecu.core import TcuInputs, TcuOutputs, TcuState, new_state, step

REQUIRED = ("PLANT_Driver", "PLANT_Powertrain")
MODE_CODES = {"auto": 0, "economy": 1, "sporty": 2}


def _check(spec: MessageSpec, names: tuple[str, ...]) -> None:
    got = tuple(sig.name for sig in spec.signals)
    if got != names:
        raise ValueError(f"DBC message {spec.name}: expected signals {names}, got {got}")


class EcuNode:
    """Bus side of the TCU."""

    def __init__(
        self,
        codec: Codec,
        calibration: Calibration,
        bench_mode: bool = False,
        force_mode: int = 0,
        probability_raw: int = -1,
        compiled: bool | None = None,
    ) -> None:
        self.codec = codec
        self.calibration = calibration
        self.bench_mode = bench_mode
        self.force_mode = force_mode
        self.probability_raw = probability_raw
        self.rx = Receiver(codec, "TCU", required=REQUIRED)
        self._state = new_state(calibration)
        #: the step compiled (:mod:`ecu.kernel`, the same integer code) or None:
        #: :func:`ecu.core.step` itself.  Default: compiled where numba is installed.
        use_kernel = kernel.AVAILABLE if compiled is None else compiled and kernel.AVAILABLE
        self.compiled = kernel.CompiledStep(calibration, self._state) if use_kernel else None
        if self.compiled is not None:
            self.compiled.attach_frames(codec, "TCU_Command", "TCU_Target")
        self.inputs = TcuInputs()
        self.outputs = TcuOutputs()
        self.overruns = 0
        self.deadline_misses = 0
        self.ticks = 0
        #: ticks spent in each TcuState (INIT, RUN, DEGRADED, LIMP_HOME)
        self.state_ticks = [0, 0, 0, 0]
        self._driver = codec.message("PLANT_Driver")
        self._powertrain = codec.message("PLANT_Powertrain")
        self._bench = codec.message("TESTER_Bench")
        self._command = codec.message("TCU_Command")
        self._target = codec.message("TCU_Target")
        self._status = codec.message("TCU_Status")
        self._rx_errors = codec.message("TCU_RxErrors")
        _check(self._driver, ("PedalPosition", "BrakePosition", "VehicleSpeed"))
        _check(
            self._powertrain,
            ("EngineSpeed", "ActualRatio", "OutputSpeed", "Gear", "TransmissionType"),
        )
        _check(
            self._bench,
            ("ForceMode", "ProbabilityOverrideEnable", "ProbabilityOverride", "LimpHomeRequest"),
        )
        _check(
            self._command, ("RatioCommand", "TargetRatio", "TcuState", "DriveMode")
        )
        _check(
            self._target,
            ("TargetEngineSpeed", "TargetProbability", "SportyEngineSpeed", "EconomyEngineSpeed"),
        )
        self._driver_raw = self.rx.raw("PLANT_Driver")
        self._powertrain_raw = self.rx.raw("PLANT_Powertrain")
        self._bench_raw = self.rx.raw("TESTER_Bench")
        self._counters: dict[int, int] = {}
        #: the class of the frames built (the SIL sets a cheaper-to-copy subclass)
        self.frame_class: type[can.Message] = can.Message
        # generated packers (dbc.codec.Codec.packer) and alive counters of the fast frames
        self._pack_command = codec.packer(self._command)
        self._pack_target = codec.packer(self._target)
        self._command_id = self._command.frame_id
        self._target_id = self._target.frame_id
        self._fast_counter = -1
        self._slow_every = (self._status.cycle_time_ms or 100) // (self._command.cycle_time_ms or 10)

    @property
    def state(self) -> TcuState:
        """The step's state (with the compiled step: a copy taken now)."""
        return self.compiled.state() if self.compiled is not None else self._state

    def on_frame(self, msg: can.Message, now_s: float) -> None:
        self.rx.receive(
            msg.arbitration_id, msg.data, now_s, msg.is_extended_id, msg.is_remote_frame
        )

    def _message(self, spec: MessageSpec, raws: list[int], now_s: float) -> can.Message:
        counter = self._counters.get(spec.frame_id, -1) + 1
        self._counters[spec.frame_id] = counter
        return self.frame_class(
            timestamp=now_s,
            arbitration_id=spec.frame_id,
            is_extended_id=False,
            data=self.codec.packer(spec)(*raws, counter),
        )

    def update_inputs(self, now_s: float) -> TcuInputs:
        """Fill the step inputs from the receiver at ``now_s``."""
        self._input_values(now_s)
        return self.inputs

    def _input_values(self, now_s: float) -> tuple[int, ...]:
        """The step inputs at ``now_s`` into ``self.inputs``, also as a tuple
        in :mod:`ecu.kernel`'s ``IN_*`` order."""
        valid = self.rx.inputs_valid(now_s)
        d = self._driver_raw
        w = self._powertrain_raw
        force_mode = self.force_mode
        probability = self.probability_raw
        limp = False
        if self.bench_mode and self.rx.is_fresh("TESTER_Bench", now_s):
            b = self._bench_raw
            if self.force_mode == 0:
                force_mode = b[0]
            if self.probability_raw < 0 and b[1]:
                probability = b[2]
            limp = bool(b[3])
        values = (d[0], d[1], d[2], w[0], w[1], w[2], valid, force_mode, probability, limp)
        inp = self.inputs
        (inp.pedal_raw, inp.brake_raw, inp.vehicle_speed_raw, inp.engine_speed_raw,
         inp.actual_ratio_raw, inp.output_speed_raw, inp.inputs_valid, inp.force_mode,
         inp.probability_override_raw, inp.limp_home_request) = values
        return values

    def tick(self, now_s: float) -> list[can.Message]:
        """One 10 ms cycle: inputs, step, frames."""
        # TCU_Command and TCU_Target go out every tick, so they share one counter
        counter = self._fast_counter = self._fast_counter + 1
        frame = self.frame_class
        compiled = self.compiled
        if compiled is not None:  # step and both frames in one compiled call
            tcu_state = compiled.run_pack(self._input_values(now_s), self.outputs,
                                          counter)[kernel.OUT_TCU_STATE]
            v = compiled.frames_view
            frames = [
                frame(timestamp=now_s, arbitration_id=self._command_id, is_extended_id=False,
                      data=bytearray(v[0:8])),
                frame(timestamp=now_s, arbitration_id=self._target_id, is_extended_id=False,
                      data=bytearray(v[8:16])),
            ]
        else:
            out = step(self._state, self.update_inputs(now_s), self.calibration, self.outputs)
            tcu_state = out.tcu_state
            frames = [
                frame(timestamp=now_s, arbitration_id=self._command_id, is_extended_id=False,
                      data=self._pack_command(out.ratio_command_raw, out.target_ratio_raw,
                                              tcu_state, out.drive_mode, counter)),
                frame(timestamp=now_s, arbitration_id=self._target_id, is_extended_id=False,
                      data=self._pack_target(out.target_engine_speed_raw,
                                             out.target_probability_raw,
                                             out.sporty_engine_speed_raw,
                                             out.economy_engine_speed_raw, counter)),
            ]
        self.state_ticks[tcu_state] += 1
        if self.ticks % self._slow_every == 0:
            c = self.rx.counts
            frames.append(
                self._message(
                    self._status,
                    [self.overruns, self.deadline_misses, c.timeouts, int(self.bench_mode)],
                    now_s,
                )
            )
            frames.append(
                self._message(
                    self._rx_errors, [c.crc, c.counter, c.length, c.range, c.unknown_id], now_s
                )
            )
        self.ticks += 1
        return frames
