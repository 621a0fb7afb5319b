"""The TCU on the bus: received frames -> step inputs, step outputs -> TCU frames.

No clock and no bus here (the runner owns both).  Every 10 ms the runner
calls :meth:`EcuNode.tick`: supervision decides input validity (both
``PLANT_Driver`` and ``PLANT_Powertrain`` received, neither lost for 100 ms,
not both stale for 45 ms: see :mod:`dbc.receive`), the last accepted raw
values go into the step (:func:`ecu.core.tcu_step`), and its outputs are
packed into ``TCU_Command``, ``TCU_Target`` and ``TCU_EngineRequest`` in the same call
(:func:`step_pack`, every tick), ``TCU_Status`` / ``TCU_RxErrors`` every
100 ms.  Every signal is bound by name (:mod:`dbc.binding`) at start-up: the
step's inputs from :data:`ecu.layout.INPUT_SIGNALS`, its outputs to
:data:`ecu.layout.OUTPUT_SIGNALS`, the bench and status signals below.

SecOC (``secoc``, a :class:`dbc.secoc.SecOc`; off by default): the plant's
frames count only once their authenticator frames verify (else they are
rejected and counted, and the TCU sees lost frames: DEGRADED as for any lost
input), each ``TCU_Command`` and ``TCU_EngineRequest`` is followed by its
authenticator (``TCU_CommandAuth``, ``TCU_EngineRequestAuth``), and
``TCU_AuthErrors`` reports the verification failures every 100 ms.  The MAC
is computed here, around the step, never in it.

XCP (:mod:`ecu.xcp`, docs/XCP.md): ``XCP_Command`` frames go to the slave, not to
the receive checks; the slave answers at the start of the next tick, before the
step (a calibration DOWNLOAD takes effect in that step), and its running DAQ
lists are sampled after the step; its packets go out as ``XCP_Response``.

Overrides: ``force_mode`` / ``probability_raw`` given at start (command-line
``--mode`` / ``--probability``) always apply; the ``TESTER_Bench`` frame is
obeyed only with ``bench_mode`` and only while it is fresh; UDS input/output
control (:mod:`ecu.uds`, extended session and security only) overrides both
while it lasts.

Diagnostics: frames on the UDS request IDs (0x7E1, 0x7DF) go to the UDS server
(:class:`ecu.uds.UdsServer`), not through the receive checks (ISO-TP frames
have no CRC or alive counter); the server runs from :meth:`EcuNode.tick` and
its frames go out with the tick's.  The DTC memory (:mod:`ecu.dtc`) takes
its monitors' results every ``MONITOR_TICKS`` ticks from what the node and
its receiver count (:meth:`EcuNode._monitors`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import can
import numpy as np

from cvtbase.jit import bound, jit
from cvtbase.timing import CONTROL_PERIOD_MS, CONTROL_PERIOD_S
from dbc import frames as dbc_frames
from dbc import kernel as dbc_kernel
from dbc.binding import bind, bind_message
from dbc.codec import Codec, Packer
from dbc.frames import FrameMaker
from dbc.kernel import pack_physical
from dbc.receive import CF_LAST, CF_OWN_LAST, Receiver, inputs_valid_at
from dbc.secoc import SecOc
from ecu import dtc as dtcm
from ecu import uds
from ecu.calibration import Calibration
from ecu.core import (
    PLAUSIBILITY_NAMES,
    RUN,
    TcuInputs,
    TcuOutputs,
    TcuState,
    new_state,
    tcu_step,
)
from ecu.layout import (
    CALIBRATION,
    CLASSIFIER_CALIBRATION,
    IN,
    INPUT_SIGNAL_CELLS,
    INPUT_SIGNALS,
    MEM,
    OUT,
    OUTPUT_SIGNAL_CELLS,
    OUTPUT_SIGNALS,
    calibration_vector,
)
from ecu.xcp import XcpSlave

REQUIRED = ("PLANT_Driver", "PLANT_Powertrain")
PLANT_MESSAGES = ("PLANT_Driver", "PLANT_Powertrain", "PLANT_Status")
MODE_CODES = {"auto": 0, "economy": 1, "sporty": 2}
#: the frames the step packs, in the order of :func:`step_pack`'s output
STEP_FRAMES = ("TCU_Command", "TCU_Target", "TCU_EngineRequest")
BENCH = ("ForceMode", "ProbabilityOverrideEnable", "ProbabilityOverride", "LimpHomeRequest")
STATUS = ("LoopOverrunCount", "DeadlineMissCount", "RxTimeoutCount", "BenchMode",
          "IdConflict")
#: IdConflict stays set this long after the last frame with a TCU ID from someone else
ID_CONFLICT_HOLD_S = 1.0
RX_ERRORS = ("RxCrcErrorCount", "RxCounterErrorCount", "RxLengthErrorCount",
             "RxRangeErrorCount", "RxUnknownIdCount")
AUTH_ERRORS = ("RxAuthMissingCount", "RxAuthMacCount", "RxAuthFreshnessCount")
#: a slow frame: id, packer, positions of its signals (in the order above), counter cell
SlowFrame = tuple[int, Packer, tuple[int, ...], list[int]]


class MonitorSeen(NamedTuple):
    """What the DTC monitors look at, as it was at a period's end
    (:meth:`EcuNode.monitor_period`): the step's inputs and outputs, the last accepted
    frame's time of each plant message (-inf: none yet), the engine-protection
    monitor's tested and clamped flags of the period."""

    inp: Any
    out: Any
    last_times: Sequence[float]
    tested: bool
    clamped: bool
    #: the receiver's counts the monitors look at (:meth:`EcuNode.monitor_counts`'s
    #: order) and the plausibility faults counted (:data:`ecu.core.PLAUSIBILITY_NAMES`'
    #: order), as they were then (None: as they are now)
    counts: tuple[int, ...] | None = None
    plausible: tuple[int, ...] | None = None


#: :func:`load_inputs` writes the inputs as declared: the bus signals first, then these
_NODE_INPUTS = ("inputs_valid", "force_mode", "probability_override_raw", "limp_home_request",
                "id_conflict")
assert INPUT_SIGNAL_CELLS == tuple(range(len(INPUT_SIGNALS)))


def writable_cells() -> frozenset[int]:
    """The calibration-vector cells of :data:`ecu.uds.WRITABLE`."""
    cells, at = set(), 0
    for cell in CALIBRATION + CLASSIFIER_CALIBRATION:
        if cell.attr in uds.WRITABLE:
            cells.add(at)
        at += cell.size
    assert len(cells) == len(uds.WRITABLE), "every writable value is a cell the step reads"
    return frozenset(cells)
assert IN._fields[len(INPUT_SIGNALS):] == _NODE_INPUTS


@jit
def load_inputs(mem: Any, values: Any, rows: Any, positions: Any, st: Any, required: Any,
                now_s: float, force_mode: int, probability: int, limp: int,
                conflict: bool) -> None:
    """The step's inputs into ``mem`` in the declared order (:data:`ecu.layout.INPUTS`):
    each bus signal's last accepted raw value (``values[rows[i], positions[i]]``, the
    receiver's :attr:`dbc.receive.Receiver.values`), then the inputs' validity at
    ``now_s`` (:func:`dbc.receive.inputs_valid_at` of the ``required`` rows of ``st``,
    after supervision) and the node's own (:data:`_NODE_INPUTS`)."""
    n = rows.shape[0]
    for i in range(n):
        mem[MEM.inputs + i] = values[rows[i], positions[i]]
    mem[MEM.inputs + n] = 1 if inputs_valid_at(st, required, now_s) else 0
    mem[MEM.inputs + n + 1] = force_mode
    mem[MEM.inputs + n + 2] = probability
    mem[MEM.inputs + n + 3] = limp
    mem[MEM.inputs + n + 4] = 1 if conflict else 0


@jit
def step_pack(mem: Any, calv: Any, tx_i: Any, tx_f: Any, out: Any, counter: int) -> None:
    """:func:`ecu.core.tcu_step`, then the :data:`STEP_FRAMES` packed from its outputs
    into ``out`` (8 bytes each) with the alive counter ``counter``: the bytes of the
    generated packers (:func:`dbc.kernel.pack_physical` on raw values: a layout of
    scale 1 and offset 0, see :func:`step_frames_layout`)."""
    tcu_step(mem, calv)
    pack_physical(tx_i, tx_f, 0, mem, counter, out[0:8])
    pack_physical(tx_i, tx_f, 1, mem, counter, out[8:16])
    pack_physical(tx_i, tx_f, 2, mem, counter, out[16:24])


def step_frames_layout(codec: Codec) -> tuple[np.ndarray, np.ndarray]:
    """``tx_i``, ``tx_f`` of :data:`STEP_FRAMES` with every signal from its output in
    the step's memory, bound by name (:data:`ecu.layout.OUTPUT_SIGNALS`), as raw values."""
    outputs = bind(codec, OUTPUT_SIGNALS)
    sources = []
    for name in STEP_FRAMES:
        mine = [k for k, m in enumerate(outputs.messages) if m == name]
        # every signal of the frame comes from an output
        frame = bind_message(codec, name, (outputs.specs[k].name for k in mine))
        by_position = {outputs.positions[k]: MEM.outputs + OUTPUT_SIGNAL_CELLS[k] for k in mine}
        sources.append(tuple(by_position[p] for p in range(len(frame))))
    tx_i, tx_f = dbc_kernel.tx_layout(codec, STEP_FRAMES, tuple(sources))
    tx_f[:, dbc_kernel.TF_SCALE::dbc_kernel.N_TF] = 1.0  # raw values in, raw out
    tx_f[:, dbc_kernel.TF_OFFSET::dbc_kernel.N_TF] = 0.0
    return tx_i, tx_f


class EcuNode:
    """Bus side of the TCU."""

    def __init__(
        self,
        codec: Codec,
        calibration: Calibration,
        bench_mode: bool = False,
        force_mode: int = 0,
        probability_raw: int = -1,
        secoc: SecOc | None = None,
        dtc_memory: dtcm.DtcMemory | None = None,
        identity: uds.Identity | None = None,
        seeds: Any = None,
        start_s: float | None = None,
        first_timeout_s: float = 1.0,
    ) -> None:
        self.codec = codec
        self.secoc = secoc
        self.calibration = calibration
        self.bench_mode = bench_mode
        self.force_mode = force_mode
        self.probability_raw = probability_raw
        # every plant message is exclusive: a second sender interleaving its frames
        # with the plant's is rejected as ``early``, and (as the TCU's own IDs from
        # someone else) is a stranger on the bus: DEGRADED, no engine request
        self.rx = Receiver(codec, "TCU", required=REQUIRED, exclusive=PLANT_MESSAGES,
                           secoc=secoc)
        #: the step's memory (state, inputs, outputs) and calibration vector
        self.core: TcuState = new_state(calibration)
        self.overruns = 0
        self.deadline_misses = 0
        self.ticks = 0
        #: ticks spent in each TcuState (INIT, RUN, DEGRADED, LIMP_HOME)
        self.state_ticks = [0, 0, 0, 0]
        #: plausibility faults detected (debounced check turning on), by reason
        self.plausibility_counts = dict.fromkeys(PLAUSIBILITY_NAMES, 0)
        self._implausible = 0
        #: a frame with one of the TCU's own IDs from someone else: first seen at
        #: (``rx.own_id_first_s``), reported in TCU_Status.IdConflict from ...
        self.id_conflict_reported_s: float | None = None
        self._id_conflict = False
        #: builds the frames sent (:mod:`dbc.frames`; the SIL sets its own frame class)
        self.make_frame: FrameMaker = dbc_frames.message
        # bus inputs: (the receiver's row, position) per signal, in the declared order
        inputs = bind(codec, INPUT_SIGNALS)
        #: the rows of :attr:`dbc.receive.Receiver.values` and positions of the bus inputs
        self.input_rows = np.array([self.rx.slot(m).index for m in inputs.messages],
                                   dtype=np.int64)
        self.input_positions = np.array(inputs.positions, dtype=np.int64)
        self._bench_raw = self.rx.raw("TESTER_Bench")
        self._bench = bind_message(codec, "TESTER_Bench", BENCH).positions
        self._status = self._slow_frame("TCU_Status", STATUS)
        self._rx_errors = self._slow_frame("TCU_RxErrors", RX_ERRORS)
        self._auth_errors = self._slow_frame("TCU_AuthErrors", AUTH_ERRORS) \
            if secoc is not None else None
        # the fast frames: packed in the step's call
        self._tx_i, self._tx_f = step_frames_layout(codec)
        self._frame_ids = [codec.message(name).frame_id for name in STEP_FRAMES]
        self._frames = np.zeros(8 * len(STEP_FRAMES), dtype=np.uint8)
        self._frames_view = self._frames.data
        self._fast_counter = -1
        command = codec.message(STEP_FRAMES[0])
        self._slow_every = ((codec.message("TCU_Status").cycle_time_ms or 100)
                            // (command.cycle_time_ms or CONTROL_PERIOD_MS))
        #: the DTC memory (a new operation cycle: this start) and the UDS server
        self.dtc = dtc_memory if dtc_memory is not None else dtcm.DtcMemory.load()
        self.uds = uds.UdsServer(self, self.dtc, identity or uds.Identity(), seeds)
        #: frames on the UDS request IDs, handed to the server (not the receiver's)
        self.diag_frames = 0
        self._start_s = start_s
        #: a message never received is lost (its DTC failing) only after this long
        #: from the start (AUTOSAR COM's first timeout): ``hil`` gives the plant
        #: its start-up time, a bench TCU started before its plant would otherwise
        #: confirm every plant message lost before the plant's first frame
        self.first_timeout_s = first_timeout_s
        self._monitor_in = dtcm.MONITOR_TICKS
        self._protection_seen = False
        #: the engine-protection monitor's enable condition (RUN for
        #: dtc.PROTECTION_ENABLE_S): in RUN since (None: not in RUN); tested this period
        self._run_since_s: float | None = None
        self._protection_tested = False
        self._last_counts: tuple[int, ...] | None = None
        self._last_plausible = dict(self.plausibility_counts)
        self._timeout_slots = [(name, self.rx.slot(name)) for name in PLANT_MESSAGES]
        # XCP: the slave reads and writes the step's vectors in place
        self.xcp = XcpSlave(lambda: (self.core.mem, self.core.calv, self.calibration),
                            self._install_calibration, "cvtbench TCU")
        self._xcp_command_id = codec.message("XCP_Command").frame_id
        self._xcp_response_id = codec.message("XCP_Response").frame_id
        #: the IDs :meth:`receive` hands to the UDS server or the XCP slave
        self._routed = frozenset((uds.PHYSICAL_ID, uds.FUNCTIONAL_ID, self._xcp_command_id))
        self._rx_receive = self.rx.receive
        self._conflicts = self.rx.conflicts  # (read every tick)
        # compile (or load from numba's cache) now, on scratch copies, not in the
        # first real-time cycle
        step_pack(self.core.mem.copy(), self.core.calv, self._tx_i, self._tx_f,
                  self._frames.copy(), 0)
        #: :func:`step_pack` on this node's arrays (written in place, never replaced)
        self._step_pack = bound(step_pack, self.core.mem, self.core.calv, self._tx_i,
                               self._tx_f, self._frames, rest=(0,))
        #: :func:`load_inputs` on this node's memory and receiver
        self._load_inputs = bound(load_inputs, self.core.mem, self.rx.values, self.input_rows,
                                  self.input_positions, self.rx.st, self.rx.required_rows,
                                  rest=(0.0, 0, 0, 0, False))

    def _slow_frame(self, name: str, signals: tuple[str, ...]) -> SlowFrame:
        """Frame id, packer, the positions of ``signals`` and the alive counter cell."""
        spec = self.codec.message(name)
        return (spec.frame_id, self.codec.packer(spec),
                bind_message(self.codec, name, signals).positions, [-1])

    @property
    def state(self) -> TcuState:
        """The step's state (:class:`ecu.core.TcuState`, live)."""
        return self.core

    @property
    def inputs(self) -> TcuInputs:
        """The last step's inputs (a copy taken now)."""
        return self.core.inputs()

    @property
    def outputs(self) -> TcuOutputs:
        """The last step's outputs (a copy taken now)."""
        return self.core.outputs()

    def _install_calibration(self, calibration: Calibration, calv: np.ndarray) -> None:
        """An XCP DOWNLOAD's calibration: in force from the next step on."""
        self.calibration = self.core.cal = calibration
        self.core.calv[:] = calv

    def receive(self, frame_id: int, data: bytes | bytearray, now_s: float,
                is_extended: bool = False, is_remote: bool = False,
                arrival_s: float | None = None) -> None:
        """One received frame (:meth:`dbc.receive.Receiver.receive`'s arguments): the
        UDS request IDs to the diagnostic server, an XCP command to the slave, any
        other through the receive checks."""
        if frame_id in self._routed and not is_extended and not is_remote:
            if frame_id == self._xcp_command_id:
                self.xcp.command(data)
                return
            self.diag_frames += 1
            self.uds.on_frame(frame_id, data)
            return
        self._rx_receive(frame_id, data, now_s, is_extended, is_remote, arrival_s)

    def on_frame(self, msg: can.Message, now_s: float) -> None:
        # the bus's timestamp for the counter-against-time check (Receiver.receive);
        # an interface that gives none (0) leaves it to the time the frame is read
        self.receive(
            msg.arbitration_id, msg.data, now_s, msg.is_extended_id, msg.is_remote_frame,
            msg.timestamp or None,
        )

    def _slow_message(self, frame: SlowFrame, values: tuple[int, ...],
                      now_s: float) -> can.Message:
        frame_id, packer, positions, counter = frame
        counter[0] += 1
        raws = [0] * len(positions)
        for p, v in zip(positions, values, strict=True):
            raws[p] = v
        return self.make_frame(now_s, frame_id, False, packer(*raws, counter[0]))

    def _write_inputs(self, now_s: float) -> None:
        """The step's inputs at ``now_s`` into its memory (:func:`load_inputs`), after
        the receiver's supervision to ``now_s``."""
        self.rx.update(now_s)
        force_mode = self.force_mode
        probability = self.probability_raw
        limp = 0
        if self.bench_mode and self.rx.is_fresh("TESTER_Bench", now_s):
            b = self._bench_raw
            force, enable, override, limp_request = self._bench
            if self.force_mode == 0:
                force_mode = b[force]
            if self.probability_raw < 0 and b[enable]:
                probability = b[override]
            limp = b[limp_request]
        server = self.uds
        if not server.idle:  # UDS input/output control (extended session, unlocked) wins
            if server.io_force_mode is not None:
                force_mode = server.io_force_mode
            if server.io_probability_raw is not None:
                probability = server.io_probability_raw
        # a stranger seen lately (the receiver's conflicts: NaN never, and so not held)
        conflict = now_s - self._conflicts.item(CF_LAST) <= ID_CONFLICT_HOLD_S
        self._load_inputs(now_s, force_mode, probability, limp, conflict)

    def tick(self, now_s: float) -> list[can.Message]:
        """One 10 ms cycle: inputs, step and both fast frames in one call, slow frames."""
        # the step's frames go out every tick, so they share one counter; it
        # counts the 10 ms cycles since the start, so it moves with time also across
        # missed deadlines (receivers see lost frames, not a counter standing still
        # against their clock: dbc.receive ``stale``)
        if self._start_s is None:
            self._start_s = now_s
        counter = self._fast_counter = max(self._fast_counter + 1,
                                           round(now_s / CONTROL_PERIOD_S))
        core = self.core
        xcp = self.xcp
        # XCP commands first: a DOWNLOAD is in force in this step
        xcp_packets = xcp.serve() if xcp.pending else None
        self._write_inputs(now_s)
        self._step_pack(counter)
        if xcp.daq_running:
            daq = xcp.sample()
            xcp_packets = daq if xcp_packets is None else xcp_packets + daq
        out = core.out.tolist()  # (one read of the outputs looked at here)
        state = out[OUT.tcu_state]
        self.state_ticks[state] += 1
        implausible = out[OUT.implausible]
        if implausible != self._implausible:
            rising = implausible & ~self._implausible
            for bit, name in enumerate(PLAUSIBILITY_NAMES):
                if rising >> bit & 1:
                    self.plausibility_counts[name] += 1
            self._implausible = implausible
        conflict = now_s - self._conflicts.item(CF_OWN_LAST) <= ID_CONFLICT_HOLD_S  # (NaN: no)
        report_now = conflict and not self._id_conflict
        self._id_conflict = conflict
        if report_now and self.id_conflict_reported_s is None:
            self.id_conflict_reported_s = now_s
        frame = self.make_frame
        v = self._frames_view
        command_id, target_id, request_id = self._frame_ids
        frames = [
            frame(now_s, command_id, False, bytearray(v[0:8])),
            frame(now_s, target_id, False, bytearray(v[8:16])),
            frame(now_s, request_id, False, bytearray(v[16:24])),
        ]
        if self.secoc is not None:  # each Secured PDU's authenticator, right after it
            auth_id, auth = self.secoc.sign(request_id, frames[2].data, now_s)
            frames.insert(3, frame(now_s, auth_id, False, bytearray(auth)))
            auth_id, auth = self.secoc.sign(command_id, frames[0].data, now_s)
            frames.insert(1, frame(now_s, auth_id, False, bytearray(auth)))
        # engine protection: a set-point outside the window, clamped, counts once the TCU
        # has been in RUN for a while (after a start or a DEGRADED spell the window
        # reopens at its rate, and a clamp then is that spell's fail-safe reaction,
        # reported by the spell's own DTCs)
        if state == RUN:
            if self._run_since_s is None:
                self._run_since_s = now_s
            if now_s - self._run_since_s >= dtcm.PROTECTION_ENABLE_S:
                self._protection_tested = True
                target = out[OUT.target_ratio_raw]
                if target > out[OUT.ratio_limit_max_raw] or target < out[OUT.ratio_limit_min_raw]:
                    self._protection_seen = True
        else:
            self._run_since_s = None
        self._monitor_in -= 1
        if self._monitor_in == 0:
            self.monitor_period(now_s, conflict)
        if self.ticks % self._slow_every == 0 or report_now:  # a conflict: at once
            c = self.rx.counts
            frames.append(self._slow_message(
                self._status, (self.overruns, self.deadline_misses, c.timeouts,
                               int(self.bench_mode), int(conflict)), now_s))
            frames.append(self._slow_message(
                # a stale frame is an alive-counter error (it does not move with time)
                self._rx_errors, (c.crc, c.counter + c.stale, c.length, c.range, c.unknown_id),
                now_s))
            if self._auth_errors is not None:
                frames.append(self._slow_message(
                    self._auth_errors, (c.auth_missing, c.auth_mac, c.auth_freshness), now_s))
        server = self.uds
        if not server.idle:
            for frame_id, data in server.poll(now_s):
                frames.append(frame(now_s, frame_id, False, bytearray(data)))
        if xcp_packets:
            response_id = self._xcp_response_id
            frames.extend(frame(now_s, response_id, False, bytearray(packet))
                          for packet in xcp_packets)
        self.ticks += 1
        return frames

    # -- diagnostics -------------------------------------------------------------
    def uptime_s(self, now_s: float) -> float:
        """Time since this TCU started (or was last reset)."""
        return now_s - (now_s if self._start_s is None else self._start_s)

    def monitor_period(self, now_s: float, conflict: bool,
                       seen: MonitorSeen | None = None) -> None:
        """The end of a DTC monitor period (every ``MONITOR_TICKS`` ticks, after the
        step): the monitors' results into the DTC memory, saved when due.  Nothing else
        in a tick depends on it, so it may run later from ``seen``: what the monitors
        look at, as it was at ``now_s`` (the lock-step lane's kernel records it and runs
        its periods' ends after its call, in order; it keeps the period's count itself)."""
        if seen is None:
            self._monitor_in = dtcm.MONITOR_TICKS
        self.dtc.update(self._monitors(now_s, conflict, seen))
        self.dtc.maybe_save(now_s)

    def _monitors(self, now_s: float, conflict: bool,
                  seen: MonitorSeen | None = None) -> dtcm.Monitors:
        """The DTC monitors' results over the last monitor period (:mod:`ecu.dtc`), from
        the node as it is, or as ``seen`` recorded it (:meth:`monitor_period`)."""
        if seen is None:
            inp, out = self.core.inp, self.core.out
            last_times: Sequence[float] = [slot.last_time_s for _, slot in self._timeout_slots]
            tested, clamped = self._protection_tested, self._protection_seen
            self._protection_seen = self._protection_tested = False
        else:
            inp, out, last_times, tested, clamped = seen[:5]
        counts = self.monitor_counts() if seen is None or seen.counts is None else seen.counts
        last = self._last_counts if self._last_counts is not None else counts
        self._last_counts = counts
        failed: dict[str, bool] = {}
        for name, now, before in zip(("crc", "counter", "length", "range", "auth_mac",
                                      "auth_freshness", "auth_missing"), counts, last,
                                     strict=True):
            failed[name] = now > before
        if self.secoc is None:  # not tested without SecOC
            del failed["auth_mac"], failed["auth_freshness"], failed["auth_missing"]
        up = self.uptime_s(now_s)
        for (name, slot), last_s in zip(self._timeout_slots, last_times, strict=True):
            if last_s > float("-inf"):  # received (its last frame's time; -inf: never)
                failed[f"timeout_{name}"] = now_s - last_s > slot.timeout_s
            elif up >= self.first_timeout_s:  # never received since the start: lost
                failed[f"timeout_{name}"] = True
        failed["id_conflict"] = conflict or bool(inp[IN.id_conflict])
        bits = int(out[OUT.implausible])
        for bit, name in enumerate(PLAUSIBILITY_NAMES):
            count = self.plausibility_counts[name] if seen is None or seen.plausible is None \
                else seen.plausible[bit]
            failed[f"implausible_{name}"] = bool(bits >> bit & 1) or \
                count != self._last_plausible[name]
            self._last_plausible[name] = count
        if tested:  # else not tested this period (its enable condition)
            failed["engine_protection"] = clamped
        values = self.uds.live_values_at(now_s, inp, out)
        snapshot = {name: values[name] for _, name, _ in dtcm.SNAPSHOT_DIDS}
        return dtcm.Monitors(failed=failed, snapshot=snapshot)

    def monitor_counts(self) -> tuple[int, ...]:
        """The receiver's counts the DTC monitors look at, now: CRC, alive counter (a
        stale frame is one), length, range, and SecOC's MAC, freshness and missing."""
        c = self.rx.counts
        return (c.crc, c.counter + c.stale, c.length, c.range, c.auth_mac, c.auth_freshness,
                c.auth_missing)

    def set_calibration(self, cal: Calibration) -> None:
        """A new calibration from a diagnostic write: only cells of
        :data:`ecu.uds.WRITABLE` may change (the others, the step's buffer sizes
        among them, are as they were), copied into the running step's vector."""
        new = calibration_vector(cal)
        old = self.core.calv
        changed = {int(k) for k in np.flatnonzero(new != old)} if new.shape == old.shape \
            else {-1}
        if not changed <= writable_cells():
            raise ValueError(f"a diagnostic write may not change calibration cells {changed}")
        old[:] = new
        self.calibration = cal
        self.core.cal = cal

    def restart(self, now_s: float) -> None:
        """ECUReset: the step starts again (INIT), a new operation cycle."""
        # in place: the runners (the SIL's sampler) hold views into the memory
        self.core.mem[:] = new_state(self.calibration).mem
        self._start_s = now_s
        self._implausible = 0
        self._protection_seen = self._protection_tested = False
        self._run_since_s = None
        self.dtc.save(now_s)
        self.dtc.start_cycle()

    def close(self, now_s: float | None = None) -> None:
        """Write the DTC memory (its file, where it has one)."""
        self.dtc.save(now_s)
