"""The TCU's XCP address space: where each cell of :mod:`ecu.layout` is, as bytes.

One flat 32-bit address space (address extension 0), three regions, each the
bytes of one vector as the step holds it (``int64``, little-endian):

* :data:`MEM_BASE` + 8 x cell: the step's memory ``mem`` (state, inputs, outputs,
  rings, queues: :data:`ecu.layout.MEM`);
* :data:`CAL_BASE` + 8 x cell: the calibration vector ``calv`` (scalars, the
  classifier's, the lines' tables: :data:`ecu.layout.CAL_VECTOR`);
* :data:`ID_BASE`: the identification strings GET_ID points the MTA at (read only).

A cell is 8 bytes; its value fits the A2L type of its declared raw limits
(:func:`cell_type`: UBYTE .. SLONG), so the A2L addresses each cell's low bytes
(little-endian: the cell's own address) in that type, and a DAQ ODT of 7 bytes
holds up to three values.  :func:`objects` lists every object the A2L declares
(:mod:`ecu.a2l`) with its address: MEASUREMENTs for the state, inputs and
outputs and the derived calibration cells, CHARACTERISTICs for the calibration
values the YAML holds (named by their YAML key), one per table element.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ecu.calibration import Calibration, load_calibration
from ecu.layout import (
    CAL_VECTOR,
    CALIBRATION,
    CLASSIFIER_CALIBRATION,
    CLASSIFIER_STATE,
    INPUTS,
    MEM,
    OUTPUTS,
    STATE,
    TABLES,
    Cell,
)

#: region bases (address extension 0)
MEM_BASE = 0x0001_0000
CAL_BASE = 0x0002_0000
ID_BASE = 0x000F_0000
#: bytes per cell (``int64``)
CELL_BYTES = 8

#: A2L datatype: (bytes, signed)
TYPES = {"UBYTE": (1, False), "SBYTE": (1, True), "UWORD": (2, False), "SWORD": (2, True),
         "ULONG": (4, False), "SLONG": (4, True)}


def cell_type(lo: int, hi: int) -> str:
    """The smallest A2L datatype that holds every raw value in ``lo .. hi``."""
    for name, (size, signed) in TYPES.items():
        bits = 8 * size
        low, high = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
        if low <= lo and hi <= high:
            return name
    raise ValueError(f"raw limits {lo} .. {hi} do not fit 32 bits")


@dataclass(frozen=True)
class XcpObject:
    """One A2L object: a MEASUREMENT or a CHARACTERISTIC at ``address``."""

    name: str
    kind: str  # "MEASUREMENT" or "CHARACTERISTIC"
    address: int
    datatype: str
    factor: float
    unit: str
    lo: int
    hi: int
    doc: str
    #: the vector the cell is in ("mem" or "cal") and its index there
    vector: str
    index: int
    #: the YAML key a CHARACTERISTIC writes (``group.name``; a table's element ``[i]``)
    key: str | None = None

    @property
    def size(self) -> int:
        return TYPES[self.datatype][0]


def _measurement_name(region: str, c: Cell) -> str:
    """The DBC signal's name where the cell has one, else region.cell."""
    if c.signal is not None:
        return c.signal.split(".")[1]
    return f"{region}.{c.name}"


def objects(calibration: Calibration | None = None) -> list[XcpObject]:
    """Every object of the A2L, in address order within each region; the tables'
    lengths from ``calibration`` (default: the shipped one)."""
    cal = calibration or load_calibration()
    out: list[XcpObject] = []
    for region, base, cells in (("state", MEM.state, STATE),
                                ("classifier", MEM.classifier, CLASSIFIER_STATE),
                                ("inputs", MEM.inputs, INPUTS),
                                ("outputs", MEM.outputs, OUTPUTS)):
        at = base
        for c in cells:
            for k in range(c.size):
                suffix = f"[{k}]" if c.size > 1 else ""
                out.append(XcpObject(_measurement_name(region, c) + suffix, "MEASUREMENT",
                                     MEM_BASE + CELL_BYTES * (at + k), cell_type(c.min, c.max),
                                     c.factor, c.unit, c.min, c.max, c.doc, "mem", at + k))
            at += c.size
    for base, cells in ((CAL_VECTOR.scalars, CALIBRATION),
                        (CAL_VECTOR.classifier, CLASSIFIER_CALIBRATION)):
        for i, c in enumerate(cells):
            index = base + i
            address = CAL_BASE + CELL_BYTES * index
            if c.key is None:  # derived, not linear in one key: read only
                out.append(XcpObject(f"cal.{c.name}", "MEASUREMENT", address,
                                     cell_type(c.min, c.max), c.factor, c.unit, c.min, c.max,
                                     c.doc + " (derived at load)", "cal", index))
            else:
                out.append(XcpObject(c.key, "CHARACTERISTIC", address, cell_type(c.min, c.max),
                                     c.factor, c.unit, c.min, c.max, c.doc, "cal", index,
                                     c.key))
    lines_fields = {f.name: f.metadata for f in dataclasses.fields(type(cal.lines))}
    n = cal.lines.points
    for t, table in enumerate(TABLES):
        meta = lines_fields[table.split(".")[1]]
        for k in range(n):
            index = CAL_VECTOR.tables + t * n + k
            out.append(XcpObject(f"{table}[{k}]", "CHARACTERISTIC", CAL_BASE + CELL_BYTES * index,
                                 cell_type(meta["min"], meta["max"]), meta["factor"], meta["unit"],
                                 meta["min"], meta["max"], meta["doc"], "cal", index,
                                 f"{table}[{k}]"))
    return out
