"""An interrupt raised inside a ctypes callback (llvmlite's object cache calls back
into Python during a compile) cannot propagate: Python reports it through
``sys.unraisablehook``. Once the command's handler has recorded the request, that
report is quiet (the run raises the interrupt again); any other is printed."""

from __future__ import annotations

import ctypes
import sys

import pytest

from cvtbase import interrupt
from tools import cli

CALLBACK = ctypes.CFUNCTYPE(None)


def _raising_callback() -> None:
    raise KeyboardInterrupt


def _call_through_c() -> None:
    """Call a Python function from C, as llvmlite's callbacks are."""
    CALLBACK(_raising_callback)()


@pytest.fixture
def hook():
    previous = sys.unraisablehook
    sys.unraisablehook = cli._quiet_interrupts
    interrupt.reset()
    yield
    sys.unraisablehook = previous
    interrupt.reset()


def test_a_recorded_interrupt_in_a_callback_prints_nothing(hook, capsys) -> None:
    interrupt.request()
    _call_through_c()
    assert capsys.readouterr().err == ""
    with pytest.raises(KeyboardInterrupt):
        interrupt.check()  # the run still sees it


def test_an_unrecorded_exception_in_a_callback_is_still_printed(hook, capsys) -> None:
    _call_through_c()  # not through the handler: Python's own report
    assert "KeyboardInterrupt" in capsys.readouterr().err


def test_main_restores_the_hook_it_replaced() -> None:
    before = sys.unraisablehook
    assert cli.main(["sim", "--bogus"]) == 2
    assert sys.unraisablehook is before
