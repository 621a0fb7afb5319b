"""The project's one numba helper.

Every algorithm that runs in the loop (the TCU step, the plant physics, the
cycle follower, the frame packer and checker, the candump parser) is written
once, in the subset of Python that numba compiles: numbers, numpy arrays, no
objects.  :func:`jit` compiles such a function where numba is installed and
returns it unchanged where it is not, or where ``NUMBA_DISABLE_JIT=1`` is
set; so the same source runs compiled and interpreted, and the tests compare
the two.
"""

from __future__ import annotations

import os
from typing import Any

njit: Any
try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a dependency; the Python paths still run
    njit = None

#: numba is installed (kernels are compiled unless ``NUMBA_DISABLE_JIT=1``)
AVAILABLE: bool = njit is not None
#: kernels really run compiled: numba is installed and not disabled
COMPILED: bool = AVAILABLE and os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")


def jit(fn: Any = None, *, inline: bool = False) -> Any:
    """The project's numba options for every compiled kernel (``cache=True``: compiled
    once per machine; numpy's error model; no fastmath, so IEEE results equal the
    interpreted run's); ``fn`` itself without numba.  ``@jit(inline=True)``: inlined
    into its compiled callers (numba IR inlining), for the small parts of a hot
    loop split out for reading."""
    if fn is None:
        return lambda f: jit(f, inline=inline)
    if njit is None:
        return fn
    return njit(cache=True, error_model="numpy", fastmath=False, nogil=True,
                inline="always" if inline else "never")(fn)
