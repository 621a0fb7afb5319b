"""The fault filter's one implementation, compiled: what a tick's plant frames go through.

:func:`filter_tick` is :class:`tools.sim.faults.FaultInjector`'s ``process`` (every kind
but ``spoof``), :func:`spoof_tick` its ``inject`` (a third sender's frames): the
python-can lane calls them from those methods on the injector's arrays, and the
lock-step lane's compiled call (:mod:`tools.sim.lockstep_kernel`) calls them in its
ticks on the same arrays.  So a fault's frames, its counts and the state it keeps are the
same on both lanes by construction.

Its random draws are Python's own: :func:`mt_next` is CPython's Mersenne Twister
(``random.Random``, MT19937 with its tempering) on the generator's state as
``random.Random.getstate`` gives it (624 words and the index), and :func:`mt_random`,
:func:`mt_bits` and :func:`mt_below` are ``random()``, ``getrandbits(k)`` and the
``randrange`` beneath ``randint`` and ``choice``, word for word; a filter seeded with
``--seed`` draws what ``random.Random(seed)`` draws (``tests/unit/tools/test_faults.py``).

The arrays (:class:`tools.sim.faults.FaultInjector` makes them):

- the faults: each one's kind's code (``kinds``: its place in
  :data:`tools.sim.faults.KINDS`), its start, end and argument (``times``), its target
  (``targets``: ``FT_*``), per codec row the signal ``range`` sets (``range_signal``),
  and what the faults keep (``state``: a frozen counter per codec row, ``stuck``'s
  value);
- ``mt``: the generator; ``fs``: the last tick's time (NaN: none) and babble's credit;
- the frames ``delay`` holds back (``held_t`` due, ``held_i`` ID and length, ``held_d``
  data; ``ints[I_HELD]`` of them);
- the frames ``replay`` may send again: per codec row a ring of the frames sent
  (``hist_t`` time, ``hist_d`` data and length), its first entry and count
  (``hist_i``), kept 0.1 s longer than the longest
  reach back (``keep_s``; 0: none kept);
- ``hits``: the frames each fault took, changed or added.
"""

from __future__ import annotations

import numpy as np

from cvtbase.jit import jit
from dbc.kernel import (
    N_TF,
    N_TM,
    N_TS,
    TF_OFFSET,
    TF_SCALE,
    TM_LENGTH,
    TM_N_SIGNALS,
    TS_HI,
    TS_LO,
    TS_MASK,
    corrupt_crc,
    counter_of,
    pack_frame,
    set_counter,
    set_signal_raw,
    signal_raw,
    to_raw,
)

#: each kind's code (its place in tools.sim.faults.KINDS)
(K_SILENCE, K_DROP, K_DELAY, K_CRC, K_COUNTER, K_RANGE, K_DLC, K_BABBLE, K_VALUE, K_STUCK,
 K_SCALE, K_REPLAY, K_SPOOF) = range(13)
#: a fault's row of ``targets``: the codec's row of the message whose signal it sets
#: (value, stuck, scale; -1 other kinds), the signal's place in it, ``value``'s raw value
FT_ROW, FT_SIGNAL, FT_RAW = 0, 1, 2
#: ``ints``: the frames held back
I_HELD = 0
N_INTS = 1
#: ``fs``: the last tick's time (NaN: none yet), babble's credit (frames owed)
F_LAST, F_CREDIT = 0, 1
N_FLOATS = 2
#: IDs used by ``babble``: none of them in the DBC (tools.sim.faults.BABBLE_IDS)
BABBLE_IDS = np.array([0x000, 0x001, 0x010, 0x05F, 0x09F, 0x200, 0x7FF], dtype=np.int64)
#: ``spoof_raw``: a signal the spoof leaves as the genuine frame has it
_LEFT = np.iinfo(np.int64).min
LEFT = _LEFT
#: the generator's words, and the index of the next one (random.Random.getstate's)
MT_N = 624
_MT_M = 397


@jit
def mt_next(mt: np.ndarray) -> int:
    """The next 32-bit word of CPython's MT19937 (``genrand_uint32``) on ``mt``."""
    i = mt[MT_N]
    if i >= MT_N:  # the next 624 words (the twist)
        for k in range(MT_N):
            y = (mt[k] & 0x80000000) | (mt[(k + 1) % MT_N] & 0x7FFFFFFF)
            v = mt[(k + _MT_M) % MT_N] ^ (y >> 1)
            if y & 1:
                v ^= 0x9908B0DF
            mt[k] = v
        i = 0
    y = mt[i]
    mt[MT_N] = i + 1
    y ^= y >> 11
    y ^= (y << 7) & 0x9D2C5680
    y ^= (y << 15) & 0xEFC60000
    y ^= y >> 18
    return y


@jit
def mt_random(mt: np.ndarray) -> float:
    """``random.Random.random()``: 53 bits from two words."""
    a = mt_next(mt) >> 5
    b = mt_next(mt) >> 6
    return (a * 67108864.0 + b) * (1.0 / 9007199254740992.0)


@jit
def mt_bits(mt: np.ndarray, k: int) -> int:
    """``random.Random.getrandbits(k)`` for ``1 <= k <= 32``."""
    return mt_next(mt) >> (32 - k)


@jit
def mt_below(mt: np.ndarray, n: int) -> int:
    """``random.Random._randbelow(n)`` (``randint``'s and ``choice``'s): ``getrandbits``
    of ``n``'s bit length until one is below ``n``."""
    k = 0
    while (1 << k) <= n:
        k += 1
    r = mt_bits(mt, k)
    while r >= n:
        r = mt_bits(mt, k)
    return r


@jit
def mutate_frame(kind: int, j: int, tx_i: np.ndarray, tx_f: np.ndarray,
                 range_signal: np.ndarray, targets: np.ndarray, state: np.ndarray,
                 factor: float, m: int, data: np.ndarray, n: int) -> tuple[int, bool]:
    """Fault ``j`` of ``kind`` (``crc`` ... ``scale``, :data:`tools.sim.faults.MUTATE_KINDS`)
    on a frame of the codec's message row ``m``, its ``data[:n]`` changed in place (room
    for 8 bytes): its new length, and whether the fault changed it (counted).

    ``crc`` inverts the CRC byte; ``counter`` freezes the alive counter at the first
    frame's (``state[j, m]``, -1: none yet) and reseals the CRC; ``range`` sets the
    message's range target (``range_signal[m]``, -1: none) to all ones, above its
    maximum; ``dlc`` cuts the frame to 4 bytes; ``value``, ``stuck`` and ``scale`` set
    their signal (``targets[j]``) to the value, to the first frame's (``state[j, -1]``,
    ``state[j, -2]`` 1 once taken), or to the physical value times ``factor``, rounded
    half to even and saturated as :meth:`dbc.codec.SignalSpec.to_raw` does, each
    resealed."""
    frame = data[:n]
    if kind == K_CRC:
        corrupt_crc(tx_i, m, frame)
        return n, True
    if kind == K_COUNTER:
        if state[j, m] < 0:
            state[j, m] = counter_of(tx_i, m, frame)
        set_counter(tx_i, m, frame, state[j, m])
        return n, True
    if kind == K_RANGE:
        i = range_signal[m]
        if i < 0:
            return n, False
        set_signal_raw(tx_i, m, i, frame, tx_i[m, N_TM + i * N_TS + TS_MASK])
        return n, True
    if kind == K_DLC:
        return min(n, 4), True
    if kind == K_VALUE or kind == K_STUCK or kind == K_SCALE:
        if targets[j, FT_ROW] != m:
            return n, False
        i = targets[j, FT_SIGNAL]
        if kind == K_VALUE:
            raw = targets[j, FT_RAW]
        elif kind == K_SCALE:
            o = N_TM + i * N_TS
            scale = tx_f[m, i * N_TF + TF_SCALE]
            offset = tx_f[m, i * N_TF + TF_OFFSET]
            physical = signal_raw(tx_i, m, i, frame) * scale + offset  # (SignalSpec's)
            raw = to_raw((physical * factor - offset) / scale, tx_i[m, o + TS_LO],
                         tx_i[m, o + TS_HI])
        else:
            if state[j, state.shape[1] - 2] == 0:
                state[j, state.shape[1] - 2] = 1
                state[j, state.shape[1] - 1] = signal_raw(tx_i, m, i, frame)
            raw = state[j, state.shape[1] - 1]
        set_signal_raw(tx_i, m, i, frame, raw)
        return n, True
    return n, False


@jit
def _active(times: np.ndarray, j: int, now_s: float) -> bool:
    return times[j, 0] <= now_s < times[j, 1]  # (Fault.active)


@jit
def _babble_owed(kinds: np.ndarray, times: np.ndarray, fs: np.ndarray, dt_s: float,
                 now_s: float, hits: np.ndarray, take: bool) -> int:
    """The frames babble owes at ``now_s``: each active babble fault's rate times the time
    since the last tick added to the credit, a frame per whole unit; with ``take``, the
    credit left kept and each fault's frames counted in ``hits``."""
    credit = fs[F_CREDIT]
    n = 0
    for j in range(kinds.shape[0]):
        if kinds[j] == K_BABBLE and _active(times, j, now_s):
            credit += times[j, 2] * dt_s
            while credit >= 1.0:
                credit -= 1.0
                n += 1
                if take:
                    hits[j] += 1
    if take:
        fs[F_CREDIT] = credit
    return n


@jit
def filter_idle(kinds: np.ndarray, times: np.ndarray, keep_s: float, fs: np.ndarray,
                ints: np.ndarray, now_s: float) -> bool:
    """Whether :func:`filter_tick` at ``now_s`` would pass every frame as it came and add
    none, keeping nothing but the tick's time (no fault active, no frame held back, no
    history kept); the caller then keeps the tick's time (``fs[F_LAST]``) instead."""
    if ints[I_HELD] or keep_s > 0.0:
        return False
    for j in range(kinds.shape[0]):
        if _active(times, j, now_s):
            return False
    return True


@jit
def filter_room(kinds: np.ndarray, times: np.ndarray, keep_s: float, fs: np.ndarray,
                ints: np.ndarray, held_t: np.ndarray, hist_t: np.ndarray,
                hist_i: np.ndarray, hits: np.ndarray, n_in: int, out_rows: int,
                now_s: float) -> int:
    """Whether :func:`filter_tick` of ``n_in`` frames at ``now_s`` has room in the held
    frames' and the history's arrays and in ``out_rows`` rows out: -1 not, else how many
    frames it may put out beyond ``n_in`` (the held frames, babble's)."""
    n_held = ints[I_HELD]
    if n_held + n_in > held_t.shape[0]:
        return -1
    if keep_s > 0.0:
        for row in range(hist_i.shape[0]):
            if hist_i[row, 1] + n_in > hist_t.shape[1]:
                return -1
    dt_s = 0.0 if fs[F_LAST] != fs[F_LAST] else now_s - fs[F_LAST]
    extra = n_held + _babble_owed(kinds, times, fs, dt_s, now_s, hits, False)
    return -1 if n_in + extra > out_rows else extra


@jit
def filter_tick(kinds: np.ndarray, times: np.ndarray, targets: np.ndarray,
                range_signal: np.ndarray, state: np.ndarray, tx_i: np.ndarray,
                tx_f: np.ndarray, keep_s: float, mt: np.ndarray, fs: np.ndarray,
                ints: np.ndarray, held_t: np.ndarray, held_i: np.ndarray,
                held_d: np.ndarray, hist_t: np.ndarray, hist_d: np.ndarray,
                hist_i: np.ndarray, hits: np.ndarray, in_i: np.ndarray, in_d: np.ndarray,
                in_t: np.ndarray, out_i: np.ndarray, out_d: np.ndarray, n_in: int,
                now_s: float) -> int:
    """The plant frames of the tick at ``now_s`` through the faults, in order (the arrays:
    the module doc): ``in_i`` (ID, length, codec row or -1), ``in_d``, ``in_t`` (each
    one's timestamp) of ``n_in`` frames; into ``out_i`` (ID, length, and where it came
    from: ``f`` frame ``f`` passed unchanged, ``-f - 2`` frame ``f`` changed, -1 a frame
    held back or babble's) and ``out_d``; returns how many.  :func:`filter_room` first
    (the caller's: this one does not check).

    In order: the tick's frames remembered for ``replay``; the held frames whose time
    has come; each frame through the faults active, in the filter's order (``silence``
    takes it, ``drop`` when its draw is below its fraction, ``delay`` holds it back its
    milliseconds, ``replay`` sends the frame of its ID sent its seconds before instead,
    the others change it: :func:`mutate_frame`), the first that takes it ending its way;
    then babble's frames owed (its rate times the time since the last tick, one credit
    carried over), each one of random length, ID (:data:`BABBLE_IDS`) and bytes, and each
    put before all the others (so the last drawn comes first)."""
    dt_s = 0.0 if fs[F_LAST] != fs[F_LAST] else now_s - fs[F_LAST]
    fs[F_LAST] = now_s
    if keep_s > 0.0:  # replay's history: every frame sent, oldest first, per message
        cap = hist_t.shape[1]
        for f in range(n_in):
            row = in_i[f, 2]
            if row < 0:
                continue
            first, count = hist_i[row, 0], hist_i[row, 1]
            at = (first + count) % cap
            hist_t[row, at] = now_s
            hist_d[row, at, :in_i[f, 1]] = in_d[f, :in_i[f, 1]]
            hist_d[row, at, 8] = in_i[f, 1]
            count += 1
            while count and hist_t[row, first] < now_s - keep_s - 0.1:
                first = (first + 1) % cap
                count -= 1
            hist_i[row, 0], hist_i[row, 1] = first, count
    # babble's frames go first (counted here, drawn after the others' draws)
    n_babble = _babble_owed(kinds, times, fs, dt_s, now_s, hits, True)
    n_out = n_babble
    # the held frames whose time has come, in the order they were held
    kept = 0
    for k in range(ints[I_HELD]):
        if held_t[k] <= now_s + 1e-9:
            out_i[n_out, 0] = held_i[k, 0]
            out_i[n_out, 1] = held_i[k, 1]
            out_i[n_out, 2] = -1
            out_d[n_out, :held_i[k, 1]] = held_d[k, :held_i[k, 1]]
            n_out += 1
        else:
            held_t[kept] = held_t[k]
            held_i[kept] = held_i[k]
            held_d[kept] = held_d[k]
            kept += 1
    ints[I_HELD] = kept
    for f in range(n_in):
        frame = out_d[n_out]
        n = in_i[f, 1]
        frame[:n] = in_d[f, :n]
        row = in_i[f, 2]
        taken = False
        changed = False
        for j in range(kinds.shape[0]):
            if not _active(times, j, now_s):
                continue
            kind = kinds[j]
            if kind == K_SILENCE:
                taken = True
            elif kind == K_DROP:
                taken = mt_random(mt) < times[j, 2]
            elif kind == K_DELAY:
                k = ints[I_HELD]
                held_t[k] = now_s + times[j, 2] / 1000.0
                held_i[k, 0] = in_i[f, 0]
                held_i[k, 1] = n
                held_d[k, :n] = frame[:n]
                ints[I_HELD] = k + 1
                taken = True
            elif row < 0:
                continue  # (no message of the DBC: nothing to change)
            elif kind == K_REPLAY:
                then_s = in_t[f] - times[j, 2] + 1e-9
                # the last frame sent at or before then (times never go back)
                cap = hist_t.shape[1]
                first, count = hist_i[row, 0], hist_i[row, 1]
                lo, hi = 0, count
                while lo < hi:
                    mid = (lo + hi) // 2
                    if hist_t[row, (first + mid) % cap] > then_s:
                        hi = mid
                    else:
                        lo = mid + 1
                if lo > 0:
                    at = (first + lo - 1) % cap
                    n = hist_d[row, at, 8]
                    frame[:n] = hist_d[row, at, :n]
                    hits[j] += 1
                    changed = True
            elif K_CRC <= kind <= K_DLC or K_VALUE <= kind <= K_SCALE:
                n, hit = mutate_frame(kind, j, tx_i, tx_f, range_signal, targets, state,
                                      times[j, 2], row, frame, n)
                if hit:
                    hits[j] += 1
                    changed = True
            if taken:
                hits[j] += 1
                break
        if not taken:
            out_i[n_out, 0] = in_i[f, 0]
            out_i[n_out, 1] = n
            out_i[n_out, 2] = -f - 2 if changed else f
            n_out += 1
    # babble's frames, drawn now, each before the ones drawn earlier
    for k in range(n_babble - 1, -1, -1):
        length = mt_below(mt, 9)
        out_i[k, 0] = BABBLE_IDS[mt_below(mt, BABBLE_IDS.shape[0])]
        out_i[k, 1] = length
        out_i[k, 2] = -1
        for b in range(length):
            out_d[k, b] = mt_bits(mt, 8)
    return n_out


@jit
def spoof_bound(kinds: np.ndarray, times: np.ndarray, n_src: int, now_s: float) -> int:
    """At most how many frames :func:`spoof_tick` puts out at ``now_s`` after ``n_src``."""
    n = 0
    for j in range(kinds.shape[0]):
        if kinds[j] == K_SPOOF and _active(times, j, now_s):
            n += n_src
    return n


@jit
def spoof_tick(kinds: np.ndarray, times: np.ndarray, spoof_i: np.ndarray,
               spoof_raw: np.ndarray, tx_i: np.ndarray, tx_f: np.ndarray, rows: np.ndarray,
               hits: np.ndarray, src_i: np.ndarray, src_d: np.ndarray, n_src: int,
               out_i: np.ndarray, out_d: np.ndarray, values: np.ndarray,
               now_s: float) -> int:
    """The third sender's frames of the tick at ``now_s`` (``spoof``), after the plant's
    frames put on the bus and the TCU's (``src_i``: ID and length, ``src_d``, ``n_src``
    of them, in that order): for each active spoof fault in order (``spoof_i``: its
    message's ID, its authenticator's or -1; ``spoof_raw[j, i]``: signal ``i``'s raw value
    to set, or the int64 minimum: left), a frame right after each genuine one of its
    message (the genuine signals with the fault's set, counted) or of its authenticator,
    with the genuine counter + 1 and a valid CRC (:func:`dbc.kernel.pack_frame` of the
    raw values; ``rows``: each ID's codec row).  Into ``out_i`` (ID, length), ``out_d``;
    returns how many (room for ``n_src`` per fault: the caller's)."""
    n_out = 0
    for j in range(kinds.shape[0]):
        if kinds[j] != K_SPOOF or not _active(times, j, now_s):
            continue
        for f in range(n_src):
            frame_id = src_i[f, 0]
            if frame_id != spoof_i[j, 0] and frame_id != spoof_i[j, 1]:
                continue
            m = rows[frame_id]
            data = src_d[f, :src_i[f, 1]]
            n_signals = tx_i[m, TM_N_SIGNALS]
            for i in range(n_signals):
                values[i] = signal_raw(tx_i, m, i, data)
            if frame_id == spoof_i[j, 0]:
                for i in range(n_signals):
                    if spoof_raw[j, i] != _LEFT:
                        values[i] = spoof_raw[j, i]
                hits[j] += 1
            length = tx_i[m, TM_LENGTH]
            pack_frame(tx_i, tx_f, m, values, counter_of(tx_i, m, data) + 1,
                       out_d[n_out, :length], False)
            out_i[n_out, 0] = frame_id
            out_i[n_out, 1] = length
            n_out += 1
    return n_out
