"""The TCU step's modules imported a second time with :func:`cvtbase.jit.jit` off.

:func:`interpreted_core` gives a copy of :mod:`ecu.core` (with its own copies
of :mod:`ecu.fixed`, :mod:`ecu.rolling` and :mod:`ecu.classifier`) whose
functions are the plain Python the source says, as under
``NUMBA_DISABLE_JIT=1``, while the modules the rest of the process uses stay
compiled: the same source, run both ways in one process.
"""

from __future__ import annotations

import importlib
import sys
from types import ModuleType

import cvtbase.jit
import ecu

STEP_MODULES = ("ecu.fixed", "ecu.rolling", "ecu.classifier", "ecu.core")
_cache: dict[str, ModuleType] = {}


def interpreted_core() -> ModuleType:
    """:mod:`ecu.core` imported with ``jit`` returning each function unchanged."""
    if "core" not in _cache:
        saved = {name: sys.modules.pop(name) for name in STEP_MODULES}
        njit = cvtbase.jit.njit
        cvtbase.jit.njit = None
        try:
            plain = {name: importlib.import_module(name) for name in STEP_MODULES}
        finally:
            cvtbase.jit.njit = njit
            sys.modules.update(saved)
            for name, module in saved.items():
                setattr(ecu, name.rpartition(".")[2], module)
        core = plain["ecu.core"]
        assert not hasattr(core.tcu_step, "py_func") and not hasattr(core.sat, "py_func")
        _cache["core"] = core
    return _cache["core"]
