"""Lock-step software-in-the-loop: plant (1 ms) and TCU (10 ms) on a virtual bus.

Two lanes carry the frames (``SilConfig.bus``), with the same nodes, checks and
recorder, so the same inputs give the same bytes in both:

* ``virtual`` (``cvtbench sim``'s default): python-can's ``virtual`` bus, every
  frame queued for every receiver (its lock, queue and condition per frame);
* ``lockstep`` (``sweep``'s and ``study``'s default, ``--bus lockstep``): the
  same frames handed straight from sender to receivers in send order
  (:class:`LockstepBus`), as :class:`LaneFrame` (no ``can.Message`` per frame);
  with the plant and the TCU alone on the bus, its plain ticks run many at a
  time in one compiled call of the same kernels
  (:mod:`tools.sim.lockstep_kernel`), the others in ``direct_tick``.

Simulated time only: one loop advances an integer microsecond clock, steps
the plant every ``dt`` and, at every 10 ms boundary, lets the plant send its
frames, the TCU receive them and step, and the recorder write every frame
put on the bus to ``bus.log``.  Every exchange between plant and
TCU is a real python-can frame on a ``virtual`` bus, encoded and checked
through the DBC.  No wall clock is read: the same inputs give byte-identical
outputs, as fast as the CPU allows.

Order within a 10 ms tick ``t``: plant frames (time ``t``) -> optional fault
injector -> bus -> TCU receives, steps, sends (time ``t``) -> the plant takes the TCU's frames up and applies them from its next 1 ms step
on.  (Frames only appear at ticks, so the plant's bus is drained there.)

Speed (see docs/BENCHMARKS.md, "SIL real-time factor"):

* Between ticks the driver's command and the plant's 10 steps are one
  compiled call (:meth:`plant_emulator.drivers.Driver.drive`) when the
  driver only changes its command at ticks (``update_period_s`` a multiple
  of 10 ms, as the cycle follower); other drivers are asked every step.
  The plant's frames are packed from its state vector, the sample rows
  written from it and the TCU's outputs (:class:`tools.sim.sil_kernel.Sampler`)
  into a block that goes to a temporary column file when full
  (:mod:`tools.logio.column_file`): the run's memory does not grow with its
  simulated length; ``SilResult.columns`` reads the columns back from it.
* Frames go on the bus as :class:`SilFrame`: a ``can.Message`` whose
  ``__deepcopy__`` (the virtual bus deep-copies every frame for every
  receiver) is the frame itself: no node changes a frame once sent, so the
  receivers read the sender's object, as on the lock-step lane (11 % of the
  virtual lane's tick was the copies: docs/BENCHMARKS.md).
* Every send reaches every other node's queue synchronously, so each node
  knows how many frames wait for it and calls ``recv(0)`` exactly that often:
  no empty polls.
* The recorder taps each transmission onto the bus (in send order: the
  virtual bus delivers synchronously, so that is what a listening node would
  receive) instead of being a third bus node, which cost a third copy of
  every frame. It writes the candump -L lines itself, byte for byte what
  ``can.CanutilsLogWriter`` writes for a listener (a test compares them),
  buffered per tick; any frame kind it does not format itself goes through
  the writer.
"""

from __future__ import annotations

import itertools
import os
import random
import tempfile
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import can
import numpy as np
from can.interfaces.virtual import VirtualBus

from cvtbase import interrupt
from cvtbase.timing import CONTROL_PERIOD_MS, CONTROL_PERIOD_US
from dbc.codec import Codec, default_codec
from dbc.secoc import SecOc
from ecu.calibration import Calibration
from ecu.node import EcuNode
from ecu.uds import Identity, vehicle_id
from plant_emulator.drivers import Driver as ArrayDriver
from plant_emulator.node import PlantNode
from plant_emulator.params import VehicleParams
from plant_emulator.plant import Plant
from tools.logio import columns
from tools.logio.column_file import ColumnWriter, Derived
from tools.logio.recorder import SIM_EPOCH_S, CandumpRecorder, WriterRecorder, open_recorder
from tools.sim.diag_script import DiagStep, DiagTester
from tools.sim.lanes import BUS_LANES
from tools.sim.lockstep_kernel import LockstepTicks, PlantTicks
from tools.sim.sil_kernel import Sampler
from tools.version import project_version

#: signals.csv's columns (:mod:`tools.logio.columns`, the one table)
PLANT_COLUMNS = ("time_s", *(column for column, _, _ in columns.PLANT_COLUMNS))
TCU_COLUMNS = tuple(column for column, _, _ in columns.TCU_COLUMNS)
#: the driver's columns (the cycle's reference speed), placed by ``columns.AFTER``
DRIVER_COLUMNS = tuple(column for column, _, _ in columns.DRIVER_COLUMNS)

_run_ids = itertools.count()


class Driver(Protocol):
    """``command`` is asked every plant step, or only at ticks when the driver has
    ``update_period_s`` (a multiple of 10 ms): it then changes its output only
    at those times."""

    duration_s: float

    def command(self, time_s: float, vehicle_speed_kmh: float) -> tuple[float, float]: ...


class SilFrame(can.Message):
    """A ``can.Message`` built with its fields set directly, which the virtual bus
    hands to every receiver as it was sent (:meth:`__deepcopy__`)."""

    __slots__ = ()

    def __init__(self, timestamp: float = 0.0, arbitration_id: int = 0,
                 is_extended_id: bool = True, data: bytes | bytearray | None = None,
                 **kwargs: Any) -> None:
        """``can.Message(timestamp=, arbitration_id=, is_extended_id=, data=)``, the
        same fields set directly; any other argument goes to ``can.Message``."""
        if kwargs:
            super().__init__(timestamp=timestamp, arbitration_id=arbitration_id,
                             is_extended_id=is_extended_id, data=data, **kwargs)
            return
        self.timestamp = timestamp
        self.arbitration_id = arbitration_id
        self.is_extended_id = is_extended_id
        self.is_remote_frame = False
        self.is_error_frame = False
        self.channel = None
        # as can.Message: a bytearray is kept, anything else copied into one
        self.data = data if type(data) is bytearray else \
            bytearray() if data is None else bytearray(data)
        self.dlc = len(self.data)
        self.is_fd = False
        self.is_rx = True
        self.bitrate_switch = False
        self.error_state_indicator = False

    def __deepcopy__(self, memo: dict[int, Any] | None) -> SilFrame:
        """The frame itself: a frame is never changed once sent, so every receiver
        may read the sender's object (the virtual bus deep-copies every frame for
        every receiver; it then only sets ``timestamp`` to the one sent, ``channel``
        and ``is_rx`` on it, which no node or recorder reads of a frame sent).
        ``tests/integration/test_bus_lanes.py`` checks, over runs with every kind of
        sender, that no frame changes after its send."""
        return self


class LaneFrame:
    """A frame of the lock-step lane: the fields of ``can.Message`` that the nodes,
    checks and recorder read, the constant ones on the class; a tenth of a
    ``can.Message``'s construction.  Its frames are only ever standard-ID data
    frames (the nodes' own); :meth:`__copy__` gives a ``can.Message``."""

    __slots__ = ("timestamp", "arbitration_id", "data")
    is_extended_id = False
    is_remote_frame = False
    is_error_frame = False
    is_fd = False
    is_rx = True
    bitrate_switch = False
    error_state_indicator = False
    channel = None

    def __init__(self, timestamp: float = 0.0, arbitration_id: int = 0,
                 is_extended_id: bool = False, data: bytes | bytearray | None = None) -> None:
        if is_extended_id:
            raise ValueError("the lock-step lane's frames are standard-ID frames")
        self.timestamp = timestamp
        self.arbitration_id = arbitration_id
        self.data = data if type(data) is bytearray else \
            bytearray() if data is None else bytearray(data)

    @property
    def dlc(self) -> int:
        return len(self.data)

    def __copy__(self) -> can.Message:
        return can.Message(timestamp=self.timestamp, arbitration_id=self.arbitration_id,
                           is_extended_id=False, data=bytearray(self.data))

    def __repr__(self) -> str:
        return f"LaneFrame({self.timestamp:f}, 0x{self.arbitration_id:03X}, {self.data.hex()})"


class LockstepBus:
    """The lock-step lane's bus: one node's end.  :meth:`send` hands the frame to
    every other node's inbox at once, in send order, as the ``virtual`` bus
    delivers (synchronously, never to the sender), without its deep copy, queue
    and lock per frame: a receiver gets the sender's object (the nodes and the
    recorder only read a frame).  :meth:`recv` takes the oldest; the SIL knows
    how many wait for each node and reads exactly those (no wait, no clock)."""

    __slots__ = ("_nodes", "_inbox")

    def __init__(self, nodes: list[LockstepBus]) -> None:
        self._inbox: deque[Any] = deque()
        self._nodes = nodes
        nodes.append(self)

    def send(self, msg: Any) -> None:
        for node in self._nodes:
            if node is not self:
                node._inbox.append(msg)

    def recv(self, timeout: float | None = None) -> Any:
        inbox = self._inbox
        return inbox.popleft() if inbox else None

    def shutdown(self) -> None:
        if self in self._nodes:
            self._nodes.remove(self)
        self._inbox.clear()


def as_sil_frame(msg: can.Message) -> can.Message:
    """``msg`` as a :class:`SilFrame` (same object, same slots; plain Messages only)."""
    if type(msg) is can.Message:
        msg.__class__ = SilFrame
    return msg


class FrameFilter(Protocol):
    """Sits between the plant and the bus (fault injection).  If it also has
    ``inject(sent, now_s) -> frames``, those frames go on the bus from a third
    node right after the TCU's ``sent`` (``spoof``): the plant and the TCU both
    receive them, as on a real bus, where no node receives its own frames."""

    def process(self, frames: list[can.Message], now_s: float) -> list[can.Message]: ...

    # A filter that also has ``quiet_ticks(t_us, period_us, limit) -> n`` (how many
    # of the next ticks it passes unchanged, keeping nothing) and ``passed(now_s)``
    # (they went by without it) lets the lock-step lane run those ticks compiled
    # (tools.sim.faults.FaultInjector).


@dataclass
class SilConfig:
    transmission: str = "cvt"
    use_tcu: bool = True
    force_mode: int = 0
    probability_raw: int = -1
    duration_s: float | None = None
    dt_s: float | None = None
    bench_mode: bool = False
    #: keep the sampled signals (``SilResult.columns``); False for long soaks
    record_signals: bool = True
    #: SecOC key (16 bytes): both nodes authenticate their frames (dbc.secoc); None: off
    secoc_key: bytes | None = None
    #: where the temporary file of the sample rows goes (None: the system's temp folder)
    samples_dir: str | None = None
    #: a scripted UDS tester on the bus (:mod:`tools.sim.diag_script`); () none
    diag_script: tuple[DiagStep, ...] = ()
    #: udsoncan's client as the tester, lock-step (:mod:`tools.sim.uds_client`):
    #: ``fn(client, tester)`` from ``uds_session_start_s`` on; None: none
    uds_session: Any = None
    uds_session_start_s: float = 0.5
    #: the vehicle's name, for the TCU's VIN-like id (DID F190)
    vehicle_name: str = "table1"
    #: the lane (:data:`BUS_LANES`): ``virtual`` (python-can's virtual bus) or
    #: ``lockstep`` (frames handed over directly); the same bytes either way
    bus: str = "virtual"


@dataclass
class SilResult:
    #: the sampled signals: a :class:`tools.logio.column_file.ColumnFile` (read from
    #: a temporary file, deleted with it); empty arrays without ``record_signals``
    columns: Mapping[str, np.ndarray]
    plant: Plant
    tcu: EcuNode | None
    plant_node: PlantNode
    frames_logged: int = 0
    extra: dict[str, float] = field(default_factory=dict)
    #: the scripted tester (its exchanges), None without a diagnostic script
    diag: Any = None
    #: ticks the lock-step lane ran in its compiled call (:mod:`tools.sim.lockstep_kernel`),
    #: and the calls it put back at a tick that was not plain (that tick: direct_tick's)
    compiled_ticks: int = 0
    compiled_calls_undone: int = 0


def holds_over_ticks(driver: object) -> bool:
    """True when ``driver`` changes its command only at multiples of 10 ms."""
    period = getattr(driver, "update_period_s", None)
    if not isinstance(period, float | int) or period <= 0:
        return False
    ticks = period * 1e6 / CONTROL_PERIOD_US
    return round(ticks) >= 1 and abs(ticks - round(ticks)) < 1e-9


Monitor = Callable[[float, Plant, "EcuNode | None"], None]


def run_sil(
    params: VehicleParams,
    driver: Driver,
    calibration: Calibration | None,
    config: SilConfig,
    log_path: Path | None = None,
    progress: Callable[[float], None] | None = None,
    frame_filter: FrameFilter | None = None,
    codec: Codec | None = None,
    monitor: Monitor | None = None,
) -> SilResult:
    """Run the closed loop in simulated time; write ``log_path`` if given (candump -L
    for ``.log``, else python-can's writer for the suffix: ``.asc``, ``.blf``, ``.mf4``),
    its timestamps simulated time plus :data:`tools.logio.recorder.SIM_EPOCH_S`.

    ``monitor(now_s, plant, tcu)`` is called at every tick after the plant took
    the TCU's frames up (soak checks).
    """
    codec = codec or default_codec()
    use_tcu = config.use_tcu and config.transmission == "cvt"
    if use_tcu and calibration is None:
        raise ValueError("the TCU needs a calibration")
    dt_s = config.dt_s if config.dt_s is not None else params.sim.dt_s
    dt_us = round(dt_s * 1e6)
    if dt_us <= 0 or CONTROL_PERIOD_US % dt_us:
        raise ValueError(f"plant step {dt_s} s must divide {CONTROL_PERIOD_MS} ms")
    steps_per_tick = CONTROL_PERIOD_US // dt_us
    duration_s = config.duration_s if config.duration_s is not None else driver.duration_s
    end_us = round(duration_s * 1e6)

    plant = Plant(params, config.transmission, dt_s)
    plant.reset()
    def secoc() -> SecOc | None:  # one per node: each keeps its own freshness values
        return SecOc(config.secoc_key, codec) if config.secoc_key is not None else None

    plant_node = PlantNode(plant, codec, use_tcu=use_tcu, secoc=secoc())
    tcu = (
        EcuNode(
            codec,
            calibration,  # type: ignore[arg-type]
            bench_mode=config.bench_mode,
            force_mode=config.force_mode,
            probability_raw=config.probability_raw,
            secoc=secoc(),
            identity=Identity(software_version=project_version(),
                              vin=vehicle_id(config.vehicle_name)),
            # SecurityAccess seeds from a fixed sequence: a run's bus.log is reproducible
            seeds=random.Random(0),
        )
        if use_tcu
        else None
    )

    if config.bus not in BUS_LANES:
        raise ValueError(f"bus lane {config.bus!r}: expected one of {', '.join(BUS_LANES)}")
    lockstep = config.bus == "lockstep"
    channel = f"cvtbench-sil-{next(_run_ids)}"
    lane: list[LockstepBus] = []

    def virtual_bus() -> Any:
        if lockstep:
            return LockstepBus(lane)
        # simulated timestamps are kept as sent (preserve_timestamps); the class itself,
        # not can.Bus(...), which would merge ~/.canrc and CAN_* variables into it
        return VirtualBus(channel=channel, preserve_timestamps=True)

    plant_bus = virtual_bus()
    tcu_bus = virtual_bus() if tcu is not None else None
    inject = getattr(frame_filter, "inject", None) if tcu is not None else None
    # a third sender (spoof faults): its frames reach the plant and the TCU
    third_bus = virtual_bus() if inject is not None else None
    third_recv = third_bus.recv if third_bus is not None else None
    # a scripted UDS tester: a node of its own; the TCU's frames then go through its
    # node's routing (the request IDs to its UDS server)
    tester: Any = None
    if config.diag_script and tcu is not None:
        tester = DiagTester(config.diag_script)
    elif config.uds_session is not None and tcu is not None:
        from tools.sim.uds_client import LockstepTester  # start-up: with a session only

        tester = LockstepTester(config.uds_session, config.uds_session_start_s)
    tester_bus = virtual_bus() if tester is not None else None
    # the log's time is simulated time from SIM_EPOCH_S (2000-01-01T00:00:00Z)
    recorder = open_recorder(log_path, SIM_EPOCH_S) if log_path is not None else None
    tap = recorder.write_all if recorder is not None else None

    n_samples = end_us // CONTROL_PERIOD_US + 1
    names = PLANT_COLUMNS + (TCU_COLUMNS if tcu is not None else ())
    record = config.record_signals
    # the sample rows go to a temporary file a block at a time (memory flat in
    # simulated time); the run's columns are read back from it
    writer = None
    if record:
        handle, samples_path = tempfile.mkstemp(prefix="cvtbench-signals-", suffix=".f64",
                                                dir=config.samples_dir)
        os.close(handle)
        writer = ColumnWriter(Path(samples_path), names, n_samples)
    sampler = Sampler(plant.state, tcu, codec, writer)
    n_ticks = 0
    progress_every = max(1, n_samples // 100)

    plant_send = plant_bus.send
    plant_recv = plant_bus.recv
    plant_receive = plant_node.rx.receive
    frames_due = plant_node.frames_due
    apply_inputs = plant_node.apply_inputs
    # (without a TCU only tcu_tick is looked at)
    tcu_send = tcu_bus.send if tcu_bus is not None else plant_send
    tcu_recv = tcu_bus.recv if tcu_bus is not None else plant_recv
    tcu_receive = tcu.receive if tcu is not None else plant_receive
    tcu_tick = tcu.tick if tcu is not None else None

    def transmit(send: Callable[[can.Message], None], frames: list[can.Message]) -> None:
        for msg in frames:
            send(msg)
        if tap is not None:
            tap(frames)

    def deliver(recv: Callable[[float], can.Message | None],
                receive: Callable[..., object], n: int) -> None:
        """The ``n`` frames waiting in a node's queue through its receive checks."""
        for _ in range(n):
            got = recv(0)
            if got is None:
                raise RuntimeError("the virtual bus did not deliver a frame it was sent")
            receive(got.arbitration_id, got.data, got.timestamp, got.is_extended_id,
                    got.is_remote_frame)
    # the nodes build SilFrames (cheaper copies on the virtual bus), or LaneFrames
    frame_class: Any = LaneFrame if lockstep else SilFrame
    plant_node.make_frame = frame_class
    if tcu is not None:
        tcu.make_frame = frame_class
    own = (lambda frames: frames) if lockstep else \
        (lambda frames: [as_sil_frame(m) for m in frames])

    def finish_tick(now_s: float) -> None:
        """The end of every tick, on either path: the plant takes the TCU's frames up,
        the sample row, the monitor, the progress (and a swallowed Ctrl-C)."""
        nonlocal n_ticks
        apply_inputs(now_s)
        if record:
            sampler.sample(now_s)
        if monitor is not None:
            monitor(now_s, plant, tcu)
        n_ticks += 1
        if n_ticks % progress_every == 0:
            interrupt.check()  # a Ctrl-C that a library swallowed (cvtbase.interrupt)
            if progress is not None:
                progress(n_ticks / n_samples)

    def tick(t_us: int) -> None:
        # Every send reaches the other node's queue at once (the virtual bus is
        # synchronous), so each node calls recv(0) exactly as often as frames
        # wait for it: no empty polls.
        now_s = t_us / 1e6
        tester_frames: list[can.Message] = []
        if tester is not None and tester_bus is not None:
            tester_frames = own(tester.poll(now_s))
            transmit(tester_bus.send, tester_frames)
        frames = frames_due(t_us // 1000, now_s)
        if frame_filter is not None:
            frames = own(frame_filter.process(frames, now_s))
        transmit(plant_send, frames)
        if tcu_tick is not None:
            deliver(tcu_recv, tcu_receive, len(tester_frames) + len(frames))
            replies = tcu_tick(now_s)
            transmit(tcu_send, replies)
            foreign: list[can.Message] = []
            if inject is not None and third_bus is not None:
                foreign = own(inject(replies, now_s))
                transmit(third_bus.send, foreign)
            if recorder is not None:
                recorder.end_tick()
            # TCU frames only appear at ticks: the plant takes them up here and
            # applies them from its next step on (the same as draining every step)
            deliver(plant_recv, plant_receive, len(tester_frames) + len(replies) + len(foreign))
            if foreign:  # the TCU receives the third node's frames, not its own
                deliver(tcu_recv, tcu_receive, len(foreign))
            if third_recv is not None:
                # the third node only sends: what the others sent is taken off its
                # queue (left there, a 2 h soak kept 3 million frames: +690 MB)
                for _ in range(len(tester_frames) + len(frames) + len(replies)):
                    third_recv(0)
            if tester is not None and tester_bus is not None:
                # what the others sent: the tester takes up the TCU's responses
                for _ in range(len(frames) + len(replies) + len(foreign)):
                    got = tester_bus.recv(0)
                    if got is not None:
                        tester.on_frame(got)
        elif recorder is not None:
            recorder.end_tick()
        finish_tick(now_s)

    def direct_tick(t_us: int) -> None:
        """:func:`tick` on the lock-step lane with the plant and the TCU alone on the bus
        (no tester, no third sender): each frame handed to the other node's receive
        checks at once, in send order, with the arguments :func:`deliver` gives them
        (the frame's timestamp as the time it is read), and tapped as sent."""
        now_s = t_us / 1e6
        frames = frames_due(t_us // 1000, now_s)
        if frame_filter is not None:
            frames = frame_filter.process(frames, now_s)
        if tap is not None:
            tap(frames)
        if tcu_tick is not None:
            for msg in frames:
                tcu_receive(msg.arbitration_id, msg.data, msg.timestamp, msg.is_extended_id,
                            msg.is_remote_frame)
            replies = tcu_tick(now_s)
            if tap is not None:
                tap(replies)
            if recorder is not None:
                recorder.end_tick()
            for msg in replies:
                plant_receive(msg.arbitration_id, msg.data, msg.timestamp, msg.is_extended_id,
                              msg.is_remote_frame)
        elif recorder is not None:
            recorder.end_tick()
        finish_tick(now_s)

    if lockstep and tester is None and inject is None:
        tick = direct_tick  # noqa: F811 - the same exchange without the inboxes

    # the driver is asked once per tick when it only changes its command at ticks
    # (the cycle follower), else every step; then the plant steps to the next call
    steps_per_call = steps_per_tick if holds_over_ticks(driver) else 1
    drive = _driving(driver, plant)
    # the lock-step lane with the plant and the TCU alone: its plain ticks in one
    # compiled call (tools.sim.lockstep_kernel), the others in direct_tick (tick with a
    # tester)
    batch: LockstepTicks | PlantTicks | None = None
    # a fault filter's quiet ticks (none of its faults in reach) go in the call too (with
    # SecOC; else the call runs the filter itself: below), and a tester's (it sends
    # nothing, nothing for it comes)
    quiet = getattr(frame_filter, "quiet_ticks", None)
    tester_quiet = getattr(tester, "quiet_ticks", None)
    # the call logs candump -L lines itself (from 2**20 s on: put_seconds), or hands a
    # python-can writer's recorder the frames after it (lockstep_kernel.CallLog)
    loggable = recorder is None or type(recorder) is WriterRecorder \
        or (type(recorder) is CandumpRecorder and recorder.offset >= 2.0 ** 20)
    if lockstep and (tester is None or tester_quiet is not None) \
            and (frame_filter is None or quiet is not None) \
            and monitor is None and tcu is not None and use_tcu \
            and isinstance(driver, ArrayDriver) and loggable:
        batch = LockstepTicks(plant_node, tcu, driver, sampler, recorder, steps_per_tick,
                              steps_per_call, frame_filter)
    elif lockstep and tester is None and tcu is None and config.secoc_key is None \
            and (frame_filter is None or quiet is not None) \
            and monitor is None and isinstance(driver, ArrayDriver) and loggable:
        # the plant alone (no TCU, the automatic): every tick plain
        batch = PlantTicks(plant_node, driver, sampler, recorder, steps_per_tick,
                           steps_per_call, frame_filter)
    if batch is not None and batch.fault_filter is not None:
        # the call applies the filter's faults of CALL_KINDS itself: it runs up to the
        # reach of a fault of another kind
        quiet = batch.fault_filter.call_ticks
    try:
        t_us = 0
        tick(0)
        while t_us < end_us:
            # (from a tick on: a driver asked every step is driven 1 ms at a time between)
            if batch is not None and t_us % CONTROL_PERIOD_US == 0 \
                    and end_us - t_us >= CONTROL_PERIOD_US:
                limit = min((end_us - t_us) // CONTROL_PERIOD_US,
                            progress_every - n_ticks % progress_every)
                if quiet is not None:
                    limit = quiet(t_us, CONTROL_PERIOD_US, limit)
                if tester_quiet is not None and limit:
                    limit = tester_quiet(t_us, CONTROL_PERIOD_US, limit)
                done = batch.run(t_us, limit)
                if done:
                    t_us += done * CONTROL_PERIOD_US
                    if quiet is not None:
                        frame_filter.passed(t_us / 1e6)  # type: ignore[union-attr]
                    n_ticks += done
                    if n_ticks % progress_every == 0:
                        interrupt.check()
                        if progress is not None:
                            progress(n_ticks / n_samples)
                    continue
                # the next tick is not a plain one: direct_tick's
            steps = min(steps_per_call, -(-(end_us - t_us) // dt_us))
            drive(t_us / 1e6, steps)
            t_us += steps * dt_us
            if t_us % CONTROL_PERIOD_US == 0:
                tick(t_us)
        if progress is not None:
            progress(1.0)  # the last call above may have been short of the end
        sampler.flush()
    except BaseException:
        if writer is not None:
            writer.close()
            writer.path.unlink(missing_ok=True)
        raise
    finally:
        if recorder is not None:
            recorder.stop()
        if tester is not None and hasattr(tester, "close"):
            tester.close()
        for bus in (plant_bus, tcu_bus, third_bus, tester_bus):
            if bus is not None:
                bus.shutdown()
    if writer is not None:
        columns: Mapping[str, np.ndarray] = writer.finish(*driver_columns(names, driver))
    else:
        columns = with_driver_columns({name: np.zeros(0) for name in names}, driver)
    return SilResult(
        columns=columns,
        plant=plant,
        tcu=tcu,
        plant_node=plant_node,
        frames_logged=recorder.frames if recorder is not None else 0,
        diag=tester,
        compiled_ticks=batch.ticks_run if batch is not None else 0,
        compiled_calls_undone=batch.calls_undone if batch is not None else 0,
    )


def reference_speed_kmh(time_s: np.ndarray, driver: object) -> np.ndarray:
    """The cycle's speed at ``time_s`` (linear between its points, held past its
    ends, as :func:`plant_emulator.drivers.hint_interp` reads it); NaN for a driver
    without a cycle (a pedal trace)."""
    ts, vs = getattr(driver, "time_s", None), getattr(driver, "speed_kmh", None)
    if not isinstance(ts, np.ndarray) or not isinstance(vs, np.ndarray) or ts.size == 0:
        return np.full(np.shape(time_s), np.nan)
    return np.interp(time_s, ts, vs)


def driver_columns(names: tuple[str, ...], driver: object
                   ) -> tuple[dict[str, Derived], tuple[str, ...]]:
    """(:data:`DRIVER_COLUMNS` as columns derived from ``time_s``, the key order with
    them placed after their ``columns.AFTER``) for :class:`ColumnFile`."""
    derived: dict[str, Derived] = {
        "reference_speed_kmh": ("time_s", lambda t: reference_speed_kmh(t, driver))}
    order: list[str] = []
    for name in names:
        order.append(name)
        order += [new for new, after in columns.AFTER.items() if after == name]
    return derived, tuple(order)


def with_driver_columns(cols: dict[str, np.ndarray], driver: object) -> dict[str, np.ndarray]:
    """``cols`` with :data:`DRIVER_COLUMNS` inserted after their ``columns.AFTER``."""
    extra = {"reference_speed_kmh": reference_speed_kmh(cols["time_s"], driver)}
    out: dict[str, np.ndarray] = {}
    for name, values in cols.items():
        out[name] = values
        for new, after in columns.AFTER.items():
            if after == name:
                out[new] = extra[new]
    return out


def _driving(driver: Driver, plant: Plant) -> Callable[[float, int], None]:
    """``drive(time_s, n_steps)``: the driver's command into the plant, then the
    plant's steps; one compiled call for the project's drivers."""
    if isinstance(driver, ArrayDriver):
        state, data = plant.state, plant.data
        driver.reserve(1)
        return lambda time_s, n_steps: driver.drive(state, data, time_s, n_steps)
    command = driver.command
    advance = plant.advance

    def drive(time_s: float, n_steps: int) -> None:
        plant.pedal_pct, plant.brake_pct = command(time_s, plant.vehicle_speed_kmh)
        advance(n_steps)

    return drive
