"""The plant on the bus: plant attributes -> PLANT frames, TCU frames -> plant inputs.

No clock and no bus here (the runner owns both): :meth:`PlantNode.on_frame`
takes each received frame with its time, :meth:`PlantNode.frames_due` builds
the frames due at a 10 ms tick.  The plant uses the TCU's ratio command
while ``TCU_Command`` is fresh (see :mod:`dbc.receive`); without one, the
CVT follows its own shift map, as with ``--no-tcu``.  Its engine follows the
TCU's torque request while ``TCU_EngineRequest`` is fresh and active and no
stranger has been seen on the bus for ``CONFLICT_HOLD_S``; without one (lost,
stale, rejected by a receive check, inactive outside RUN, or untrusted) it
follows its throttle map from the pedal, as the AT and ``--no-tcu`` always do.

SecOC (``secoc``, a :class:`dbc.secoc.SecOc`; off by default): each PLANT
frame is followed by its authenticator frame, and a ``TCU_Command`` counts
only once its ``TCU_CommandAuth`` verifies; a forged or unauthenticated
command is rejected and counted, so the plant keeps the last genuine command
while it is fresh and then, the stream lost, its own shift map.
"""

from __future__ import annotations

import can
import numpy as np

from cvtbase.jit import bound, jit
from cvtbase.timing import CONTROL_PERIOD_MS
from dbc import frames as dbc_frames
from dbc import kernel as dbc_kernel
from dbc.binding import bind, bind_message
from dbc.codec import Codec
from dbc.frames import FrameMaker
from dbc.receive import CF_LAST, Receiver, fresh_at
from dbc.secoc import SECURED, SecOc
from plant_emulator.layout import S
from plant_emulator.plant import Plant

#: a stranger seen on the bus (a second sender of a TCU message, a plant ID from
#: someone else) makes the plant ignore engine requests for this long after (s),
#: as long as the TCU's IdConflict holds
CONFLICT_HOLD_S = 1.0

#: which plant state value feeds which DBC signal, per frame in send order: 10 ms
#: frames, then the 100 ms frame (every ``SLOW_EVERY`` ticks); a float is a constant
#: (TransmissionType: set per plant)
FRAMES: tuple[tuple[str, dict[str, int | float]], ...] = (
    ("PLANT_Driver", {"PedalPosition": S.pedal_pct, "BrakePosition": S.brake_pct,
                      "VehicleSpeed": S.speed_kmh}),
    ("PLANT_Powertrain", {"EngineSpeed": S.engine_rpm, "ActualRatio": S.actual_ratio,
                          "OutputSpeed": S.output_rpm, "Gear": S.gear_out,
                          "TransmissionType": 0.0}),
    ("PLANT_Status", {"EngineTorque": S.engine_torque_nm, "FuelRate": S.fuel_rate_gps,
                      "TurbineSpeed": S.turbine_rpm, "WheelForce": S.wheel_force_n}),
)
#: the alive counters' columns in the layout: the fast frames share one
FAST_COUNTER, SLOW_COUNTER = dbc_kernel.COUNTERS, dbc_kernel.COUNTERS + 1


def frame_layout(codec: Codec, is_at: bool) -> tuple[np.ndarray, np.ndarray]:
    """:func:`dbc.kernel.tx_layout` of :data:`FRAMES`, bound by name."""
    sources = []
    for message, feeds in FRAMES:
        binding = bind_message(codec, message, feeds)
        row: list[int | float] = [0] * len(binding)
        for name, position in zip(binding.names, binding.positions, strict=True):
            src = feeds[name.partition(".")[2]]
            row[position] = (1.0 if is_at else 0.0) if name.endswith(".TransmissionType") else src
        sources.append(tuple(row))
    return dbc_kernel.tx_layout(codec, tuple(m for m, _ in FRAMES), tuple(sources))


@jit
def pack_frames(s: np.ndarray, tx_i: np.ndarray, tx_f: np.ndarray, out: np.ndarray,
                slow: bool) -> None:
    """The fast frames (and with ``slow`` the status frame) from the plant state into
    ``out`` (8 bytes each), their alive counters advanced in ``tx_i``."""
    row = tx_i.shape[0] - 1
    counter = tx_i[row, FAST_COUNTER] + 1
    tx_i[row, FAST_COUNTER] = counter
    dbc_kernel.pack_physical(tx_i, tx_f, 0, s, counter, out[0:8])
    dbc_kernel.pack_physical(tx_i, tx_f, 1, s, counter, out[8:16])
    if slow:
        counter = tx_i[row, SLOW_COUNTER] + 1
        tx_i[row, SLOW_COUNTER] = counter
        dbc_kernel.pack_physical(tx_i, tx_f, 2, s, counter, out[16:24])


@jit
def pack_due(s: np.ndarray, tx_i: np.ndarray, tx_f: np.ndarray, out: np.ndarray,
             due: np.ndarray, fast_ms: int, slow_ms: int, tick_ms: int) -> int:
    """The frames due at integer millisecond ``tick_ms`` packed into ``out``
    (:func:`pack_frames`); how many: 0, the 2 fast frames, or 3 with the status frame.
    ``due[0]`` is the slow period last sent (-1: none yet).  A slow frame is due at each
    multiple of its period, or at the first tick after one that was skipped (a node
    behind its schedule keeps its slow frames going); the alive counters count the
    cycles since the start, so they move with time also across missed deadlines
    (dbc.receive ``stale``)."""
    if tick_ms % fast_ms:
        return 0
    slow_index = tick_ms // slow_ms
    slow = slow_index > due[0]
    if slow:
        due[0] = slow_index
    row = tx_i.shape[0] - 1
    tx_i[row, FAST_COUNTER] = max(tx_i[row, FAST_COUNTER], tick_ms // fast_ms - 1)
    if slow:
        tx_i[row, SLOW_COUNTER] = max(tx_i[row, SLOW_COUNTER], tick_ms // slow_ms - 1)
    pack_frames(s, tx_i, tx_f, out, slow)
    return 3 if slow else 2


@jit
def take_up(s: np.ndarray, st: np.ndarray, values: np.ndarray, request_row: int,
            torque_pos: int, active_pos: int, torque_scale: float, command_row: int,
            ratio_pos: int, neutral_pos: int, ratio_scale: float, trusted: bool,
            now_s: float) -> int:
    """The TCU's last accepted frames into the plant's state at ``now_s`` (``values``
    and ``st``: the plant receiver's :attr:`dbc.receive.Receiver.values` and ``st``):
    a fresh, active engine request (only ``trusted``) to the engine, else its throttle
    map; a fresh ratio command and its neutral request to the CVT, else its own map
    with the forward clutch engaged.  Returns 1 (requesting) + 2 (commanding)."""
    flags = 0
    if trusted and fresh_at(st[request_row], now_s) and values[request_row, active_pos] != 0:
        s[S.has_torque_request] = 1.0
        s[S.torque_request_nm] = values[request_row, torque_pos] * torque_scale
        flags = 1
    else:
        s[S.has_torque_request] = 0.0
        s[S.torque_request_nm] = 0.0
    if fresh_at(st[command_row], now_s):
        s[S.has_ratio_command] = 1.0
        s[S.ratio_command] = values[command_row, ratio_pos] * ratio_scale
        s[S.neutral_request] = 1.0 if values[command_row, neutral_pos] != 0 else 0.0
        flags += 2
    else:
        s[S.has_ratio_command] = 0.0
        s[S.ratio_command] = 0.0
        s[S.neutral_request] = 0.0
    return flags


class PlantNode:
    """Bus side of the plant emulator."""

    def __init__(self, plant: Plant, codec: Codec, use_tcu: bool = True,
                 secoc: SecOc | None = None) -> None:
        self.plant = plant
        self.codec = codec
        self.secoc = secoc
        self.use_tcu = use_tcu
        # every TCU message is exclusive: a second sender interleaving its frames
        # with the TCU's (a spoofer with the counter + 1) is rejected as ``early``; the
        # plant keeps following the sender it is locked onto, and while a stranger
        # has been seen (that, or its own IDs from someone else) it trusts no engine
        # request (docs/SECURITY.md)
        tcu_messages = tuple(spec.name for spec in codec.by_id.values()
                             if "PLANT" in spec.receivers and "TCU" in spec.senders
                             and spec.name not in SECURED.values())
        self.rx = Receiver(codec, "PLANT", required=("TCU_Command",) if use_tcu else (),
                           exclusive=tcu_messages, secoc=secoc)
        #: engine requests ignored because a stranger was seen (ticks), and when first
        self.untrusted_ticks = 0
        self.untrusted_first_s: float | None = None
        command = bind(codec, ("TCU_Command.RatioCommand", "TCU_Command.NeutralRequest"))
        self._ratio_index, self._neutral_index = command.positions
        self._ratio_scale = command.scales[0]
        self._command_slot = self.rx.slot("TCU_Command")
        request = bind(codec, ("TCU_EngineRequest.EngineTorqueRequest",
                               "TCU_EngineRequest.EngineRequestActive"))
        self._torque_index, self._active_index = request.positions
        self._torque_scale = request.scales[0]
        self._request_slot = self.rx.slot("TCU_EngineRequest")
        #: :func:`take_up` on the plant's state and this node's receiver
        self._take_up = bound(
            take_up, plant.state, self.rx.st, self.rx.values, self._request_slot.index,
            self._torque_index, self._active_index, self._torque_scale,
            self._command_slot.index, self._ratio_index, self._neutral_index,
            self._ratio_scale, rest=(True, 0.0))
        self.tcu_requesting = False
        #: builds the frames sent (:mod:`dbc.frames`; the SIL sets its own frame class)
        self.make_frame: FrameMaker = dbc_frames.message
        self._is_at = plant.transmission == "at"
        self._tx_i, self._tx_f = frame_layout(codec, self._is_at)
        row = self._tx_i.shape[0] - 1
        self._tx_i[row, FAST_COUNTER] = self._tx_i[row, SLOW_COUNTER] = -1
        self._out = np.zeros(24, dtype=np.uint8)
        self._view = self._out.data
        specs = [codec.message(m) for m, _ in FRAMES]
        self._frames = tuple((spec.frame_id, 8 * i, 8 * i + spec.length)
                             for i, spec in enumerate(specs))
        self._fast_period_ms = specs[0].cycle_time_ms or CONTROL_PERIOD_MS
        self._slow_period_ms = specs[2].cycle_time_ms or 100
        #: the slow period last sent (-1: none yet), :func:`pack_due`'s ``due``
        self._due = np.full(1, -1, dtype=np.int64)
        #: :func:`pack_due` on the plant's state and this node's arrays
        self._pack_due = bound(pack_due, plant.state, self._tx_i, self._tx_f, self._out,
                              self._due, self._fast_period_ms, self._slow_period_ms,
                              rest=(0,))
        self.tcu_commanding = False
        #: (time_s, frame_id, reason) of the last rejected frame
        self.last_reject: tuple[float, int, str] | None = None

    # -- receive ----------------------------------------------------------------
    def on_frame(self, msg: can.Message, now_s: float) -> None:
        # the bus's timestamp for the counter-against-time check (Receiver.receive);
        # an interface that gives none (0) leaves it to the time the frame is read
        self.rx.receive(
            msg.arbitration_id, msg.data, now_s, msg.is_extended_id, msg.is_remote_frame,
            msg.timestamp or None,
        )

    def apply_inputs(self, now_s: float) -> None:
        """Set the plant's ratio command, neutral request and engine torque request from
        the freshest TCU frames (or none)."""
        if self._is_at or not self.use_tcu:
            return
        # (the receiver's last stranger: NaN never, and then trusted)
        trusted = not now_s - self.rx.conflicts.item(CF_LAST) <= CONFLICT_HOLD_S
        if not trusted:  # the engine follows the pedal: never more than it asks
            self.untrusted_ticks += 1
            if self.untrusted_first_s is None:
                self.untrusted_first_s = now_s
        flags = self._take_up(trusted, now_s)
        self.tcu_requesting = bool(flags & 1)
        self.tcu_commanding = bool(flags & 2)

    # -- transmit ---------------------------------------------------------------
    @property
    def counters(self) -> tuple[int, int]:
        """The alive counters last sent: (fast frames, status frame); -1 before any."""
        row = self._tx_i.shape[0] - 1
        return int(self._tx_i[row, FAST_COUNTER]), int(self._tx_i[row, SLOW_COUNTER])

    @property
    def _slow_sent(self) -> int:
        """The slow period last sent (-1: none yet)."""
        return int(self._due[0])

    @_slow_sent.setter
    def _slow_sent(self, value: int) -> None:
        self._due[0] = value

    def frames_due(self, tick_ms: int, now_s: float) -> list[can.Message]:
        """Frames due at integer millisecond ``tick_ms`` (a multiple of 10 for any),
        packed from the plant's state (:data:`FRAMES`, :func:`pack_due`)."""
        n = self._pack_due(tick_ms)
        if not n:
            return []
        frame = self.make_frame
        v = self._view
        frames = [frame(now_s, frame_id, False, bytearray(v[a:b]))
                  for frame_id, a, b in self._frames[:n]]
        secoc = self.secoc
        if secoc is None:
            return frames
        secured = []  # each frame followed by its authenticator
        for msg in frames:
            secured.append(msg)
            auth_id, auth = secoc.sign(msg.arbitration_id, msg.data, now_s)
            secured.append(frame(now_s, auth_id, False, bytearray(auth)))
        return secured
