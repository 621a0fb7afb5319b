""":class:`dbc.receive.Receiver` compiled with numba, for the SIL's plant side.

The same checks in the same order (unknown ID / ignored, length, CRC, range,
alive counter), the same counters and the same supervision (timeouts,
freshness), on flat arrays built from a :class:`~dbc.receive.Receiver`:
:class:`CompiledReceiver` loads a receiver's state, runs frames through
:func:`receive` (callable from other compiled code) and writes the state back
into the receiver.  ``dbc.receive`` stays the definition;
``tests/test_fastrx.py`` feeds both the same fuzzed frame streams and
requires the same counts, values, freshness and last rejection after every
frame.  Frames of up to 8 bytes (classic CAN) only.

Arrays:

* ``cfg`` (int64, static): ``CFG_*`` header, the ID map (2048 entries: slot
  index, :data:`NOT_IN_DBC` or :data:`NOT_FOR_NODE`), per slot ``SL_*``
  fields, per slot and signal ``SG_*`` fields, the CRC table;
* ``ist`` (int64, state): the counts (``C_*``, in :class:`RxCounts` order),
  the last rejection's ID and reason, per slot the last counter, fresh,
  received, the raw values and a scratch row;
* ``fst`` (float64, state): per slot timeout, single timeout, last time;
  then the last rejection's time.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dbc.e2e import COUNTER_MODULO, CRC_TABLE, MAX_COUNTER_JUMP, id_seed
from dbc.receive import REJECT_REASONS, Receiver

njit: Any
try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a dependency
    AVAILABLE = False
    njit = None
else:
    AVAILABLE = True

NOT_IN_DBC = -1
NOT_FOR_NODE = -2
N_IDS = 0x800

# cfg header
CFG_N_SLOTS, CFG_MAX_SIGNALS, CFG_IDMAP, CFG_SLOTS, CFG_SIGS, CFG_TABLE = range(6)
N_CFG_HEADER = 6
# per slot in cfg
SL_FRAME_ID, SL_LENGTH, SL_HAS_CRC, SL_HAS_COUNTER, SL_N_SIGNALS, SL_SEED = range(6)
N_SL = 6
# per signal in cfg
SG_START, SG_MASK, SG_SIGNED, SG_LO, SG_HI = range(5)
N_SG = 5
# ist: counts in RxCounts field order, then the last rejection
(C_ACCEPTED, C_IGNORED, C_LOST, C_TIMEOUTS, C_UNKNOWN, C_LENGTH, C_CRC, C_COUNTER,
 C_RANGE) = range(9)
I_REJECT_ID, I_REJECT_REASON, I_SLOTS = 9, 10, 11
# per slot in ist: last counter, fresh, received, then raw[max], scratch[max]
IS_LAST_COUNTER, IS_FRESH, IS_RECEIVED, IS_RAW = range(4)
# per slot in fst
FS_TIMEOUT, FS_SINGLE_TIMEOUT, FS_LAST_TIME = range(3)
N_FS = 3
#: reason codes (``I_REJECT_REASON``): the count index of each reason
REASON_COUNT = {"unknown_id": C_UNKNOWN, "length": C_LENGTH, "crc": C_CRC,
                "counter": C_COUNTER, "range": C_RANGE}
COUNT_FIELDS = ("accepted", "ignored", "lost_frames", "timeouts", "unknown_id", "length",
                "crc", "counter", "range")
assert set(REASON_COUNT) == set(REJECT_REASONS)


def _jit(fn: Any) -> Any:
    if njit is None:
        return fn
    return njit(cache=True, error_model="numpy", nogil=True)(fn)


@_jit
def _slot_base(cfg: np.ndarray, slot: int) -> int:
    return I_SLOTS + slot * (IS_RAW + 2 * cfg[CFG_MAX_SIGNALS])


@_jit
def _reject(ist: np.ndarray, fst: np.ndarray, reason: int, frame_id: int, now_s: float) -> None:
    ist[reason] += 1
    ist[I_REJECT_ID] = frame_id
    ist[I_REJECT_REASON] = reason
    fst[fst.shape[0] - 1] = now_s


@_jit
def receive(cfg: np.ndarray, ist: np.ndarray, fst: np.ndarray, frame_id: int,
            is_extended: bool, is_remote: bool, data: np.ndarray, n: int, now_s: float) -> int:
    """:meth:`dbc.receive.Receiver.receive` of one frame (``data[:n]``).

    Returns the slot of an accepted frame, else -1.
    """
    slot = cfg[cfg[CFG_IDMAP] + frame_id] if 0 <= frame_id < N_IDS else NOT_IN_DBC
    if slot < 0 or is_extended or is_remote:
        if not is_extended and not is_remote and slot == NOT_FOR_NODE:
            ist[C_IGNORED] += 1
            return -1
        _reject(ist, fst, C_UNKNOWN, frame_id, now_s)
        return -1
    sl = cfg[CFG_SLOTS] + slot * N_SL
    if n != cfg[sl + SL_LENGTH]:
        _reject(ist, fst, C_LENGTH, frame_id, now_s)
        return -1
    if cfg[sl + SL_HAS_CRC]:
        table = cfg[cfg[CFG_TABLE]:cfg[CFG_TABLE] + 256]
        crc = cfg[sl + SL_SEED]
        for i in range(1, n):
            crc = table[crc ^ data[i]]
        if data[0] != crc ^ 0xFF:
            _reject(ist, fst, C_CRC, frame_id, now_s)
            return -1
    word = np.uint64(0)
    for i in range(n):
        word |= np.uint64(data[i]) << np.uint64(8 * i)
    ms = cfg[CFG_MAX_SIGNALS]
    base = _slot_base(cfg, slot)
    scratch = base + IS_RAW + ms
    sg = cfg[CFG_SIGS] + slot * ms * N_SG
    for i in range(cfg[sl + SL_N_SIGNALS]):
        g = sg + i * N_SG
        mask = cfg[g + SG_MASK]
        value = np.int64((word >> np.uint64(cfg[g + SG_START])) & np.uint64(mask))
        if cfg[g + SG_SIGNED] and value & ((mask + 1) >> 1):
            value -= mask + 1
        if value < cfg[g + SG_LO] or value > cfg[g + SG_HI]:
            _reject(ist, fst, C_RANGE, frame_id, now_s)
            return -1
        ist[scratch + i] = value
    fs = slot * N_FS
    if cfg[sl + SL_HAS_COUNTER]:
        counter = np.int64(data[1] & 0x0F)
        last = ist[base + IS_LAST_COUNTER]
        fresh = ist[base + IS_FRESH] != 0
        last_time = fst[fs + FS_LAST_TIME]
        timeout = fst[fs + FS_TIMEOUT]
        if not (fresh and (counter - last) % COUNTER_MODULO == 1
                and now_s - last_time <= timeout):
            stale = not fresh or now_s - last_time > timeout
            if last >= 0:
                delta = (counter - last) % COUNTER_MODULO
                if delta == 0:
                    _reject(ist, fst, C_COUNTER, frame_id, now_s)
                    return -1
                if stale:
                    delta = 1
                elif delta > MAX_COUNTER_JUMP:
                    ist[base + IS_LAST_COUNTER] = counter
                    _reject(ist, fst, C_COUNTER, frame_id, now_s)
                    return -1
                ist[C_LOST] += delta - 1
        ist[base + IS_LAST_COUNTER] = counter
    for i in range(cfg[sl + SL_N_SIGNALS]):
        ist[base + IS_RAW + i] = ist[scratch + i]
    fst[fs + FS_LAST_TIME] = now_s
    ist[base + IS_FRESH] = 1
    ist[base + IS_RECEIVED] = 1
    ist[C_ACCEPTED] += 1
    return slot


@_jit
def update(cfg: np.ndarray, ist: np.ndarray, fst: np.ndarray, now_s: float) -> None:
    """:meth:`dbc.receive.Receiver.update`: count the timeouts of stale messages."""
    for slot in range(cfg[CFG_N_SLOTS]):
        base = _slot_base(cfg, slot)
        fs = slot * N_FS
        if ist[base + IS_FRESH] != 0 and now_s - fst[fs + FS_LAST_TIME] > fst[fs + FS_TIMEOUT]:
            ist[base + IS_FRESH] = 0
            ist[C_TIMEOUTS] += 1


@_jit
def is_fresh(cfg: np.ndarray, ist: np.ndarray, fst: np.ndarray, slot: int, now_s: float) -> bool:
    """:meth:`dbc.receive.Receiver.is_fresh` of a slot."""
    fs = slot * N_FS
    return ist[_slot_base(cfg, slot) + IS_FRESH] != 0 and \
        now_s - fst[fs + FS_LAST_TIME] <= fst[fs + FS_TIMEOUT]


@_jit
def receive_all(cfg: np.ndarray, ist: np.ndarray, fst: np.ndarray, meta: np.ndarray,
                buf: np.ndarray, n_frames: int, now_s: float) -> None:
    """:func:`receive` of ``n_frames`` frames: ``meta`` rows (ID, flags, length),
    the data of frame ``k`` in ``buf[8 k: 8 k + length]`` (flags: 1 extended,
    2 remote)."""
    for k in range(n_frames):
        flags = meta[k, 1]
        receive(cfg, ist, fst, meta[k, 0], (flags & 1) != 0, (flags & 2) != 0,
                buf[8 * k:8 * k + 8], meta[k, 2], now_s)


class CompiledReceiver:
    """The arrays of one :class:`~dbc.receive.Receiver`, loaded from it and
    written back into it (:meth:`store`)."""

    def __init__(self, receiver: Receiver) -> None:
        self.receiver = receiver
        slots = list(receiver.slots.values())
        self.slot_ids = [slot.spec.frame_id for slot in slots]
        ms = max([len(slot.spec.signals) for slot in slots] + [1])
        self.max_signals = ms
        n = len(slots)
        idmap = np.full(N_IDS, NOT_IN_DBC, dtype=np.int64)
        for frame_id in receiver.codec.by_id:
            if not 0 <= frame_id < N_IDS:
                raise ValueError(f"frame 0x{frame_id:X}: only standard IDs are supported")
            idmap[frame_id] = NOT_FOR_NODE
        slot_rows = np.zeros((n, N_SL), dtype=np.int64)
        sig_rows = np.zeros((n, ms, N_SG), dtype=np.int64)
        for i, slot in enumerate(slots):
            spec = slot.spec
            if spec.length > 8:
                raise ValueError(f"{spec.name}: only classic CAN frames (<= 8 bytes)")
            idmap[spec.frame_id] = i
            slot_rows[i] = (spec.frame_id, spec.length, spec.crc is not None,
                            spec.counter is not None, len(spec.signals), id_seed(spec.frame_id))
            for j, sig in enumerate(spec.signals):
                sig_rows[i, j] = (sig.start, sig.mask, sig.signed, sig.raw_min, sig.raw_max)
        header = np.zeros(N_CFG_HEADER, dtype=np.int64)
        header[CFG_N_SLOTS] = n
        header[CFG_MAX_SIGNALS] = ms
        header[CFG_IDMAP] = N_CFG_HEADER
        header[CFG_SLOTS] = N_CFG_HEADER + N_IDS
        header[CFG_SIGS] = header[CFG_SLOTS] + n * N_SL
        header[CFG_TABLE] = header[CFG_SIGS] + n * ms * N_SG
        self.cfg = np.concatenate((header, idmap, slot_rows.ravel(), sig_rows.ravel(),
                                   np.array(CRC_TABLE, dtype=np.int64)))
        self.ist = np.zeros(I_SLOTS + n * (IS_RAW + 2 * ms), dtype=np.int64)
        self.fst = np.zeros(n * N_FS + 1)
        self.load()

    def base(self, index: int) -> int:
        return I_SLOTS + index * (IS_RAW + 2 * self.max_signals)

    def load(self) -> None:
        """Take the receiver's state."""
        rx = self.receiver
        counts = rx.counts
        self.ist[:C_RANGE + 1] = [getattr(counts, name) for name in COUNT_FIELDS]
        for i, frame_id in enumerate(self.slot_ids):
            slot = rx.slots[frame_id]
            b = self.base(i)
            self.ist[b + IS_LAST_COUNTER] = slot.last_counter
            self.ist[b + IS_FRESH] = slot.fresh
            self.ist[b + IS_RECEIVED] = slot.received
            self.ist[b + IS_RAW:b + IS_RAW + len(slot.raw)] = slot.raw
            self.fst[i * N_FS:(i + 1) * N_FS] = (slot.timeout_s, slot.single_timeout_s,
                                                 slot.last_time_s)
        self.ist[I_REJECT_REASON] = -1
        if rx.last_reject is not None:
            time_s, frame_id, reason = rx.last_reject
            self.fst[-1] = time_s
            self.ist[I_REJECT_ID] = frame_id
            self.ist[I_REJECT_REASON] = REASON_COUNT[reason]

    def store(self) -> None:
        """Write the state back into the receiver."""
        rx = self.receiver
        ist = self.ist.tolist()
        for name, value in zip(COUNT_FIELDS, ist[:C_RANGE + 1], strict=True):
            setattr(rx.counts, name, value)
        for i, frame_id in enumerate(self.slot_ids):
            slot = rx.slots[frame_id]
            b = self.base(i)
            slot.last_counter = ist[b + IS_LAST_COUNTER]
            slot.fresh = bool(ist[b + IS_FRESH])
            slot.received = bool(ist[b + IS_RECEIVED])
            slot.raw[:] = ist[b + IS_RAW:b + IS_RAW + len(slot.raw)]
            slot.last_time_s = float(self.fst[i * N_FS + FS_LAST_TIME])
        if ist[I_REJECT_REASON] >= 0:
            names = {v: k for k, v in REASON_COUNT.items()}
            rx.last_reject = (float(self.fst[-1]), ist[I_REJECT_ID], names[ist[I_REJECT_REASON]])

    def receive(self, frame_id: int, data: bytes | bytearray, now_s: float,
                is_extended: bool = False, is_remote: bool = False) -> int:
        """One frame (for tests; compiled callers use :func:`receive`)."""
        buf = np.zeros(8, dtype=np.uint8)
        n = len(data)  # longer than 8 bytes: rejected on its length before any byte is read
        buf[:min(n, 8)] = np.frombuffer(bytes(data[:8]), dtype=np.uint8)
        return int(receive(self.cfg, self.ist, self.fst, frame_id, is_extended, is_remote,
                           buf, n, now_s))
