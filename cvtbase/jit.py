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

import functools
import hashlib
import os
from pathlib import Path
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


#: the packages whose kernels call each other (a kernel's compiled code includes its
#: callees from other modules)
_KERNEL_PACKAGES = ("cvtbase", "dbc", "ecu", "plant_emulator", "tools")
_ROOT = Path(__file__).resolve().parents[1]
#: modules without kernels whose constants the kernels compile in (the TCU's memory
#: offsets, the plant's state and parameter offsets): stamped with them
_KERNEL_CONSTANT_MODULES = ("ecu/layout.py", "ecu/calibration.py", "plant_emulator/layout.py")


def _kernel_sources_stamp() -> str:
    """One stamp over every project module that uses this helper (name, mtime, size)."""
    h = hashlib.sha256()
    for package in _KERNEL_PACKAGES:
        for path in sorted((_ROOT / package).rglob("*.py")):
            try:
                text = path.read_text(encoding="utf-8")
                constants = path.relative_to(_ROOT).as_posix() in _KERNEL_CONSTANT_MODULES
                if "cvtbase.jit" not in text and not constants:
                    continue  # defines no kernel and none of their constants
                st = path.stat()
            except OSError:
                continue
            h.update(f"{path.relative_to(_ROOT)}:{st.st_mtime_ns}:{st.st_size};".encode())
    return h.hexdigest()


def _install_cache_locator() -> None:
    """numba's on-disk cache (``cache=True``) checks only the stamp of a kernel's own
    file, but a kernel's machine code includes the kernels it calls from other
    modules (``plant_emulator.run.run_driven`` inlines ``physics.advance``): after
    an edit of the callee a stale caller would be loaded.  This locator stamps the
    project's kernels with :func:`_kernel_sources_stamp` instead, so any edit of any
    kernel module recompiles them all."""
    from numba.core import caching

    stamp = _kernel_sources_stamp()

    class ProjectLocator(caching.InTreeCacheLocator):
        def get_source_stamp(self) -> Any:
            return stamp

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            try:
                package = Path(py_file).resolve().relative_to(_ROOT).parts[0]
            except (ValueError, IndexError):
                return None
            if package not in _KERNEL_PACKAGES:
                return None  # not ours: numba's own locators
            return super().from_function(py_func, py_file)

    caching.CacheImpl._locator_classes.insert(0, ProjectLocator)


if njit is not None:
    _install_cache_locator()


#: every compiled kernel made by :func:`jit` in this process (for :func:`needs_compiling`)
_KERNELS: list[Any] = []


def _magic_tuple() -> Any:
    """The key numba's cache files its entries under for this process's target."""
    from numba.core.registry import cpu_target  # only when a cache is looked at

    return cpu_target.target_context.codegen().magic_tuple()


def needs_compiling(*kernels: Any) -> bool:
    """True when one of ``kernels`` (default: every kernel made so far) has no
    current entry in numba's on-disk cache
    (the first run on a machine, or after an edit of a kernel module): its first
    call compiles it, seconds rather than milliseconds.  False without numba, with
    ``NUMBA_DISABLE_JIT=1``, or when numba's cache cannot be read."""
    if not COMPILED:
        return False
    for kernel in kernels or _KERNELS:
        try:
            if kernel.overloads:
                continue  # compiled in this process already
            cache_file = kernel._cache._cache_file
            index = cache_file._load_index()
            if not index:  # absent, or stamped with other sources
                return True
            # entries are per target machine (numba's magic tuple: the triple, the CPU
            # name and features): one compiled for this host is not one for
            # NUMBA_CPU_NAME=generic (the vcan guest's), nor the other way round
            if not any(key[1] == _magic_tuple() for key in index):
                return True
        except Exception:  # noqa: BLE001 - numba internals changed: say nothing
            return False
    return False


def jit(fn: Any = None, *, inline: bool = False) -> Any:
    """The project's numba options for every compiled kernel (``cache=True``: compiled
    once per machine; numpy's error model; no fastmath, so IEEE results equal the
    interpreted run's); ``fn`` itself without numba.  ``@jit(inline=True)``: numba
    inlines the function into its compiled callers (``inline="always"``; for a part
    of a hot loop that takes records, not arrays: an inlined array argument is
    reference-counted on every call)."""
    if fn is None:
        return lambda f: jit(f, inline=inline)
    if njit is None:
        return fn
    kernel = njit(cache=True, error_model="numpy", fastmath=False, nogil=True,
                  inline="always" if inline else "never")(fn)
    _KERNELS.append(kernel)
    return kernel


def bound(kernel: Any, *fixed: Any, rest: tuple[Any, ...] = ()) -> Any:
    """``kernel`` with its first arguments ``fixed`` bound: a callable of the others,
    whose types are those of the examples ``rest``, for a call made every tick on
    arrays made once (a node's layout, state, scratch).

    Compiled, it is the kernel's machine code for exactly those types, called without
    numba's dispatch (which types every argument on every call: 0.3-0.4 us a call
    here, 5-10 % of a SIL tick over its ten calls, docs/BENCHMARKS.md). So the bound
    arrays must not be replaced (only written in place), and each later argument must
    have its example's type: a number converts as numba converts it, but an array or
    a buffer of another type would be read as the example's, which the caller must
    rule out (:meth:`dbc.receive.Receiver.receive` checks the type of its frames' data).
    Interpreted (no numba, ``NUMBA_DISABLE_JIT=1``), or where numba's compiled
    versions cannot be looked up, it is ``kernel`` itself with ``fixed`` bound."""
    plain = functools.partial(kernel, *fixed)
    if not COMPILED or not hasattr(kernel, "overloads"):
        return plain
    try:
        from numba import typeof  # only with numba, once per binding

        signature = tuple(typeof(a) for a in (*fixed, *rest))
        kernel.compile(signature)  # compiled or loaded from the cache; not run
        entry = kernel.overloads[signature].entry_point
    except Exception:  # noqa: BLE001 - numba internals changed: its dispatch, as before
        return plain
    return functools.partial(entry, *fixed)
