"""DTC memory: what the TCU detects, as ISO 14229-1 diagnostic trouble codes.

The one DTC table is :data:`DTCS` (3-byte DTC numbers: the SAE J2012 code in the
first two bytes, the failure type byte third; docs/DIAGNOSTICS.md lists them).
Nothing new is detected here: each DTC's *monitor* reads what the node and its
receiver already count or the step already reports (:class:`Monitors`: receive
timeouts per message, CRC / alive-counter / length / range rejections, a stranger
on the bus (IdConflict), SecOC failures, each plausibility kind, the engine
protection window clamping the set-point).

Each monitor gives one result per *monitor period* (:data:`MONITOR_TICKS` TCU
ticks, 100 ms): failed or passed.  Debounce is counter-based, in ticks: a
DTC's fault detection counter moves by the period's ticks towards
``+debounce_ticks`` while failing (from 0 at the first failure) and towards
``-debounce_ticks`` while passing; at either end the test result is reported
(``testFailed`` set or cleared).  Status bits (ISO 14229-1 DTCStatusMask, the
availability mask :data:`STATUS_AVAILABILITY` = 0x7F, no warning indicator):

====  ===================================  ==========================================
bit   name                                 set / cleared here
====  ===================================  ==========================================
0x01  testFailed                           failure reported / pass reported
0x02  testFailedThisOperationCycle         failure reported / operation cycle start
0x04  pendingDTC                           failure reported / a cycle start after a
                                           completed cycle without failure
0x08  confirmedDTC                         failure reported (confirmation threshold:
                                           one debounced failure) / aged, or cleared
0x10  testNotCompletedSinceLastClear       clear / a result reported
0x20  testFailedSinceLastClear             failure reported / clear
0x40  testNotCompletedThisOperationCycle   cycle start / a result reported
====  ===================================  ==========================================

An operation cycle is a TCU start (:meth:`DtcMemory.start_cycle`, from
:func:`DtcMemory.load`).  Ageing: a confirmed DTC whose test completed without
failure in :data:`AGEING_CYCLES` operation cycles in a row is forgotten
(``confirmedDTC`` cleared, its snapshot dropped).

Snapshot (freeze frame), record 1: taken each time the DTC's failure is
reported: the time since the TCU's start, the operation cycle, vehicle speed,
engine speed, actual ratio, pedal and TCU state (raw values, the DBC's
scalings; :data:`SNAPSHOT_DIDS`).

The memory survives a restart: :meth:`DtcMemory.save` writes JSON atomically
(a temporary file in the same folder, then ``os.replace``); the node saves
when something changed, at most once per :data:`SAVE_EVERY_S`, and on close.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cvtbase.errors import InputError
from ecu.core import PLAUSIBILITY_NAMES

#: ISO 14229-1 DTC status bits
TEST_FAILED = 0x01
TEST_FAILED_THIS_CYCLE = 0x02
PENDING = 0x04
CONFIRMED = 0x08
NOT_COMPLETED_SINCE_CLEAR = 0x10
FAILED_SINCE_CLEAR = 0x20
NOT_COMPLETED_THIS_CYCLE = 0x40
WARNING_INDICATOR = 0x80
#: the status bits this TCU supports (no warning indicator)
STATUS_AVAILABILITY = 0x7F
#: a DTC never tested since the last clear
STATUS_CLEARED = NOT_COMPLETED_SINCE_CLEAR | NOT_COMPLETED_THIS_CYCLE
#: the monitors run every this many TCU ticks (100 ms)
MONITOR_TICKS = 10
#: the engine-protection monitor (P1710) is tested only after the TCU has been in RUN
#: this long without a break (its enable condition, docs/DIAGNOSTICS.md)
PROTECTION_ENABLE_S = 5.0
#: a confirmed DTC not failing this many operation cycles in a row is forgotten
AGEING_CYCLES = 40
#: the file is written at most this often while the memory changes (s)
SAVE_EVERY_S = 1.0
FILE_FORMAT = 1

#: the snapshot record's data identifiers, in record order: (DID, field, bytes)
SNAPSHOT_DIDS = (
    (0xDD00, "time_ms", 4),
    (0xDD01, "operation_cycle", 2),
    (0x0105, "vehicle_speed_raw", 2),
    (0x0100, "engine_speed_raw", 2),
    (0x0101, "actual_ratio_raw", 2),
    (0x0106, "pedal_raw", 2),
    (0x0104, "tcu_state", 1),
)
SNAPSHOT_RECORD = 1


@dataclass(frozen=True)
class DtcSpec:
    """One row of the DTC table."""

    number: int
    #: the :class:`Monitors` result it reads
    monitor: str
    meaning: str
    #: debounce: ticks of failure before it is reported (a multiple of MONITOR_TICKS)
    debounce_ticks: int

    @property
    def code(self) -> str:
        """The SAE J2012 text: ``U1100-00``."""
        letter = "PCBU"[self.number >> 22 & 3]
        return f"{letter}{self.number >> 8 & 0x3FFF:04X}-{self.number & 0xFF:02X}"


def _plausibility_rows() -> tuple[DtcSpec, ...]:
    return tuple(DtcSpec(0x170100 + (k << 8), f"implausible_{name}",
                         f"plausibility: {name.replace('_', ' ')} (debounced in the step)",
                         MONITOR_TICKS)
                 for k, name in enumerate(PLAUSIBILITY_NAMES))


#: the DTC table: number, monitor, meaning, debounce (docs/DIAGNOSTICS.md)
DTCS: tuple[DtcSpec, ...] = (
    DtcSpec(0xD10000, "timeout_PLANT_Driver",
            "PLANT_Driver lost: no valid frame for 4.5 cycle times", 2 * MONITOR_TICKS),
    DtcSpec(0xD10100, "timeout_PLANT_Powertrain",
            "PLANT_Powertrain lost: no valid frame for 4.5 cycle times", 2 * MONITOR_TICKS),
    DtcSpec(0xD10200, "timeout_PLANT_Status",
            "PLANT_Status lost: no valid frame for 4.5 cycle times", 2 * MONITOR_TICKS),
    DtcSpec(0xD20000, "crc", "E2E: frames rejected for a wrong CRC", MONITOR_TICKS),
    DtcSpec(0xD20100, "counter",
            "E2E: frames rejected for their alive counter (repeated, jumped or stale)",
            MONITOR_TICKS),
    DtcSpec(0xD20200, "length", "frames rejected for their length (DLC)", MONITOR_TICKS),
    DtcSpec(0xD20300, "range", "frames rejected for a value outside its DBC range",
            MONITOR_TICKS),
    DtcSpec(0xD30000, "id_conflict",
            "a stranger on the bus: the TCU's own IDs from someone else or a second sender "
            "of a plant message (IdConflict)", MONITOR_TICKS),
    DtcSpec(0xD40000, "auth_mac", "SecOC: a wrong MAC (forged, altered, another key)",
            MONITOR_TICKS),
    DtcSpec(0xD40100, "auth_freshness", "SecOC: a replayed or old freshness value",
            MONITOR_TICKS),
    DtcSpec(0xD40200, "auth_missing", "SecOC: a secured frame without its authenticator",
            MONITOR_TICKS),
    *_plausibility_rows(),
    DtcSpec(0x171000, "engine_protection",
            "engine protection: the ratio set-point outside the window that keeps the "
            "engine between its minimum and over-speed limit (the command clamped)",
            3 * MONITOR_TICKS),
)
BY_NUMBER = {spec.number: spec for spec in DTCS}
assert len(BY_NUMBER) == len(DTCS), "DTC numbers must be unique"
assert all(s.debounce_ticks % MONITOR_TICKS == 0 and s.debounce_ticks > 0 for s in DTCS)


@dataclass
class DtcRecord:
    """One DTC's memory."""

    status: int = STATUS_CLEARED
    #: fault detection counter, ticks (-debounce .. +debounce)
    fdc: int = 0
    #: operation cycles in a row completed without failure, while confirmed
    ageing: int = 0
    #: failures reported since the last clear
    occurrences: int = 0
    snapshot: dict[str, int] | None = None

    def as_json(self) -> dict[str, Any]:
        return {"status": self.status, "fdc": self.fdc, "ageing": self.ageing,
                "occurrences": self.occurrences, "snapshot": self.snapshot}


@dataclass
class Monitors:
    """One monitor period's test results by monitor name (True: failed), and the
    snapshot values at its end."""

    failed: dict[str, bool] = field(default_factory=dict)
    snapshot: dict[str, int] = field(default_factory=dict)


class DtcMemory:
    """The DTC memory of one TCU (see the module's text)."""

    def __init__(self, path: str | Path | None = None) -> None:
        self.path = Path(path) if path is not None else None
        self.operation_cycle = 0
        self.records: dict[int, DtcRecord] = {spec.number: DtcRecord() for spec in DTCS}
        self.dirty = False
        self._saved_s: float | None = None
        #: bumped by every change of the records; :meth:`update`'s last results that
        #: changed nothing (with that version), or None
        self._version = 0
        self._settled: tuple[Any, ...] | None = None

    # -- the file --------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path | None = None) -> DtcMemory:
        """The memory in ``path`` (a missing file: an empty memory), with a new
        operation cycle started.  A file that is not this format: one-line error."""
        memory = cls(path)
        if memory.path is not None and memory.path.exists():
            memory._read(memory.path)
        memory.start_cycle()
        return memory

    def _read(self, path: Path) -> None:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputError(f"{path}: not a readable DTC memory file ({exc})") from None
        if not isinstance(data, dict) or data.get("format") != FILE_FORMAT \
                or not isinstance(data.get("dtcs"), dict):
            raise InputError(f"{path}: not a DTC memory file (expected format {FILE_FORMAT} "
                             "with a 'dtcs' mapping)")
        cycle = data.get("operation_cycle", 0)
        if not isinstance(cycle, int) or cycle < 0:
            raise InputError(f"{path}: operation_cycle must be a whole number >= 0")
        self.operation_cycle = cycle
        for text, entry in data["dtcs"].items():
            try:
                number = int(text, 16)
                record = DtcRecord(
                    status=int(entry["status"]) & STATUS_AVAILABILITY,
                    fdc=int(entry.get("fdc", 0)),
                    ageing=int(entry.get("ageing", 0)),
                    occurrences=int(entry.get("occurrences", 0)),
                    snapshot=({str(k): int(v) for k, v in entry["snapshot"].items()}
                              if entry.get("snapshot") else None),
                )
            except (ValueError, TypeError, KeyError, AttributeError):
                raise InputError(f"{path}: DTC entry {text!r} is not a DTC record") from None
            if number in self.records:  # a DTC this TCU no longer has is dropped
                spec = BY_NUMBER[number]
                record.fdc = max(-spec.debounce_ticks, min(spec.debounce_ticks, record.fdc))
                self.records[number] = record
        self._version += 1

    def as_json(self) -> dict[str, Any]:
        return {
            "format": FILE_FORMAT,
            "operation_cycle": self.operation_cycle,
            "dtcs": {f"{number:06X}": {"code": BY_NUMBER[number].code, **record.as_json()}
                     for number, record in self.records.items()},
        }

    def save(self, now_s: float | None = None) -> None:
        """Write the file atomically (no file given: nothing)."""
        self.dirty = False
        self._saved_s = now_s
        if self.path is None:
            return
        text = json.dumps(self.as_json(), indent=1, sort_keys=True) + "\n"
        folder = self.path.parent
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", dir=folder)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
            os.replace(tmp, self.path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def maybe_save(self, now_s: float) -> None:
        """Save if changed and the last save is :data:`SAVE_EVERY_S` old."""
        if self.dirty and (self._saved_s is None or now_s - self._saved_s >= SAVE_EVERY_S):
            self.save(now_s)

    # -- the operation cycle ---------------------------------------------------
    def start_cycle(self) -> None:
        """A new operation cycle (a TCU start): ISO 14229-1's cycle-start rules, ageing."""
        self.operation_cycle += 1
        for number, record in list(self.records.items()):
            status = record.status
            completed = not status & NOT_COMPLETED_THIS_CYCLE
            failed = bool(status & TEST_FAILED_THIS_CYCLE)
            if completed and not failed:
                status &= ~PENDING
                if status & CONFIRMED:
                    record.ageing += 1
                    if record.ageing >= AGEING_CYCLES:  # aged: forgotten
                        status &= ~CONFIRMED
                        record.ageing = 0
                        record.snapshot = None
            elif failed:
                record.ageing = 0
            status &= ~TEST_FAILED_THIS_CYCLE
            status |= NOT_COMPLETED_THIS_CYCLE
            record.status = status
            self.records[number] = record
        self.dirty = True
        self._version += 1

    # -- results ---------------------------------------------------------------
    def repeats(self, ticks: int = MONITOR_TICKS) -> bool:
        """Whether a period (``ticks`` long) whose results are the last period's (which
        the caller knows) would change nothing: the memory settled on them (and nothing
        changed it since).  Then :meth:`update` need not be given them."""
        settled = self._settled
        return settled is not None and settled[0] == self._version and settled[1] == ticks

    def update(self, monitors: Monitors, ticks: int = MONITOR_TICKS) -> None:
        """One monitor period's results (``ticks`` long): debounce and status.  The same
        results as a period that changed nothing, on the same records, change nothing
        again: they are not gone through (most periods, once every count has settled)."""
        key = (self._version, ticks, tuple(monitors.failed.items()))
        if key == self._settled:
            return
        changed = False
        for spec in DTCS:
            failed = monitors.failed.get(spec.monitor)
            if failed is None:  # not tested this period (its monitor not ready)
                continue
            record = self.records[spec.number]
            limit = spec.debounce_ticks
            if failed:
                fdc = min(max(record.fdc, 0) + ticks, limit)
            else:
                fdc = max(min(record.fdc, 0) - ticks, -limit)
            if fdc != record.fdc:
                record.fdc = fdc
                changed = True
            status = record.status
            if fdc >= limit and not status & TEST_FAILED or \
                    fdc >= limit and status & NOT_COMPLETED_THIS_CYCLE:
                record.occurrences += 1
                record.ageing = 0
                record.snapshot = {"record": SNAPSHOT_RECORD, **monitors.snapshot}
                status |= (TEST_FAILED | TEST_FAILED_THIS_CYCLE | PENDING | CONFIRMED
                           | FAILED_SINCE_CLEAR)
                status &= ~(NOT_COMPLETED_SINCE_CLEAR | NOT_COMPLETED_THIS_CYCLE)
            elif fdc <= -limit and (status & TEST_FAILED
                                    or status & (NOT_COMPLETED_SINCE_CLEAR
                                                 | NOT_COMPLETED_THIS_CYCLE)):
                status &= ~(TEST_FAILED | NOT_COMPLETED_SINCE_CLEAR | NOT_COMPLETED_THIS_CYCLE)
            if status != record.status:
                record.status = status
                self.dirty = True
                changed = True
        if changed:
            self._version += 1
            self._settled = None
        else:
            self._settled = key

    def clear(self, group: int = 0xFFFFFF) -> bool:
        """ClearDiagnosticInformation: all DTCs (group 0xFFFFFF) or one number;
        False for a number not in the table."""
        numbers = list(self.records) if group == 0xFFFFFF else [group]
        if any(n not in self.records for n in numbers):
            return False
        for number in numbers:
            self.records[number] = DtcRecord()
        self.dirty = True
        self._version += 1
        return True

    def matching(self, mask: int) -> list[tuple[int, int]]:
        """(number, status) of every DTC whose status has a bit of ``mask``, by number."""
        return [(n, r.status & STATUS_AVAILABILITY) for n, r in sorted(self.records.items())
                if r.status & mask & STATUS_AVAILABILITY]

    def active(self) -> list[str]:
        """The codes of the DTCs that are confirmed now (for run summaries)."""
        return [BY_NUMBER[n].code for n, r in sorted(self.records.items())
                if r.status & CONFIRMED]
