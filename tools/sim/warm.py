"""Compile the loop's kernels into numba's on-disk cache, the TCU's and the plant's side by side.

numba compiles a kernel at its first call and keeps it in its cache
(``cache=True``, per machine, see the project's jit helper in cvtbase).  On a fresh machine a first
``cvtbench sim`` compiles the TCU's kernels (``ecu.node.step_pack`` and all it
calls: about 9 s here) and then the plant's (the driver, the physics, the
plant's frame packer: about 9 s); the two trees do not call each other, so two
processes compile them at once in about half the time.

:func:`warm_kernels` does that when a kernel lacks a current cache entry (else it
returns at once).  The test session calls it before its workers start
(``tests/conftest.py``), so the two workers do not each compile the same
kernels; ``python -m tools.sim.warm`` does it by hand (say after an edit of a
kernel module).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

# the helper's module, not its dotted name: a module naming it is counted among
# the kernel modules whose edit recompiles every kernel (the cache stamp)
from cvtbase import jit
from cvtbase.machine import usable_cpus
from dbc.codec import default_codec
from ecu.calibration import load_calibration
from plant_emulator.drivers import drive_advance
from tools.report.progress import announce_compiling

#: each group's work compiles one tree of kernels (see the module docstring)
GROUPS = ("tcu", "plant")
#: ... and after them, the lock-step lane's ticks (``tools.sim.lockstep_kernel``), which
#: call both trees: compiled once they are in the cache, it compiles only its own code
AFTER = ("lockstep",)


def _compile_group(group: str) -> None:
    if group == "tcu":
        from ecu.node import EcuNode  # start-up: the kernels only in the compiling process

        EcuNode(default_codec(), load_calibration())  # compiles its step on scratch copies
    elif group == "lockstep":
        from tools.sim.simulate import simulate  # start-up: as EcuNode above

        simulate(cycle="manhattan_bus", duration=1.0, bus="lockstep")
        simulate(cycle="manhattan_bus", tcu=False, duration=1.0, bus="lockstep")  # plant alone
    elif group == "plant":
        from tools.sim.simulate import simulate  # start-up: as EcuNode above

        run = simulate(cycle="manhattan_bus", tcu=False, duration=1.0)
        with tempfile.TemporaryDirectory() as scratch:  # signals.csv's writer too
            run.write(Path(scratch), plots=False, log=False)
        _change_a_frame()
    else:
        raise ValueError(f"unknown kernel group {group!r}; expected one of "
                         f"{', '.join(GROUPS + AFTER)}")


def _change_a_frame() -> None:
    """The fault filter as the python-can lane calls it (its ``process`` and ``inject``:
    :func:`tools.sim.fault_kernel.filter_tick` and ``spoof_tick`` from Python), and a
    receiver's note of a stranger (:func:`dbc.receive.note_stranger`)."""
    import can  # start-up: as EcuNode above
    import numpy as np  # start-up: as EcuNode above

    from dbc.receive import N_CF, note_stranger  # start-up: as EcuNode above
    from tools.sim.faults import parse_faults  # start-up: as EcuNode above

    codec = default_codec()
    spec = codec.message("PLANT_Driver")
    injector = parse_faults(["crc@0-1", "spoof@0-1:PLANT_Driver.PedalPosition=1"])
    assert injector is not None
    sent = injector.process([can.Message(arbitration_id=spec.frame_id, is_extended_id=False,
                                         data=codec.pack_raw(spec, [0] * len(spec.signals)))],
                            0.5)
    injector.inject(sent, 0.5)  # (spoof_tick)
    note_stranger(np.full(N_CF, np.nan), True, 0.5)  # (a receiver's stranger)


def _roots() -> tuple[Any, ...]:
    """The root of each group's tree: the kernels the loop calls (their callees are
    compiled with them)."""
    # start-up: the kernels' modules only when the cache is checked, not for --help
    from dbc.receive import note_stranger  # (a receiver's stranger, from Python)
    from ecu.node import load_inputs, step_pack
    from plant_emulator.node import pack_due, take_up
    from plant_emulator.physics import steady_fuel_grid  # (the summary's static optimum)
    from tools.logio.csv_kernel import format_rows  # (signals.csv)
    from tools.metrics.optimum_kernel import least_fuel  # (the static optimum's search)
    from tools.sim.fault_kernel import (  # (the fault filter's)
        filter_idle,
        filter_room,
        filter_tick,
        spoof_tick,
    )
    from tools.sim.lockstep_kernel import run_plant_ticks, run_ticks  # (the lock-step lane)

    return (step_pack, load_inputs, drive_advance, pack_due, take_up, steady_fuel_grid,
            least_fuel, format_rows, filter_tick, filter_room, filter_idle, spoof_tick,
            note_stranger,
            run_ticks, run_plant_ticks)


def kernels_missing() -> bool:
    """True when a group's root kernel has no current entry in numba's cache."""
    return bool(jit.needs_compiling(*_roots()))


def warm_kernels(timeout_s: float = 600.0) -> float | None:
    """Compile the kernels missing from numba's cache, one process per group at once.

    Returns the seconds it took, or None when nothing was missing.  Raises
    ``RuntimeError`` naming the group whose process failed (its stderr's last line)."""
    if not kernels_missing():
        return None
    return _compile_side_by_side(timeout_s)


def _compile_side_by_side(timeout_s: float = 600.0) -> float:
    """One process per group at once; the seconds it took (``RuntimeError`` as above)."""
    start = time.perf_counter()
    failed = _compile_groups(GROUPS, timeout_s)
    if not failed:
        failed = _compile_groups(AFTER, timeout_s)
    if failed:
        raise RuntimeError("compiling the kernels failed: " + "; ".join(failed))
    return time.perf_counter() - start


def _compile_groups(groups: tuple[str, ...], timeout_s: float) -> list[str]:
    """One process per group at once; what failed, one line each."""
    procs = {g: subprocess.Popen([sys.executable, "-m", "tools.sim.warm", "--group", g],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for g in groups}
    failed = []
    for group, proc in procs.items():
        try:
            _, err = proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            failed.append(f"{group}: no result in {timeout_s:.0f} s")
            continue
        if proc.returncode != 0:
            last = (err.strip().splitlines() or ["no message"])[-1]
            failed.append(f"{group}: exit {proc.returncode}, {last}")
    return failed


def compile_ahead(quiet: bool = False) -> None:
    """Before a run (``cvtbench sim``, ``sweep``, ``study``): when kernels are missing,
    the compile line (unless ``quiet``) and, with two CPUs or more, both groups
    compiled side by side; a failure there is one warning line (the run then
    compiles what it needs itself)."""
    if not kernels_missing():
        return
    announce_compiling(*_roots(), quiet=quiet)
    if usable_cpus() < 2:
        return  # one CPU: the run compiles them one after the other anyway
    try:
        _compile_side_by_side()
    except RuntimeError as exc:
        print(f"warning: {exc}; the run compiles them itself", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.sim.warm", description=__doc__.split(
        "\n\n")[0])
    parser.add_argument("--group", choices=GROUPS + AFTER,
                        help="compile this group here (default: every group, side by side)")
    args = parser.parse_args(argv)
    if args.group:
        _compile_group(args.group)
        return 0
    try:
        took = warm_kernels()
    except RuntimeError as exc:
        print(f"warm: {exc}", file=sys.stderr)
        return 1
    print("warm: every kernel was in numba's cache already" if took is None
          else f"warm: compiled the TCU's and the plant's kernels in {took:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
