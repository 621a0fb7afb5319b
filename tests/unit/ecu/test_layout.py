"""The TCU's one layout declaration (ecu/layout.py) against what it declares: the DBC
signals, the calibration it is built from, the memory the step uses, the docs."""

from __future__ import annotations

import dataclasses
import re
from operator import attrgetter
from pathlib import Path

import pytest

from cvtbase.errors import ConfigError
from dbc.codec import default_codec
from ecu import calibration as calmod
from ecu import core, layout
from ecu.calibration import load_calibration

ROOT = Path(__file__).resolve().parents[3]
CAL = load_calibration()


def test_the_step_objects_have_the_declared_cells_in_order() -> None:
    assert tuple(f.name for f in dataclasses.fields(core.TcuInputs)) == layout.IN._fields
    assert tuple(f.name for f in dataclasses.fields(core.TcuOutputs)) == layout.OUT._fields


def test_every_declared_signal_is_the_dbc_signal_with_its_scaling_and_range() -> None:
    codec = default_codec()
    cells = [c for c in layout.INPUTS + layout.OUTPUTS if c.signal]
    assert len(cells) == len(layout.INPUT_SIGNALS) + len(layout.OUTPUT_SIGNALS)
    for c in cells:
        assert c.signal is not None
        message, _, name = c.signal.partition(".")
        sig = codec.message(message).signals[codec.message(message).index(name)]
        assert sig.scale == pytest.approx(c.factor), c.name
        assert sig.offset == pytest.approx(c.offset), c.name
        # the step saturates to the declared range, which the signal carries whole
        assert sig.raw_min <= c.min and c.max <= sig.raw_max, (c.name, sig.raw_min, sig.raw_max)
        if sig.unit and c.unit:
            assert sig.unit.replace(" ", "") == c.unit.replace(" ", ""), c.name


def test_the_calibration_vector_holds_each_declared_cell_at_its_offset() -> None:
    vector = layout.calibration_vector(CAL)
    for region, address, c in layout.entries():
        if region.endswith("calibration"):
            assert c.attr is not None
            value = attrgetter(c.attr)(CAL)
            assert vector[address] == value, c.name
            assert c.min <= value <= c.max, (c.name, value)
    n = CAL.lines.points
    tables = vector[layout.CAL_VECTOR.tables:]
    assert len(tables) == len(layout.TABLES) * n == 5 * n
    for k, table in enumerate(layout.TABLES):
        assert tuple(tables[k * n:(k + 1) * n]) == attrgetter(table)(CAL), table
    assert layout.TABLES[1:] == tuple(f"lines.{t}" for t in calmod.LINE_TABLES)


def test_every_calibration_cell_is_a_field_and_every_yaml_key_of_the_step_is_named() -> None:
    declared = {c.attr for c in layout.CALIBRATION + layout.CLASSIFIER_CALIBRATION}
    for group in dataclasses.fields(calmod.Calibration):
        for f in dataclasses.fields(getattr(CAL, group.name)):
            if f.metadata.get("cell"):
                assert f"{group.name}.{f.name}" in declared
            # every value has a unit and a description, for the docs and an A2L
            assert "unit" in f.metadata and f.metadata.get("doc"), f"{group.name}.{f.name}"
            if f.init:  # a YAML key: its bounds
                assert "min" in f.metadata and "max" in f.metadata
    for c in layout.CALIBRATION + layout.CLASSIFIER_CALIBRATION:
        if c.key is not None:  # the YAML key it is in `unit`: a real key of the schema
            group, _, name = c.key.partition(".")
            fields = {f.name: f for f in dataclasses.fields(getattr(CAL, group))}
            assert fields[name].init, c.key


def test_the_step_reads_every_declared_calibration_cell() -> None:
    """A cell declared but never read is a calibration value that does nothing."""
    sources = (Path(core.__file__).read_text() + Path(core.__file__).with_name(
        "classifier.py").read_text())
    used = set(re.findall(r"\bCAL\.(\w+)", sources)) | set(re.findall(r"\bCLS_CAL\.(\w+)", sources))
    declared = set(layout.CAL._fields) | set(layout.CLS_CAL._fields)
    assert declared - used == set()
    assert used - declared == set()


def test_the_memory_regions_follow_one_another_without_overlap() -> None:
    regions = list(layout.MEM._asdict().items())
    sizes = {"state": layout.N_STATE, "classifier": layout.N_CLASSIFIER_STATE,
             "inputs": layout.N_INPUTS, "outputs": layout.N_OUTPUTS,
             "target_history": layout.HISTORY, "command_history": layout.HISTORY}
    for (name, start), (_, nxt) in zip(regions, regions[1:], strict=False):
        assert nxt - start == sizes[name], name
    calv = layout.calibration_vector(CAL)
    mem = core.new_memory(calv)
    assert len(mem) == layout.memory_size(calv) == (
        layout.MEM.queues + 2 * layout.N_QUEUES * CAL.classifier.queue_capacity)


def test_mem_offset_names_inputs_and_outputs_and_refuses_others() -> None:
    assert layout.mem_offset("pedal_raw") == layout.MEM.inputs
    assert layout.mem_offset("ratio_command_raw") == layout.MEM.outputs
    with pytest.raises(KeyError, match="no TCU input or output named 'nope'"):
        layout.mem_offset("nope")


def test_a_derived_value_is_not_a_key_a_file_may_set(tmp_path: Path) -> None:
    path = tmp_path / "cal.yaml"
    path.write_text("states: {degraded_hold_steps: 3}\n")
    with pytest.raises(ConfigError, match=r"unknown key 'states.degraded_hold_steps'"):
        load_calibration(path)


def test_the_layout_document_is_current() -> None:
    doc = ROOT / "docs" / "TCU_LAYOUT.md"
    assert doc.read_text() == layout.markdown(), (
        "docs/TCU_LAYOUT.md is out of date: python -m ecu.layout > docs/TCU_LAYOUT.md")
