"""``cvtbench a2l``: the A2L, read back by an A2L parser (pya2ldb), against the layout
declaration (ecu/layout.py, ecu/calibration.py), and every address it names read over
XCP from a TCU in the closed loop."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ecu.calibration import load_calibration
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
    calibration_vector,
    memory_size,
)
from plant_emulator.drivers import PedalTrace
from plant_emulator.params import load_vehicle_params
from tests.xcp_master import ScriptedMaster, connect, short_upload
from tools.cli import main
from tools.sim.sil import SilConfig, run_sil

pya2l = pytest.importorskip("pya2l")
model = pytest.importorskip("pya2l.model")

CAL = load_calibration()
_SIZES = {"UBYTE": (1, False), "SBYTE": (1, True), "UWORD": (2, False), "SWORD": (2, True),
          "ULONG": (4, False), "SLONG": (4, True)}
#: the address map docs/XCP.md states
MEM_BASE, CAL_BASE = 0x10000, 0x20000


@pytest.fixture(scope="module")
def a2l_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("a2l") / "tcu.a2l"
    assert main(["a2l", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def parsed(a2l_file: Path) -> dict[str, Any]:
    session = pya2l.import_a2l(str(a2l_file), in_memory=True)
    compu = {c.name: c for c in session.query(model.CompuMethod).all()}
    objects: dict[str, dict[str, Any]] = {}
    for m in session.query(model.Measurement).all():
        cm = compu[m.conversion]
        objects[m.name] = {"kind": "MEASUREMENT", "address": m.ecu_address.address,
                           "type": m.datatype, "factor": cm.coeffs_linear.a,
                           "offset": cm.coeffs_linear.b, "unit": cm.unit,
                           "limits": (m.lowerLimit, m.upperLimit)}
    for c in session.query(model.Characteristic).all():
        cm = compu[c.conversion]
        objects[c.name] = {"kind": "CHARACTERISTIC", "address": c.address,
                           "type": c.deposit.removeprefix("RL_"), "factor": cm.coeffs_linear.a,
                           "offset": cm.coeffs_linear.b, "unit": cm.unit,
                           "limits": (c.lowerLimit, c.upperLimit), "value_type": c.type}
    return objects


def _expected() -> dict[str, tuple[str, int, Any]]:
    """Every object the layout declares: name -> (kind, address, cell)."""
    out: dict[str, tuple[str, int, Any]] = {}
    for region, base, cells in (("state", MEM.state, STATE),
                                ("classifier", MEM.classifier, CLASSIFIER_STATE),
                                ("inputs", MEM.inputs, INPUTS), ("outputs", MEM.outputs, OUTPUTS)):
        at = base
        for c in cells:
            name = c.signal.split(".")[1] if c.signal else f"{region}.{c.name}"
            for k in range(c.size):
                out[name + (f"[{k}]" if c.size > 1 else "")] = (
                    "MEASUREMENT", MEM_BASE + 8 * (at + k), c)
            at += c.size
    for base, cells in ((CAL_VECTOR.scalars, CALIBRATION),
                        (CAL_VECTOR.classifier, CLASSIFIER_CALIBRATION)):
        for i, c in enumerate(cells):
            name, kind = (c.key, "CHARACTERISTIC") if c.key else (f"cal.{c.name}", "MEASUREMENT")
            out[name] = (kind, CAL_BASE + 8 * (base + i), c)
    n = CAL.lines.points
    for t, table in enumerate(TABLES):
        for k in range(n):
            out[f"{table}[{k}]"] = ("CHARACTERISTIC",
                                    CAL_BASE + 8 * (CAL_VECTOR.tables + t * n + k), None)
    return out


def test_every_declared_cell_is_in_the_a2l_at_its_address_with_its_scaling(
        parsed: dict[str, Any]) -> None:
    expected = _expected()
    assert set(parsed) == set(expected)
    for name, (kind, address, cell) in expected.items():
        got = parsed[name]
        assert (got["kind"], got["address"]) == (kind, address), name
        size, signed = _SIZES[got["type"]]
        if cell is None:  # a table element: the lines' metadata
            continue
        assert got["factor"] == pytest.approx(cell.factor) and got["offset"] == 0, name
        assert got["unit"] == cell.unit, name
        lo, hi = sorted((cell.min * cell.factor, cell.max * cell.factor))
        assert got["limits"] == (pytest.approx(lo), pytest.approx(hi)), name
        # the type holds every raw value the cell may take
        bits = 8 * size
        assert (-(1 << (bits - 1)) if signed else 0) <= cell.min, name
        assert cell.max <= ((1 << (bits - 1)) - 1 if signed else (1 << bits) - 1), name
    assert parsed["TargetEngineSpeed"]["unit"] == "rpm"
    assert parsed["pi.kp_q8"]["value_type"] == "VALUE"


def test_the_a2l_names_the_dbc_xcp_ids_and_the_regions(a2l_file: Path) -> None:
    text = a2l_file.read_text()
    assert re.search(r"CAN_ID_MASTER 0x7F0\b", text) and re.search(r"CAN_ID_SLAVE 0x7F1\b", text)
    calv = calibration_vector(CAL)
    assert f"0x{MEM_BASE:X} 0x{memory_size(calv) * 8:X}" in text
    assert f"0x{CAL_BASE:X} 0x{calv.size * 8:X}" in text
    assert '/begin EVENT "10ms" "10ms" 0 DAQ 0xFF 10 6 0 /end EVENT' in text


def test_a_bad_out_path_is_one_line_and_exit_2(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["a2l", "--out", str(tmp_path / "missing" / "tcu.a2l")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write" in err


def test_every_a2l_address_reads_back_over_xcp_the_value_the_tcu_holds(
        parsed: dict[str, Any]) -> None:
    """Mid-drive (RUN, 40 % pedal): one SHORT_UPLOAD per object; each answers with the
    cell as the TCU held it after its previous step."""
    ask = 300
    names = sorted(parsed)
    master = ScriptedMaster({ask - 1: [connect()],
                             ask: [short_upload(_SIZES[parsed[n]["type"]][0], parsed[n]["address"])
                                   for n in names]})
    held: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def monitor(now_s: float, plant: Any, tcu: Any) -> None:
        held[round(now_s * 100)] = (tcu.core.mem.copy(), tcu.core.calv.copy())

    driver = PedalTrace(np.array([0.0, 1.0, 4.0]), np.array([0.0, 40.0, 40.0]))
    run_sil(load_vehicle_params(), driver, CAL, SilConfig(duration_s=4.0),
            frame_filter=master, monitor=monitor)
    assert master.at(ask)[0][0] == 0xFF  # connected
    answers = master.at(ask + 1)
    assert len(answers) == len(names)
    mem, calv = held[ask]
    assert mem[MEM.outputs + 7] == 1  # RUN
    nonzero = 0
    for name, answer in zip(names, answers, strict=True):
        o = parsed[name]
        size, signed = _SIZES[o["type"]]
        base, vector = (MEM_BASE, mem) if o["address"] < CAL_BASE else (CAL_BASE, calv)
        value = int(vector[(o["address"] - base) // 8])
        assert answer[0] == 0xFF and int.from_bytes(answer[1:], "little", signed=signed) == value, \
            name
        nonzero += value != 0
    assert nonzero > 100


def test_the_addresses_docs_xcp_md_quotes_are_the_maps() -> None:
    from ecu.xcp_map import objects

    by_name = {o.name: o.address for o in objects(CAL)}
    text = (Path(__file__).resolve().parents[3] / "docs" / "XCP.md").read_text()
    quoted = re.findall(r"xm\.\w+\([^#\n]*?(0x[0-9A-F]{8})[^#\n]*#\s*([\w.]+)", text)
    assert len(quoted) >= 4
    for address, name in quoted:
        assert by_name[name] == int(address, 16), name
    named = re.findall(r"`([\w.]+)`\s\([^)]*\)\s+is\s+\w+\s+at\s+(0x[0-9A-F]{8})", text)
    assert len(named) == 2
    for name, address in named:
        assert by_name[name] == int(address, 16), name
