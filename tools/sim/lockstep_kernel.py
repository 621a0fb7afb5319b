"""The lock-step lane's ticks in one compiled call (``--bus lockstep``, :mod:`tools.sim.sil`).

:func:`run_ticks` runs whole 10 ms ticks one after another without returning to
Python: the driver and the plant's steps, the plant's frames packed, the TCU's receive
checks, its inputs and step with its frames packed, the plant's receive checks and
inputs, the candump -L lines and the sample row.  Every algorithm in it is the one the
python-can lane runs, called here: the driver and the physics
(:func:`plant_emulator.drivers.drive_advance`), the packing and E2E
(:func:`plant_emulator.node.pack_due`, :func:`ecu.node.step_pack`), the receive checks
and supervision (:func:`dbc.receive.receive_frame`, :func:`dbc.receive.supervise`), the
TCU's inputs (:func:`ecu.node.load_inputs`) and step (inside ``step_pack``), the plant's
take-up of the TCU's frames (:func:`plant_emulator.node.take_up`) and the sample row
(:func:`tools.sim.sil_kernel.sample_row`).  What is here is the rest of the nodes' glue
between them, as :class:`ecu.node.EcuNode.tick` does it, and the log line.

The log is written in the call too: candump -L lines (:func:`put_line`), or for a
python-can writer's log (asc, blf, ...) each frame's row, handed to the recorder after
the call as the frame the node would have sent, in send order (:class:`CallLog`): the
writer is python-can's on both lanes.

With SecOC (:mod:`dbc.secoc`) each secured frame's receive checks take it at once (the
same :func:`dbc.receive.receive_frame`: its authenticator follows it with nothing
between, so checking it then and committing it with the authenticator come to the
same), and its authenticator frame is left for after the call: its log line with the
data to come, and a row of what was sent.  After the call :meth:`LockstepTicks.run`
signs each one with its sender's :class:`dbc.secoc.SecOc` and has the receiver verify
it (:meth:`dbc.receive.Receiver.authenticated`), in send order, as the python-can lane
does them (the MAC is the ``cryptography`` package's AES-CMAC, which a compiled call
cannot run); the digits go into the lines.  One that fails puts the whole call back
and the rest of the run goes on in Python.  In bench mode the calls start only while
no bench frame is fresh (none arrives in them).

With no TCU on the bus (``--no-tcu``, the automatic: a sweep's and a study's baseline
cases) :func:`run_plant_ticks` and :class:`PlantTicks` run the plant's ticks alone:
the driver, the physics, its frames packed and logged, the sample row; nobody receives
the frames, so every tick is plain.

With a fault filter (:class:`tools.sim.faults.FaultInjector`) a call puts the plant's
frames through it itself: :func:`tools.sim.fault_kernel.filter_tick` on the filter's own
arrays, the code its ``process`` runs on the python-can lane; and a spoofer's frames
after the TCU's (:func:`tools.sim.fault_kernel.spoof_tick`, its ``inject``'s), which
reach the plant, then the TCU.  Its draws are Python's Mersenne Twister on the filter's
generator state, so both lanes draw the same.  The frames it takes are lost at the TCU,
those it changes or adds (``babble``'s, a spoofer's) are checked there, as in Python:
a frame with a node's own ID or a second sender's evidence is a stranger
(:func:`dbc.receive.note_stranger` on the receiver's ``conflicts``), and the TCU's ID
conflict (its input, ``TCU_Status`` at once, the report's time) and the plant's distrust
follow from those times as :class:`ecu.node.EcuNode` and
:class:`plant_emulator.node.PlantNode` decide them.  With SecOC a call runs only the
filter's quiet ticks, those before the next fault's window
(:meth:`tools.sim.faults.FaultInjector.quiet_ticks`), in which the filter passes the
frames unchanged and keeps nothing of them; the windows go through the filter in Python
(a receiver's decision there depends on a MAC, computed after the call).

It takes only *plain* ticks: no frame for the TCU's diagnostic servers, and with SecOC
every frame accepted.  Each receiver's rejections (by :func:`dbc.receive.receive_frame`'s
code, an unknown ID, its own ID; the last one's time, ID and reason: :func:`take_frame`),
the frames lost, the TCU's timeouts and its plausibility faults as they come on are
counted in the call, as :class:`dbc.receive.Receiver` and :meth:`ecu.node.EcuNode.tick`
count them, and ``TCU_Status`` and ``TCU_RxErrors`` carry the counts.  At a tick that ends a DTC monitor period it records what the monitors look
at (the step's inputs and outputs, the plant messages' last times, the engine-protection
flags, the counts so far); after the call the periods' ends run in Python from those
records, in order (:meth:`ecu.node.EcuNode.monitor_period`: nothing else in a tick
depends on them).  Any other tick it does not take:
it returns before it, or, when the tick turns out not plain half-way (a frame
rejected), puts back every array the tick changed and returns before it.  The SIL
then runs that tick in Python (:func:`tools.sim.sil.run_sil`'s ``direct_tick``), the
same code as the python-can lane, and calls this again.  So the bytes are the same
either way: ``tests/integration/test_bus_lanes.py`` and the golden scenarios check it.

:class:`LockstepTicks` holds the arrays and copies the nodes' few Python fields to
and from them around each call.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from cvtbase.jit import bound, jit
from cvtbase.timing import CONTROL_PERIOD_S, CONTROL_PERIOD_US
from dbc.kernel import pack_frame
from dbc.receive import (
    CF_LAST,
    CF_OWN_LAST,
    REJECT_CODES,
    ST_LAST_TIME,
    note_stranger,
    receive_frame,
    supervise,
)
from ecu import dtc as dtcm
from ecu.core import PLAUSIBILITY_NAMES, RUN
from ecu.layout import IN, MEM, OUT
from ecu.node import (
    AUTH_ERRORS,
    ID_CONFLICT_HOLD_S,
    RX_ERRORS,
    STATUS,
    MonitorSeen,
    load_inputs,
    step_pack,
)
from plant_emulator.drivers import D_N_FULL, drive_advance
from plant_emulator.node import CONFLICT_HOLD_S, pack_due, take_up
from tools.sim.fault_kernel import (
    F_LAST,
    filter_idle,
    filter_room,
    filter_tick,
    spoof_bound,
    spoof_tick,
)
from tools.sim.sil_kernel import PLANT_SOURCES, sample_row

# the glue's integer cells (``g``)
G_FAST = 0           # EcuNode._fast_counter
G_TICKS = 1          # EcuNode.ticks
G_MONITOR_IN = 2     # EcuNode._monitor_in
G_SLOW_EVERY = 3     # EcuNode._slow_every
G_TESTED = 4         # EcuNode._protection_tested
G_SEEN = 5           # EcuNode._protection_seen
G_FORCE = 6          # EcuNode.force_mode
G_PROBABILITY = 7    # EcuNode.probability_raw
G_IMPLAUSIBLE = 8    # EcuNode._implausible
G_REQUESTING = 9     # PlantNode.tcu_requesting
G_COMMANDING = 10    # PlantNode.tcu_commanding
G_FRAMES = 11        # frames logged
G_ROW = 12           # the sample block's next row
G_POS = 13           # the log buffer's next byte
G_SLOW_SENT = 14     # PlantNode._slow_sent
G_STATUS_COUNTER = 15  # TCU_Status's alive counter (EcuNode._status)
G_RXERR_COUNTER = 16   # TCU_RxErrors's (EcuNode._rx_errors)
G_N_MONITOR = 17     # monitor periods ended in this call (their rows of ``mon``)
G_AUTHERR_COUNTER = 18  # TCU_AuthErrors's (EcuNode._auth_errors; SecOC)
G_N_SIGNED = 19      # authenticators sent in this call (their rows of ``rec_*``; SecOC)
G_STATE_TICKS = 20   # EcuNode.state_ticks (4 cells)
G_TIMEOUTS = 24      # the TCU's messages timed out in this call
G_PLAUSIBLE = 25     # plausibility faults counted in this call (a cell each) ...
G_ID_CONFLICT = G_PLAUSIBLE + len(PLAUSIBILITY_NAMES)  # EcuNode._id_conflict
G_CONFLICT_NOW = G_ID_CONFLICT + 1  # this tick's own-ID conflict (TCU_Status.IdConflict)
G_UNTRUSTED = G_CONFLICT_NOW + 1    # the plant's ticks untrusted in this call
#: each receiver's counts in this call (added after it), a block each: the TCU's, the
#: plant's; in a block the frames accepted, ignored, lost, the last rejected one's ID
#: and code (0: none), then the frames rejected by code (:data:`CALL_CODES`)
RX_ACCEPTED, RX_IGNORED, RX_LOST, RX_LAST_ID, RX_LAST_CODE, RX_REJECTED = range(6)
CODE_UNKNOWN_ID, CODE_OWN_ID = 7, 8  # (beside receive_frame's codes 1..6)
N_CODES = 9
RX_SIZE = RX_REJECTED + N_CODES
G_T_RX = G_UNTRUSTED + 1
G_P_RX = G_T_RX + RX_SIZE
G_SIZE = G_P_RX + RX_SIZE
#: the TCU's block's rejections by code
G_REJECTED = G_T_RX + RX_REJECTED
# the glue's float cells (``gf``)
GF_RUN_SINCE = 0     # EcuNode._run_since_s (NaN: None)
GF_T_LAST_REJECT = 1  # the TCU's last rejected frame's time, the plant's
GF_P_LAST_REJECT = 2
GF_REPORTED = 3      # EcuNode.id_conflict_reported_s (NaN: None)
GF_UNTRUSTED_FIRST = 4  # PlantNode.untrusted_first_s (NaN: None)
GF_SIZE = 5
# a monitor period's row of ``mon``: its time, the engine-protection flags, the last
# accepted frame's time of each plant message (EcuNode._timeout_slots), the step's inputs
# and outputs (mem[MEM.inputs:MEM.target_history])
MON_NOW, MON_TESTED, MON_CLAMPED, MON_LAST = 0, 1, 2, 3
MON_MEM = MON_LAST + 3
#: ... then the call's rejections at the TCU by code and plausibility faults so far, and
#: the TCU's own-ID conflict then (EcuNode.monitor_period's ``conflict``)
MON_COUNTS = MON_MEM + MEM.target_history - MEM.inputs
MON_PLAUSIBLE = MON_COUNTS + N_CODES
MON_CONFLICT = MON_PLAUSIBLE + len(PLAUSIBILITY_NAMES)
MON_SIZE = MON_CONFLICT + 1
#: monitor periods a call records at most
MONITOR_ROWS = 256
#: a tick sends at most this many frames (with SecOC: six of the plant's, eight of the TCU's);
#: the log buffer keeps room for them, each a line of at most the prefix buffer's length
TICK_LOG_FRAMES = 16
#: the TCU's 100 ms frames' values (``slow``): TCU_Status's, TCU_RxErrors's, then (SecOC)
#: TCU_AuthErrors's, in the order of ecu.node.STATUS, RX_ERRORS and AUTH_ERRORS
N_STATUS = 5
N_RXERR = 5
N_SLOW_VALUES = 13
#: a SecOC tick sends at most this many authenticators (three plant frames, two TCU's)
TICK_SIGNED = 5
#: an authenticator's row of ``rec_i``: who sent it (0 the plant, 1 the TCU), the
#: Authentic PDU's ID, where its data's hex digits are in the log buffer (-1: no log),
#: the Authentic PDU's length
REC_SENDER, REC_ID, REC_POS, REC_LENGTH = 0, 1, 2, 3
_HEX = np.frombuffer(b"0123456789ABCDEF", dtype=np.uint8).copy()


@jit
def put_seconds(buf: np.ndarray, pos: int, x: float) -> int:
    """``f"{x:f}"`` for ``2**20 <= x < 2**52`` into ``buf`` at ``pos`` (returns the end):
    the exact binary value rounded half to even to 6 decimals, as Python formats it.
    From ``2**20`` on a double has at most 32 bits after the point, so the fraction
    times ``2**32`` is an integer and times 10**6 still fits in 53 bits."""
    whole = np.int64(np.floor(x))
    frac = np.int64((x - whole) * 4294967296.0)  # exact (Sterbenz, a power of two)
    scaled = frac * 1000000
    micro = scaled >> 32
    rest = scaled & 0xFFFFFFFF
    if rest > 0x80000000 or (rest == 0x80000000 and micro & 1):
        micro += 1
    if micro == 1000000:
        micro = np.int64(0)
        whole += 1
    digits = 1
    top = np.int64(10)
    while whole >= top:
        digits += 1
        top *= 10
    for k in range(digits - 1, -1, -1):
        buf[pos + k] = 48 + whole % 10
        whole //= 10
    pos += digits
    buf[pos] = 46  # .
    for k in range(6, 0, -1):
        buf[pos + k] = 48 + micro % 10
        micro //= 10
    return pos + 7


@jit
def put_prefix(out: np.ndarray, ts: float, channel: np.ndarray) -> int:
    """A tick's lines' common start, ``(TS) CHANNEL``, into ``out``; its length."""
    out[0] = 40  # (
    pos = put_seconds(out, 1, ts)
    out[pos] = 41  # )
    out[pos + 1] = 32
    pos += 2
    for k in range(channel.shape[0]):
        out[pos + k] = channel[k]
    return pos + channel.shape[0]


@jit
def put_line(buf: np.ndarray, pos: int, prefix: np.ndarray, n_prefix: int, frame_id: int,
             data: np.ndarray) -> int:
    """One candump -L line of a standard-ID data frame received, as
    :class:`tools.logio.recorder.CandumpRecorder` writes it: ``(TS) CHANNEL ID#DATA R``
    (``prefix[:n_prefix]`` the first two: :func:`put_prefix`)."""
    for k in range(n_prefix):
        buf[pos + k] = prefix[k]
    pos += n_prefix
    buf[pos] = 32
    buf[pos + 1] = _HEX[(frame_id >> 8) & 0xF]
    buf[pos + 2] = _HEX[(frame_id >> 4) & 0xF]
    buf[pos + 3] = _HEX[frame_id & 0xF]
    buf[pos + 4] = 35  # #
    pos += 5
    for k in range(data.shape[0]):
        buf[pos] = _HEX[data[k] >> 4]
        buf[pos + 1] = _HEX[data[k] & 0xF]
        pos += 2
    buf[pos] = 32
    buf[pos + 1] = 82  # R
    buf[pos + 2] = 10
    return pos + 3


#: the rejections a call counts, by their cell's code
CALL_CODES = {**REJECT_CODES, CODE_UNKNOWN_ID: "unknown_id", CODE_OWN_ID: "own_id"}
#: a frame's place at a node by its ID (:meth:`LockstepTicks._routes`): beside its slot,
#: ignored (a DBC frame for someone else), not in the DBC, one of the node's own IDs
#: (from someone else), not a call's (the TCU's diagnostic servers', SecOC's)
ROUTE_IGNORED, ROUTE_UNKNOWN, ROUTE_OWN, ROUTE_NOT_PLAIN = -1, -3, -5, -4


@jit
def _slow_value(slow_values: np.ndarray, slow_adds: np.ndarray, g: np.ndarray, i: int) -> int:
    """The TCU's 100 ms frames' value ``i`` now: as it was at the call (``slow_values``),
    plus the call's counts it adds up (``slow_adds[i]``: cells of ``g``, -1 none)."""
    value = slow_values[i]
    for j in range(slow_adds.shape[1]):
        if slow_adds[i, j] >= 0:
            value += g[slow_adds[i, j]]
    return value


@jit
def _tcu_frame(t_out: np.ndarray, slow_out: np.ndarray, slow_lengths: np.ndarray,
               f: int) -> np.ndarray:
    """The TCU's frame ``f`` of a tick: the step's three, then TCU_Status, TCU_RxErrors
    (and with SecOC TCU_AuthErrors)."""
    if f < 3:
        return t_out[8 * f:8 * f + 8]
    return slow_out[8 * (f - 3):8 * (f - 3) + slow_lengths[f - 3]]


@jit
def log_frame(buf: np.ndarray, g: np.ndarray, lines: bool, prefix: np.ndarray, n_prefix: int,
              lf_i: np.ndarray, lf_d: np.ndarray, lf_t: np.ndarray, frame_id: int,
              data: np.ndarray, now_s: float) -> int:
    """One frame sent at ``now_s`` into the log: its candump -L line into ``buf``
    (``lines``: :func:`put_line`), else its row of ``lf_*`` (ID and length, data, time),
    which :meth:`LockstepTicks.run` hands to the recorder's python-can writer after the
    call (``G_POS``: the buffer's next byte, or the next row).  Returns where its data
    go: the line's first hex digit, or the row."""
    at = g[G_POS]
    if lines:
        g[G_POS] = put_line(buf, at, prefix, n_prefix, frame_id, data)
        at += n_prefix + 5  # after "(TS) CHANNEL ID#"
    else:
        lf_i[at, 0] = frame_id
        lf_i[at, 1] = data.shape[0]
        lf_d[at, :data.shape[0]] = data
        lf_t[at] = now_s
        g[G_POS] = at + 1
    g[G_FRAMES] += 1
    return at


@jit
def _authenticator(buf: np.ndarray, g: np.ndarray, log: bool, lines: bool,
                   prefix: np.ndarray, n_prefix: int, lf_i: np.ndarray, lf_d: np.ndarray,
                   lf_t: np.ndarray, auth_id: int, zeros: np.ndarray, rec_i: np.ndarray,
                   rec_d: np.ndarray, rec_t: np.ndarray, sender: int, frame_id: int,
                   data: np.ndarray, now_s: float) -> None:
    """An Authentic PDU's authenticator frame (SecOC), right after it: its log line with
    the data left for later, and a row of ``rec_*`` for :meth:`LockstepTicks.run` to sign
    it and verify it after the call with the nodes' :class:`dbc.secoc.SecOc`, and to
    write its data into the line or the log's row (the MAC is the ``cryptography`` package's, which a
    compiled call cannot run; nothing in a plain tick reads the authenticator's bytes
    but the receiver's verification, which the row keeps)."""
    n = g[G_N_SIGNED]
    rec_i[n, REC_POS] = -1
    if log:
        rec_i[n, REC_POS] = log_frame(buf, g, lines, prefix, n_prefix, lf_i, lf_d, lf_t,
                                      auth_id, zeros, now_s)
    rec_i[n, REC_SENDER] = sender
    rec_i[n, REC_ID] = frame_id
    rec_i[n, REC_LENGTH] = data.shape[0]
    rec_d[n, :data.shape[0]] = data
    rec_t[n] = now_s
    g[G_N_SIGNED] = n + 1


@jit
def _filter_room(kinds: np.ndarray, times: np.ndarray, keep_s: float, fs: np.ndarray,
                 ints: np.ndarray, held_t: np.ndarray, hist_t: np.ndarray,
                 hist_i: np.ndarray, hits: np.ndarray, n_plant: int, out_i: np.ndarray,
                 sp_i: np.ndarray, log: bool, lines: bool, g: np.ndarray, prefix: np.ndarray,
                 buf: np.ndarray, lf_t: np.ndarray, now_s: float) -> bool:
    """Room for the tick at ``now_s`` in the fault filter's arrays
    (:func:`tools.sim.fault_kernel.filter_room`; a third sender's,
    :func:`~tools.sim.fault_kernel.spoof_bound`) and in the log for the frames it holds
    back and adds (up to ``n_plant`` of the plant's, the TCU's)."""
    extra = filter_room(kinds, times, keep_s, fs, ints, held_t, hist_t, hist_i, hits,
                        n_plant, out_i.shape[0], now_s)
    if extra < 0:
        return False
    spoofed = spoof_bound(kinds, times, n_plant + extra + TICK_LOG_FRAMES, now_s)
    if spoofed > sp_i.shape[0]:
        return False
    extra += spoofed
    if log and lines:
        return g[G_POS] + (TICK_LOG_FRAMES + extra) * prefix.shape[0] <= buf.shape[0]
    return not log or g[G_POS] + TICK_LOG_FRAMES + extra <= lf_t.shape[0]


@jit
def _filtered(kinds: np.ndarray, times: np.ndarray, targets: np.ndarray,
              range_signal: np.ndarray, state: np.ndarray, tx_i: np.ndarray,
              tx_f: np.ndarray, keep_s: float, mt: np.ndarray, fs: np.ndarray,
              ints: np.ndarray, held_t: np.ndarray, held_i: np.ndarray, held_d: np.ndarray,
              hist_t: np.ndarray, hist_d: np.ndarray, hist_i: np.ndarray, hits: np.ndarray,
              in_i: np.ndarray, in_d: np.ndarray, in_t: np.ndarray, out_i: np.ndarray,
              out_d: np.ndarray, p_frames: np.ndarray, p_frow: np.ndarray, p_out: np.ndarray,
              n_plant: int, now_s: float) -> int:
    """The plant's ``n_plant`` frames of the tick (``p_frames``' rows of ``p_out``, each one's
    row in the filter's codec ``p_frow``) through the fault filter
    (:func:`tools.sim.fault_kernel.filter_tick` on the filter's arrays, as
    :meth:`tools.sim.faults.FaultInjector.process` puts them): into ``out_i``, ``out_d``;
    how many."""
    for f in range(n_plant):
        n = p_frames[f, 2] - p_frames[f, 1]
        in_i[f, 0] = p_frames[f, 0]
        in_i[f, 1] = n
        in_i[f, 2] = p_frow[f]
        in_d[f, :n] = p_out[p_frames[f, 1]:p_frames[f, 2]]
        in_t[f] = now_s
    return filter_tick(kinds, times, targets, range_signal, state, tx_i, tx_f, keep_s, mt, fs,
                       ints, held_t, held_i, held_d, hist_t, hist_d, hist_i, hits, in_i, in_d,
                       in_t, out_i, out_d, n_plant, now_s)


#: :func:`take_frame`'s results: not a call's frame, accepted, ignored, rejected
NOT_PLAIN, TOOK, IGNORED, REJECTED = -1, 0, 1, 2


@jit
def _rejected(g: np.ndarray, gf: np.ndarray, base: int, gf_last: int, code: int,
              frame_id: int, now_s: float) -> None:
    """A frame rejected by ``code`` (:data:`CALL_CODES`), counted in ``g``'s receiver block
    at ``base``, the last one's ID, code and time kept (Receiver._reject's)."""
    g[base + RX_REJECTED + code] += 1
    g[base + RX_LAST_ID] = frame_id
    g[base + RX_LAST_CODE] = code
    gf[gf_last] = now_s


@jit
def _routed(g: np.ndarray, gf: np.ndarray, base: int, gf_last: int, cf: np.ndarray,
            slot: int, frame_id: int, now_s: float) -> int:
    """:func:`take_frame` of a frame of none of the node's messages (``slot`` < 0)."""
    if slot == ROUTE_IGNORED:
        g[base + RX_IGNORED] += 1
        return IGNORED
    if slot == ROUTE_OWN:
        note_stranger(cf, True, now_s)
        _rejected(g, gf, base, gf_last, CODE_OWN_ID, frame_id, now_s)
        return REJECTED
    if slot == ROUTE_UNKNOWN:
        _rejected(g, gf, base, gf_last, CODE_UNKNOWN_ID, frame_id, now_s)
        return REJECTED
    return NOT_PLAIN


@jit
def _took(g: np.ndarray, gf: np.ndarray, base: int, gf_last: int, cf: np.ndarray,
          code: int, lost: int, stranger: bool, frame_id: int, now_s: float) -> int:
    """:func:`take_frame` after :func:`dbc.receive.receive_frame` gave ``code``, ``lost``,
    ``stranger`` (Receiver._committed's counts)."""
    g[base + RX_LOST] += lost
    if stranger:
        note_stranger(cf, False, now_s)
    if code != 0:
        _rejected(g, gf, base, gf_last, code, frame_id, now_s)
        return REJECTED
    g[base + RX_ACCEPTED] += 1
    return TOOK


@jit
def take_frame(tx_i: np.ndarray, rows: np.ndarray, lengths: np.ndarray,
               scratch: np.ndarray, values: np.ndarray, st: np.ndarray, route: np.ndarray,
               cf: np.ndarray, g: np.ndarray, gf: np.ndarray, base: int, gf_last: int,
               frame_id: int, data: np.ndarray, now_s: float) -> int:
    """One frame through a node's receive checks, as :meth:`dbc.receive.Receiver.receive`
    takes it (its slots' arrays; ``route``: the node's place of each ID,
    :meth:`LockstepTicks._routes`): a DBC frame for someone else ignored, one with the
    node's own ID or not in the DBC rejected (the first a stranger,
    :func:`dbc.receive.note_stranger` on ``cf``), a frame of one of its messages through
    :func:`dbc.receive.receive_frame` (frames lost, a second sender's evidence, a
    rejection); counted in ``g``'s receiver block at ``base``.  Returns :data:`TOOK`
    (accepted), :data:`IGNORED`, :data:`REJECTED` or :data:`NOT_PLAIN` (the diagnostic
    servers' IDs, SecOC's: not a call's).  (:func:`run_ticks` has its lines inline for
    the frames of every tick: a call with this many arrays costs.)"""
    slot = route[frame_id]
    if slot < 0:
        return _routed(g, gf, base, gf_last, cf, slot, frame_id, now_s)
    code, lost, stranger = receive_frame(tx_i, rows[slot], scratch[slot, :lengths[slot]],
                                         values[slot, :lengths[slot]], st[slot], data, now_s,
                                         now_s)
    if code == 0 and lost == 0 and not stranger:
        g[base + RX_ACCEPTED] += 1
        return TOOK
    return _took(g, gf, base, gf_last, cf, code, lost, stranger, frame_id, now_s)


@jit
def _held(cf: np.ndarray, cell: int, now_s: float, hold_s: float) -> bool:
    """A stranger (``cf``'s ``cell``) seen at most ``hold_s`` before ``now_s``: still held
    against it (EcuNode's ID conflict, PlantNode's distrust)."""
    last = cf[cell]
    return last == last and now_s - last <= hold_s


@jit
def _spoofed(kinds: np.ndarray, times: np.ndarray, spoof_i: np.ndarray,
             spoof_raw: np.ndarray, tx_i: np.ndarray, tx_f: np.ndarray, id_rows: np.ndarray,
             hits: np.ndarray, out_i: np.ndarray, out_d: np.ndarray, n_plant: int,
             t_ids: np.ndarray, t_seq: np.ndarray, t_out: np.ndarray, slow_out: np.ndarray,
             slow_lengths: np.ndarray, n_tcu: int, src_i: np.ndarray, src_d: np.ndarray,
             sp_i: np.ndarray, sp_d: np.ndarray, values: np.ndarray, now_s: float) -> int:
    """The third sender's frames of the tick (:func:`tools.sim.fault_kernel.spoof_tick`,
    as :meth:`tools.sim.faults.FaultInjector.inject` makes them) after the plant's frames
    put on the bus (``out_*``, ``n_plant``) and the TCU's (``n_tcu`` of ``t_seq``), into
    ``sp_i``, ``sp_d``; how many."""
    n = 0
    for f in range(n_plant):
        src_i[n, 0] = out_i[f, 0]
        src_i[n, 1] = out_i[f, 1]
        src_d[n, :out_i[f, 1]] = out_d[f, :out_i[f, 1]]
        n += 1
    for f in range(n_tcu):
        data = _tcu_frame(t_out, slow_out, slow_lengths, t_seq[f]) if t_seq[f] >= 0 \
            else t_out[0:0]  # (an authenticator: no SecOC in a call with faults)
        src_i[n, 0] = t_ids[f]
        src_i[n, 1] = data.shape[0]
        src_d[n, :data.shape[0]] = data
        n += 1
    return spoof_tick(kinds, times, spoof_i, spoof_raw, tx_i, tx_f, id_rows, hits, src_i,
                      src_d, n, sp_i, sp_d, values, now_s)


@jit
def put_back(s: np.ndarray, d: np.ndarray, mem: np.ndarray, p_tx_i: np.ndarray,
             t_st: np.ndarray, p_st: np.ndarray, t_scratch: np.ndarray, p_scratch: np.ndarray,
             t_values: np.ndarray, p_values: np.ndarray, g: np.ndarray, gf: np.ndarray,
             t_cf: np.ndarray, p_cf: np.ndarray,
             b_s: np.ndarray, b_d: np.ndarray, b_mem: np.ndarray, b_p_tx_i: np.ndarray,
             b_t_st: np.ndarray, b_p_st: np.ndarray, b_t_scratch: np.ndarray,
             b_p_scratch: np.ndarray, b_t_values: np.ndarray, b_p_values: np.ndarray,
             b_g: np.ndarray, b_gf: np.ndarray, b_t_cf: np.ndarray,
             b_p_cf: np.ndarray) -> None:
    """Every array :func:`run_ticks` changes back as it was at its call (``b_*``, the
    copies it took then): a tick that is not plain, or SecOC's check after the call
    (:meth:`LockstepTicks.run`) failing."""
    s[:] = b_s
    d[:] = b_d
    mem[:] = b_mem
    p_tx_i[p_tx_i.shape[0] - 1] = b_p_tx_i  # (the alive counters' row)
    t_st[:] = b_t_st
    p_st[:] = b_p_st
    t_scratch[:] = b_t_scratch
    p_scratch[:] = b_p_scratch
    t_values[:] = b_t_values
    p_values[:] = b_p_values
    g[:] = b_g
    gf[:] = b_gf
    t_cf[:] = b_t_cf
    p_cf[:] = b_p_cf


@jit
def run_ticks(
        steps: int, step_us: int, per_call: int,
        # the driver and the plant (drive_advance's arguments)
        s: np.ndarray, k: np.ndarray, kind: int, c: np.ndarray, d: np.ndarray, ts: np.ndarray,
        ys: np.ndarray, zs: np.ndarray, full_times: np.ndarray,
        # the plant's frames (pack_due) and where they go at the TCU
        p_tx_i: np.ndarray, p_tx_f: np.ndarray, p_out: np.ndarray, p_frames: np.ndarray,
        fast_ms: int, slow_ms: int, p_auth: np.ndarray,
        # the TCU: its memory, calibration, frames (step_pack), receiver
        mem: np.ndarray, calv: np.ndarray, t_tx_i: np.ndarray, t_tx_f: np.ndarray,
        t_out: np.ndarray, t_seq: np.ndarray, t_ids: np.ndarray,
        n_fast: int, codec_tx_i: np.ndarray,
        codec_tx_f: np.ndarray, slow_rows: np.ndarray, slow_lengths: np.ndarray,
        status_pos: np.ndarray, rxerr_pos: np.ndarray, autherr_pos: np.ndarray,
        slow_values: np.ndarray, slow_adds: np.ndarray, status_values: np.ndarray,
        rxerr_values: np.ndarray,
        autherr_values: np.ndarray, slow_out: np.ndarray,
        t_st: np.ndarray, t_scratch: np.ndarray, t_values: np.ndarray, t_rows: np.ndarray,
        t_lengths: np.ndarray, required: np.ndarray, in_rows: np.ndarray, in_pos: np.ndarray,
        # the plant's receiver and inputs
        p_st: np.ndarray, p_scratch: np.ndarray, p_values: np.ndarray, p_rows: np.ndarray,
        p_lengths: np.ndarray,
        request_row: int, torque_pos: int, active_pos: int, torque_scale: float,
        command_row: int, ratio_pos: int, neutral_pos: int, ratio_scale: float,
        # the sample rows (sample_row) and the log
        record: bool, tcu_sources: np.ndarray, scales: np.ndarray, table: np.ndarray,
        log: bool, buf: np.ndarray, channel: np.ndarray, offset_s: float, prefix: np.ndarray,
        lines: bool, lf_i: np.ndarray, lf_d: np.ndarray, lf_t: np.ndarray,
        # SecOC: the authenticators sent, for the call's end (_authenticator)
        sec: bool, zeros: np.ndarray, rec_i: np.ndarray, rec_d: np.ndarray, rec_t: np.ndarray,
        # the fault filter (filter_tick's arrays: CallFaults.args) and the TCU's routes
        f_kinds: np.ndarray, f_times: np.ndarray, f_targets: np.ndarray,
        f_range: np.ndarray, f_state: np.ndarray, f_tx_i: np.ndarray, f_tx_f: np.ndarray,
        f_keep: float, f_mt: np.ndarray, f_fs: np.ndarray, f_ints: np.ndarray,
        f_held_t: np.ndarray, f_held_i: np.ndarray, f_held_d: np.ndarray,
        f_hist_t: np.ndarray, f_hist_d: np.ndarray, f_hist_i: np.ndarray, f_hits: np.ndarray,
        f_in_i: np.ndarray, f_in_d: np.ndarray, f_in_t: np.ndarray, f_out_i: np.ndarray,
        f_out_d: np.ndarray, f_spoof_i: np.ndarray, f_spoof_raw: np.ndarray,
        f_id_rows: np.ndarray, f_src_i: np.ndarray, f_src_d: np.ndarray, f_sp_i: np.ndarray,
        f_sp_d: np.ndarray, f_values: np.ndarray, p_frow: np.ndarray,
        # each node's routes by ID and its strangers (Receiver.conflicts)
        t_route_id: np.ndarray, p_route_id: np.ndarray, t_cf: np.ndarray, p_cf: np.ndarray,
        # the glue, and the copies a tick that is not plain is put back from
        g: np.ndarray, gf: np.ndarray, mon: np.ndarray, mon_rows: np.ndarray,
        b_s: np.ndarray, b_d: np.ndarray, b_mem: np.ndarray, b_p_tx_i: np.ndarray,
        b_t_st: np.ndarray, b_p_st: np.ndarray, b_t_scratch: np.ndarray,
        b_p_scratch: np.ndarray, b_t_values: np.ndarray, b_p_values: np.ndarray,
        b_g: np.ndarray, b_gf: np.ndarray, b_t_cf: np.ndarray, b_p_cf: np.ndarray,
        t_us: int, max_ticks: int) -> int:
    """Up to ``max_ticks`` plain ticks after the one at ``t_us`` (each: the driver and
    ``steps`` plant steps of ``step_us``, the driver asked every ``per_call`` of them,
    then the tick); returns how many it ran, or ``-n - 1`` when
    tick ``n`` of the call was not plain: then every array is as it was at the call (the
    caller runs the ``n`` plain ticks again, the same, then that one in Python)."""
    counter_row = p_tx_i.shape[0] - 1
    state = 0
    # every array a tick changes, as at the call (a tick that is not plain puts them back)
    b_s[:] = s
    b_d[:] = d
    b_mem[:] = mem
    b_p_tx_i[:] = p_tx_i[counter_row]
    b_t_st[:] = t_st
    b_p_st[:] = p_st
    b_t_scratch[:] = t_scratch
    b_p_scratch[:] = p_scratch
    b_t_values[:] = t_values
    b_p_values[:] = p_values
    b_g[:] = g
    b_gf[:] = gf
    b_t_cf[:] = t_cf
    b_p_cf[:] = p_cf
    for done in range(max_ticks):
        start_us = t_us + done * CONTROL_PERIOD_US
        now_us = start_us + CONTROL_PERIOD_US
        tick_ms = now_us // 1000
        # not taken here: more room needed first
        if d[D_N_FULL] + steps // per_call > full_times.shape[0] \
                or (record and g[G_ROW] >= table.shape[0]) \
                or (log and lines and g[G_POS] + TICK_LOG_FRAMES * prefix.shape[0] > buf.shape[0]) \
                or (log and not lines and g[G_POS] + TICK_LOG_FRAMES > lf_t.shape[0]) \
                or (g[G_MONITOR_IN] == 1 and g[G_N_MONITOR] >= mon.shape[0]) \
                or (sec and g[G_N_SIGNED] + TICK_SIGNED > rec_t.shape[0]):
            return done
        # the fault filter (FaultInjector.process's), but where it would pass the frames
        # as they come; room for its frames first
        through = f_kinds.shape[0] > 0 and not filter_idle(f_kinds, f_times, f_keep, f_fs,
                                                            f_ints, now_us / 1e6)
        if through and not _filter_room(f_kinds, f_times, f_keep, f_fs, f_ints, f_held_t,
                                        f_hist_t, f_hist_i, f_hits, p_frames.shape[0],
                                        f_out_i, f_sp_i, log, lines, g, prefix, buf, lf_t,
                                        now_us / 1e6):
            return done
        plain = True
        at_us = start_us  # the driver asked every per_call steps (Driver.drive)
        while at_us < now_us:
            drive_advance(s, k, kind, c, d, ts, ys, zs, full_times, at_us / 1e6, per_call)
            at_us += per_call * step_us
        now_s = now_us / 1e6
        n_prefix = put_prefix(prefix, now_s + offset_s, channel) if log and lines else 0
        # the plant's frames (PlantNode.frames_due) to the TCU
        n_plant = pack_due(s, p_tx_i, p_tx_f, p_out, g[G_SLOW_SENT:G_SLOW_SENT + 1], fast_ms,
                           slow_ms, tick_ms)
        n_frames = n_plant
        if through:
            n_frames = _filtered(f_kinds, f_times, f_targets, f_range, f_state, f_tx_i,
                                 f_tx_f, f_keep, f_mt, f_fs, f_ints, f_held_t, f_held_i,
                                 f_held_d, f_hist_t, f_hist_d, f_hist_i, f_hits, f_in_i,
                                 f_in_d, f_in_t, f_out_i, f_out_d, p_frames, p_frow, p_out,
                                 n_plant, now_s)
        elif f_kinds.shape[0]:
            f_fs[F_LAST] = now_s  # (the filter idle: filter_idle)
        for f in range(n_frames):
            if through:
                frame_id = f_out_i[f, 0]
                data = f_out_d[f, :f_out_i[f, 1]]
            else:
                frame_id = p_frames[f, 0]
                data = p_out[p_frames[f, 1]:p_frames[f, 2]]
            if log:
                log_frame(buf, g, lines, prefix, n_prefix, lf_i, lf_d, lf_t, frame_id, data,
                          now_s)
            slot = t_route_id[frame_id]  # (take_frame's, inline)
            if slot < 0:
                got = _routed(g, gf, G_T_RX, GF_T_LAST_REJECT, t_cf, slot, frame_id, now_s)
            else:
                code, lost, stranger = receive_frame(
                    codec_tx_i, t_rows[slot], t_scratch[slot, :t_lengths[slot]],
                    t_values[slot, :t_lengths[slot]], t_st[slot], data, now_s, now_s)
                got = TOOK
                if code == 0 and lost == 0 and not stranger:
                    g[G_T_RX + RX_ACCEPTED] += 1
                else:
                    got = _took(g, gf, G_T_RX, GF_T_LAST_REJECT, t_cf, code, lost, stranger,
                                frame_id, now_s)
            # (SecOC: the TCU's receive checks took the frame at once, as they take it
            # with its authenticator right after it, nothing else between; not one they
            # reject: its authenticator is missing then)
            if got < 0 or (sec and got == REJECTED):
                plain = False
                break
            if sec:
                _authenticator(buf, g, log, lines, prefix, n_prefix, lf_i, lf_d, lf_t,
                               p_auth[f], zeros, rec_i, rec_d, rec_t, 0, p_frames[f, 0], data,
                               now_s)
        # the TCU's tick (EcuNode.tick): inputs, the step and its frames
        if plain:
            counter = max(g[G_FAST] + 1, np.int64(np.rint(now_s / CONTROL_PERIOD_S)))
            g[G_FAST] = counter
            g[G_TIMEOUTS] += supervise(t_st, now_s)  # (Receiver.update)
            # (no limp-home request: no bench frame) a stranger seen lately
            load_inputs(mem, t_values, in_rows, in_pos, t_st, required, now_s, g[G_FORCE],
                        g[G_PROBABILITY], 0, _held(t_cf, CF_LAST, now_s, ID_CONFLICT_HOLD_S))
            step_pack(mem, calv, t_tx_i, t_tx_f, t_out, counter)
            state = mem[MEM.outputs + OUT.tcu_state]
            g[G_STATE_TICKS + state] += 1
            implausible = mem[MEM.outputs + OUT.implausible]
            if implausible != g[G_IMPLAUSIBLE]:  # the faults counted as they come on
                rising = implausible & ~g[G_IMPLAUSIBLE]
                for bit in range(len(PLAUSIBILITY_NAMES)):
                    if rising >> bit & 1:
                        g[G_PLAUSIBLE + bit] += 1
                g[G_IMPLAUSIBLE] = implausible
            # a frame with one of its own IDs from someone else lately: reported at once
            conflict = _held(t_cf, CF_OWN_LAST, now_s, ID_CONFLICT_HOLD_S)
            report_now = conflict and g[G_ID_CONFLICT] == 0
            g[G_ID_CONFLICT] = 1 if conflict else 0
            g[G_CONFLICT_NOW] = g[G_ID_CONFLICT]
            if report_now and gf[GF_REPORTED] != gf[GF_REPORTED]:
                gf[GF_REPORTED] = now_s
            if state == RUN:  # the engine-protection monitor's enable condition
                if gf[GF_RUN_SINCE] != gf[GF_RUN_SINCE]:
                    gf[GF_RUN_SINCE] = now_s
                if now_s - gf[GF_RUN_SINCE] >= dtcm.PROTECTION_ENABLE_S:
                    g[G_TESTED] = 1
                    target = mem[MEM.outputs + OUT.target_ratio_raw]
                    if target > mem[MEM.outputs + OUT.ratio_limit_max_raw] or \
                            target < mem[MEM.outputs + OUT.ratio_limit_min_raw]:
                        g[G_SEEN] = 1
            else:
                gf[GF_RUN_SINCE] = np.nan
            g[G_MONITOR_IN] -= 1
            if g[G_MONITOR_IN] == 0:  # a monitor period's end: what it looks at, recorded
                row = mon[g[G_N_MONITOR]]  # (EcuNode.monitor_period after the call)
                row[MON_NOW] = now_s
                row[MON_TESTED] = g[G_TESTED]
                row[MON_CLAMPED] = g[G_SEEN]
                for j in range(mon_rows.shape[0]):
                    row[MON_LAST + j] = t_st[mon_rows[j], ST_LAST_TIME]
                for j in range(MEM.target_history - MEM.inputs):
                    row[MON_MEM + j] = mem[MEM.inputs + j]
                for j in range(N_CODES):
                    row[MON_COUNTS + j] = g[G_REJECTED + j]
                for j in range(len(PLAUSIBILITY_NAMES)):
                    row[MON_PLAUSIBLE + j] = g[G_PLAUSIBLE + j]
                row[MON_CONFLICT] = g[G_ID_CONFLICT]
                g[G_N_MONITOR] += 1
                g[G_TESTED] = 0
                g[G_SEEN] = 0
                g[G_MONITOR_IN] = dtcm.MONITOR_TICKS
            # the 100 ms frames (EcuNode._slow_message: the codec's raw packer), at once
            # with a conflict
            n_tcu = n_fast  # the step's frames (with SecOC each secured one's authenticator)
            if g[G_TICKS] % g[G_SLOW_EVERY] == 0 or report_now:
                g[G_STATUS_COUNTER] += 1
                g[G_RXERR_COUNTER] += 1
                for i in range(N_STATUS):
                    status_values[status_pos[i]] = _slow_value(slow_values, slow_adds, g, i)
                for i in range(N_RXERR):
                    rxerr_values[rxerr_pos[i]] = _slow_value(slow_values, slow_adds, g,
                                                             N_STATUS + i)
                slow_out[:] = 0
                pack_frame(codec_tx_i, codec_tx_f, slow_rows[0], status_values,
                           g[G_STATUS_COUNTER], slow_out[0:slow_lengths[0]], False)
                pack_frame(codec_tx_i, codec_tx_f, slow_rows[1], rxerr_values,
                           g[G_RXERR_COUNTER], slow_out[8:8 + slow_lengths[1]], False)
                if slow_rows.shape[0] > 2:  # SecOC's TCU_AuthErrors
                    g[G_AUTHERR_COUNTER] += 1
                    for i in range(autherr_pos.shape[0]):
                        autherr_values[autherr_pos[i]] = slow_values[N_STATUS + N_RXERR + i]
                    pack_frame(codec_tx_i, codec_tx_f, slow_rows[2], autherr_values,
                               g[G_AUTHERR_COUNTER], slow_out[16:16 + slow_lengths[2]], False)
                n_tcu = t_seq.shape[0]
            g[G_TICKS] += 1
            # its frames in their send order (t_seq: a frame of _tcu_frame, or -k - 1 the
            # authenticator of step frame k), logged, then to the plant
            if log:
                for f in range(n_tcu):
                    if t_seq[f] >= 0:
                        log_frame(buf, g, lines, prefix, n_prefix, lf_i, lf_d, lf_t, t_ids[f],
                                  _tcu_frame(t_out, slow_out, slow_lengths, t_seq[f]), now_s)
                    else:
                        _authenticator(buf, g, log, lines, prefix, n_prefix, lf_i, lf_d, lf_t,
                                       t_ids[f], zeros, rec_i, rec_d, rec_t, 1, t_ids[f - 1],
                                       _tcu_frame(t_out, slow_out, slow_lengths, -t_seq[f] - 1),
                                       now_s)
            elif sec:
                for f in range(n_tcu):
                    if t_seq[f] < 0:
                        _authenticator(buf, g, log, lines, prefix, n_prefix, lf_i, lf_d, lf_t,
                                       t_ids[f], zeros, rec_i, rec_d, rec_t, 1, t_ids[f - 1],
                                       _tcu_frame(t_out, slow_out, slow_lengths, -t_seq[f] - 1),
                                       now_s)
            # a third sender's frames (the filter's spoof faults: FaultInjector.inject's)
            n_spoof = 0
            if through:
                n_spoof = _spoofed(f_kinds, f_times, f_spoof_i, f_spoof_raw, f_tx_i, f_tx_f,
                                   f_id_rows, f_hits, f_out_i, f_out_d, n_frames, t_ids, t_seq,
                                   t_out, slow_out, slow_lengths, n_tcu, f_src_i, f_src_d,
                                   f_sp_i, f_sp_d, f_values, now_s)
                if log:
                    for f in range(n_spoof):
                        log_frame(buf, g, lines, prefix, n_prefix, lf_i, lf_d, lf_t,
                                  f_sp_i[f, 0], f_sp_d[f, :f_sp_i[f, 1]], now_s)
            for f in range(n_tcu):
                if t_seq[f] < 0:  # an authenticator: its frame was taken at once (above)
                    continue
                slot = p_route_id[t_ids[f]]  # (take_frame's, inline)
                if slot < 0:
                    got = _routed(g, gf, G_P_RX, GF_P_LAST_REJECT, p_cf, slot, t_ids[f], now_s)
                else:
                    code, lost, stranger = receive_frame(
                        codec_tx_i, p_rows[slot], p_scratch[slot, :p_lengths[slot]],
                        p_values[slot, :p_lengths[slot]], p_st[slot],
                        _tcu_frame(t_out, slow_out, slow_lengths, t_seq[f]), now_s, now_s)
                    got = TOOK
                    if code == 0 and lost == 0 and not stranger:
                        g[G_P_RX + RX_ACCEPTED] += 1
                    else:
                        got = _took(g, gf, G_P_RX, GF_P_LAST_REJECT, p_cf, code, lost,
                                    stranger, t_ids[f], now_s)
                if got < 0 or (sec and got == REJECTED):
                    plain = False
                    break
            # the third sender's frames reach the plant, then the TCU
            for f in range(n_spoof):
                data = f_sp_d[f, :f_sp_i[f, 1]]
                if take_frame(codec_tx_i, p_rows, p_lengths, p_scratch, p_values, p_st,
                              p_route_id, p_cf, g, gf, G_P_RX, GF_P_LAST_REJECT, f_sp_i[f, 0],
                              data, now_s) < 0:
                    plain = False
            for f in range(n_spoof):
                data = f_sp_d[f, :f_sp_i[f, 1]]
                if take_frame(codec_tx_i, t_rows, t_lengths, t_scratch, t_values, t_st,
                              t_route_id, t_cf, g, gf, G_T_RX, GF_T_LAST_REJECT, f_sp_i[f, 0],
                              data, now_s) < 0:
                    plain = False
        if not plain:  # this tick is Python's: every array back as it was at the call
            put_back(s, d, mem, p_tx_i, t_st, p_st, t_scratch, p_scratch, t_values, p_values,
                     g, gf, t_cf, p_cf, b_s, b_d, b_mem, b_p_tx_i, b_t_st, b_p_st,
                     b_t_scratch, b_p_scratch, b_t_values, b_p_values, b_g, b_gf, b_t_cf,
                     b_p_cf)
            return -done - 1
        # the plant takes the TCU's frames up (PlantNode.apply_inputs: not trusted while
        # a stranger was seen lately)
        trusted = not _held(p_cf, CF_LAST, now_s, CONFLICT_HOLD_S)
        if not trusted:
            g[G_UNTRUSTED] += 1
            if gf[GF_UNTRUSTED_FIRST] != gf[GF_UNTRUSTED_FIRST]:
                gf[GF_UNTRUSTED_FIRST] = now_s
        flags = take_up(s, p_st, p_values, request_row, torque_pos, active_pos, torque_scale,
                        command_row, ratio_pos, neutral_pos, ratio_scale, trusted, now_s)
        g[G_REQUESTING] = flags & 1
        g[G_COMMANDING] = flags >> 1
        if record:
            sample_row(s, PLANT_SOURCES, mem, tcu_sources, scales, table, g[G_ROW], now_s)
            g[G_ROW] += 1
    return max_ticks


def _nan(value: float | None) -> float:
    return np.nan if value is None else value


def _none(value: float) -> float | None:
    return None if value != value else float(value)


class CallFaults:
    """A call's share of the fault filter: its arrays (the kernels' ``f_*`` arguments:
    :meth:`tools.sim.faults.FaultInjector.tables`, the same the filter's own ``process``
    runs on), its codec's row of each plant frame, and copies of what a call changes,
    to put back a call that is undone; ``filter`` None: none (no filter, or SecOC's runs).
    The filter's arrays are made anew when it needs more room (``version``): the calls
    are bound again then."""

    def __init__(self, frame_filter: Any, frame_ids: list[int]) -> None:
        self.filter = frame_filter if hasattr(frame_filter, "call_ticks") else None
        self.frame_ids = frame_ids
        self.version = -1
        self.args: tuple[Any, ...] = ()
        self._kept: tuple[np.ndarray, ...] = ()
        self._copies: tuple[np.ndarray, ...] = ()
        self.bind()

    def bind(self) -> bool:
        """The arguments from the filter's arrays as they are now; whether they changed."""
        f = self.filter
        if f is None:
            if self.args:
                return False
            z_i, z_f = np.zeros((0, 3), dtype=np.int64), np.zeros((0, 3))
            table: tuple[Any, ...] = (
                np.zeros(0, dtype=np.int64), z_f, z_i, np.zeros(1, dtype=np.int64),
                np.zeros((0, 3), dtype=np.int64), np.zeros((1, 1), dtype=np.int64),
                np.zeros((1, 1)), 0.0, np.zeros(625, dtype=np.int64), np.zeros(2),
                np.zeros(1, dtype=np.int64), np.zeros(1), np.zeros((1, 2), dtype=np.int64),
                np.zeros((1, 8), dtype=np.uint8), np.zeros((1, 1)),
                np.zeros((1, 1, 9), dtype=np.uint8), np.zeros((1, 2), dtype=np.int64),
                np.zeros(0, dtype=np.int64))
            z_2, z_d = np.zeros((0, 2), dtype=np.int64), np.zeros((0, 8), dtype=np.uint8)
            frames: tuple[Any, ...] = (z_i, z_d, np.zeros(0), z_i, z_d, z_2,
                                       np.zeros((0, 1), dtype=np.int64),
                                       np.zeros(1, dtype=np.int64), z_2, z_d, z_2, z_d,
                                       np.zeros(1))
            rows = np.zeros(len(self.frame_ids), dtype=np.int64)
        else:
            if f.version == self.version:
                return False
            self.version = f.version
            table = f.tables()
            frames = (f.in_i, f.in_d, f.in_t, f.out_i, f.out_d, f.spoof_i, f.spoof_raw,
                      f.id_rows, f.src_i, f.src_d, f.sp_i, f.sp_d, f.values)
            rows = np.array([f.codec.row[i] for i in self.frame_ids], dtype=np.int64)
            self._kept = f.kept()
            self._copies = tuple(a.copy() for a in self._kept)
        self.args = (*table, *frames, rows)
        return True

    def take(self) -> None:
        """Before a call: what it may change, copied."""
        for kept, copy in zip(self._kept, self._copies, strict=True):
            np.copyto(copy, kept)

    def undo(self) -> None:
        """A call undone: what it changed, back as it was at its start (the history's
        rings were only appended to: their indexes are among these)."""
        for kept, copy in zip(self._kept, self._copies, strict=True):
            np.copyto(kept, copy)

    def put(self) -> None:
        """After the call: the frames each fault took, changed or added, counted."""
        if self.filter is not None:
            self.filter.count_hits()


class CallLog:
    """A call's log (:func:`log_frame`): with a :class:`tools.logio.recorder.CandumpRecorder`
    the candump -L lines, in a byte buffer (written as text after the call); with a
    :class:`~tools.logio.recorder.WriterRecorder` (python-can's writers: asc, blf, ...)
    the frames' rows, each handed to the recorder after the call as the frame the node
    would have sent (``make_frame``), in send order, as the python-can lane taps them."""

    #: ticks a call logs at most (then it returns, and is called again)
    TICKS = 2048

    def __init__(self, recorder: Any, make_frame: Any) -> None:
        self.recorder, self.make_frame = recorder, make_frame
        self.lines = recorder is None or hasattr(recorder, "write_text")
        channel = np.frombuffer(
            (getattr(recorder, "channel", "") if recorder is not None else "").encode("ascii"),
            dtype=np.uint8)
        # a line's room: "(TS) " (TS from 2**20 s on: at most 16 + 7 digits), the channel,
        # " ID#", 8 bytes' digits, " R\n"
        line = 26 + channel.shape[0] + 5 + 16 + 3
        on = recorder is not None
        self.buf = np.zeros(self.TICKS * TICK_LOG_FRAMES * line if on and self.lines else 0,
                            dtype=np.uint8)
        rows = self.TICKS * TICK_LOG_FRAMES if on and not self.lines else 1
        self.lf_i = np.zeros((rows, 2), dtype=np.int64)
        self.lf_d = np.zeros((rows, 8), dtype=np.uint8)
        self.lf_t = np.zeros(rows)
        #: the kernels' log arguments (``log`` ... ``lf_t``)
        self.args = (on, self.buf, channel, recorder.offset if on else 0.0,
                     np.zeros(line, dtype=np.uint8), self.lines, self.lf_i, self.lf_d,
                     self.lf_t)

    def put_data(self, at: list[int], data: list[bytes]) -> None:
        """Frames' 8 bytes (SecOC's authenticators) where :func:`log_frame` left them."""
        if not at:
            return
        if self.lines:  # each one's 16 hex digits into its line
            digits = np.frombuffer(b"".join(data).hex().upper().encode("ascii"),
                                   dtype=np.uint8).reshape(len(at), 16)
            self.buf[np.array(at)[:, None] + np.arange(16)] = digits
        else:
            self.lf_d[np.array(at)] = np.frombuffer(b"".join(data), dtype=np.uint8
                                                    ).reshape(len(at), 8)

    def write(self, end: int, frames: int) -> None:
        """The call's log to the recorder (``end``: ``G_POS`` after the call)."""
        if self.recorder is None or not end:
            return
        if self.lines:
            self.recorder.write_text(self.buf[:end].tobytes().decode("ascii"), frames)
            return
        make, data = self.make_frame, self.lf_d[:end].tobytes()
        self.recorder.write_all([
            make(now_s, frame_id, False, bytearray(data[8 * k:8 * k + length]))
            for k, (frame_id, length), now_s in zip(range(end), self.lf_i[:end].tolist(),
                                                    self.lf_t[:end].tolist(), strict=True)])


class LockstepTicks:
    """:func:`run_ticks` on one SIL run's nodes: :meth:`run` copies the nodes' Python
    fields in, runs the plain ticks, and copies them back (and the log's bytes out)."""

    def __init__(self, plant_node: Any, tcu: Any, driver: Any, sampler: Any,
                 recorder: Any, steps_per_tick: int, steps_per_call: int,
                 frame_filter: Any = None) -> None:
        self.plant_node, self.tcu, self.driver = plant_node, tcu, driver
        self.sampler = sampler
        self.steps = steps_per_tick
        self.per_call = steps_per_call
        self.step_us = CONTROL_PERIOD_US // steps_per_tick
        codec = tcu.codec
        plant, t_rx, p_rx = plant_node.plant, tcu.rx, plant_node.rx
        self.t_rx, self.p_rx = t_rx, p_rx
        frames = np.array(plant_node._frames, dtype=np.int64)
        t_routes = self._routes(t_rx, tcu._routed)
        #: SecOC: both nodes authenticate their frames (each its own freshness values)
        self.sec = tcu.secoc is not None
        if self.sec != (plant_node.secoc is not None) or (self.sec and (t_routes[frames[:, 0]] < 0).any()):
            raise ValueError("SecOC on one node only, or a secured frame the other ignores")
        auth_of = tcu.secoc.auth_of if self.sec else {}
        self.p_auth = np.array([auth_of[i].frame_id if i in auth_of else -1
                                for i in frames[:, 0].tolist()], dtype=np.int64)
        slow = [tcu._status, tcu._rx_errors] + ([tcu._auth_errors] if self.sec else [])
        slow_specs = [codec.by_id[frame[0]] for frame in slow]
        # the TCU's frames in their send order (EcuNode.tick): the step's, each secured one
        # followed by its authenticator (-k - 1: step frame k's), then the 100 ms frames
        seq: list[int] = []
        ids: list[int] = []
        for k, frame_id in enumerate(tcu._frame_ids):
            seq.append(k)
            ids.append(frame_id)
            if frame_id in auth_of:
                seq.append(-k - 1)
                ids.append(auth_of[frame_id].frame_id)
        self.n_fast = len(seq)
        seq += [3 + j for j in range(len(slow_specs))]
        ids += [spec.frame_id for spec in slow_specs]
        self.t_seq = np.array(seq, dtype=np.int64)
        self.t_ids = np.array(ids, dtype=np.int64)
        self.t_slots = list(t_rx.slots.values())
        self.p_slots = list(p_rx.slots.values())
        request, command = p_rx.slot("TCU_EngineRequest"), p_rx.slot("TCU_Command")
        self.g = np.zeros(G_SIZE, dtype=np.int64)
        assert len(tcu._timeout_slots) == MON_MEM - MON_LAST
        #: the monitor periods ended in a call (:data:`MON_NOW` ...)
        self.mon = np.zeros((MONITOR_ROWS, MON_SIZE))
        self.slow_values = np.zeros(N_SLOW_VALUES, dtype=np.int64)
        #: the call's counts each 100 ms value adds up (_slow_value)
        self.slow_adds = np.full((N_SLOW_VALUES, 2), -1, dtype=np.int64)
        at = {reason: G_REJECTED + code for code, reason in CALL_CODES.items()}
        adds = {"RxTimeoutCount": (G_TIMEOUTS,), "IdConflict": (G_CONFLICT_NOW,),
                "RxCrcErrorCount": (at["crc"],), "RxUnknownIdCount": (at["unknown_id"],),
                # (a stale frame is an alive-counter error: EcuNode.tick)
                "RxCounterErrorCount": (at["counter"], at["stale"]),
                "RxLengthErrorCount": (at["length"],), "RxRangeErrorCount": (at["range"],)}
        for i, name in enumerate(STATUS + RX_ERRORS + AUTH_ERRORS):
            for j, cell in enumerate(adds.get(name, ())):
                self.slow_adds[i, j] = cell
        self.gf = np.zeros(GF_SIZE)
        # the fault filter's faults in the calls (not with SecOC: a loss may take an
        # authenticator's frame, a frame changed leaves its authenticator unmatched)
        self.faults = CallFaults(None if self.sec else frame_filter, frames[:, 0].tolist())
        #: the filter whose faults the calls apply, None: none
        self.fault_filter = self.faults.filter
        #: SecOC: the authenticators a call sent (_authenticator), signed after it
        n_rec = 2048 * TICK_SIGNED if self.sec else 1
        self.rec_i = np.zeros((n_rec, 4), dtype=np.int64)
        self.rec_d = np.zeros((n_rec, 8), dtype=np.uint8)
        self.rec_t = np.zeros(n_rec)
        self.log = CallLog(recorder, plant_node.make_frame)
        d = driver
        core = tcu.core
        lengths = [np.array([len(s.spec.signals) for s in slots], dtype=np.int64)
                   for slots in (self.t_slots, self.p_slots)]
        rows = [np.array([s.row for s in slots], dtype=np.int64)
                for slots in (self.t_slots, self.p_slots)]
        #: the arrays run_ticks changes, and its copies of them as at its call
        self._changed = (plant.state, d.state, core.mem, plant_node._tx_i, t_rx.st, p_rx.st,
                         t_rx.scratch, p_rx.scratch, t_rx.values, p_rx.values, self.g, self.gf,
                         t_rx.conflicts, p_rx.conflicts)
        self._backups = (plant.state.copy(), d.state.copy(), core.mem.copy(),
                         plant_node._tx_i[-1].copy(), t_rx.st.copy(), p_rx.st.copy(),
                         t_rx.scratch.copy(), p_rx.scratch.copy(), t_rx.values.copy(),
                         p_rx.values.copy(), self.g.copy(), self.gf.copy(),
                         t_rx.conflicts.copy(), p_rx.conflicts.copy())
        #: SecOC's check after a call failed once (the rest of the run in Python)
        self.sec_failed = False
        self._fixed_head = (plant.state, plant.data, d.kind, d.consts, d.state, d.ts, d.ys, d.zs)
        self._fixed_tail = (
            plant_node._tx_i, plant_node._tx_f, plant_node._out, frames,
            plant_node._fast_period_ms, plant_node._slow_period_ms, self.p_auth,
            core.mem, core.calv, tcu._tx_i, tcu._tx_f, tcu._frames, self.t_seq, self.t_ids,
            self.n_fast, codec.tx_i, codec.tx_f,
            np.array([codec.row[spec.frame_id] for spec in slow_specs], dtype=np.int64),
            np.array([spec.length for spec in slow_specs], dtype=np.int64),
            *(np.array(frame[2], dtype=np.int64) for frame in slow),
            *(() if self.sec else (np.zeros(0, dtype=np.int64),)),
            self.slow_values, self.slow_adds,
            *(np.zeros(len(spec.signals)) for spec in slow_specs),
            *(() if self.sec else (np.zeros(1),)),
            np.zeros(24, dtype=np.uint8),
            t_rx.st, t_rx.scratch, t_rx.values, rows[0], lengths[0], t_rx.required_rows,
            tcu.input_rows, tcu.input_positions,
            p_rx.st, p_rx.scratch, p_rx.values, rows[1], lengths[1],
            request.index, plant_node._torque_index, plant_node._active_index,
            plant_node._torque_scale,
            command.index, plant_node._ratio_index, plant_node._neutral_index,
            plant_node._ratio_scale,
            sampler.writer is not None, sampler.tcu_sources, sampler.scales, sampler.table,
            *self.log.args,
            self.sec, np.zeros(8, dtype=np.uint8), self.rec_i, self.rec_d, self.rec_t)
        #: ... the fault filter's arguments between (CallFaults.args), then each node's
        #: routes by ID and strangers ...
        self._routes_cf = (t_routes, self._routes(p_rx, ()),
                           t_rx.conflicts, p_rx.conflicts)
        self._fixed_end = (
            self.g, self.gf, self.mon,
            np.array([slot.index for _, slot in tcu._timeout_slots], dtype=np.int64),
            *self._backups)
        self._call: Any = None
        self._full_times: Any = None
        #: ticks run by :func:`run_ticks` so far, and calls it put back (a tick not plain)
        self.ticks_run = 0
        self.calls_undone = 0

    @staticmethod
    def _routes(rx: Any, routed: Any) -> np.ndarray:
        """Each 11-bit ID's place at a node (its receiver ``rx``; ``routed``: the IDs it
        hands to its diagnostic servers before the receiver): its slot's row,
        :data:`ROUTE_IGNORED` (a DBC frame not addressed to it), :data:`ROUTE_UNKNOWN`
        (not in the DBC: ``unknown_id``), :data:`ROUTE_OWN` (one of its own IDs, from
        someone else: ``own_id``), or :data:`ROUTE_NOT_PLAIN` (the servers' IDs, SecOC's
        authenticators: not a call's)."""
        route = np.full(2048, ROUTE_UNKNOWN, dtype=np.int64)
        for frame_id in rx.codec.by_id:
            route[frame_id] = ROUTE_IGNORED
        for frame_id in rx.own_ids:
            route[frame_id] = ROUTE_OWN
        for frame_id in (*routed, *rx._auth_slot):
            route[frame_id] = ROUTE_NOT_PLAIN
        for frame_id, slot in rx.slots.items():
            route[frame_id] = slot.index
        return route

    def usable(self, t_us: int) -> bool:
        """The nodes are in a state whose plain ticks :func:`run_ticks` takes after the
        tick at ``t_us``: the TCU's diagnostic servers idle, no XCP; in bench mode no
        bench frame fresh (none arrives in a plain tick, so none is until the call ends);
        with SecOC no frame waiting for its authenticator."""
        tcu, t_rx, p_rx = self.tcu, self.t_rx, self.p_rx
        now_s = (t_us + CONTROL_PERIOD_US) / 1e6  # (as the SIL's loop computes it)
        return (tcu.uds.idle
                and not tcu.xcp.pending and not tcu.xcp.daq_running
                and not (tcu.bench_mode and t_rx.is_fresh("TESTER_Bench", now_s))
                and not (self.sec and (self.sec_failed or any(
                    slot.pending for rx in (t_rx, p_rx) for slot in rx.slots.values()))))

    def _sign(self, n: int) -> bool:
        """SecOC after a call: the ``n`` authenticators it sent, in send order, signed by
        their sender's :class:`dbc.secoc.SecOc` (:meth:`~dbc.secoc.SecOc.sign`, the
        python-can lane's call) and verified by the receiver as it verifies them there
        (:meth:`dbc.receive.Receiver.authenticated`, its Authentic PDU waiting for it, as
        the kernel's receive checks took it); their data into their log lines.  False
        when one fails (its receiver rejects it: not a plain tick, the nodes' keys
        differ), with the nodes' SecOC state as it was (the caller puts the call back)."""
        ends = ((self.plant_node.secoc, self.t_rx), (self.tcu.secoc, self.p_rx))
        # what the signing and verifying change, to put back if one fails
        sent = [dict(secoc._tx_fv) for secoc, _ in ends]
        secured = [slot for _, rx in ends for slot in rx.slots.values() if slot.secured]
        accepted_fv = [slot.last_fv for slot in secured]
        rejected = [(replace(rx.counts), rx.last_reject) for _, rx in ends]
        data = self.rec_d[:n].tobytes()
        written: list[bytes] = []
        at: list[int] = []
        for k, (sender, frame_id, pos, length), now_s in zip(
                range(n), self.rec_i[:n].tolist(), self.rec_t[:n].tolist(), strict=True):
            payload = data[8 * k:8 * k + length]
            secoc, rx = ends[sender]
            auth_id, auth = secoc.sign(frame_id, payload, now_s)
            slot = rx.slots[frame_id]
            entry = [now_s, payload, payload[1] & 0x0F, False, None, now_s]
            slot.pending.append(entry)
            if rx.authenticated(auth_id, auth, now_s) is not entry or slot.pending:
                for (secoc, rx), fvs, (counts, last) in zip(ends, sent, rejected, strict=True):
                    secoc._tx_fv = fvs
                    vars(rx.counts).update(vars(counts))
                    rx.last_reject = last
                for slot, fv in zip(secured, accepted_fv, strict=True):
                    slot.last_fv = fv
                    slot.pending.clear()
                return False
            if pos >= 0:
                written.append(auth)
                at.append(pos)
        self.log.put_data(at, written)
        return True

    def _monitor_periods(self, n: int, counts: tuple[int, ...],
                         plausible: list[int]) -> None:
        """The ``n`` monitor periods a call ended, in order, from what it recorded
        (``counts``, ``plausible``: the TCU's monitor counts and plausibility counts at
        the call's start; each row has the call's own since).  A period whose results
        are the last period's, on a DTC memory that settled on them, changes nothing
        and is not gone through (:meth:`ecu.dtc.DtcMemory.repeats`): from a call's third
        period on, one with the same engine-protection flags, timeouts and plausibility
        bits as the period before, where neither saw a count move (the monitors look at
        the counts' moves: a period's first is to the one before the call), and every
        plant message received (one never received fails by the TCU's time up)."""
        if not n:
            return
        tcu, dtc = self.tcu, self.tcu.dtc
        rows = self.mon[:n]
        n_in = MEM.outputs - MEM.inputs
        code_of = {reason: code for code, reason in CALL_CODES.items()}
        # each period's monitor counts (EcuNode.monitor_counts' order) and plausibility
        # counts: the call's start's plus the call's own
        adds = rows[:, MON_COUNTS:MON_COUNTS + N_CODES]
        cells = [[code_of["crc"]], [code_of["counter"], code_of["stale"]],
                 [code_of["length"]], [code_of["range"]], [], [], []]
        seen_counts = np.array(counts, dtype=np.int64) + np.stack(
            [adds[:, cell].sum(axis=1) if cell else np.zeros(n) for cell in cells],
            axis=1).astype(np.int64)
        seen_plausible = np.array(plausible, dtype=np.int64) \
            + rows[:, MON_PLAUSIBLE:MON_CONFLICT].astype(np.int64)
        moved = np.ones(n, dtype=bool)  # a count moved in the period (the first: unknown)
        moved[1:] = (np.diff(seen_counts, axis=0) != 0).any(axis=1) \
            | (np.diff(seen_plausible, axis=0) != 0).any(axis=1)
        last = rows[:, MON_LAST:MON_MEM]
        timeout_s = np.array([slot.timeout_s for _, slot in tcu._timeout_slots])
        # what else the monitors look at: the flags, the ID conflict (the node's, the
        # step's input), each message timed out (none never received), the plausibility
        # bits
        key = np.concatenate([
            rows[:, [MON_TESTED, MON_CLAMPED, MON_CONFLICT, MON_MEM + IN.id_conflict]],
            rows[:, MON_NOW:MON_NOW + 1] - last > timeout_s,
            np.isneginf(last),
            rows[:, MON_MEM + n_in + OUT.implausible:MON_MEM + n_in + OUT.implausible + 1]],
            axis=1)
        same = np.zeros(n, dtype=bool)
        same[2:] = ~moved[2:] & ~moved[1:-1] & (key[2:] == key[1:-1]).all(axis=1) \
            & ~np.isneginf(last[2:]).any(axis=1)
        for k, row in enumerate(rows.tolist()):  # in order
            if same[k] and dtc.repeats():
                dtc.maybe_save(row[MON_NOW])
                continue
            mem = np.array(row[MON_MEM:MON_COUNTS], dtype=np.int64)
            tcu.monitor_period(row[MON_NOW], bool(row[MON_CONFLICT]), MonitorSeen(
                mem[:n_in], mem[n_in:], row[MON_LAST:MON_MEM],
                bool(row[MON_TESTED]), bool(row[MON_CLAMPED]),
                tuple(seen_counts[k].tolist()), tuple(seen_plausible[k].tolist())))

    def run(self, t_us: int, max_ticks: int) -> int:
        """Up to ``max_ticks`` plain ticks after the tick at ``t_us`` (done); how many ran."""
        tcu, plant_node, g = self.tcu, self.plant_node, self.g
        if max_ticks <= 0 or t_us % CONTROL_PERIOD_US or not self.usable(t_us):
            return 0  # (a call starts after a tick: a driver asked every step is between)
        d = self.driver
        calls = self.steps // self.per_call
        if d.state[D_N_FULL] + calls > len(d.full_times):  # room for a tick's (Driver.drive)
            d.reserve(calls)
        # (the driver's reserve() grew its array, the filter needed more room)
        if self.faults.bind() or self._full_times is not d.full_times:
            self._full_times = d.full_times
            self._call = bound(run_ticks, self.steps, self.step_us, self.per_call,
                               *self._fixed_head, d.full_times, *self._fixed_tail,
                               *self.faults.args, *self._routes_cf, *self._fixed_end,
                               rest=(0, 0))
        # (the per-call counts start at 0)
        g[:] = 0
        g[G_FAST], g[G_TICKS], g[G_MONITOR_IN], g[G_SLOW_EVERY] = \
            tcu._fast_counter, tcu.ticks, tcu._monitor_in, tcu._slow_every
        g[G_TESTED], g[G_SEEN] = tcu._protection_tested, tcu._protection_seen
        g[G_FORCE], g[G_PROBABILITY] = tcu.force_mode, tcu.probability_raw
        g[G_IMPLAUSIBLE], g[G_ID_CONFLICT] = tcu._implausible, tcu._id_conflict
        g[G_ROW], g[G_SLOW_SENT] = self.sampler.rows, plant_node._slow_sent
        g[G_STATUS_COUNTER], g[G_RXERR_COUNTER] = tcu._status[3][0], tcu._rx_errors[3][0]
        g[G_AUTHERR_COUNTER] = tcu._auth_errors[3][0] if self.sec else 0
        g[G_STATE_TICKS:G_STATE_TICKS + 4] = tcu.state_ticks
        self.faults.take()
        c = self.t_rx.counts
        self.slow_values[:] = (tcu.overruns, tcu.deadline_misses, c.timeouts,
                               int(tcu.bench_mode), 0,  # (the conflict: G_CONFLICT_NOW)
                               c.crc, c.counter + c.stale, c.length, c.range, c.unknown_id,
                               c.auth_missing, c.auth_mac, c.auth_freshness)
        gf = self.gf
        gf[:] = 0.0
        gf[GF_RUN_SINCE] = _nan(tcu._run_since_s)
        gf[GF_REPORTED] = _nan(tcu.id_conflict_reported_s)
        gf[GF_UNTRUSTED_FIRST] = _nan(plant_node.untrusted_first_s)
        done = self._call(t_us, max_ticks)
        if done < 0:  # tick -done - 1 was not plain, and the call undone: the ones before it
            done = -done - 1
            self.calls_undone += 1
            self.faults.undo()  # (the same ticks again)
            if done and self._call(t_us, done) != done:
                raise RuntimeError("the lock-step kernel ran the same ticks differently")
        self.faults.put()
        if done == 0:
            return 0
        if self.sec and not self._sign(int(g[G_N_SIGNED])):
            put_back(*self._changed, *self._backups)
            self.sec_failed = True
            self.calls_undone += 1
            return 0
        self.ticks_run += done
        v = g.tolist()
        tcu._fast_counter = v[G_FAST]
        tcu.ticks = v[G_TICKS]
        tcu._monitor_in = v[G_MONITOR_IN]
        tcu._protection_tested = bool(v[G_TESTED])
        tcu._protection_seen = bool(v[G_SEEN])
        tcu._id_conflict = bool(v[G_ID_CONFLICT])
        tcu.id_conflict_reported_s = _none(gf[GF_REPORTED])
        plant_node.untrusted_ticks += v[G_UNTRUSTED]
        plant_node.untrusted_first_s = _none(gf[GF_UNTRUSTED_FIRST])
        tcu.state_ticks[:] = v[G_STATE_TICKS:G_STATE_TICKS + 4]
        tcu._status[3][0] = v[G_STATUS_COUNTER]
        tcu._rx_errors[3][0] = v[G_RXERR_COUNTER]
        if self.sec:
            tcu._auth_errors[3][0] = v[G_AUTHERR_COUNTER]
        plant_node._slow_sent = v[G_SLOW_SENT]
        tcu._run_since_s = _none(gf[GF_RUN_SINCE])
        self.sampler.rows = v[G_ROW]
        plant_node.tcu_requesting = bool(v[G_REQUESTING])
        plant_node.tcu_commanding = bool(v[G_COMMANDING])
        # (the frames' values are in the receivers' values, which the slots' raw are)
        before = tcu.monitor_counts()
        plausible_before = list(tcu.plausibility_counts.values())
        self.t_rx.counts.timeouts += v[G_TIMEOUTS]
        for rx, base, last in ((self.t_rx, G_T_RX, GF_T_LAST_REJECT),
                               (self.p_rx, G_P_RX, GF_P_LAST_REJECT)):
            counts = rx.counts  # (Receiver._reject's and _committed's counts)
            counts.accepted += v[base + RX_ACCEPTED]
            counts.ignored += v[base + RX_IGNORED]
            counts.lost_frames += v[base + RX_LOST]
            for code, reason in CALL_CODES.items():
                if v[base + RX_REJECTED + code]:
                    setattr(counts, reason,
                            getattr(counts, reason) + v[base + RX_REJECTED + code])
            if v[base + RX_LAST_CODE]:
                rx.last_reject = (float(gf[last]), v[base + RX_LAST_ID],
                                  CALL_CODES[v[base + RX_LAST_CODE]])
            rx.sync_slots()
        tcu._implausible = v[G_IMPLAUSIBLE]
        for bit, name in enumerate(PLAUSIBILITY_NAMES):
            tcu.plausibility_counts[name] += v[G_PLAUSIBLE + bit]
        self.log.write(v[G_POS], v[G_FRAMES])
        self._monitor_periods(int(v[G_N_MONITOR]), before, plausible_before)
        return int(done)


@jit
def run_plant_ticks(
        steps: int, step_us: int, per_call: int,
        s: np.ndarray, k: np.ndarray, kind: int, c: np.ndarray, d: np.ndarray, ts: np.ndarray,
        ys: np.ndarray, zs: np.ndarray, full_times: np.ndarray,
        p_tx_i: np.ndarray, p_tx_f: np.ndarray, p_out: np.ndarray, p_frames: np.ndarray,
        fast_ms: int, slow_ms: int,
        record: bool, tcu_mem: np.ndarray, tcu_sources: np.ndarray, scales: np.ndarray,
        table: np.ndarray,
        log: bool, buf: np.ndarray, channel: np.ndarray, offset_s: float, prefix: np.ndarray,
        lines: bool, lf_i: np.ndarray, lf_d: np.ndarray, lf_t: np.ndarray,
        f_kinds: np.ndarray, f_times: np.ndarray, f_targets: np.ndarray,
        f_range: np.ndarray, f_state: np.ndarray, f_tx_i: np.ndarray, f_tx_f: np.ndarray,
        f_keep: float, f_mt: np.ndarray, f_fs: np.ndarray, f_ints: np.ndarray,
        f_held_t: np.ndarray, f_held_i: np.ndarray, f_held_d: np.ndarray,
        f_hist_t: np.ndarray, f_hist_d: np.ndarray, f_hist_i: np.ndarray, f_hits: np.ndarray,
        f_in_i: np.ndarray, f_in_d: np.ndarray, f_in_t: np.ndarray, f_out_i: np.ndarray,
        f_out_d: np.ndarray, f_spoof_i: np.ndarray, f_spoof_raw: np.ndarray,
        f_id_rows: np.ndarray, f_src_i: np.ndarray, f_src_d: np.ndarray, f_sp_i: np.ndarray,
        f_sp_d: np.ndarray, f_values: np.ndarray, p_frow: np.ndarray,
        g: np.ndarray, t_us: int, max_ticks: int) -> int:
    """:func:`run_ticks` for the plant alone on the bus (no TCU: the CVT on its own map,
    the automatic): up to ``max_ticks`` ticks after the one at ``t_us``, each the driver
    and the plant's steps, its frames packed (:func:`plant_emulator.node.pack_due`),
    through the fault filter (:func:`tools.sim.fault_kernel.filter_tick`) and logged,
    the sample row; how many ran.  Nobody receives the frames, so every tick is plain
    (the caller keeps spoof's windows out of the call; a tick for which the filter's
    arrays have no room ends it, and runs in Python, which makes more)."""
    for done in range(max_ticks):
        start_us = t_us + done * CONTROL_PERIOD_US
        now_us = start_us + CONTROL_PERIOD_US
        if d[D_N_FULL] + steps // per_call > full_times.shape[0] \
                or (record and g[G_ROW] >= table.shape[0]) \
                or (log and lines and g[G_POS] + TICK_LOG_FRAMES * prefix.shape[0] > buf.shape[0]) \
                or (log and not lines and g[G_POS] + TICK_LOG_FRAMES > lf_t.shape[0]):
            return done
        # the fault filter (FaultInjector.process's), but where it would pass the frames
        # as they come; room for its frames first
        through = f_kinds.shape[0] > 0 and not filter_idle(f_kinds, f_times, f_keep, f_fs,
                                                            f_ints, now_us / 1e6)
        if through and not _filter_room(f_kinds, f_times, f_keep, f_fs, f_ints, f_held_t,
                                        f_hist_t, f_hist_i, f_hits, p_frames.shape[0],
                                        f_out_i, f_sp_i, log, lines, g, prefix, buf, lf_t,
                                        now_us / 1e6):
            return done
        at_us = start_us
        while at_us < now_us:
            drive_advance(s, k, kind, c, d, ts, ys, zs, full_times, at_us / 1e6, per_call)
            at_us += per_call * step_us
        now_s = now_us / 1e6
        n_plant = pack_due(s, p_tx_i, p_tx_f, p_out, g[G_SLOW_SENT:G_SLOW_SENT + 1], fast_ms,
                           slow_ms, now_us // 1000)
        n_prefix = put_prefix(prefix, now_s + offset_s, channel) if log and lines else 0
        if through:  # through the fault filter, logged
            n_frames = _filtered(f_kinds, f_times, f_targets, f_range, f_state, f_tx_i,
                                 f_tx_f, f_keep, f_mt, f_fs, f_ints, f_held_t, f_held_i,
                                 f_held_d, f_hist_t, f_hist_d, f_hist_i, f_hits, f_in_i,
                                 f_in_d, f_in_t, f_out_i, f_out_d, p_frames, p_frow, p_out,
                                 n_plant, now_s)
            if log:
                for f in range(n_frames):
                    log_frame(buf, g, lines, prefix, n_prefix, lf_i, lf_d, lf_t,
                              f_out_i[f, 0], f_out_d[f, :f_out_i[f, 1]], now_s)
        else:
            if f_kinds.shape[0]:
                f_fs[F_LAST] = now_s  # (the filter idle: filter_idle)
            if log:
                for f in range(n_plant):
                    log_frame(buf, g, lines, prefix, n_prefix, lf_i, lf_d, lf_t,
                              p_frames[f, 0], p_out[p_frames[f, 1]:p_frames[f, 2]], now_s)
        if record:
            sample_row(s, PLANT_SOURCES, tcu_mem, tcu_sources, scales, table, g[G_ROW], now_s)
            g[G_ROW] += 1
    return max_ticks


class PlantTicks:
    """:func:`run_plant_ticks` on one SIL run's plant node (no TCU), as
    :class:`LockstepTicks` runs :func:`run_ticks`."""

    def __init__(self, plant_node: Any, driver: Any, sampler: Any, recorder: Any,
                 steps_per_tick: int, steps_per_call: int, frame_filter: Any = None) -> None:
        self.plant_node, self.driver = plant_node, driver
        self.sampler = sampler
        self.steps = steps_per_tick
        self.per_call = steps_per_call
        self.step_us = CONTROL_PERIOD_US // steps_per_tick
        self.g = np.zeros(G_SIZE, dtype=np.int64)
        self.log = CallLog(recorder, plant_node.make_frame)
        self.faults = CallFaults(frame_filter, [i for i, *_ in plant_node._frames])
        #: the filter whose faults the calls apply, None: none
        self.fault_filter = self.faults.filter
        plant, d = plant_node.plant, driver
        self._fixed_head = (plant.state, plant.data, d.kind, d.consts, d.state, d.ts, d.ys, d.zs)
        self._fixed_tail = (
            plant_node._tx_i, plant_node._tx_f, plant_node._out,
            np.array(plant_node._frames, dtype=np.int64),
            plant_node._fast_period_ms, plant_node._slow_period_ms,
            sampler.writer is not None, sampler.tcu, sampler.tcu_sources, sampler.scales,
            sampler.table, *self.log.args)
        self._call: Any = None
        self._full_times: Any = None
        self.ticks_run = 0
        self.calls_undone = 0  # (none: every tick is plain)

    def run(self, t_us: int, max_ticks: int) -> int:
        """Up to ``max_ticks`` ticks after the tick at ``t_us``; how many ran."""
        if max_ticks <= 0 or t_us % CONTROL_PERIOD_US:
            return 0
        d, g, plant_node = self.driver, self.g, self.plant_node
        calls = self.steps // self.per_call
        if d.state[D_N_FULL] + calls > len(d.full_times):
            d.reserve(calls)
        if self.faults.bind() or self._full_times is not d.full_times:
            self._full_times = d.full_times
            self._call = bound(run_plant_ticks, self.steps, self.step_us, self.per_call,
                               *self._fixed_head, d.full_times, *self._fixed_tail,
                               *self.faults.args, self.g, rest=(0, 0))
        g[:] = 0
        g[G_ROW] = self.sampler.rows
        g[G_SLOW_SENT] = plant_node._slow_sent
        done = int(self._call(t_us, max_ticks))
        self.faults.put()
        if done == 0:
            return 0
        self.ticks_run += done
        v = g.tolist()
        self.sampler.rows = v[G_ROW]
        plant_node._slow_sent = v[G_SLOW_SENT]
        self.log.write(v[G_POS], v[G_FRAMES])
        return done
