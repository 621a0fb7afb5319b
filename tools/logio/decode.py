"""Vectorised decoding and E2E checks of logged frames, per message ID.

The signal layout comes from the codec (:mod:`dbc.codec`, built from the DBC
by cantools, which stays the source of truth: a test checks every decoded
value against ``cantools`` ``decode_message``).  Each message's rows are
decoded at once: the 8 data bytes viewed as one little-endian ``uint64``,
then per signal a shift, a mask, sign extension and ``raw * scale + offset``
(the same float operations cantools does, so the values are equal).

E2E checks, in the order :class:`dbc.receive.Receiver` applies them, give
per message the accepted rows and a count of each rejection reason:

``length``   DLC differs from the DBC's
``crc``      byte 0 is not the CRC8 of data ID + bytes 1..7 (:func:`dbc.kernel.crc_rows`,
             compiled)
``range``    a raw value outside its signal's DBC minimum..maximum
``counter``  alive counter repeated (always, also after a timeout) or, within
             TIMEOUT_CYCLES cycle times of the last *accepted* frame, jumped by
             more than MAX_COUNTER_JUMP, against the previous frame that passed
             the checks above -- the receiver's rule exactly (vectorised, with
             a short sequential pass only over runs of counter rejections; see
             :func:`counter_check`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dbc.codec import Codec, MessageSpec, SignalSpec
from dbc.e2e import COUNTER_MODULO, CRC_TABLE_ARRAY, MAX_COUNTER_JUMP, id_seed
from dbc.kernel import crc_rows
from dbc.receive import TIMEOUT_CYCLES
from tools.logio.logs import FrameArrays

REASONS = ("length", "crc", "range", "counter")


@dataclass
class DecodedMessage:
    """One message's frames from a log: decoded values and E2E verdicts."""

    spec: MessageSpec
    #: indices into the decoded FrameArrays of this message's frames, log order
    rows: np.ndarray
    time_s: np.ndarray
    #: every signal of the DBC message (CRC and counter too), raw integers (int64)
    raw: dict[str, np.ndarray]
    #: True where the frame passes all E2E checks
    accepted: np.ndarray
    counts: dict[str, int] = field(default_factory=dict)

    def physical(self, name: str, accepted_only: bool = True) -> np.ndarray:
        """Physical values of signal ``name`` (float64)."""
        sig = signal_by_name(self.spec, name)
        raw = self.raw[name][self.accepted] if accepted_only else self.raw[name]
        return raw * sig.scale + sig.offset

    def accepted_time_s(self) -> np.ndarray:
        return self.time_s[self.accepted]


def all_signals(spec: MessageSpec) -> tuple[SignalSpec, ...]:
    """Every signal of the message in layout order (CRC, counter, then the rest)."""
    extra = tuple(s for s in (spec.crc, spec.counter) if s is not None)
    return tuple(sorted(extra + spec.signals, key=lambda s: s.start))


def signal_by_name(spec: MessageSpec, name: str) -> SignalSpec:
    for sig in all_signals(spec):
        if sig.name == name:
            return sig
    raise KeyError(f"{spec.name} has no signal {name}")


def decode_raw(spec: MessageSpec, data: np.ndarray) -> dict[str, np.ndarray]:
    """Raw values (int64) of every signal from an (n, 8) uint8 matrix; no checks."""
    word = np.ascontiguousarray(data, dtype=np.uint8).view("<u8").ravel()
    out: dict[str, np.ndarray] = {}
    for sig in all_signals(spec):
        raw = ((word >> np.uint64(sig.start)) & np.uint64(sig.mask)).astype(np.int64)
        if sig.signed:
            raw = np.where(raw >= (1 << (sig.length - 1)), raw - (1 << sig.length), raw)
        out[sig.name] = raw
    return out


def to_physical(spec: MessageSpec, raw: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``raw * scale + offset`` for every signal in ``raw`` (float64)."""
    return {
        sig.name: raw[sig.name] * sig.scale + sig.offset
        for sig in all_signals(spec)
        if sig.name in raw
    }


def crc_ok(frame_id: int, data: np.ndarray, length: int) -> np.ndarray:
    """Per row: byte 0 equals the CRC8 over data ID (LE) and bytes 1..length-1
    (:func:`dbc.kernel.crc_rows`, the one CRC)."""
    out = np.zeros(data.shape[0], dtype=bool)
    crc_rows(CRC_TABLE_ARRAY, id_seed(frame_id), length,
             np.ascontiguousarray(data, dtype=np.uint8), out)
    return out


def counter_check(
    counter: np.ndarray, time_s: np.ndarray, timeout_s: float
) -> tuple[np.ndarray, int]:
    """The receiver's alive-counter rule over frames that passed the other checks.

    delta = (counter - previous counter) mod 16 against the previous frame that
    passed (the receiver's last counter is always that one's: it resynchronises
    on a big jump, and a repeat leaves it unchanged).  delta 0 is rejected, also
    after a timeout; a frame more than ``timeout_s`` after the last *accepted*
    one resynchronises; otherwise delta 1..MAX_COUNTER_JUMP is accepted and
    ``delta - 1`` frames are counted lost.  Returns (accepted mask, lost frames).
    """
    n = counter.size
    accepted = np.ones(n, dtype=bool)
    if n == 0:
        return accepted, 0
    delta = np.ones(n, dtype=np.int64)  # the first frame is taken as it comes
    delta[1:] = (counter[1:] - counter[:-1]) % COUNTER_MODULO
    stale = np.zeros(n, dtype=bool)
    stale[1:] = (time_s[1:] - time_s[:-1]) > timeout_s
    in_seq = (delta >= 1) & (delta <= MAX_COUNTER_JUMP)
    # verdicts assuming the previous frame was accepted (true until the first rejection)
    assumed = (delta != 0) & (stale | in_seq)
    bad = np.flatnonzero(~assumed)
    k = 0
    while k < bad.size:
        j = int(bad[k])
        last_accepted_s = float(time_s[j - 1])  # accepted: everything before j was
        while j < n:
            stale[j] = time_s[j] - last_accepted_s > timeout_s
            if delta[j] != 0 and (stale[j] or in_seq[j]):
                break  # accepted; the assumption holds again from j + 1
            accepted[j] = False
            j += 1
        k = int(np.searchsorted(bad, j + 1))
    lost = int(np.sum((delta - 1)[accepted & ~stale & (delta > 1)]))
    return accepted, lost


def check_frames(
    spec: MessageSpec, time_s: np.ndarray, dlc: np.ndarray, data: np.ndarray,
    raw: dict[str, np.ndarray],
) -> tuple[np.ndarray, dict[str, int]]:
    """E2E checks of one message's frames: (accepted mask, counts per reason)."""
    n = time_s.size
    counts = {reason: 0 for reason in REASONS}
    ok = dlc == spec.length
    counts["length"] = int(np.count_nonzero(~ok))
    if spec.crc is not None:
        good = crc_ok(spec.frame_id, data, spec.length)
        counts["crc"] = int(np.count_nonzero(ok & ~good))
        ok &= good
    in_range = np.ones(n, dtype=bool)
    for sig in spec.signals:
        values = raw[sig.name]
        in_range &= (values >= sig.raw_min) & (values <= sig.raw_max)
    counts["range"] = int(np.count_nonzero(ok & ~in_range))
    ok &= in_range
    lost = 0
    if spec.counter is not None:
        passing = np.flatnonzero(ok)
        cycle_s = (spec.cycle_time_ms or 100) / 1000.0
        good_counter, lost = counter_check(
            raw[spec.counter.name][passing], time_s[passing], TIMEOUT_CYCLES * cycle_s
        )
        counts["counter"] = int(np.count_nonzero(~good_counter))
        ok[passing[~good_counter]] = False
    counts["frames"] = int(n)
    counts["accepted"] = int(np.count_nonzero(ok))
    counts["rejected"] = int(n - counts["accepted"])
    counts["lost_frames"] = lost
    return ok, counts


def decode_frames(frames: FrameArrays, codec: Codec) -> dict[str, DecodedMessage]:
    """Decode and check every frame of a known ID, grouped per message name (the
    periodic messages: XCP's frames are left out).

    ``frames`` should hold only DBC IDs (see :func:`tools.logio.logs.known_frames`);
    other IDs are ignored here.
    """
    out: dict[str, DecodedMessage] = {}
    ids = frames.arbitration_id
    order = np.argsort(ids, kind="stable")
    sorted_ids = ids[order]
    for frame_id, spec in sorted(codec.by_id.items()):
        if not spec.protected:  # XCP's event frames: no signals to check (docs/XCP.md)
            continue
        lo, hi = np.searchsorted(sorted_ids, [frame_id, frame_id + 1])
        rows = order[lo:hi]
        if rows.size == 0:
            continue
        rows = rows[~frames.is_extended[rows] & ~frames.is_remote[rows]]
        data = frames.data[rows]
        raw = decode_raw(spec, data)
        time_s = frames.timestamp_s[rows]
        accepted, counts = check_frames(spec, time_s, frames.dlc[rows], data, raw)
        out[spec.name] = DecodedMessage(spec, rows, time_s, raw, accepted, counts)
    return out


def rejection_totals(decoded: dict[str, DecodedMessage]) -> dict[str, int]:
    """Counts of each rejection reason summed over messages."""
    total = {reason: 0 for reason in REASONS}
    for msg in decoded.values():
        for reason in REASONS:
            total[reason] += msg.counts.get(reason, 0)
    return total
