"""The diagnostic tester: udsoncan's client over can-isotp on any python-can bus.

The TCU's UDS server is :mod:`ecu.uds` (docs/DIAGNOSTICS.md).  :func:`open_client`
gives a connected :class:`udsoncan.client.Client` configured with the TCU's DIDs
and key algorithm; the functions below are what ``cvtbench diag`` runs, each
returning printable lines (a negative response raises
:class:`udsoncan.exceptions.NegativeResponseException`, no response
:class:`udsoncan.exceptions.TimeoutException`).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Any

import can
import isotp
from udsoncan.client import Client
from udsoncan.connections import PythonIsoTpConnection
from udsoncan.services import ECUReset, InputOutputControlByIdentifier

from cvtbase.errors import InputError
from ecu import dtc as dtcm
from ecu import uds
from tools.sim.uds_config import (  # noqa: F401 - the tester's names, kept here too
    BY_DID,
    DIDS,
    IO,
    MODES,
    STATES,
    STATUS_BITS,
    client_config,
    key_algorithm,
    parse_did,
)

#: what a tester needs to hear: the TCU's responses alone (``bus.set_filters``; on
#: SocketCAN a kernel filter, so a tester on a loaded bus wakes only for them)
RESPONSE_FILTERS: list[can.typechecking.CanFilter] = [
    {"can_id": uds.RESPONSE_ID, "can_mask": 0x7FF, "extended": False}]


@contextlib.contextmanager
def open_client(bus: can.BusABC, functional: bool = False,
                timeout_s: float = 2.0) -> Iterator[Client]:
    """A udsoncan client on ``bus`` to the TCU (0x7E1 / 0x7E9; with ``functional``
    its single-frame requests go to 0x7DF)."""
    address = isotp.Address(isotp.AddressingMode.Normal_11bits, txid=uds.PHYSICAL_ID,
                            rxid=uds.RESPONSE_ID)
    if functional:
        address = isotp.Address(isotp.AddressingMode.Normal_11bits, txid=uds.FUNCTIONAL_ID,
                                rxid=uds.RESPONSE_ID)
    stack = isotp.CanStack(bus, address=address, params={
        "tx_padding": uds.PADDING, "tx_data_length": 8, "blocksize": 0, "stmin": 0,
        "rx_flowcontrol_timeout": 1000, "rx_consecutive_frame_timeout": 1000})
    connection = PythonIsoTpConnection(stack)
    config: Any = client_config(timeout_s)
    with Client(connection, config=config) as client:
        yield client


def describe(did: int, data: bytes) -> str:
    """One DID's value as text."""
    name = BY_DID.get(did)
    if name is None:
        return f"{did:04X} = {data.hex(' ')}"
    _, _, kind, scale, unit = DIDS[name]
    if kind == "ascii":
        text = data.decode("ascii", errors="replace")
    elif kind == "hex":
        text = data.hex()
    else:
        raw = int.from_bytes(data, "big", signed=kind == "int")
        text = f"{raw * scale:g}" if scale != 1 else str(raw)
        if name == "tcu-state" and raw < len(STATES):
            text += f" ({STATES[raw]})"
        if name in ("mode",):
            text += f" ({next((k for k, v in MODES.items() if v == raw), '?')})"
    return f"{did:04X} {name} = {text}{' ' + unit if unit else ''}"


def read_dids(client: Client, dids: list[int]) -> list[str]:
    lines = []
    for did in dids:  # one request each: the strings have no fixed length
        response: Any = client.read_data_by_identifier(did)
        lines.append(describe(did, response.service_data.values[did]))
    return lines


def unlock(client: Client) -> None:
    """Extended session, then SecurityAccess level 1."""
    client.change_session(uds.EXTENDED_SESSION)
    client.unlock_security_access(1)


def write_did(client: Client, did: int, value: int) -> list[str]:
    if did not in uds.CAL_DIDS:
        raise InputError(f"DID {did:04X} is not writable (the calibration values "
                         f"{min(uds.CAL_DIDS):04X}..{max(uds.CAL_DIDS):04X} are)")
    unlock(client)
    client.write_data_by_identifier(did, value)
    return read_dids(client, [did])


def status_text(status: int) -> str:
    return ", ".join(name for bit, name in enumerate(STATUS_BITS) if status >> bit & 1) or "-"


def read_dtcs(client: Client, mask: int, snapshot: bool) -> list[str]:
    response: Any = client.get_dtc_by_status_mask(mask)
    dtcs = response.service_data.dtcs
    lines = [f"{len(dtcs)} DTC(s) with status mask 0x{mask:02X}"]
    for item in dtcs:
        spec = dtcm.BY_NUMBER.get(item.id)
        what = f"{spec.code} {spec.meaning}" if spec else "(not in this TCU's table)"
        lines.append(f"{item.id:06X} status 0x{item.status.get_byte_as_int():02X} "
                     f"[{status_text(item.status.get_byte_as_int())}] {what}")
        if snapshot:
            snap: Any = client.get_dtc_snapshot_by_dtc_number(item.id, record_number=1)
            for found in snap.service_data.dtcs:
                for record in found.snapshots:
                    lines.append(f"    snapshot {record.record_number}: "
                                 + describe(record.did, record.data))
    return lines


def clear_dtcs(client: Client, group: int) -> list[str]:
    client.clear_dtc(group)
    return [f"cleared DTC group {group:06X}"]


def io_control(client: Client, what: str, value: int | None, hold_s: float,
               sleep: Callable[[float], None] = time.sleep) -> list[str]:
    """Force the mode or p for ``hold_s`` (TesterPresent keeps the session), then
    return control to the TCU."""
    did = IO[what]
    unlock(client)
    lines = []
    response: Any
    if value is None:
        response = client.io_control(did, control_param=InputOutputControlByIdentifier
                                     .ControlParam.returnControlToECU)
        lines.append(f"{what}: control returned to the TCU")
        return lines
    response = client.io_control(did, control_param=InputOutputControlByIdentifier
                                 .ControlParam.shortTermAdjustment, values=[value])
    lines.append(f"{what}: forced to {value} "
                 f"(TCU reports {response.service_data.decoded_data!r})")
    end = time.monotonic() + hold_s
    while time.monotonic() < end:
        sleep(min(1.0, max(0.0, end - time.monotonic())))
        client.tester_present()
    client.io_control(did, control_param=InputOutputControlByIdentifier
                      .ControlParam.returnControlToECU)
    lines.append(f"{what}: held {hold_s:g} s, control returned to the TCU")
    return lines


def session(client: Client, name: str) -> list[str]:
    code = {"default": uds.DEFAULT_SESSION, "extended": uds.EXTENDED_SESSION,
            "programming": uds.PROGRAMMING_SESSION}[name]
    response: Any = client.change_session(code)
    timing = response.service_data.p2_server_max
    return [f"session {name} (P2 {timing * 1000:g} ms)" if timing is not None
            else f"session {name}"]


def reset(client: Client, kind: str) -> list[str]:
    code = {"hard": ECUReset.ResetType.hardReset, "soft": ECUReset.ResetType.softReset}[kind]
    client.ecu_reset(code)
    return [f"{kind} reset accepted"]
