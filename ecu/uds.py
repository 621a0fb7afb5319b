"""The TCU's UDS server (ISO 14229-1) over ISO-TP (ISO 15765-2), driven from the tick.

Requests arrive on 0x7E1 (physical) and 0x7DF (functional, single frames),
responses leave on 0x7E9; 11-bit IDs, normal addressing, frames padded to 8
bytes (the DBC's ``DIAG_*`` messages).  The ISO-TP side is can-isotp's
non-threaded :class:`isotp.TransportLayerLogic`: no thread and no sleep; the
node hands it the frames it received (:meth:`UdsServer.on_frame`) and calls
:meth:`UdsServer.poll` once per tick, which runs the layer's ``process()``
only while something is under way (idle: two attribute tests).  Its timers
(N_Bs, N_Cr, STmin) run on the node's clock (:class:`_ClockTimer`), so the
same server runs in simulated time (the SIL) and in real time.

Services, sessions, security and the DIDs: docs/DIAGNOSTICS.md.  What a
request may change is bounded: a calibration write goes through the
calibration's own checks (the key's limits, the cross-checks; only the
values in :data:`WRITABLE` may be written, none of the engine-protection
limits), and input/output control forces only the drive mode and p (the
blend between the two calibrated lines; the step's engine-protection window
still bounds every command), only in the extended session with security
unlocked, released when the session ends, at the S3 timeout and at reset.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import random
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import isotp
import isotp.tools
from isotp.protocol import TransportLayerLogic

from cvtbase.config import build_dataclass
from ecu import dtc as dtcm
from ecu.calibration import Calibration
from ecu.layout import IN, OUT

PHYSICAL_ID = 0x7E1
FUNCTIONAL_ID = 0x7DF
RESPONSE_ID = 0x7E9
PADDING = 0xCC

DEFAULT_SESSION = 0x01
PROGRAMMING_SESSION = 0x02
EXTENDED_SESSION = 0x03
#: P2 and P2* server (ms) as announced in the DiagnosticSessionControl response
P2_MS = 50
P2_STAR_MS = 5000
#: S3 server: a non-default session falls back this long after the last request (s)
S3_S = 5.0
#: SecurityAccess: wrong keys allowed, then this delay (s) before a new seed
SECURITY_ATTEMPTS = 3
SECURITY_DELAY_S = 10.0
SECURITY_CONSTANT = b"cvtbench-tcu-level-1"
#: ECUReset only below this vehicle speed (raw, 0.01 km/h): a reset restarts the step
RESET_MAX_SPEED_RAW = 50

# negative response codes (ISO 14229-1 Annex A)
NRC_SERVICE_NOT_SUPPORTED = 0x11
NRC_SUBFUNCTION_NOT_SUPPORTED = 0x12
NRC_INCORRECT_LENGTH = 0x13
NRC_RESPONSE_TOO_LONG = 0x14
NRC_BUSY_REPEAT = 0x21
NRC_CONDITIONS_NOT_CORRECT = 0x22
NRC_REQUEST_SEQUENCE_ERROR = 0x24
NRC_OUT_OF_RANGE = 0x31
NRC_SECURITY_ACCESS_DENIED = 0x33
NRC_INVALID_KEY = 0x35
NRC_EXCEEDED_ATTEMPTS = 0x36
NRC_DELAY_NOT_EXPIRED = 0x37
NRC_RESPONSE_PENDING = 0x78
NRC_SUBFUNCTION_NOT_IN_SESSION = 0x7E
NRC_SERVICE_NOT_IN_SESSION = 0x7F
#: functional requests get no negative response with these (ISO 14229-1 7.5)
_FUNCTIONAL_SILENT = {NRC_SERVICE_NOT_SUPPORTED, NRC_SUBFUNCTION_NOT_SUPPORTED,
                      NRC_OUT_OF_RANGE, NRC_SUBFUNCTION_NOT_IN_SESSION,
                      NRC_SERVICE_NOT_IN_SESSION}

# identification DIDs
DID_ACTIVE_SESSION = 0xF186
DID_PART_NUMBER = 0xF187
DID_SOFTWARE_VERSION = 0xF189
DID_SERIAL = 0xF18C
DID_VIN = 0xF190
DID_CALIBRATION_HASH = 0xFD80
# live values (raw, the DBC's scalings): DID -> (name, bytes)
LIVE_DIDS: dict[int, tuple[str, int]] = {
    0x0100: ("engine_speed_raw", 2),      # rpm
    0x0101: ("actual_ratio_raw", 2),      # 0.001
    0x0102: ("target_probability_raw", 2),  # p, 0.001
    0x0103: ("drive_mode", 1),            # 0 none, 1 economy, 2 sporty
    0x0104: ("tcu_state", 1),             # 0 INIT, 1 RUN, 2 DEGRADED, 3 LIMP_HOME
    0x0105: ("vehicle_speed_raw", 2),     # 0.01 km/h
    0x0106: ("pedal_raw", 2),             # 0.1 %
    0x0107: ("ratio_command_raw", 2),     # 0.001
    0xDD00: ("time_ms", 4),               # ms since the TCU's start
    0xDD01: ("operation_cycle", 2),
}
#: InputOutputControlByIdentifier: DID -> (what, lowest, highest value)
IO_DIDS: dict[int, tuple[str, int, int]] = {
    0x0103: ("force_mode", 0, 2),                 # 0 none (the classifier), 1, 2
    0x0102: ("probability_raw", 0, 1000),         # p x 1000
}
IO_RETURN_CONTROL = 0x00
IO_SHORT_TERM_ADJUSTMENT = 0x03
#: WriteDataByIdentifier: the calibration values a tester may write (int32, the YAML's
#: raw value, within its key's limits and the calibration's cross-checks); none of
#: the engine-protection limits, the ratio range or the sizes of the step's buffers
WRITABLE: tuple[str, ...] = (
    "classifier.rise_threshold_raw",
    "classifier.sporty_pedal_above_raw",
    "classifier.economy_pedal_min_raw",
    "classifier.economy_pedal_max_raw",
    "classifier.economy_max_change_raw",
    "probability.initial_raw",
    "engine_request.sporty_progression_pct",
    "engine_request.economy_progression_pct",
)
CAL_DID_BASE = 0xFD00
CAL_DIDS = {CAL_DID_BASE + k: name for k, name in enumerate(WRITABLE)}

PART_NUMBER = "CVTB-TCU-0001"
#: the TCU's ISO-TP layer logs here, errors only: a stranger's malformed frames on
#: 0x7E1 must not turn into a line on stderr each (I/O in the tick)
_LOGGER = "cvtbench.tcu.isotp"
logging.getLogger(_LOGGER).setLevel(logging.ERROR)


def vehicle_id(name: str) -> str:
    """A VIN-like 17-character vehicle id from the vehicle's name (F190):
    ``CVTB`` and the name's letters and digits, upper case, filled with 0."""
    body = "".join(ch for ch in name.upper() if ch.isascii() and ch.isalnum())
    return ("CVTB" + body + "0" * 17)[:17]


def security_key(seed: bytes) -> bytes:
    """The level-1 key for ``seed``: the first 4 bytes of SHA-256 over
    ``b"cvtbench-tcu-level-1"`` followed by the seed (docs/DIAGNOSTICS.md)."""
    return hashlib.sha256(SECURITY_CONSTANT + bytes(seed)).digest()[:4]


def calibration_data(cal: Calibration) -> dict[str, Any]:
    """The calibration's YAML keys (no derived values), as loaded."""
    out: dict[str, Any] = {}
    for group in dataclasses.fields(cal):
        value = getattr(cal, group.name)
        out[group.name] = {f.name: (list(getattr(value, f.name))
                                    if isinstance(getattr(value, f.name), tuple)
                                    else getattr(value, f.name))
                           for f in dataclasses.fields(value) if f.init}
    return out


def calibration_hash(calv: Any) -> bytes:
    """SHA-256 of the calibration vector the step runs on (int64, little-endian)."""
    return hashlib.sha256(calv.astype("<i8").tobytes()).digest()


@dataclass(frozen=True)
class Identity:
    """What the identification DIDs report."""

    software_version: str = "unknown"
    serial: str = "CVTB000001"
    vin: str = "CVTBENCH000000000"
    part_number: str = PART_NUMBER


class _ClockTimer(isotp.tools.Timer):
    """can-isotp's timer on the node's clock (ns) instead of ``perf_counter``."""

    def __init__(self, timeout: float, clock: Callable[[], int]) -> None:
        self._clock = clock
        super().__init__(timeout)

    def start(self, timeout: float | None = None) -> None:
        if timeout is not None:
            self.set_timeout(timeout)
        self.start_time = self._clock()

    def elapsed_ns(self) -> int:
        return self._clock() - self.start_time if self.start_time is not None else 0

    def elapsed(self) -> float:
        return self.elapsed_ns() / 1e9


class _Layer(TransportLayerLogic):
    """The transport layer with its timers on the node's clock."""

    def __init__(self, clock: Callable[[], int], **kwargs: Any) -> None:
        self._clock = clock
        super().__init__(**kwargs)
        self.timer_tx_stmin = _ClockTimer(0, clock)

    def load_params(self) -> None:
        super().load_params()
        self.timer_rx_fc = _ClockTimer(self.params.rx_flowcontrol_timeout / 1000, self._clock)
        self.timer_rx_cf = _ClockTimer(self.params.rx_consecutive_frame_timeout / 1000,
                                       self._clock)


class NegativeResponse(Exception):
    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


def _need(ok: bool, code: int) -> None:
    if not ok:
        raise NegativeResponse(code)


class UdsServer:
    """UDS on the TCU node: sessions, security, DIDs, DTCs, I/O control."""

    def __init__(self, node: Any, dtc_memory: dtcm.DtcMemory, identity: Identity,
                 seeds: random.Random | None = None) -> None:
        #: the :class:`ecu.node.EcuNode` (its step state, calibration, overrides)
        self.node = node
        self.dtc = dtc_memory
        self.identity = identity
        self._seeds = seeds if seeds is not None else random.SystemRandom()
        self._rx: deque[isotp.CanMessage] = deque()
        self._tx: list[tuple[int, bytes]] = []
        self._now_ns = 0
        self.layer = _Layer(
            clock=self._clock,
            rxfn=self._rxfn, txfn=self._txfn,
            address=isotp.Address(isotp.AddressingMode.Normal_11bits,
                                  txid=RESPONSE_ID, rxid=PHYSICAL_ID),
            params={"stmin": 0, "blocksize": 0, "tx_padding": PADDING, "tx_data_length": 8,
                    "wftmax": 0, "max_frame_size": 4095, "can_fd": False,
                    "rx_flowcontrol_timeout": 1000, "rx_consecutive_frame_timeout": 1000,
                    "logger_name": _LOGGER},
        )
        self.session = DEFAULT_SESSION
        self.unlocked = False
        self._seed: bytes | None = None
        self._failed_keys = 0
        self._locked_until_s = -1.0
        self._last_request_s = 0.0
        #: I/O control: forced mode and p (None: the TCU's own)
        self.io_force_mode: int | None = None
        self.io_probability_raw: int | None = None
        #: a job that takes time: (request, function) run in the next poll (0x78 sent)
        self._job: tuple[bytes, Callable[[], bytes]] | None = None
        self._after_send: Callable[[], None] | None = None
        self.requests = 0
        self.negative = 0
        self._busy = False
        self._now_s = 0.0

    # -- the bus side ------------------------------------------------------------
    def _clock(self) -> int:
        return self._now_ns

    def _rxfn(self, timeout: float) -> isotp.CanMessage | None:
        return self._rx.popleft() if self._rx else None

    def _txfn(self, msg: isotp.CanMessage) -> None:
        self._tx.append((msg.arbitration_id, bytes(msg.data)))

    def on_frame(self, frame_id: int, data: bytes | bytearray) -> None:
        """A frame on 0x7E1 or 0x7DF (the node routes them here)."""
        if frame_id == FUNCTIONAL_ID:
            # functional addressing: single frames only (ISO 15765-2); while a physical
            # exchange is under way it is not answered
            if data and data[0] >> 4 == 0 and 0 < (data[0] & 0x0F) <= len(data) - 1:
                if not self._idle_layer():
                    return
                self._functional = bytes(data[1:1 + (data[0] & 0x0F)])
                self._busy = True
            return
        self._rx.append(isotp.CanMessage(arbitration_id=frame_id, data=bytes(data)))
        self._busy = True

    _functional: bytes | None = None

    def _idle_layer(self) -> bool:
        return (self.layer.rx_state == TransportLayerLogic.RxState.IDLE
                and self.layer.tx_state == TransportLayerLogic.TxState.IDLE)

    @property
    def idle(self) -> bool:
        """Nothing under way and the default session (the cheap path of :meth:`poll`)."""
        return not self._busy and self.session == DEFAULT_SESSION

    def poll(self, now_s: float) -> list[tuple[int, bytes]]:
        """Run the server at ``now_s``: the frames to send (ID, 8 bytes)."""
        if not self._busy and self.session == DEFAULT_SESSION:
            return []
        self._now_s = now_s
        self._now_ns = round(now_s * 1e9)
        self._tx = []
        if self.session != DEFAULT_SESSION and now_s - self._last_request_s > S3_S \
                and self._idle_layer() and self._job is None:
            self._end_session()  # S3 timeout
        if self._job is not None:
            request, job = self._job
            self._job = None
            self._respond(request, self._run(request, job), functional=False)
        self.layer.process()
        while self.layer.available():
            received = self.layer.recv()
            if received is not None:
                self._request(bytes(received), functional=False)
        if self._functional is not None:
            request, self._functional = self._functional, None
            self._request(request, functional=True)
        self.layer.process()
        if self._after_send is not None and not self.layer.transmitting():
            action, self._after_send = self._after_send, None
            action()
        self._busy = bool(self._rx or self._job is not None or self._after_send is not None
                          or not self._idle_layer() or self._functional is not None)
        return self._tx

    # -- requests ----------------------------------------------------------------
    def _request(self, request: bytes, functional: bool) -> None:
        self.requests += 1
        self._last_request_s = self._now_s
        if not request:
            return
        if self._job is not None:  # one job at a time
            self._respond(request, bytes((0x7F, request[0], NRC_BUSY_REPEAT)), functional)
            return
        self._respond(request, self._run(request, lambda: self._dispatch(request)), functional)

    def _run(self, request: bytes, fn: Callable[[], bytes]) -> bytes:
        try:
            return fn()
        except NegativeResponse as nrc:
            return bytes((0x7F, request[0], nrc.code))

    def _respond(self, request: bytes, response: bytes, functional: bool) -> None:
        if not response:  # suppressed positive response
            return
        if response[0] == 0x7F:
            if functional and response[2] in _FUNCTIONAL_SILENT:
                return
            if response[2] != NRC_RESPONSE_PENDING:
                self.negative += 1
        self.layer.send(response)

    def _dispatch(self, req: bytes) -> bytes:
        sid = req[0]
        handler = _SERVICES.get(sid)
        _need(handler is not None, NRC_SERVICE_NOT_SUPPORTED)
        assert handler is not None
        return handler(self, req)

    @staticmethod
    def _subfunction(req: bytes) -> tuple[int, bool]:
        _need(len(req) >= 2, NRC_INCORRECT_LENGTH)
        return req[1] & 0x7F, bool(req[1] & 0x80)

    # 0x10
    def _session_control(self, req: bytes) -> bytes:
        sub, suppress = self._subfunction(req)
        _need(len(req) == 2, NRC_INCORRECT_LENGTH)
        _need(sub in (DEFAULT_SESSION, EXTENDED_SESSION),
              NRC_SUBFUNCTION_NOT_SUPPORTED)  # programming: no boot loader here
        if sub != self.session or sub == DEFAULT_SESSION:
            self._end_session()
        self.session = sub
        if suppress:
            return b""
        return bytes((0x50, sub)) + P2_MS.to_bytes(2, "big") + (P2_STAR_MS // 10).to_bytes(2, "big")

    def _end_session(self) -> None:
        """Back to the default session: security locked, I/O control released."""
        self.session = DEFAULT_SESSION
        self.unlocked = False
        self._seed = None
        self.io_force_mode = None
        self.io_probability_raw = None

    # 0x11
    def _ecu_reset(self, req: bytes) -> bytes:
        sub, suppress = self._subfunction(req)
        _need(len(req) == 2, NRC_INCORRECT_LENGTH)
        _need(sub in (0x01, 0x03), NRC_SUBFUNCTION_NOT_SUPPORTED)  # hard, soft
        speed = int(self.node.core.inp[IN.vehicle_speed_raw])
        _need(speed <= RESET_MAX_SPEED_RAW, NRC_CONDITIONS_NOT_CORRECT)
        self._after_send = self._reset
        return b"" if suppress else bytes((0x51, sub))

    def _reset(self) -> None:
        self._end_session()
        self.node.restart(self._now_s)

    # 0x3E
    def _tester_present(self, req: bytes) -> bytes:
        sub, suppress = self._subfunction(req)
        _need(len(req) == 2, NRC_INCORRECT_LENGTH)
        _need(sub == 0, NRC_SUBFUNCTION_NOT_SUPPORTED)
        return b"" if suppress else b"\x7e\x00"

    # 0x22
    def _read_did(self, req: bytes) -> bytes:
        _need(len(req) >= 3 and len(req) % 2 == 1, NRC_INCORRECT_LENGTH)
        out = bytearray(b"\x62")
        found = False
        for k in range(1, len(req), 2):
            did = int.from_bytes(req[k:k + 2], "big")
            value = self.did_value(did)
            if value is not None:
                out += req[k:k + 2] + value
                found = True
        _need(found, NRC_OUT_OF_RANGE)
        _need(len(out) <= 4095, NRC_RESPONSE_TOO_LONG)
        return bytes(out)

    def live_values(self) -> dict[str, int]:
        return self.live_values_at(self._now_s)

    def live_values_at(self, now_s: float, inp: Any = None, out: Any = None) -> dict[str, int]:
        """The live values the DIDs and the DTC snapshot report, at ``now_s``: from the
        step's inputs and outputs now, or ``inp`` and ``out`` as they were then."""
        core = self.node.core
        if inp is None or out is None:
            inp, out = core.inp, core.out
        return {
            "engine_speed_raw": int(inp[IN.engine_speed_raw]),
            "actual_ratio_raw": int(inp[IN.actual_ratio_raw]),
            "target_probability_raw": int(out[OUT.target_probability_raw]),
            "drive_mode": int(out[OUT.drive_mode]),
            "tcu_state": int(out[OUT.tcu_state]),
            "vehicle_speed_raw": int(inp[IN.vehicle_speed_raw]),
            "pedal_raw": int(inp[IN.pedal_raw]),
            "ratio_command_raw": int(out[OUT.ratio_command_raw]),
            "time_ms": int(round(self.node.uptime_s(now_s) * 1000)),
            "operation_cycle": self.dtc.operation_cycle,
        }

    def did_value(self, did: int) -> bytes | None:
        """The bytes of a readable DID (None: not one)."""
        ident = self.identity
        if did == DID_PART_NUMBER:
            return ident.part_number.encode()
        if did == DID_SOFTWARE_VERSION:
            return ident.software_version.encode()
        if did == DID_SERIAL:
            return ident.serial.encode()
        if did == DID_VIN:
            return ident.vin.encode()
        if did == DID_ACTIVE_SESSION:
            return bytes((self.session,))
        if did == DID_CALIBRATION_HASH:
            return calibration_hash(self.node.core.calv)
        if did in LIVE_DIDS:
            name, size = LIVE_DIDS[did]
            value = self.live_values()[name]
            return max(0, min(value, (1 << 8 * size) - 1)).to_bytes(size, "big")
        if did in CAL_DIDS:
            group, key = CAL_DIDS[did].split(".")
            return int(getattr(getattr(self.node.calibration, group), key)).to_bytes(
                4, "big", signed=True)
        return None

    # 0x2E
    def _write_did(self, req: bytes) -> bytes:
        _need(len(req) >= 4, NRC_INCORRECT_LENGTH)
        did = int.from_bytes(req[1:3], "big")
        _need(did in CAL_DIDS, NRC_OUT_OF_RANGE)
        _need(len(req) == 7, NRC_INCORRECT_LENGTH)
        _need(self.session == EXTENDED_SESSION, NRC_SERVICE_NOT_IN_SESSION)
        _need(self.unlocked, NRC_SECURITY_ACCESS_DENIED)
        value = int.from_bytes(req[3:7], "big", signed=True)
        # the calibration's own checks take longer than a frame: answered "pending"
        # now, done at the next tick, never inside the step
        self._job = (req, lambda: self._write_calibration(req, did, value))
        return bytes((0x7F, 0x2E, NRC_RESPONSE_PENDING))

    def _write_calibration(self, req: bytes, did: int, value: int) -> bytes:
        group, key = CAL_DIDS[did].split(".")
        data = calibration_data(self.node.calibration)
        data[group][key] = value
        try:
            cal = build_dataclass(data, Calibration, "the diagnostic write")
        except Exception:  # out of the key's limits or failing a cross-check
            raise NegativeResponse(NRC_OUT_OF_RANGE) from None
        self.node.set_calibration(cal)
        return bytes((0x6E,)) + req[1:3]

    # 0x27
    def _security_access(self, req: bytes) -> bytes:
        sub, suppress = self._subfunction(req)
        _need(sub in (0x01, 0x02), NRC_SUBFUNCTION_NOT_SUPPORTED)
        _need(self.session == EXTENDED_SESSION, NRC_SUBFUNCTION_NOT_IN_SESSION)
        if sub == 0x01:
            _need(len(req) == 2, NRC_INCORRECT_LENGTH)
            _need(self._now_s >= self._locked_until_s, NRC_DELAY_NOT_EXPIRED)
            if self.unlocked:
                return b"\x67\x01\x00\x00\x00\x00"
            self._seed = bytes(self._seeds.getrandbits(8) for _ in range(4))
            if self._seed == b"\x00\x00\x00\x00":
                self._seed = b"\x00\x00\x00\x01"
            return b"\x67\x01" + self._seed
        _need(len(req) == 6, NRC_INCORRECT_LENGTH)
        _need(self._seed is not None, NRC_REQUEST_SEQUENCE_ERROR)
        assert self._seed is not None
        if bytes(req[2:6]) != security_key(self._seed):
            self._seed = None
            self._failed_keys += 1
            if self._failed_keys >= SECURITY_ATTEMPTS:
                self._failed_keys = 0
                self._locked_until_s = self._now_s + SECURITY_DELAY_S
                raise NegativeResponse(NRC_EXCEEDED_ATTEMPTS)
            raise NegativeResponse(NRC_INVALID_KEY)
        self._seed = None
        self._failed_keys = 0
        self.unlocked = True
        return b"" if suppress else b"\x67\x02"

    # 0x2F
    def _io_control(self, req: bytes) -> bytes:
        _need(len(req) >= 4, NRC_INCORRECT_LENGTH)
        did = int.from_bytes(req[1:3], "big")
        _need(did in IO_DIDS, NRC_OUT_OF_RANGE)
        _need(self.session == EXTENDED_SESSION, NRC_SERVICE_NOT_IN_SESSION)
        _need(self.unlocked, NRC_SECURITY_ACCESS_DENIED)
        what, lo, hi = IO_DIDS[did]
        option = req[3]
        size = LIVE_DIDS[did][1]
        if option == IO_RETURN_CONTROL:
            _need(len(req) == 4, NRC_INCORRECT_LENGTH)
            setattr(self, f"io_{what}", None)
        elif option == IO_SHORT_TERM_ADJUSTMENT:
            _need(len(req) == 4 + size, NRC_INCORRECT_LENGTH)
            value = int.from_bytes(req[4:4 + size], "big")
            _need(lo <= value <= hi, NRC_OUT_OF_RANGE)
            setattr(self, f"io_{what}", value)
        else:
            raise NegativeResponse(NRC_OUT_OF_RANGE)
        current = getattr(self, f"io_{what}")
        if current is None:
            current = getattr(self.node, what)
            current = max(current, 0)
        return bytes((0x6F,)) + req[1:4] + int(current).to_bytes(size, "big")

    # 0x19
    def _read_dtc(self, req: bytes) -> bytes:
        sub, _ = self._subfunction(req)
        avail = dtcm.STATUS_AVAILABILITY
        if sub in (0x01, 0x02):
            _need(len(req) == 3, NRC_INCORRECT_LENGTH)
            found = self.dtc.matching(req[2])
            if sub == 0x01:  # number, format ISO 14229-1 DTC format (0x01)
                return bytes((0x59, 0x01, avail, 0x01)) + len(found).to_bytes(2, "big")
            out = bytearray((0x59, 0x02, avail))
            for number, status in found:
                out += number.to_bytes(3, "big") + bytes((status,))
            return bytes(out)
        if sub == 0x0A:  # supported DTCs
            _need(len(req) == 2, NRC_INCORRECT_LENGTH)
            out = bytearray((0x59, 0x0A, avail))
            for number, record in sorted(self.dtc.records.items()):
                out += number.to_bytes(3, "big") + bytes((record.status & avail,))
            return bytes(out)
        if sub == 0x04:  # snapshot record by DTC number
            _need(len(req) == 6, NRC_INCORRECT_LENGTH)
            number = int.from_bytes(req[2:5], "big")
            wanted = req[5]
            _need(number in self.dtc.records, NRC_OUT_OF_RANGE)
            _need(wanted in (dtcm.SNAPSHOT_RECORD, 0xFF), NRC_OUT_OF_RANGE)
            record = self.dtc.records[number]
            out = bytearray((0x59, 0x04)) + req[2:5] + bytes((record.status & avail,))
            if record.snapshot is not None:
                out += bytes((dtcm.SNAPSHOT_RECORD, len(dtcm.SNAPSHOT_DIDS)))
                for did, name, size in dtcm.SNAPSHOT_DIDS:
                    value = max(0, min(int(record.snapshot.get(name, 0)), (1 << 8 * size) - 1))
                    out += did.to_bytes(2, "big") + value.to_bytes(size, "big")
            return bytes(out)
        raise NegativeResponse(NRC_SUBFUNCTION_NOT_SUPPORTED)

    # 0x14
    def _clear_dtc(self, req: bytes) -> bytes:
        _need(len(req) == 4, NRC_INCORRECT_LENGTH)
        group = int.from_bytes(req[1:4], "big")
        _need(self.dtc.clear(group), NRC_OUT_OF_RANGE)
        return b"\x54"


_SERVICES: dict[int, Callable[[UdsServer, bytes], bytes]] = {
    0x10: UdsServer._session_control,
    0x11: UdsServer._ecu_reset,
    0x14: UdsServer._clear_dtc,
    0x19: UdsServer._read_dtc,
    0x22: UdsServer._read_did,
    0x27: UdsServer._security_access,
    0x2E: UdsServer._write_did,
    0x2F: UdsServer._io_control,
    0x3E: UdsServer._tester_present,
}
