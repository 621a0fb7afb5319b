"""The tester's side of the TCU's UDS server, shared by the real-time tester
(:mod:`tools.rt.diag`, ``cvtbench diag``) and the lock-step one in the SIL
(:mod:`tools.sim.uds_client`): the DIDs by name with their codecs, the key
algorithm, udsoncan's client configuration."""

from __future__ import annotations

from typing import Any

import udsoncan
from udsoncan.configs import default_client_config

from cvtbase.errors import InputError
from ecu import uds

#: DID names the command takes: name -> (DID, bytes (None: the rest), kind, scale, unit)
DIDS: dict[str, tuple[int, int | None, str, float, str]] = {
    "part-number": (uds.DID_PART_NUMBER, None, "ascii", 1, ""),
    "software-version": (uds.DID_SOFTWARE_VERSION, None, "ascii", 1, ""),
    "serial": (uds.DID_SERIAL, None, "ascii", 1, ""),
    "vin": (uds.DID_VIN, None, "ascii", 1, ""),
    "session": (uds.DID_ACTIVE_SESSION, 1, "uint", 1, ""),
    "calibration-hash": (uds.DID_CALIBRATION_HASH, 32, "hex", 1, ""),
    "engine-speed": (0x0100, 2, "uint", 1, "rpm"),
    "ratio": (0x0101, 2, "uint", 0.001, ""),
    "p": (0x0102, 2, "uint", 0.001, ""),
    "mode": (0x0103, 1, "uint", 1, ""),
    "tcu-state": (0x0104, 1, "uint", 1, ""),
    "vehicle-speed": (0x0105, 2, "uint", 0.01, "km/h"),
    "pedal": (0x0106, 2, "uint", 0.1, "%"),
    "ratio-command": (0x0107, 2, "uint", 0.001, ""),
    "time": (0xDD00, 4, "uint", 0.001, "s"),
    "operation-cycle": (0xDD01, 2, "uint", 1, ""),
    **{name: (did, 4, "int", 1, "") for did, name in uds.CAL_DIDS.items()},
}
BY_DID = {spec[0]: name for name, spec in DIDS.items()}
IO = {"mode": 0x0103, "p": 0x0102}
MODES = {"none": 0, "economy": 1, "sporty": 2}
STATES = ("INIT", "RUN", "DEGRADED", "LIMP_HOME")
STATUS_BITS = ("testFailed", "testFailedThisOperationCycle", "pendingDTC", "confirmedDTC",
               "testNotCompletedSinceLastClear", "testFailedSinceLastClear",
               "testNotCompletedThisOperationCycle", "warningIndicatorRequested")


class _Codec(udsoncan.DidCodec):
    """Bytes as they are; ``size`` None: the rest of the response."""

    def __init__(self, size: int | None, signed: bool = False) -> None:
        self.size = size
        self.signed = signed

    def encode(self, *values: Any) -> bytes:
        value = values[0]
        if isinstance(value, bytes | bytearray):
            return bytes(value)
        assert self.size is not None
        return int(value).to_bytes(self.size, "big", signed=self.signed)

    def decode(self, payload: bytes) -> bytes:
        return bytes(payload)

    def __len__(self) -> int:
        if self.size is None:
            raise udsoncan.DidCodec.ReadAllRemainingData
        return self.size


def parse_did(text: str) -> int:
    """A DID by name (:data:`DIDS`) or number (``0xF190``, ``F190``)."""
    if text in DIDS:
        return DIDS[text][0]
    try:
        value = int(text, 16)
    except ValueError:
        raise InputError(f"DID {text!r}: expected a name ({', '.join(DIDS)}) or a hex "
                         "number such as F190") from None
    if not 0 <= value <= 0xFFFF:
        raise InputError(f"DID {text!r}: out of 0000..FFFF")
    return value


def key_algorithm(level: int, seed: bytes, params: Any = None) -> bytes:
    """udsoncan's ``security_algo``: the TCU's level-1 key (:func:`ecu.uds.security_key`)."""
    return uds.security_key(seed)


def client_config(timeout_s: float = 2.0) -> dict[str, Any]:
    config = dict(default_client_config)
    codecs: dict[int | str, Any] = {"default": _Codec(None)}  # any other DID: its bytes
    for _, (did, size, kind, _, _) in DIDS.items():
        codecs[did] = _Codec(size, signed=kind == "int")
    config.update({
        "data_identifiers": codecs,
        "input_output": {did: _Codec(uds.LIVE_DIDS[did][1]) for did in uds.IO_DIDS},
        "security_algo": key_algorithm,
        "request_timeout": timeout_s,
        # the wait for each response is the caller's timeout, not the P2 the server
        # gives in its session response (the TCU claims 50 ms; a loaded or emulated
        # bench answers later than it claims)
        "p2_timeout": timeout_s,
        "use_server_timing": False,
        "p2_star_timeout": 6.0,
        "dtc_snapshot_did_size": 2,
        "exception_on_negative_response": True,
        "exception_on_unexpected_response": True,
        "exception_on_invalid_response": True,
    })
    return config
