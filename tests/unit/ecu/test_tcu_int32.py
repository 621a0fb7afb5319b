"""Every intermediate of the step fits int32, over the whole input range.

The step's source runs as plain Python (:mod:`tcu_interpreted`, the jit
off) on :class:`Int32`, an ``int`` whose every arithmetic result is checked
against the int32 range (and which refuses floats and true division): the
calibration vector and the memory are numpy object arrays of Int32, so every
value the step computes derives from checked operands and is checked in turn.
Inputs cover the full raw range of their DBC signals, the calibration gains
and tables their full declared bounds.
"""

from __future__ import annotations

import dataclasses
from operator import attrgetter
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings

from ecu.calibration import Calibration, load_calibration
from ecu.core import INPUT_FIELDS, TcuInputs
from ecu.fixed import INT32_MAX, INT32_MIN
from ecu.layout import MEM
from tests.strategies import calibration_strategy, sequence_strategy
from tests.tcu_interpreted import interpreted_core

CAL = load_calibration()
PLAIN = interpreted_core()
_values = attrgetter(*INPUT_FIELDS)


class Int32(int):
    """An int whose arithmetic results must stay within int32."""

    @staticmethod
    def _wrap(value: Any) -> Int32:
        if isinstance(value, float) or not isinstance(value, int):
            raise TypeError(f"non-integer result {value!r} in the step")
        if not INT32_MIN <= value <= INT32_MAX:
            raise OverflowError(f"intermediate {value} leaves int32")
        return Int32(value)

    @staticmethod
    def _other(other: Any) -> int:
        if isinstance(other, float) or not isinstance(other, int):
            raise TypeError(f"float operand {other!r} in the step")
        return int(other)


def _binary(name: str, reflected: bool = False) -> Any:
    op = getattr(int, name)

    def method(self: Int32, other: Any) -> Any:
        return Int32._wrap(op(int(self), Int32._other(other)))

    method.__name__ = name
    return method


for _name in ("add", "sub", "mul", "floordiv", "mod", "lshift", "rshift", "and", "or", "xor"):
    setattr(Int32, f"__{_name}__", _binary(f"__{_name}__"))
    setattr(Int32, f"__r{_name}__", _binary(f"__r{_name}__"))


def _unary(name: str) -> Any:
    op = getattr(int, name)

    def method(self: Int32) -> Int32:
        return Int32._wrap(op(int(self)))

    return method


for _name in ("neg", "abs", "pos"):
    setattr(Int32, f"__{_name}__", _unary(f"__{_name}__"))


def _refuse(self: Any, other: Any) -> Any:
    raise TypeError("true division or power in the step")


Int32.__truediv__ = Int32.__rtruediv__ = Int32.__pow__ = Int32.__rpow__ = _refuse  # type: ignore[method-assign,assignment]


def checked(values: Any) -> np.ndarray:
    """``values`` (ints) as a numpy object array of :class:`Int32`."""
    out = np.empty(len(values), dtype=object)
    out[:] = [Int32(int(v)) for v in values]
    return out


def checked_run(cal: Calibration, sequence: list[tuple[TcuInputs, int]]) -> list[int]:
    """The interpreted step on Int32 memory; the last outputs."""
    calv = checked(PLAIN.calibration_vector(cal))
    mem = checked([0] * PLAIN.memory_size(calv))
    PLAIN.init(mem, calv)
    for inputs, repeat in sequence:
        values = checked(_values(inputs))
        for _ in range(repeat):
            mem[MEM.inputs:MEM.outputs] = values
            PLAIN.tcu_step(mem, calv)
            for v in mem[MEM.outputs:MEM.target_history]:
                assert INT32_MIN <= v <= INT32_MAX
    _assert_all_checked(mem)
    return list(mem[MEM.outputs:MEM.target_history])


def _assert_all_checked(mem: np.ndarray) -> None:
    """Every memory cell is an integer within int32.

    Plain ints may appear where the step assigns a literal (a timer reset to 0,
    a term set to 0 outside RUN); an operation on two such literals escapes
    the checker, which is why the step only counts them up by one under a
    saturation.  Every value derived from an input, a calibration value or a
    memory value is Int32 and was checked.
    """
    assert mem.dtype == object
    for value in mem:
        assert isinstance(value, int) and not isinstance(value, bool | float), value
        assert INT32_MIN <= value <= INT32_MAX, value


@settings(max_examples=50, deadline=None)
@given(cal=calibration_strategy(), sequence=sequence_strategy)
def test_every_intermediate_of_the_step_fits_int32(
    cal: Calibration, sequence: list[tuple[TcuInputs, int]]
) -> None:
    checked_run(cal, sequence)


@pytest.mark.slow
@settings(max_examples=600, deadline=None)
@given(cal=calibration_strategy(), sequence=sequence_strategy)
def test_every_intermediate_of_the_step_fits_int32_over_many_more_cases(
    cal: Calibration, sequence: list[tuple[TcuInputs, int]]
) -> None:
    """The same walk as the fast suite's, twelve times as many cases (the slow step)."""
    checked_run(cal, sequence)


def test_int32_checker_catches_an_overflowing_product() -> None:
    with pytest.raises(OverflowError):
        Int32(1 << 20) * (1 << 12)
    with pytest.raises(OverflowError):
        (1 << 12) * Int32(1 << 20)  # reflected, plain int on the left


def test_int32_checker_catches_an_overflow_inside_the_step() -> None:
    # a proportional gain far beyond its declared bound: Kp * error leaves int32
    pi = dataclasses.replace(CAL.pi)
    object.__setattr__(pi, "kp_q8", 1 << 24)
    bad = dataclasses.replace(CAL, pi=pi)
    run_in = TcuInputs(inputs_valid=True, pedal_raw=500, output_speed_raw=4000,
                       actual_ratio_raw=8191)
    with pytest.raises(OverflowError):
        checked_run(bad, [(run_in, 5)])


def test_int32_checker_refuses_floats_in_the_step() -> None:
    with pytest.raises(TypeError):
        Int32(3) / 2
    with pytest.raises(TypeError):
        Int32(3) + 0.5
