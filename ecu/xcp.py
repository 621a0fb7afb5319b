"""XCP on CAN slave of the TCU: measurement, calibration and DAQ over the bus.

No clock, no bus, no thread: :meth:`XcpSlave.command` queues a command packet
(the node's receive path, ``XCP_Command`` 0x7F0), :meth:`XcpSlave.serve`
answers the queued commands at the start of the node's 10 ms tick, before the
step (a DOWNLOAD takes effect in that step), and :meth:`XcpSlave.sample`
packs the running DAQ lists' ODTs after the step (event channel 0, "10ms").
Both return the packets to send (``XCP_Response`` 0x7F1); the node builds
the frames.  Idle (nothing queued, no DAQ list running) the node's tick only
reads two attributes.

Addresses: :mod:`ecu.xcp_map`.  Reads (UPLOAD, SHORT_UPLOAD, DAQ) see any byte
of ``mem``, ``calv`` and the identification strings.  DOWNLOAD writes one
calibration value at a time (the whole low bytes of one cell, in its A2L type,
or all 8), and only as the YAML loader would produce it: the value is put in
the calibration's YAML-level mapping (a derived cell's in its key's units),
the whole calibration is built again by :func:`cvtbase.config.build_dataclass`
(the key's limits, the cross-checks) and the new vector replaces ``calv``, so
every cell derived from the key is recomputed.  Refused: a cell derived from
several keys (ERR_WRITE_PROTECTED), anything outside ``calv`` (ERR_WRITE_PROTECTED),
a value the loader refuses or one whose derived cells would not give it back,
or one that changes the memory's size (ERR_OUT_OF_RANGE), and any write
unless the TCU's last inputs were valid with the vehicle standing
(vehicle speed and output speed 0: ERR_ACCESS_LOCKED).  docs/XCP.md.
"""

from __future__ import annotations

import dataclasses
import struct
import typing
from collections.abc import Callable
from typing import Any

import numpy as np

from cvtbase.config import build_dataclass
from cvtbase.errors import ConfigError
from ecu.calibration import Calibration
from ecu.layout import IN, MEM, calibration_vector, memory_size
from ecu.xcp_map import CAL_BASE, CELL_BYTES, ID_BASE, MEM_BASE, TYPES, XcpObject, objects

# -- command codes -----------------------------------------------------------------
CONNECT, DISCONNECT, GET_STATUS, SYNCH = 0xFF, 0xFE, 0xFD, 0xFC
GET_COMM_MODE_INFO, GET_ID, SET_MTA, UPLOAD, SHORT_UPLOAD, DOWNLOAD = (
    0xFB, 0xFA, 0xF6, 0xF5, 0xF4, 0xF0)
SET_DAQ_PTR, WRITE_DAQ, SET_DAQ_LIST_MODE, GET_DAQ_LIST_MODE = 0xE2, 0xE1, 0xE0, 0xDF
START_STOP_DAQ_LIST, START_STOP_SYNCH = 0xDE, 0xDD
GET_DAQ_PROCESSOR_INFO, GET_DAQ_RESOLUTION_INFO, GET_DAQ_EVENT_INFO = 0xDA, 0xD9, 0xD7
FREE_DAQ, ALLOC_DAQ, ALLOC_ODT, ALLOC_ODT_ENTRY = 0xD6, 0xD5, 0xD4, 0xD3
# -- packet identifiers and error codes --------------------------------------------
RES, ERR = 0xFF, 0xFE
ERR_CMD_SYNCH = 0x00
ERR_DAQ_ACTIVE = 0x11
ERR_CMD_UNKNOWN = 0x20
ERR_CMD_SYNTAX = 0x21
ERR_OUT_OF_RANGE = 0x22
ERR_WRITE_PROTECTED = 0x23
ERR_ACCESS_LOCKED = 0x25
ERR_MODE_NOT_VALID = 0x27
ERR_SEQUENCE = 0x29
ERR_DAQ_CONFIG = 0x2A
ERR_MEMORY_OVERFLOW = 0x30

MAX_CTO = 8
MAX_DTO = 8
#: resources: CAL/PAG and DAQ
RESOURCES = 0x05
#: COMM_MODE_BASIC: Intel byte order, byte granularity, GET_COMM_MODE_INFO available
COMM_MODE_BASIC = 0x80
#: session status: DAQ running
STATUS_DAQ_RUNNING = 0x40
#: event channel 0: the step (every 10 ms)
EVENT_NAME = b"10ms"
EVENT_CYCLE_MS = 10
TIME_UNIT_1MS = 6
#: dynamic DAQ: at most this many lists, ODTs per list and entries per ODT
MAX_DAQ = 8
MAX_ODT = 32
MAX_ODT_ENTRIES = 7
#: GET_ID types: 0 the ASCII identification, 1 the A2L's file name (no path or extension)
A2L_NAME = b"cvtbench_tcu"

_U32 = struct.Struct("<I")
_U16 = struct.Struct("<H")


class XcpError(Exception):
    """A command refused with an XCP error code."""

    def __init__(self, code: int) -> None:
        super().__init__(f"XCP error 0x{code:02X}")
        self.code = code


@dataclasses.dataclass
class DaqList:
    """One dynamic DAQ list: ODTs of (address, size) entries."""

    odts: list[list[list[int]]]
    event: int = 0
    prescaler: int = 1
    mode: int = 0
    selected: bool = False
    running: bool = False
    first_pid: int = 0
    count: int = 0


class XcpSlave:
    """The XCP protocol layer of the TCU (one master at a time).

    ``state()`` gives the node's live ``(mem, calv, calibration)``; ``install(cal,
    calv)`` puts a new calibration in force (the node keeps it and the step reads
    ``calv`` from the next step on)."""

    def __init__(self, state: Callable[[], tuple[np.ndarray, np.ndarray, Calibration]],
                 install: Callable[[Calibration, np.ndarray], None], identification: str) -> None:
        self._state = state
        self._install = install
        self.identification = identification.encode("ascii")
        #: command packets waiting for the next tick
        self.pending: list[bytes] = []
        #: a DAQ list is running (the tick samples after the step)
        self.daq_running = False
        self.connected = False
        self.mta = 0
        self._id = b""
        self.daq: list[DaqList] = []
        self._ptr: tuple[int, int, int] | None = None
        #: every characteristic by its cell in calv
        self._characteristics: dict[int, XcpObject] | None = None
        #: command packets received, downloads applied and refused
        self.received = 0
        self.downloads = 0
        self.refused = 0

    # -- the node's hooks ----------------------------------------------------------
    def command(self, data: bytes | bytearray) -> None:
        """A command packet received (answered at the next :meth:`serve`)."""
        self.received += 1
        self.pending.append(bytes(data))

    def serve(self) -> list[bytes]:
        """Answer the queued commands, in order: the response packets."""
        out = []
        for packet in self.pending:
            reply = self._handle(packet)
            if reply is not None:
                out.append(reply)
        self.pending.clear()
        return out

    def sample(self) -> list[bytes]:
        """The running DAQ lists' DTOs at the 10 ms event (after the step)."""
        mem, calv, _ = self._state()
        out = []
        for daq in self.daq:
            if not daq.running:
                continue
            daq.count += 1
            if daq.count < daq.prescaler:
                continue
            daq.count = 0
            for k, odt in enumerate(daq.odts):
                payload = bytearray((daq.first_pid + k,))
                for address, size in odt:
                    if size:
                        payload += self._read(address, size, mem, calv)
                out.append(bytes(payload))
        return out

    # -- memory --------------------------------------------------------------------
    def _region(self, address: int, size: int, mem: np.ndarray,
                calv: np.ndarray) -> tuple[np.ndarray | bytes, int]:
        for base, buffer in ((MEM_BASE, mem), (CAL_BASE, calv)):
            offset = address - base
            if 0 <= offset and offset + size <= buffer.size * CELL_BYTES:
                return buffer, offset
        offset = address - ID_BASE
        if 0 <= offset and offset + size <= len(self._id):
            return self._id, offset
        raise XcpError(ERR_OUT_OF_RANGE)

    def _read(self, address: int, size: int, mem: np.ndarray, calv: np.ndarray) -> bytes:
        buffer, offset = self._region(address, size, mem, calv)
        if isinstance(buffer, bytes):
            return buffer[offset:offset + size]
        return buffer.view(np.uint8)[offset:offset + size].tobytes()

    def characteristics(self, calibration: Calibration) -> dict[int, XcpObject]:
        """The calibration values DOWNLOAD writes, by their cell in ``calv``."""
        if self._characteristics is None:
            self._characteristics = {o.index: o for o in objects(calibration)
                                     if o.kind == "CHARACTERISTIC"}
        return self._characteristics

    def _write(self, address: int, data: bytes) -> None:
        mem, calv, calibration = self._state()
        offset = address - CAL_BASE
        if not 0 <= offset < calv.size * CELL_BYTES or offset % CELL_BYTES:
            raise XcpError(ERR_WRITE_PROTECTED)  # measurements, identification, mid-cell
        index = offset // CELL_BYTES
        target = self.characteristics(calibration).get(index)
        if target is None:
            raise XcpError(ERR_WRITE_PROTECTED)  # derived from several keys
        size, signed = TYPES[target.datatype]
        if len(data) not in (size, CELL_BYTES):
            raise XcpError(ERR_OUT_OF_RANGE)
        raw = int.from_bytes(data, "little", signed=signed or len(data) == CELL_BYTES)
        inputs = mem[MEM.inputs:MEM.outputs]
        if not (inputs[IN.inputs_valid] and inputs[IN.vehicle_speed_raw] == 0
                and inputs[IN.output_speed_raw] == 0):
            raise XcpError(ERR_ACCESS_LOCKED)
        new = _with_value(calibration, target, raw)
        vector = calibration_vector(new)
        if vector.size != calv.size or memory_size(vector) != mem.size \
                or int(vector[index]) != raw:
            raise XcpError(ERR_OUT_OF_RANGE)
        self._install(new, vector)
        self.downloads += 1

    # -- commands ------------------------------------------------------------------
    def _handle(self, packet: bytes) -> bytes | None:
        if not packet:
            return None
        code = packet[0]
        if not self.connected and code != CONNECT:
            return None  # a slave not connected answers nothing but CONNECT
        try:
            handler = _HANDLERS.get(code)
            if handler is None:
                raise XcpError(ERR_CMD_UNKNOWN)
            return bytes((RES,)) + handler(self, packet)
        except XcpError as exc:
            if code == DOWNLOAD:
                self.refused += 1
            return bytes((ERR, exc.code))
        except (IndexError, struct.error):  # a packet shorter than its command
            return bytes((ERR, ERR_CMD_SYNTAX))

    def _connect(self, p: bytes) -> bytes:
        self.connected = True
        return bytes((RESOURCES, COMM_MODE_BASIC, MAX_CTO)) + _U16.pack(MAX_DTO) + b"\x01\x01"

    def _disconnect(self, p: bytes) -> bytes:
        self._free()
        self.connected = False
        return b""

    def _get_status(self, p: bytes) -> bytes:
        status = STATUS_DAQ_RUNNING if self.daq_running else 0
        return bytes((status, 0, 0)) + _U16.pack(0)

    def _synch(self, p: bytes) -> bytes:
        raise XcpError(ERR_CMD_SYNCH)

    def _comm_mode_info(self, p: bytes) -> bytes:
        # reserved, COMM_MODE_OPTIONAL (no master block mode, no interleaving),
        # reserved, MAX_BS, MIN_ST, QUEUE_SIZE, driver version 1.0
        return bytes((0, 0, 0, 0, 0, 0, 0x10))

    def _get_id(self, p: bytes) -> bytes:
        kind = p[1]
        if kind == 0:
            self._id = self.identification
        elif kind == 1:
            self._id = A2L_NAME
        else:
            self._id = b""
        self.mta = ID_BASE
        # mode 0: the MTA points at the string, upload it
        return bytes((0, 0, 0)) + _U32.pack(len(self._id))

    def _set_mta(self, p: bytes) -> bytes:
        if p[3] != 0:
            raise XcpError(ERR_OUT_OF_RANGE)  # one address extension: 0
        self.mta = _U32.unpack_from(p, 4)[0]
        return b""

    def _upload(self, p: bytes) -> bytes:
        n = p[1]
        if not 1 <= n <= MAX_CTO - 1:
            raise XcpError(ERR_OUT_OF_RANGE)
        mem, calv, _ = self._state()
        data = self._read(self.mta, n, mem, calv)
        self.mta += n
        return data

    def _short_upload(self, p: bytes) -> bytes:
        n = p[1]
        if not 1 <= n <= MAX_CTO - 1 or p[3] != 0:
            raise XcpError(ERR_OUT_OF_RANGE)
        address = _U32.unpack_from(p, 4)[0]
        mem, calv, _ = self._state()
        data = self._read(address, n, mem, calv)
        self.mta = address + n
        return data

    def _download(self, p: bytes) -> bytes:
        n = p[1]
        if not 1 <= n <= MAX_CTO - 2 or len(p) < 2 + n:
            raise XcpError(ERR_OUT_OF_RANGE)
        self._write(self.mta, p[2:2 + n])
        self.mta += n
        return b""

    # -- DAQ -----------------------------------------------------------------------
    def _free(self) -> None:
        self.daq = []
        self._ptr = None
        self.daq_running = False

    def _free_daq(self, p: bytes) -> bytes:
        self._free()
        return b""

    def _alloc_daq(self, p: bytes) -> bytes:
        count = _U16.unpack_from(p, 2)[0]
        if self.daq or self.daq_running:
            raise XcpError(ERR_SEQUENCE)
        if count > MAX_DAQ:
            raise XcpError(ERR_MEMORY_OVERFLOW)
        self.daq = [DaqList([]) for _ in range(count)]
        return b""

    def _list(self, p: bytes) -> DaqList:
        number = _U16.unpack_from(p, 2)[0]
        if number >= len(self.daq):
            raise XcpError(ERR_OUT_OF_RANGE)
        return self.daq[number]

    def _alloc_odt(self, p: bytes) -> bytes:
        daq = self._list(p)
        if daq.odts:
            raise XcpError(ERR_SEQUENCE)
        if p[4] > MAX_ODT:
            raise XcpError(ERR_MEMORY_OVERFLOW)
        daq.odts = [[] for _ in range(p[4])]
        pid = 0
        for d in self.daq:  # absolute ODT numbers, in list order
            d.first_pid = pid
            pid += len(d.odts)
        if pid > 0xFB:
            raise XcpError(ERR_MEMORY_OVERFLOW)
        return b""

    def _alloc_odt_entry(self, p: bytes) -> bytes:
        daq = self._list(p)
        if p[4] >= len(daq.odts) or daq.odts[p[4]]:
            raise XcpError(ERR_OUT_OF_RANGE if p[4] >= len(daq.odts) else ERR_SEQUENCE)
        if p[5] > MAX_ODT_ENTRIES:
            raise XcpError(ERR_MEMORY_OVERFLOW)
        daq.odts[p[4]] = [[0, 0] for _ in range(p[5])]
        return b""

    def _set_daq_ptr(self, p: bytes) -> bytes:
        daq = self._list(p)
        if self.daq_running:
            raise XcpError(ERR_DAQ_ACTIVE)
        if p[4] >= len(daq.odts) or p[5] >= len(daq.odts[p[4]]):
            raise XcpError(ERR_OUT_OF_RANGE)
        self._ptr = (_U16.unpack_from(p, 2)[0], p[4], p[5])
        return b""

    def _write_daq(self, p: bytes) -> bytes:
        if self._ptr is None:
            raise XcpError(ERR_SEQUENCE)
        number, odt, entry = self._ptr
        entries = self.daq[number].odts[odt]
        if entry >= len(entries):
            raise XcpError(ERR_OUT_OF_RANGE)
        bit, size, extension = p[1], p[2], p[3]
        address = _U32.unpack_from(p, 4)[0]
        if bit != 0xFF or extension != 0 or not 1 <= size <= MAX_DTO - 1:
            raise XcpError(ERR_OUT_OF_RANGE)
        mem, calv, _ = self._state()
        self._region(address, size, mem, calv)  # readable
        entries[entry] = [address, size]
        if sum(s for _, s in entries) > MAX_DTO - 1:
            entries[entry] = [0, 0]
            raise XcpError(ERR_DAQ_CONFIG)
        self._ptr = (number, odt, entry + 1)
        return b""

    def _set_daq_list_mode(self, p: bytes) -> bytes:
        daq = self._list(p)
        event = _U16.unpack_from(p, 4)[0]
        if event != 0:
            raise XcpError(ERR_OUT_OF_RANGE)
        if p[1] & ~0x10:  # timestamps, direction STIM, PID off ...: not supported
            raise XcpError(ERR_MODE_NOT_VALID)
        daq.mode, daq.event, daq.prescaler = p[1], event, max(p[6], 1)
        return b""

    def _get_daq_list_mode(self, p: bytes) -> bytes:
        daq = self._list(p)
        mode = daq.mode | (0x40 if daq.running else 0) | (0x01 if daq.selected else 0)
        return bytes((mode, 0, 0)) + _U16.pack(daq.event) + bytes((daq.prescaler, 0))

    def _start_stop_daq_list(self, p: bytes) -> bytes:
        daq = self._list(p)
        mode = p[1]
        if mode > 2:
            raise XcpError(ERR_MODE_NOT_VALID)
        if mode == 0:
            daq.running = False
        elif mode == 1:
            daq.running = True
            daq.count = daq.prescaler - 1  # the first event samples
        else:
            daq.selected = True
        self.daq_running = any(d.running for d in self.daq)
        return bytes((daq.first_pid,))

    def _start_stop_synch(self, p: bytes) -> bytes:
        mode = p[1]
        if mode > 2:
            raise XcpError(ERR_MODE_NOT_VALID)
        for daq in self.daq:
            if mode == 0:
                daq.running = False
            elif daq.selected:
                daq.running = mode == 1
                daq.count = daq.prescaler - 1
                daq.selected = False
        self.daq_running = any(d.running for d in self.daq)
        return b""

    def _daq_processor_info(self, p: bytes) -> bytes:
        # DAQ_PROPERTIES: dynamic configuration, prescaler; MAX_DAQ, MAX_EVENT_CHANNEL,
        # MIN_DAQ (no predefined lists), DAQ_KEY_BYTE: absolute ODT numbers, one
        # address extension, optimisation type default
        return bytes((0x03,)) + _U16.pack(MAX_DAQ) + _U16.pack(1) + bytes((0, 0))

    def _daq_resolution_info(self, p: bytes) -> bytes:
        # granularity and maximum ODT entry size (DAQ, STIM), no timestamps
        return bytes((1, MAX_DTO - 1, 1, MAX_DTO - 1, 0)) + _U16.pack(0)

    def _daq_event_info(self, p: bytes) -> bytes:
        if _U16.unpack_from(p, 2)[0] != 0:
            raise XcpError(ERR_OUT_OF_RANGE)
        self._id = EVENT_NAME
        self.mta = ID_BASE
        # DAQ event, any number of lists, the name's length, every 1 x 10 ms, priority 0
        return bytes((0x04, 0xFF, len(EVENT_NAME), EVENT_CYCLE_MS, TIME_UNIT_1MS, 0))


_HANDLERS: dict[int, Callable[[XcpSlave, bytes], bytes]] = {
    CONNECT: XcpSlave._connect, DISCONNECT: XcpSlave._disconnect,
    GET_STATUS: XcpSlave._get_status, SYNCH: XcpSlave._synch,
    GET_COMM_MODE_INFO: XcpSlave._comm_mode_info, GET_ID: XcpSlave._get_id,
    SET_MTA: XcpSlave._set_mta, UPLOAD: XcpSlave._upload, SHORT_UPLOAD: XcpSlave._short_upload,
    DOWNLOAD: XcpSlave._download,
    FREE_DAQ: XcpSlave._free_daq, ALLOC_DAQ: XcpSlave._alloc_daq, ALLOC_ODT: XcpSlave._alloc_odt,
    ALLOC_ODT_ENTRY: XcpSlave._alloc_odt_entry, SET_DAQ_PTR: XcpSlave._set_daq_ptr,
    WRITE_DAQ: XcpSlave._write_daq, SET_DAQ_LIST_MODE: XcpSlave._set_daq_list_mode,
    GET_DAQ_LIST_MODE: XcpSlave._get_daq_list_mode,
    START_STOP_DAQ_LIST: XcpSlave._start_stop_daq_list,
    START_STOP_SYNCH: XcpSlave._start_stop_synch,
    GET_DAQ_PROCESSOR_INFO: XcpSlave._daq_processor_info,
    GET_DAQ_RESOLUTION_INFO: XcpSlave._daq_resolution_info,
    GET_DAQ_EVENT_INFO: XcpSlave._daq_event_info,
}


def yaml_mapping(calibration: Calibration) -> dict[str, dict[str, Any]]:
    """The calibration as the YAML holds it: every group's keys (tables as lists)."""
    out: dict[str, dict[str, Any]] = {}
    for group in typing.get_type_hints(Calibration):
        value = getattr(calibration, group)
        out[group] = {f.name: (list(v) if isinstance(v := getattr(value, f.name), tuple) else v)
                      for f in dataclasses.fields(value) if f.init}
    return out


def _with_value(calibration: Calibration, target: XcpObject, raw: int) -> Calibration:
    """``calibration`` with ``target``'s cell at ``raw``, built as the loader builds a
    YAML: a derived cell's raw value in its key's units (``raw x factor``, an integer)."""
    assert target.key is not None
    data = yaml_mapping(calibration)
    key, _, element = target.key.partition("[")
    group, name = key.split(".")
    if element:
        data[group][name][int(element[:-1])] = raw
    else:
        field = next(f for f in dataclasses.fields(getattr(calibration, group)) if f.name == name)
        if field.metadata.get("cell") is not None:
            value = raw  # the YAML's own raw value
        else:  # derived linearly from the key: the key's value is raw x factor
            value = round(raw * target.factor)
            if abs(value - raw * target.factor) > 1e-6:
                raise XcpError(ERR_OUT_OF_RANGE)
        data[group][name] = value
    try:
        return build_dataclass(data, Calibration, "XCP DOWNLOAD")
    except (ConfigError, ValueError) as exc:
        raise XcpError(ERR_OUT_OF_RANGE) from exc
