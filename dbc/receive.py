"""Receive checks and supervision for one bus node.

:class:`Receiver` takes every frame a node sees and either accepts it
(storing its raw values) or rejects it with a reason, counting each reason:

``unknown_id``  the arbitration ID is not in the DBC (or is extended/remote/FD)
``length``      DLC differs from the DBC's
``crc``         CRC byte wrong (see :mod:`dbc.e2e`)
``counter``     alive counter repeated or jumped too far
``range``       a raw value outside the signal's DBC minimum..maximum
``own_id``      a message this node sends, from someone else: a node does not
                receive its own frames (python-can's ``receive_own_messages``
                off, as on SocketCAN and in the SIL), so any such frame is an
                impostor's; the time of the last one is kept
                (:attr:`Receiver.own_id_last_s`)
``stale``       the alive counter does not move with time: a sender's counter
                advances one per cycle time (the nodes here tie it to their
                schedule: a missed deadline advances it too), so ``counter - now / cycle``
                (mod 16, its *phase* against this node's clock) stays put,
                within ``PHASE_TOLERANCE`` frames of jitter, and follows slow
                clock drift (a new phase once ``PHASE_FOLLOW_FRAMES`` frames in a
                row came at it: not a late frame or a burst, which would walk it
                off the sender's schedule); a frame whose phase jumped is an old frame
                (held back, delayed, replayed) and is rejected, and so is
                every frame after it at that phase, until frames arrive at
                the old phase again or -- if the jump came after a silence
                longer than the timeout, as when a sender restarts -- the
                new phase has lasted ``RELOCK_S`` (a restart, or a delay
                that never ends: beyond what a counter can tell; frames
                back at the first phase are then taken at once).  A jump
                without a silence (frames replayed in place of the real
                ones) is never taken.  The phase is taken from the first
                ``ACQUIRE_S`` of a message's frames, as the phase most of them
                came at (no frame is judged ``stale`` in that time): a
                sender's first cycles can run late (its first step, a loaded
                machine: in the emulated vcan guest the first frame or two of
                each node came 50-80 ms late), and a phase taken from one of
                them would make every on-time frame after it look stale.  A
                frame counts in full only when it came on the sender's schedule
                (the next counter, one cycle after the one before), and the
                phase is taken once ``ACQUIRE_ON_SCHEDULE_FRAMES`` did (at most
                ``ACQUIRE_MAX_S`` from the first frame): a sender behind its
                schedule for its whole first half second (a new interpreter's
                first steps beside a running node on one emulated CPU) sends
                late and skips cycles, and a phase taken from those frames
                had its on-time frames refused as stale for the rest of the run.  A shift by a
                multiple of 16 frames looks like none (the counter's
                limit; the TCU's plausibility checks see what it means)
``early``       (messages named ``exclusive``) a frame less than half a cycle
                time after the last accepted one of its message (by the
                bus's timestamps, as ``stale``): a second
                sender interleaving its frames with the one the receiver is
                locked onto; the first sender keeps the message.  One sender's
                frames held back and sent at once (a stall of its host or of a bus
                server) are such frames too, but they carry the counters that
                follow the last accepted one, in order, and the sender's next frame
                follows them: such a burst is no evidence.  So is a sender behind
                its schedule that skipped cycles: its counter moves with time, so
                its next frame, sent soon after a late one, is ahead by the cycles
                skipped (up to ``MAX_COUNTER_JUMP``).  An early frame out of
                that sequence, or an accepted frame whose counter an early frame
                carried already (a stranger sending counter + 1 before the genuine
                sender), is; ``EARLY_CONFLICT_FRAMES`` of them, each within
                ``EARLY_CONFLICT_S`` of the one before, are a stranger on the bus,
                kept as :attr:`Receiver.conflict_last_s` with ``own_id``'s

With SecOC (a :class:`dbc.secoc.SecOc` given), a secured message's frame is
held after its stateless checks (length, CRC, range) until its authenticator
frame arrives, and only then goes through the checks that keep state
(``early``, ``stale``, ``counter``); it is rejected as

``auth_missing``   no authenticator linked to it within two cycle times (also an
                   authenticator with nothing to link to)
``auth_mac``       its authenticator's MAC is wrong (forged, altered, another key)
``auth_freshness`` the MAC is right, the freshness value is not new (a replay) or
                   not near this node's clock

(:mod:`dbc.secoc`).  Without SecOC, authenticator frames are ignored.

Frames in the DBC that are not addressed to this node are ignored and
counted as ``ignored`` (they belong on the bus); so are the on-event
diagnostic frames (no cycle time, no E2E: ISO-TP), which the TCU node hands
to its UDS server before this (:mod:`ecu.uds`).  Nothing here raises on any
frame content.

Supervision: a message is *fresh* while the last accepted frame is at most
``TIMEOUT_CYCLES`` (4.5) cycle times old: up to four frames in a row may be
lost, and a silent sender is seen 40..45 ms after its last frame.  Each
fresh -> stale transition counts one ``timeout``.

Validity of the inputs (:meth:`Receiver.inputs_valid`) has two levels:

* all required messages stale at once (the sender, its bus or its E2E
  protection has failed: a common cause) -> invalid after 4.5 cycle times:
  within the TCU's 50 ms budget;
* any single required message older than ``SINGLE_TIMEOUT_CYCLES`` (10)
  cycle times -> invalid.  Random loss of single frames (20 % and more) then
  never degrades the TCU, since it does not stop all messages at once, while
  a lost message still does, 100 ms after its last frame.

Before every required message has arrived once, the inputs are invalid.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cvtbase.jit import bound, jit
from dbc.codec import Codec, MessageSpec
from dbc.e2e import COUNTER_MODULO, MAX_COUNTER_JUMP
from dbc.kernel import CHECK_CRC, CHECK_LENGTH, CHECK_RANGE, check_frame
from dbc.secoc import SECURED, VERIFY_FRESHNESS, VERIFY_OK, SecOc

TIMEOUT_CYCLES = 4.5
SINGLE_TIMEOUT_CYCLES = 10.0

REJECT_REASONS = ("unknown_id", "length", "crc", "counter", "range", "own_id", "early",
                  "stale", "auth_missing", "auth_mac", "auth_freshness")
#: SecOC: a secured frame waits for its authenticator at most this many cycle times
#: (its sender puts both on the bus together; a real-time receiver may read them
#: either side of its own cycle's work, a loaded one 10 ms and more apart)
AUTH_WAIT_CYCLES = 2.0
#: ... and at most this many of one message wait at once (the oldest is dropped)
AUTH_MAX_PENDING = 4
#: ``stale``: the phase may move this many frames (jitter, drift) ...
PHASE_TOLERANCE = 2
#: ... and the phase held follows a new one (the clocks' drift) once this many frames in
#: a row came at it, not a single late frame or a burst: following each accepted frame,
#: a burst's frames (a sender's stall, each within the tolerance of the one before) walked
#: the phase held 3 frames from the sender's schedule, and every on-time frame after it
#: was stale (seen in a hil run: 224 of the TCU's frames refused by the plant)
PHASE_FOLLOW_FRAMES = 8
#: ... and a new phase is taken after it lasted this long (s)
RELOCK_S = 2.0
#: the phase is first taken over this long from the first frame (s): the phase most
#: frames came at, no frame judged ``stale`` meanwhile ...
ACQUIRE_S = 0.5
#: ... counting a frame in full only when it came on the sender's schedule (the next
#: counter, one cycle time after the last, within half a cycle), and the others at
#: this weight (they decide only where no frame came on schedule): a sender behind
#: its schedule (its first steps on a loaded machine) sends late and skips cycles,
#: and a phase taken from those frames would make its on-time frames after them stale
ACQUIRE_OFF_SCHEDULE_WEIGHT = 1.0 / 4096.0
#: ... and going on past ACQUIRE_S until this many frames came on schedule, for at
#: most ACQUIRE_MAX_S from the first frame
ACQUIRE_ON_SCHEDULE_FRAMES = 4
ACQUIRE_MAX_S = 5.0
#: ``early``: a frame this soon (in cycle times) after the last accepted one
EXCLUSIVE_MIN_CYCLES = 0.5
#: ``early`` frames of a message each this close to the one before (s), this many in a
#: row: a second sender (a stranger, one after every genuine frame), not a burst of the
#: genuine sender's frames held back by a stall of the host or a bus server (a 40 ms
#: stall flushes 3; the realtime HIL runs see such stalls in most minutes)
EARLY_CONFLICT_S = 0.1
EARLY_CONFLICT_FRAMES = 5
_CHECK_REASONS = {CHECK_LENGTH: "length", CHECK_CRC: "crc", CHECK_RANGE: "range"}
#: every rejection code of :func:`receive_frame` (the ``COMMIT_*`` ones set below)
_REASONS = dict(_CHECK_REASONS)


@dataclass
class RxCounts:
    accepted: int = 0
    ignored: int = 0
    lost_frames: int = 0
    timeouts: int = 0
    unknown_id: int = 0
    length: int = 0
    crc: int = 0
    counter: int = 0
    range: int = 0
    own_id: int = 0
    early: int = 0
    stale: int = 0
    auth_missing: int = 0
    auth_mac: int = 0
    auth_freshness: int = 0

    @property
    def rejected(self) -> int:
        return (self.unknown_id + self.length + self.crc + self.counter + self.range
                + self.own_id + self.early + self.stale + self.auth_missing + self.auth_mac
                + self.auth_freshness)

    def as_dict(self) -> dict[str, int]:
        return {
            "accepted": self.accepted,
            "ignored": self.ignored,
            "lost_frames": self.lost_frames,
            "timeouts": self.timeouts,
            "unknown_id": self.unknown_id,
            "length": self.length,
            "crc": self.crc,
            "counter": self.counter,
            "range": self.range,
            "own_id": self.own_id,
            "early": self.early,
            "stale": self.stale,
            "auth_missing": self.auth_missing,
            "auth_mac": self.auth_mac,
            "auth_freshness": self.auth_freshness,
            "rejected": self.rejected,
        }


# The state the checks that keep state (``early``, ``stale``, ``counter``) keep per
# message: one float64 vector per slot (``RxSlot.st``), read and written by the
# compiled :func:`commit_state` (integers held exactly; NaN for "none").
ST_LAST_TIME = 0        # now_s of the last accepted frame (-inf: none)
ST_LAST_COUNTER = 1     # its alive counter (-1: none)
ST_FRESH = 2            # 1: fresh (see Receiver.update)
ST_MIN_INTERVAL = 3     # ``early``: frames closer than this to the last accepted one; 0 off
ST_PHASE = 4            # the counter's phase against this node's clock; -1: none yet
ST_SUSPECT_SINCE = 5    # a jumped phase seen since (NaN: none) ...
ST_SUSPECT_PHASE = 6    # ... and that phase
ST_AFTER_GAP = 7        # 1: the jump came after a silence (a restart: taken after RELOCK_S)
ST_PREVIOUS_PHASE = 8   # the phase before one taken that way (frames back at it: at once)
ST_ACQUIRE_UNTIL = 9    # the phase is being taken until this time ...
ST_LAST_SEEN = 10       # the last frame that passed its length, CRC and range checks
ST_LAST_ARRIVAL = 11    # the bus's timestamp of the last accepted frame (``early``)
ST_EARLY_PREV = 12      # ... and of the last frame rejected as ``early``
ST_EARLY_RUN = 13       # evidence of a second sender in a row
ST_BURST_COUNTER = 14   # the counter of the last early frame continuing the sequence; -1
ST_TIMEOUT = 15         # the message's timeout (s)
ST_HAS_COUNTER = 16     # 1: the message has an alive counter
ST_TIME_CHECK = 17      # 1: the ``stale`` check is on (Receiver.time_check)
ST_ACQUIRE_START = 18   # ... since the first frame (its time) ...
ST_ON_SCHEDULE = 19     # ... with this many frames on the sender's schedule meanwhile ...
ST_VOTES = 20           # ... from the frames counted at each phase meanwhile (16 cells)
ST_FOLLOW_PHASE = ST_VOTES + COUNTER_MODULO  # a phase near the one held, frames came at ...
ST_FOLLOW_RUN = ST_FOLLOW_PHASE + 1          # ... this many in a row (PHASE_FOLLOW_FRAMES)
ST_SINGLE_TIMEOUT = ST_FOLLOW_RUN + 1        # the message's single timeout (s; inputs_valid)
ST_SIZE = ST_SINGLE_TIMEOUT + 1
#: :func:`commit_state` / :func:`receive_frame` results beyond dbc.kernel's CHECK_*
COMMIT_EARLY, COMMIT_STALE, COMMIT_COUNTER = 4, 5, 6
_REASONS.update({COMMIT_EARLY: "early", COMMIT_STALE: "stale", COMMIT_COUNTER: "counter"})
#: :func:`receive_frame`'s rejection codes and their reasons (the lock-step lane's
#: kernel counts its rejections by code: :mod:`tools.sim.lockstep_kernel`)
REJECT_CODES: dict[int, str] = _REASONS


def slot_state(timeout_s: float, has_counter: bool, time_check: bool,
               st: np.ndarray | None = None,
               single_timeout_s: float | None = None) -> np.ndarray:
    """A message's state vector before its first frame (written into ``st`` if given);
    ``single_timeout_s`` default ``SINGLE_TIMEOUT_CYCLES`` cycle times."""
    st = np.zeros(ST_SIZE) if st is None else st
    st[ST_LAST_TIME] = st[ST_ACQUIRE_UNTIL] = st[ST_LAST_SEEN] = -np.inf
    st[ST_ACQUIRE_START] = -np.inf
    st[ST_LAST_ARRIVAL] = st[ST_EARLY_PREV] = -np.inf
    st[ST_LAST_COUNTER] = st[ST_PHASE] = st[ST_SUSPECT_PHASE] = -1.0
    st[ST_PREVIOUS_PHASE] = st[ST_BURST_COUNTER] = st[ST_FOLLOW_PHASE] = -1.0
    st[ST_SUSPECT_SINCE] = np.nan
    st[ST_TIMEOUT] = timeout_s
    st[ST_SINGLE_TIMEOUT] = SINGLE_TIMEOUT_CYCLES / TIMEOUT_CYCLES * timeout_s \
        if single_timeout_s is None else single_timeout_s
    st[ST_HAS_COUNTER] = float(has_counter)
    st[ST_TIME_CHECK] = float(time_check)
    return st


# Supervision, on the state of every message of a node (one row each: Receiver.st),
# the same code for every lane (Receiver's methods and the lock-step lane's kernel)

@jit
def supervise(st: np.ndarray, now_s: float) -> int:
    """Advance every message to ``now_s``: a fresh one whose last accepted frame is
    older than its timeout goes stale; returns how many went stale (each a
    ``timeout``)."""
    n = 0
    for i in range(st.shape[0]):
        if st[i, ST_FRESH] != 0.0 and now_s - st[i, ST_LAST_TIME] > st[i, ST_TIMEOUT]:
            st[i, ST_FRESH] = 0.0
            n += 1
    return n


@jit
def inputs_valid_at(st: np.ndarray, required: np.ndarray, now_s: float) -> bool:
    """The two-level validity of the ``required`` messages (rows of ``st``) at ``now_s``
    (after :func:`supervise`): every one received and none older than its single
    timeout, and at least one fresh (see the module doc); True without any."""
    any_fresh = False
    for k in range(required.shape[0]):
        r = required[k]
        # (never received: its last time is -inf, older than any timeout)
        if now_s - st[r, ST_LAST_TIME] > st[r, ST_SINGLE_TIMEOUT]:
            return False
        if st[r, ST_FRESH] != 0.0:
            any_fresh = True
    return any_fresh or required.shape[0] == 0


@jit
def fresh_at(row: np.ndarray, now_s: float) -> bool:
    """One message (its row of ``st``) fresh at ``now_s``: its last accepted frame at
    most its timeout old, without :func:`supervise` having to run first."""
    return row[ST_FRESH] != 0.0 and now_s - row[ST_LAST_TIME] <= row[ST_TIMEOUT]


# A receiver's strangers (Receiver.conflicts, NaN: never): a frame with one of the node's
# own IDs from someone else (``own_id``), first and last seen; a second sender of an
# exclusive message (``early``'s evidence), first and last; either of them
CF_OWN_FIRST, CF_OWN_LAST, CF_EARLY_FIRST, CF_EARLY_LAST, CF_FIRST, CF_LAST = range(6)
N_CF = 6


@jit
def note_stranger(cf: np.ndarray, own: bool, now_s: float) -> None:
    """A stranger seen at ``now_s`` (a frame with one of the node's own IDs, ``own``, or
    a second sender's evidence): its kind's first and last time, and either's."""
    first = CF_OWN_FIRST if own else CF_EARLY_FIRST
    if cf[first] != cf[first]:
        cf[first] = now_s
    cf[first + 1] = now_s
    if cf[CF_FIRST] != cf[CF_FIRST]:
        cf[CF_FIRST] = now_s
    cf[CF_LAST] = now_s


def _seen(cf: np.ndarray, cell: int) -> float | None:
    value = float(cf[cell])
    return None if value != value else value


@dataclass
class RxSlot:
    spec: MessageSpec
    #: the last accepted raw values (its row of :attr:`Receiver.values`, live)
    raw: np.ndarray
    timeout_s: float
    single_timeout_s: float
    #: the message's row in the codec's layout (:func:`dbc.kernel.check_frame`)
    row: int
    #: the checked values before they are committed to ``raw``
    scratch: np.ndarray
    #: the state of the checks that keep state (``ST_*``; :func:`commit_state`)
    st: np.ndarray
    #: (as ``st``, for the readers in Python: the same values, set with it)
    last_time_s: float = float("-inf")
    fresh: bool = False
    received: bool = False
    per_reason: dict[str, int] = field(default_factory=dict)
    #: SecOC: this message is secured (its frames wait for their authenticator)
    secured: bool = False
    #: frames waiting: [time_s, bytes, alive counter, a wrong MAC seen, checked values]
    pending: list[list] = field(default_factory=list)  # type: ignore[type-arg]
    #: the last accepted complete freshness value (-1: none yet)
    last_fv: int = -1
    cycle_s: float = 0.1
    #: :func:`receive_frame` bound to this slot: ``check(data, stamp_s, now_s)`` for a
    #: frame whose data is a ``bytearray`` (:func:`cvtbase.jit.bound`)
    check: Any = None
    #: its row in the receiver's :attr:`Receiver.st` and :attr:`Receiver.scratch`
    index: int = 0

    @property
    def last_counter(self) -> int:
        return int(self.st[ST_LAST_COUNTER])

    @property
    def phase(self) -> int:
        return int(self.st[ST_PHASE])


@jit
def _near_phase(a: int, b: int) -> bool:
    """Two counter phases within ``PHASE_TOLERANCE`` of each other (mod 16)."""
    d = (a - b) % COUNTER_MODULO
    return d <= PHASE_TOLERANCE or d >= COUNTER_MODULO - PHASE_TOLERANCE


@jit
def _second_sender_run(st: np.ndarray, stamp_s: float) -> bool:
    """Evidence of a second sender: True when it makes EARLY_CONFLICT_FRAMES in a row,
    each within EARLY_CONFLICT_S of the one before (a stranger)."""
    run = st[ST_EARLY_RUN] + 1.0 if stamp_s - st[ST_EARLY_PREV] <= EARLY_CONFLICT_S else 1.0
    st[ST_EARLY_RUN] = run
    return run >= EARLY_CONFLICT_FRAMES


@jit
def commit_state(st: np.ndarray, counter: int, stamp_s: float, now_s: float
                 ) -> tuple[int, int, bool]:
    """The checks that keep state (``early``, ``stale``, ``counter``) of one frame of a
    message whose length, CRC and range passed, on its state ``st`` (``ST_*``):
    returns (0 or a ``COMMIT_*`` rejection, frames lost before it, a stranger seen).
    Accepted, ``st`` holds it as the last frame (``now_s`` its time, ``stamp_s`` the
    bus's timestamp; ``counter`` its alive counter, -1 for none)."""
    stranger = False
    lost = 0
    fresh = st[ST_FRESH] != 0.0
    timeout_s = st[ST_TIMEOUT]
    min_interval = st[ST_MIN_INTERVAL]
    if min_interval > 0.0 and fresh and stamp_s - st[ST_LAST_ARRIVAL] < min_interval:
        # too soon after the last accepted frame: one sender's frames held back
        # and sent at once (a stall of its host or of a bus server) carry the
        # counters that follow the last accepted one, in order, or ahead of it by
        # the cycles a sender behind its schedule skipped (its counter moves with
        # time); a second sender's do not, or its counters come again from the
        # genuine sender
        base = int(st[ST_BURST_COUNTER]) if st[ST_BURST_COUNTER] >= 0.0 \
            else int(st[ST_LAST_COUNTER])
        ahead = (counter - base) % COUNTER_MODULO
        if counter >= 0 and base >= 0 and 1 <= ahead <= MAX_COUNTER_JUMP:
            st[ST_BURST_COUNTER] = counter
        else:
            stranger = _second_sender_run(st, stamp_s)
        st[ST_EARLY_PREV] = stamp_s
        return COMMIT_EARLY, lost, stranger
    last = int(st[ST_LAST_COUNTER])
    if st[ST_BURST_COUNTER] >= 0.0:
        # the first frame after early ones (a burst is only taken with counters,
        # after an accepted frame): a counter they carried already is the genuine
        # sender's after a stranger's (a burst's frames are not sent again)
        burst_counter = int(st[ST_BURST_COUNTER])
        burst = (burst_counter - last) % COUNTER_MODULO
        if (counter - last) % COUNTER_MODULO <= burst:
            stranger = _second_sender_run(st, stamp_s)
        else:
            # the burst's frames were the sender's, in order: the sequence
            # goes on from the last of them (their values are lost, not wrong)
            lost += burst
            last = burst_counter
            st[ST_LAST_COUNTER] = last
        st[ST_BURST_COUNTER] = -1.0
    seen_s = st[ST_LAST_SEEN]
    st[ST_LAST_SEEN] = now_s
    if st[ST_HAS_COUNTER] != 0.0:
        phase = (counter - int(np.rint(stamp_s * TIMEOUT_CYCLES / timeout_s))) % COUNTER_MODULO
        old_phase = int(st[ST_PHASE])
        previous = int(st[ST_PREVIOUS_PHASE])
        follow = False  # near the phase held: it follows only a run of frames (below)
        if st[ST_TIME_CHECK] == 0.0:
            pass
        elif old_phase < 0 or stamp_s < st[ST_ACQUIRE_UNTIL] or (
                st[ST_ON_SCHEDULE] < ACQUIRE_ON_SCHEDULE_FRAMES
                and stamp_s < st[ST_ACQUIRE_START] + ACQUIRE_MAX_S):
            # taking the phase: ACQUIRE_S, and on while too few frames came on the
            # sender's schedule (a sender behind it)
            if old_phase < 0:
                st[ST_ACQUIRE_UNTIL] = stamp_s + ACQUIRE_S
                st[ST_ACQUIRE_START] = stamp_s
            cycle_s = timeout_s / TIMEOUT_CYCLES
            if last >= 0 and (counter - last) % COUNTER_MODULO == 1 and \
                    abs(stamp_s - st[ST_LAST_ARRIVAL] - cycle_s) <= 0.5 * cycle_s:
                st[ST_VOTES + phase] += 1.0  # on the sender's schedule
                st[ST_ON_SCHEDULE] += 1.0
            else:
                st[ST_VOTES + phase] += ACQUIRE_OFF_SCHEDULE_WEIGHT
            # the phase most frames came at (the first of equals): taken below
            best = 0
            for v in range(1, COUNTER_MODULO):
                if st[ST_VOTES + v] > st[ST_VOTES + best]:
                    best = v
            phase = best
        elif previous >= 0 and _near_phase(phase, previous):
            st[ST_PHASE] = previous  # back on the sender's first time base
            st[ST_PREVIOUS_PHASE] = -1.0
        elif old_phase >= 0 and not _near_phase(phase, old_phase):
            if st[ST_SUSPECT_SINCE] != st[ST_SUSPECT_SINCE] or \
                    not _near_phase(phase, int(st[ST_SUSPECT_PHASE])):
                # after a silence (no frame at all), not after rejected ones
                st[ST_AFTER_GAP] = 1.0 if now_s - seen_s > timeout_s else 0.0
                st[ST_SUSPECT_SINCE] = now_s
                st[ST_SUSPECT_PHASE] = phase
            if st[ST_AFTER_GAP] == 0.0 or now_s - st[ST_SUSPECT_SINCE] < RELOCK_S:
                return COMMIT_STALE, lost, stranger
            if previous < 0:
                st[ST_PREVIOUS_PHASE] = old_phase
        else:
            follow = True
        st[ST_SUSPECT_SINCE] = np.nan
        last_time = st[ST_LAST_TIME]
        if not (fresh and (counter - last) % COUNTER_MODULO == 1
                and now_s - last_time <= timeout_s):
            # anything but the next frame in sequence of a fresh message
            stale = not fresh or now_s - last_time > timeout_s
            if last >= 0:
                delta = (counter - last) % COUNTER_MODULO
                if delta == 0:  # repeated, also after a timeout: a frozen sender stays out
                    return COMMIT_COUNTER, lost, stranger
                if stale:
                    delta = 1  # first frame after a timeout: resynchronise on it
                elif delta > MAX_COUNTER_JUMP:
                    st[ST_LAST_COUNTER] = counter  # resynchronise on it
                    return COMMIT_COUNTER, lost, stranger
                lost += delta - 1
        st[ST_LAST_COUNTER] = counter
        if not follow:  # taken, relocked, back on the first time base, or no time check
            st[ST_PHASE] = phase
            st[ST_FOLLOW_RUN] = 0.0
        elif phase == old_phase:
            st[ST_FOLLOW_RUN] = 0.0
        else:  # drift moves the phase for good; a late frame or a burst does not
            if phase == int(st[ST_FOLLOW_PHASE]):
                st[ST_FOLLOW_RUN] += 1.0
            else:
                st[ST_FOLLOW_PHASE] = phase
                st[ST_FOLLOW_RUN] = 1.0
            if st[ST_FOLLOW_RUN] >= PHASE_FOLLOW_FRAMES:
                st[ST_PHASE] = phase
                st[ST_FOLLOW_RUN] = 0.0
    st[ST_LAST_TIME] = now_s
    st[ST_LAST_ARRIVAL] = stamp_s
    st[ST_FRESH] = 1.0
    return 0, lost, stranger


@jit
def receive_frame(tx_i: np.ndarray, row: int, scratch: np.ndarray, values: np.ndarray,
                  st: np.ndarray, data: np.ndarray, stamp_s: float,
                  now_s: float) -> tuple[int, int, bool]:
    """One frame of an unsecured message through every check: length, CRC and range
    (:func:`dbc.kernel.check_frame`, the values into ``scratch``), then
    :func:`commit_state`; accepted, its values into ``values`` (the slot's ``raw``).
    Returns (0, a ``CHECK_*`` or a ``COMMIT_*`` rejection; frames lost; a stranger
    seen)."""
    code = check_frame(tx_i, row, data, scratch, True)
    if code:
        return code, 0, False
    counter = data[1] & 0x0F if st[ST_HAS_COUNTER] != 0.0 else -1  # bits 8..11
    result = commit_state(st, counter, stamp_s, now_s)
    if result[0] == 0:
        values[:] = scratch
    return result


class Receiver:
    """Checks and stores the frames one node receives."""

    def __init__(self, codec: Codec, node: str, required: Iterable[str] = (),
                 exclusive: Iterable[str] = (), time_check: bool = True,
                 secoc: SecOc | None = None) -> None:
        self.codec = codec
        self.node = node
        #: the ``stale`` check (counter against this node's clock); off: the checks
        #: of a log decoder (:mod:`tools.logio.decode`), which has no such rule
        self.time_check = time_check
        self.counts = RxCounts()
        #: IDs of the messages this node sends: received, they are an impostor's
        self.own_ids = frozenset(spec.frame_id for spec in codec.by_id.values()
                                 if node in spec.senders)
        #: the strangers seen (``CF_*``, :func:`note_stranger`; the lock-step lane's
        #: kernel writes them too): read as :attr:`own_id_last_s` ... :attr:`conflict_last_s`
        self.conflicts = np.full(N_CF, np.nan)
        # (its compiled note loaded now, on a scratch copy, not at a real-time node's first
        # stranger)
        note_stranger(self.conflicts.copy(), True, 0.0)
        self.slots: dict[int, RxSlot] = {}
        self.secoc = secoc
        auth_names = set(SECURED.values())
        # the on-event frames without counter and CRC (the UDS frames, ISO-TP, and
        # XCP's: docs/DIAGNOSTICS.md, docs/XCP.md) are no node's periodic input:
        # the node's diagnostic server and XCP slave take them before this
        specs = [spec for spec in codec.by_id.values()
                 if node in spec.receivers and spec.name not in auth_names and spec.protected]
        #: every message's state (``ST_*``), a row each (``RxSlot.st`` is its row), and
        #: the checked values before they are stored, a row each (``RxSlot.scratch``)
        self.st = np.zeros((len(specs), ST_SIZE))
        self.scratch = np.zeros((len(specs), max((len(s.signals) for s in specs), default=1)),
                                dtype=np.int64)
        #: the last accepted values, a row each (``RxSlot.raw`` is its row): written by
        #: :func:`receive_frame` as it accepts a frame
        self.values = np.zeros_like(self.scratch)
        for index, spec in enumerate(specs):
            cycle_s = (spec.cycle_time_ms or 100) / 1000.0
            self.slots[spec.frame_id] = RxSlot(
                spec=spec,
                raw=self.values[index, :len(spec.signals)],
                timeout_s=TIMEOUT_CYCLES * cycle_s,
                single_timeout_s=SINGLE_TIMEOUT_CYCLES * cycle_s,
                row=codec.row[spec.frame_id],
                scratch=self.scratch[index, :len(spec.signals)],
                st=slot_state(TIMEOUT_CYCLES * cycle_s, spec.counter is not None,
                              time_check, self.st[index], SINGLE_TIMEOUT_CYCLES * cycle_s),
                cycle_s=cycle_s,
                index=index,
            )
        #: SecOC: authenticator frame ID -> the slot of the message it secures
        self._auth_slot: dict[int, RxSlot] = {}
        if secoc is not None:
            for name, auth in SECURED.items():
                slot = self.slots.get(codec.message(name).frame_id)
                if slot is not None:
                    slot.secured = True
                    auth_id = codec.message(auth).frame_id
                    self._auth_slot[auth_id] = slot
        for name in exclusive:
            slot = self.slots[codec.message(name).frame_id]
            slot.st[ST_MIN_INTERVAL] = EXCLUSIVE_MIN_CYCLES * slot.timeout_s / TIMEOUT_CYCLES
        self.required = tuple(codec.message(name).frame_id for name in required)
        for frame_id in self.required:
            if frame_id not in self.slots:
                raise ValueError(f"{node} does not receive frame 0x{frame_id:X}")
        #: the required messages' rows of :attr:`st`
        self.required_rows = np.array([self.slots[i].index for i in self.required],
                                      dtype=np.int64)
        self._supervise = bound(supervise, self.st, rest=(0.0,))
        self._valid = bound(inputs_valid_at, self.st, self.required_rows, rest=(0.0,))
        self.last_reject: tuple[float, int, str] | None = None
        self._tx_i = codec.tx_i
        for slot in self.slots.values():
            slot.check = bound(receive_frame, self._tx_i, slot.row, slot.scratch, slot.raw,
                               slot.st,
                              rest=(bytearray(slot.spec.length), 0.0, 0.0))

    @property
    def own_id_first_s(self) -> float | None:
        """When the first frame with one of :attr:`own_ids` arrived (None: never)."""
        return _seen(self.conflicts, CF_OWN_FIRST)

    @property
    def own_id_last_s(self) -> float | None:
        """When the last frame with one of :attr:`own_ids` arrived (None: never)."""
        return _seen(self.conflicts, CF_OWN_LAST)

    @property
    def early_first_s(self) -> float | None:
        """When a second sender of an exclusive message was first seen (``early``)."""
        return _seen(self.conflicts, CF_EARLY_FIRST)

    @property
    def early_last_s(self) -> float | None:
        """... and last seen (None: never)."""
        return _seen(self.conflicts, CF_EARLY_LAST)

    @property
    def conflict_first_s(self) -> float | None:
        """A stranger on the bus (a frame with this node's own ID from someone else, or a
        second sender of an exclusive message): first seen (None: never) ..."""
        return _seen(self.conflicts, CF_FIRST)

    @property
    def conflict_last_s(self) -> float | None:
        """... and last seen."""
        return _seen(self.conflicts, CF_LAST)

    def _reject(self, reason: str, frame_id: int, now_s: float) -> None:
        setattr(self.counts, reason, getattr(self.counts, reason) + 1)
        self.last_reject = (now_s, frame_id, reason)

    def receive(
        self,
        frame_id: int,
        data: bytes | bytearray,
        now_s: float,
        is_extended: bool = False,
        is_remote: bool = False,
        arrival_s: float | None = None,
    ) -> MessageSpec | None:
        """Check one frame; on acceptance store its raw values and return its spec.

        ``arrival_s``: when the frame came off the bus, in any clock of the bus's
        (the interface's timestamp: the kernel's on SocketCAN, the server's on
        python-can-remote), for the ``stale`` check; default ``now_s``.  A node
        that reads its frames late (its process stalled, frames queued) would
        otherwise see a burst of frames at one time, their counters running ahead
        of it, as a phase jump."""
        slot = self.slots.get(frame_id)
        if slot is not None and not slot.secured and not is_extended and not is_remote:
            # a frame of an unsecured message (every tick's): length, CRC, unpack with
            # the range check, then the checks that keep state, in one compiled call
            # (the values in scratch until accepted)
            stamp_s = now_s if arrival_s is None else arrival_s
            if type(data) is bytearray:  # every node's frames, python-can's too
                code, lost, stranger = slot.check(data, stamp_s, now_s)
            else:  # bytes, a memoryview: numba's dispatch types it
                code, lost, stranger = receive_frame(self._tx_i, slot.row, slot.scratch,
                                                     slot.raw, slot.st, data, stamp_s, now_s)
            if code or lost or stranger:
                return self._committed(slot, frame_id, now_s, code, lost, stranger, None)
            # accepted (its values stored), nothing else to count: _committed's last
            # lines (every tick's case)
            slot.last_time_s = now_s
            slot.fresh = slot.received = True
            self.counts.accepted += 1
            return slot.spec
        if slot is None and self._auth_slot and frame_id in self._auth_slot \
                and not is_extended and not is_remote:
            return self._authenticate(frame_id, data, now_s)
        if slot is None or is_extended or is_remote:
            if not is_extended and not is_remote and frame_id in self.own_ids:
                note_stranger(self.conflicts, True, now_s)
                self._reject("own_id", frame_id, now_s)
                return None
            if not is_extended and not is_remote and frame_id in self.codec.by_id:
                self.counts.ignored += 1
                return None
            self._reject("unknown_id", frame_id, now_s)
            return None
        # a frame of a secured message (the unsecured ones are taken above): length,
        # CRC, unpack with the range check (dbc.kernel, compiled), into scratch before
        # committing anything; then it waits for its authenticator
        values = slot.scratch
        code = check_frame(self._tx_i, slot.row, data, values, True)
        if code:
            self._reject(_CHECK_REASONS[code], frame_id, now_s)
            return None
        self._expire(slot, now_s)
        if len(slot.pending) >= AUTH_MAX_PENDING:
            slot.pending.pop(0)
            self._reject("auth_missing", frame_id, now_s)
        # [arrival, bytes, alive counter (the link), a wrong MAC seen, checked values,
        #  the bus's timestamp]
        slot.pending.append([now_s, bytes(data), data[1] & 0x0F, False, values.tolist(),
                             now_s if arrival_s is None else arrival_s])
        return None  # (committed with its authenticator)

    def _expire(self, slot: RxSlot, now_s: float) -> None:
        """Drop the frames that waited too long for their authenticator."""
        wait_s = AUTH_WAIT_CYCLES * slot.cycle_s + 1e-9
        while slot.pending and now_s - slot.pending[0][0] > wait_s:
            failed = slot.pending.pop(0)[3]
            self._reject("auth_mac" if failed else "auth_missing", slot.spec.frame_id, now_s)

    def _authenticate(self, auth_id: int, data: bytes | bytearray,
                      now_s: float) -> MessageSpec | None:
        """An authenticator frame: verify the waiting frame it links to, accept that one."""
        slot = self._auth_slot[auth_id]
        entry = self.authenticated(auth_id, data, now_s)
        if entry is None:
            return None
        return self._commit(slot, slot.spec.frame_id, entry[1], entry[0], entry[4], entry[5])

    def authenticated(self, auth_id: int, data: bytes | bytearray,
                      now_s: float) -> list[Any] | None:
        """An authenticator frame's checks (:meth:`_authenticate` before it commits):
        the waiting frames expired, its fields read, the waiting frame it links to
        verified, the rejections counted; the entry of the frame it verified, taken
        off the waiting list and its freshness value kept (None: none).  The lock-step
        lane's compiled ticks (:mod:`tools.sim.lockstep_kernel`) verify their
        authenticators here after the call, the receive checks of the frame being
        the kernel's."""
        slot = self._auth_slot[auth_id]
        frame_id = slot.spec.frame_id
        self._expire(slot, now_s)
        secoc = self.secoc
        assert secoc is not None
        fields = secoc.read(auth_id, data)
        if fields is None:
            return None  # a damaged authenticator: its frame waits on, or expires
        link, truncated_fv, mac = fields
        pending = slot.pending
        for k in range(len(pending) - 1, -1, -1):  # the newest first
            entry = pending[k]
            if entry[2] != link:
                continue
            code, fv = secoc.verify(frame_id, entry[1], truncated_fv, mac, now_s, slot.last_fv)
            if code == VERIFY_OK:
                del pending[k]
                # the frames that waited longer than the authentic one were not it
                for _ in range(k):
                    failed = pending.pop(0)[3]
                    self._reject("auth_mac" if failed else "auth_missing", frame_id, now_s)
                slot.last_fv = fv
                return entry
            if code == VERIFY_FRESHNESS:
                del pending[k]
                self._reject("auth_freshness", frame_id, now_s)
                return None
            entry[3] = True  # a wrong MAC: it may still get its genuine authenticator
            return None
        self._reject("auth_missing", frame_id, now_s)  # nothing to authenticate
        return None

    def _stranger(self, now_s: float) -> None:
        """A second sender of an exclusive message (:func:`commit_state`'s evidence)."""
        note_stranger(self.conflicts, False, now_s)

    def _commit(self, slot: RxSlot, frame_id: int, data: bytes | bytearray,
                now_s: float, checked: list[int],
                stamp_s: float | None = None) -> MessageSpec | None:
        """A secured frame its authenticator verified: the checks that keep state
        (early, stale, counter: :func:`commit_state`), then store its values checked
        (``checked``); ``stamp_s`` the bus's timestamp of the frame (default ``now_s``:
        see :meth:`receive`)."""
        counter = data[1] & 0x0F if slot.spec.counter is not None else -1  # bits 8..11
        code, lost, stranger = commit_state(slot.st, counter,
                                            now_s if stamp_s is None else stamp_s, now_s)
        return self._committed(slot, frame_id, now_s, code, lost, stranger, checked)

    def _committed(self, slot: RxSlot, frame_id: int, now_s: float, code: int, lost: int,
                   stranger: bool, checked: list[int] | None) -> MessageSpec | None:
        """The Python side of a frame the kernels checked: counts, a stranger's
        times, and for an accepted frame the slot's times and, ``checked`` given,
        its values (else :func:`receive_frame` stored them)."""
        if lost:
            self.counts.lost_frames += lost
        if stranger:
            self._stranger(now_s)
        if code:
            self._reject(_REASONS[code], frame_id, now_s)
            return None
        if checked is not None:
            slot.raw[:] = checked
        slot.last_time_s = now_s
        slot.fresh = True
        slot.received = True
        self.counts.accepted += 1
        return slot.spec

    def update(self, now_s: float) -> None:
        """Advance supervision to ``now_s`` (:func:`supervise`): count timeouts of stale
        messages (and with SecOC drop the frames that waited too long for their
        authenticator)."""
        if self._auth_slot:
            for slot in self.slots.values():
                if slot.pending:
                    self._expire(slot, now_s)
        timeouts = self._supervise(now_s)
        if timeouts:
            self.counts.timeouts += timeouts
            self.sync_slots()

    def sync_slots(self) -> None:
        """The slots' Python fields (``fresh``, ``last_time_s``, ``received``) from
        :attr:`st`, after code that changed only the state rows (supervision, the
        lock-step lane's kernel)."""
        for slot in self.slots.values():
            st = slot.st
            slot.fresh = bool(st[ST_FRESH] != 0.0)
            slot.last_time_s = float(st[ST_LAST_TIME])
            slot.received = slot.last_time_s > float("-inf")

    def slot(self, name: str) -> RxSlot:
        """The receive slot of a message (its ``raw`` values, ``fresh``, times)."""
        return self.slots[self.codec.message(name).frame_id]

    def is_fresh(self, name: str, now_s: float) -> bool:
        """The message ``name`` fresh at ``now_s`` (:func:`fresh_at`)."""
        return bool(fresh_at(self.slots[self.codec.message(name).frame_id].st, now_s))

    def all_fresh(self, now_s: float) -> bool:
        """True when every required message has arrived and is fresh at ``now_s``."""
        self.update(now_s)
        for frame_id in self.required:
            if not self.slots[frame_id].fresh:
                return False
        return True

    def inputs_valid(self, now_s: float) -> bool:
        """The two-level validity of the required inputs (:func:`inputs_valid_at`;
        see the module doc)."""
        self.update(now_s)
        return bool(self._valid(now_s))

    def raw(self, name: str) -> np.ndarray:
        """The last accepted raw values of a message (its row of :attr:`values`,
        live)."""
        return self.slots[self.codec.message(name).frame_id].raw
