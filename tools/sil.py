"""Lock-step software-in-the-loop: plant (1 ms) and TCU (10 ms) on a virtual bus.

Simulated time only: one loop advances an integer microsecond clock, steps
the plant every ``dt`` and, at every 10 ms boundary, lets the plant send its
frames, the TCU receive them and step, and a third bus node (the recorder)
write what crossed the bus to ``bus.log``.  Every exchange between plant and
TCU is a real python-can frame on a ``virtual`` bus, encoded and checked
through the DBC.  No wall clock is read: the same inputs give byte-identical
outputs, as fast as the CPU allows.

Order within a 10 ms tick ``t``: plant frames (time ``t``) -> optional fault
injector -> bus -> TCU receives, steps, sends (time ``t``) -> recorder ->
the plant takes the TCU's frames up and applies them from its next 1 ms step
on.  (Frames only appear at ticks, so the plant's bus is drained there.)
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import can
import numpy as np

from dbc.codec import Codec, default_codec
from ecu.calibration import Calibration
from ecu.node import EcuNode
from plant_emulator.node import PlantNode
from plant_emulator.params import VehicleParams
from plant_emulator.plant import Plant

LOG_CHANNEL = "vcan0"
TICK_US = 10_000

PLANT_COLUMNS = (
    "time_s",
    "pedal_pct",
    "brake_pct",
    "vehicle_speed_kmh",
    "engine_speed_rpm",
    "turbine_speed_rpm",
    "output_speed_rpm",
    "ratio",
    "gear",
    "engine_torque_nm",
    "trans_output_torque_nm",
    "fuel_rate_gps",
    "wheel_force_n",
    "accel_mps2",
)
TCU_COLUMNS = (
    "ratio_command",
    "target_ratio",
    "target_engine_speed_rpm",
    "sporty_engine_speed_rpm",
    "economy_engine_speed_rpm",
    "target_probability",
    "drive_mode",
    "tcu_state",
    "tcu_inputs_valid",
    "tcu_actual_ratio",
    "tcu_vehicle_speed_kmh",
)

_run_ids = itertools.count()


class Driver(Protocol):
    duration_s: float

    def command(self, time_s: float, vehicle_speed_kmh: float) -> tuple[float, float]: ...


class FrameFilter(Protocol):
    """Sits between the plant and the bus (fault injection)."""

    def process(self, frames: list[can.Message], now_s: float) -> list[can.Message]: ...


@dataclass
class SilConfig:
    transmission: str = "cvt"
    use_tcu: bool = True
    force_mode: int = 0
    probability_raw: int = -1
    duration_s: float | None = None
    dt_s: float | None = None
    bench_mode: bool = False


@dataclass
class SilResult:
    columns: dict[str, np.ndarray]
    plant: Plant
    tcu: EcuNode | None
    plant_node: PlantNode
    frames_logged: int = 0
    extra: dict[str, float] = field(default_factory=dict)


def run_sil(
    params: VehicleParams,
    driver: Driver,
    calibration: Calibration | None,
    config: SilConfig,
    log_path: Path | None = None,
    progress: Callable[[float], None] | None = None,
    frame_filter: FrameFilter | None = None,
    codec: Codec | None = None,
) -> SilResult:
    """Run the closed loop in simulated time; write ``log_path`` (candump -L) if given."""
    codec = codec or default_codec()
    use_tcu = config.use_tcu and config.transmission == "cvt"
    if use_tcu and calibration is None:
        raise ValueError("the TCU needs a calibration")
    dt_s = config.dt_s if config.dt_s is not None else params.sim.dt_s
    dt_us = round(dt_s * 1e6)
    if dt_us <= 0 or TICK_US % dt_us:
        raise ValueError(f"plant step {dt_s} s must divide 10 ms")
    duration_s = config.duration_s if config.duration_s is not None else driver.duration_s
    end_us = round(duration_s * 1e6)

    plant = Plant(params, config.transmission, dt_s)
    plant.reset()
    plant_node = PlantNode(plant, codec, use_tcu=use_tcu)
    tcu = (
        EcuNode(
            codec,
            calibration,  # type: ignore[arg-type]
            bench_mode=config.bench_mode,
            force_mode=config.force_mode,
            probability_raw=config.probability_raw,
        )
        if use_tcu
        else None
    )

    channel = f"cvtbench-sil-{next(_run_ids)}"
    def virtual_bus() -> can.BusABC:
        # simulated timestamps are kept as sent (preserve_timestamps)
        return can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)

    plant_bus = virtual_bus()
    tcu_bus = virtual_bus() if tcu is not None else None
    log_bus = virtual_bus() if log_path is not None else None
    writer = can.CanutilsLogWriter(str(log_path), channel=LOG_CHANNEL) if log_path else None

    n_samples = end_us // TICK_US + 1
    names = PLANT_COLUMNS + (TCU_COLUMNS if tcu is not None else ())
    data = np.zeros((n_samples, len(names)))
    row = 0
    frames_logged = 0
    progress_every = max(1, n_samples // 100)

    def sample(now_s: float) -> None:
        nonlocal row
        p = plant
        values = [
            now_s,
            p.pedal_pct,
            p.brake_pct,
            p.vehicle_speed_kmh,
            p.engine_speed_rpm,
            p.turbine_speed_rpm,
            p.output_speed_rpm,
            p.ratio,
            p.gear,
            p.engine_torque_nm,
            p.trans_output_torque_nm,
            p.fuel_rate_gps,
            p.wheel_force_n,
            p.accel_mps2,
        ]
        if tcu is not None:
            o = tcu.outputs
            i = tcu.inputs
            values += [
                o.ratio_command_raw * 0.001,
                o.target_ratio_raw * 0.001,
                o.target_engine_speed_raw,
                o.sporty_engine_speed_raw,
                o.economy_engine_speed_raw,
                o.target_probability_raw * 0.001,
                o.drive_mode,
                o.tcu_state,
                1.0 if i.inputs_valid else 0.0,
                i.actual_ratio_raw * 0.001,
                i.vehicle_speed_raw * 0.01,
            ]
        data[row] = values
        row += 1
        if progress is not None and row % progress_every == 0:
            progress(row / n_samples)

    def drain(bus: can.BusABC, handler: Callable[[can.Message, float], None]) -> None:
        while True:
            msg = bus.recv(0)
            if msg is None:
                return
            handler(msg, msg.timestamp)

    def log_frame(msg: can.Message, now_s: float) -> None:
        nonlocal frames_logged
        msg.channel = LOG_CHANNEL
        assert writer is not None
        writer.on_message_received(msg)
        frames_logged += 1

    def tick(t_us: int) -> None:
        now_s = t_us / 1e6
        frames = plant_node.frames_due(t_us // 1000, now_s)
        if frame_filter is not None:
            frames = frame_filter.process(frames, now_s)
        for msg in frames:
            plant_bus.send(msg)
        if tcu is not None and tcu_bus is not None:
            drain(tcu_bus, tcu.on_frame)
            for msg in tcu.tick(now_s):
                tcu_bus.send(msg)
        if log_bus is not None:
            drain(log_bus, log_frame)
        # TCU frames only appear at ticks: the plant takes them up here and
        # applies them from its next step on (the same as draining every step)
        drain(plant_bus, plant_node.on_frame)
        plant_node.apply_inputs(now_s)
        sample(now_s)

    try:
        t_us = 0
        tick(0)
        step = plant.step
        command = driver.command
        while t_us < end_us:
            now_s = t_us / 1e6
            pedal, brake = command(now_s, plant.vehicle_speed_kmh)
            plant.pedal_pct = pedal
            plant.brake_pct = brake
            step(dt_s)
            t_us += dt_us
            if t_us % TICK_US == 0:
                tick(t_us)
    finally:
        if writer is not None:
            writer.stop()
        for bus in (plant_bus, tcu_bus, log_bus):
            if bus is not None:
                bus.shutdown()
    columns = {name: data[:row, i].copy() for i, name in enumerate(names)}
    return SilResult(
        columns=columns, plant=plant, tcu=tcu, plant_node=plant_node, frames_logged=frames_logged
    )
