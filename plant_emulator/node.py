"""The plant on the bus: plant attributes -> PLANT frames, TCU frames -> plant inputs.

No clock and no bus here (the runner owns both): :meth:`PlantNode.on_frame`
takes each received frame with its time, :meth:`PlantNode.frames_due` builds
the frames due at a 10 ms tick.  The plant uses the TCU's ratio command
while ``TCU_Command`` is fresh (see :mod:`dbc.receive`); without one, the
CVT follows its own shift map, as with ``--no-tcu``.
"""

from __future__ import annotations

import can
import numpy as np

from dbc.codec import Codec, MessageSpec
from dbc.receive import Receiver
from plant_emulator.plant import HeldRun, Plant

#: 10 ms frames, then the 100 ms frame (every ``SLOW_EVERY`` ticks)
FAST_FRAMES = ("PLANT_Driver", "PLANT_Powertrain")
SLOW_FRAME = "PLANT_Status"


def _expect_layout(spec: MessageSpec, names: tuple[str, ...]) -> None:
    got = tuple(sig.name for sig in spec.signals)
    if got != names:
        raise ValueError(f"DBC message {spec.name}: expected signals {names}, got {got}")


class PlantNode:
    """Bus side of the plant emulator."""

    def __init__(self, plant: Plant, codec: Codec, use_tcu: bool = True) -> None:
        self.plant = plant
        self.codec = codec
        self.use_tcu = use_tcu
        self.rx = Receiver(codec, "PLANT", required=("TCU_Command",) if use_tcu else ())
        self._driver = codec.message("PLANT_Driver")
        self._powertrain = codec.message("PLANT_Powertrain")
        self._status = codec.message("PLANT_Status")
        self._command = codec.message("TCU_Command")
        _expect_layout(self._driver, ("PedalPosition", "BrakePosition", "VehicleSpeed"))
        _expect_layout(
            self._powertrain,
            ("EngineSpeed", "ActualRatio", "OutputSpeed", "Gear", "TransmissionType"),
        )
        _expect_layout(self._status, ("EngineTorque", "FuelRate", "TurbineSpeed", "WheelForce"))
        self._ratio_index = self._command.index("RatioCommand")
        self._command_slot = self.rx.slot("TCU_Command")
        self._ratio_scale = self._command.signals[self._ratio_index].scale
        self._counters: dict[int, int] = {}
        #: the class of the frames built (the SIL sets a cheaper-to-copy subclass)
        self.frame_class: type[can.Message] = can.Message
        # generated packers from physical values (dbc.codec.Codec.physical_packer)
        self._pack_driver = codec.physical_packer(self._driver)
        self._pack_powertrain = codec.physical_packer(self._powertrain)
        self._pack_status = codec.physical_packer(self._status)
        self._driver_id = self._driver.frame_id
        self._powertrain_id = self._powertrain.frame_id
        self._status_id = self._status.frame_id
        self._fast_counter = -1
        self._is_at = plant.transmission == "at"
        self._slow_period_ms = self._status.cycle_time_ms or 100
        self._fast_period_ms = self._driver.cycle_time_ms or 10
        self.tcu_commanding = False
        #: (time_s, frame_id, reason) of the last rejected frame
        self.last_reject: tuple[float, int, str] | None = None

    # -- receive ----------------------------------------------------------------
    def on_frame(self, msg: can.Message, now_s: float) -> None:
        self.rx.receive(
            msg.arbitration_id, msg.data, now_s, msg.is_extended_id, msg.is_remote_frame
        )

    def apply_inputs(self, now_s: float) -> None:
        """Set the plant's ratio command from the freshest TCU frame (or none)."""
        if self._is_at or not self.use_tcu:
            return
        slot = self._command_slot  # Receiver.is_fresh("TCU_Command"), without the lookups
        if slot.fresh and now_s - slot.last_time_s <= slot.timeout_s:
            raw = slot.raw[self._ratio_index]
            self.plant.ratio_command = raw * self._ratio_scale
            self.tcu_commanding = True
        else:
            self.plant.ratio_command = None
            self.tcu_commanding = False

    # -- transmit ---------------------------------------------------------------
    def _next_counter(self, spec: MessageSpec) -> int:
        counter = self._counters.get(spec.frame_id, -1) + 1
        self._counters[spec.frame_id] = counter
        return counter

    def frames_due(self, tick_ms: int, now_s: float) -> list[can.Message]:
        """Frames due at integer millisecond ``tick_ms`` (a multiple of 10 for any)."""
        if tick_ms % self._fast_period_ms:
            return []
        p = self.plant
        # PLANT_Driver and PLANT_Powertrain go out together, so they share one counter
        counter = self._fast_counter = self._fast_counter + 1
        frames = [
            self.frame_class(
                timestamp=now_s,
                arbitration_id=self._driver_id,
                is_extended_id=False,
                data=self._pack_driver(p.pedal_pct, p.brake_pct, p.vehicle_speed_kmh, counter),
            ),
            self.frame_class(
                timestamp=now_s,
                arbitration_id=self._powertrain_id,
                is_extended_id=False,
                data=self._pack_powertrain(p.engine_speed_rpm, p.ratio, p.output_speed_rpm,
                                           int(p.gear), 1 if self._is_at else 0, counter),
            ),
        ]
        if tick_ms % self._slow_period_ms == 0:
            frames.append(
                self.frame_class(
                    timestamp=now_s,
                    arbitration_id=self._status_id,
                    is_extended_id=False,
                    data=self._pack_status(p.engine_torque_nm, p.fuel_rate_gps,
                                           p.turbine_speed_rpm, p.wheel_force_n,
                                           self._next_counter(self._status)),
                )
            )
        return frames


class CompiledFrames:
    """The plant's frames packed in compiled code, in the held run's drive call.

    :meth:`PlantNode.frames_due` reads the plant's attributes and packs each
    frame in Python; with the state already in compiled form (a
    :class:`~plant_emulator.plant.HeldRun` with its driver attached), the
    same bytes are packed by :func:`plant_emulator.kernel.drive_pack` at the
    end of each drive call and :meth:`frames` only wraps them.  The node's
    alive counters live in the layout meanwhile; :meth:`close` writes them
    back.  Bit-identical bus logs: ``tests/test_plant_kernel.py``.
    """

    def __init__(self, node: PlantNode, held: HeldRun) -> None:
        from dbc import kernel as dbc_kernel
        from plant_emulator import kernel

        self.node = node
        transmission = 1.0 if node._is_at else 0.0
        self.tx_i, self.tx_f = dbc_kernel.tx_layout(
            node.codec, (node._driver.name, node._powertrain.name, node._status.name),
            ((kernel.S_IN_PEDAL, kernel.S_IN_BRAKE, kernel.S_SPEED_KMH),
             (kernel.S_ENGINE_RPM, kernel.S_RATIO, kernel.S_OUTPUT_RPM, kernel.S_GEAR_OUT,
              transmission),
             (kernel.S_ENGINE_TORQUE, kernel.S_FUEL_RATE, kernel.S_TURBINE_RPM,
              kernel.S_WHEEL_FORCE)))
        self._counters = (self.tx_i.shape[0] - 1, dbc_kernel.COUNTERS)
        row, col = self._counters
        self.tx_i[row, col] = node._fast_counter
        self.tx_i[row, col + 1] = node._counters.get(node._status.frame_id, -1)
        self.out = np.zeros(24, dtype=np.uint8)
        self._view = self.out.data
        self._ids = (node._driver.frame_id, node._powertrain.frame_id, node._status.frame_id)
        self.status_every_ms = node._slow_period_ms
        held.attach_frames(self.tx_i, self.tx_f, self.out)

    def code(self, tick_ms: int) -> int:
        """What :meth:`HeldRun.drive` packs for the tick at ``tick_ms``: 1 or 2."""
        return 2 if tick_ms % self.status_every_ms == 0 else 1

    def frames(self, now_s: float, tick_ms: int) -> list[can.Message]:
        """The frames packed for the tick at ``tick_ms`` (time ``now_s``)."""
        frame = self.node.frame_class
        v = self._view
        ids = self._ids
        frames = [
            frame(timestamp=now_s, arbitration_id=ids[0], is_extended_id=False,
                  data=bytearray(v[0:8])),
            frame(timestamp=now_s, arbitration_id=ids[1], is_extended_id=False,
                  data=bytearray(v[8:16])),
        ]
        if tick_ms % self.status_every_ms == 0:
            frames.append(frame(timestamp=now_s, arbitration_id=ids[2], is_extended_id=False,
                                data=bytearray(v[16:24])))
        return frames

    def close(self) -> None:
        """The alive counters back into the node."""
        row, col = self._counters
        node = self.node
        node._fast_counter = int(self.tx_i[row, col])
        status = int(self.tx_i[row, col + 1])
        if status >= 0:
            node._counters[node._status.frame_id] = status
