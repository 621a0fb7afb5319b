"""dbc.binding: names resolved once into positions and scales, from the DBC."""

from __future__ import annotations

import doctest

import pytest

import dbc.binding
from dbc.binding import BindingError, bind, bind_message
from dbc.codec import default_codec


def test_doctest() -> None:
    assert doctest.testmod(dbc.binding).failed == 0


def test_positions_and_scales_come_from_the_dbc() -> None:
    codec = default_codec()
    b = bind(codec, ("OutputSpeed", "TCU_Command.RatioCommand", "VehicleSpeed"))
    for i, q in enumerate(b.qualified):
        msg, _, sig = q.partition(".")
        spec = codec.message(msg)
        assert spec.signals[b.positions[i]].name == sig
        assert b.scales[i] == spec.signals[b.positions[i]].scale
    assert b.index("RatioCommand") == 1
    assert b.to_physical(0, 400) == 100.0


def test_unknown_and_ambiguous_names_are_clear_errors() -> None:
    codec = default_codec()
    with pytest.raises(BindingError, match="no such signal"):
        bind(codec, ("NoSuchSignal",))
    with pytest.raises(BindingError, match="has no signal 'Speed'"):
        bind(codec, ("PLANT_Driver.Speed",))
    with pytest.raises(BindingError, match="not bound by this node"):
        bind_message(codec, "PLANT_Driver", ("PedalPosition", "BrakePosition"))
    with pytest.raises(BindingError, match="no signal Throttle"):
        bind_message(codec, "PLANT_Driver",
                     ("PedalPosition", "BrakePosition", "VehicleSpeed", "Throttle"))
