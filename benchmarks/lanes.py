"""The SIL's two lanes side by side: python-can's virtual bus and the lock-step lane.

In one run, alternating the lanes round by round (``--repeat`` rounds, medians):

1. the loop: ``run_sil`` on Manhattan with the TCU, writing bus.log and the sample
   rows, simulated s per wall s;
2. the whole command: ``cvtbench sim --cycle manhattan_bus --no-plots --quiet
   --bus LANE`` as a new process (start-up, the warm-up run, summary, signals.csv,
   bus.log), wall s;

3. the loop with faults (``--fault``, default :data:`FAULTS`: a window of each kind
   but spoof over the cycle): the lock-step lane runs them through the fault filter in
   its compiled call (:func:`tools.sim.fault_kernel.filter_tick`, which the virtual
   bus's filter runs too);
4. with SecOC (a key of :data:`KEY`), the loop and the whole command: the lock-step
   lane's calls leave the authenticators to after them, signed and verified there by
   the nodes' SecOC (the ``cryptography`` package's AES-CMAC, as on the virtual bus);
5. the loop of the plant alone (no TCU: a sweep's baseline case), the lock-step lane's
   ``PlantTicks``;

checks that both lanes wrote the same bus.log and signals.csv bytes, prints each
figure, the lock-step lane's ratio to the virtual bus's, and the issue's targets
(the loop at 1000x real time, the whole command 3x faster) as met or not.  Usage::

    python benchmarks/lanes.py [--repeat 3] [--duration S] [--fault KIND@START-END[:ARG] ...]
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ecu.calibration import load_calibration  # noqa: E402
from plant_emulator.drivers import CycleFollower  # noqa: E402
from plant_emulator.params import load_vehicle_params  # noqa: E402
from tools.sim.scenario import builtin_cycles  # noqa: E402
from tools.sim.sil import SilConfig, run_sil  # noqa: E402

LANES = ("virtual", "lockstep")
#: the faulted loop's faults (``--fault``)
FAULTS = ("drop@100-400:0.05", "crc@500-510", "counter@520-530", "range@540-550",
          "dlc@560-570", "delay@580-590:30", "babble@600-610:500", "silence@620-622",
          "value@700-720:OutputSpeed=0", "stuck@730-750:VehicleSpeed",
          "scale@760-780:EngineSpeed=0.6", "replay@800-810:1.0")
#: the SecOC runs' key
KEY = bytes(range(16))
LOOP_TARGET_X = 1000.0
WHOLE_TARGET_RATIO = 3.0


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def loop_rate(bus: str, duration_s: float | None, folder: Path,
              faults: tuple[str, ...] = (), secoc: bool = False,
              tcu: bool = True) -> tuple[float, str]:
    """(simulated s per wall s of the loop, bus.log's SHA-256), with ``faults`` if any,
    with SecOC if ``secoc``, without a TCU unless ``tcu``."""
    from tools.sim.faults import parse_faults

    params = load_vehicle_params()
    driver = CycleFollower.from_csv(builtin_cycles()["manhattan_bus"], params)
    log = folder / f"loop-{bus}.log"
    config = SilConfig(duration_s=duration_s, bus=bus, secoc_key=KEY if secoc else None,
                       use_tcu=tcu)
    injector = parse_faults(list(faults), seed=1)
    start = time.perf_counter()
    result = run_sil(params, driver, load_calibration() if tcu else None, config, log_path=log,
                     frame_filter=injector)
    wall = time.perf_counter() - start
    simulated = float(result.columns["time_s"][-1])
    return simulated / wall, digest(log)


def whole_command(bus: str, duration_s: float | None, folder: Path,
                  *extra: str) -> tuple[float, dict[str, str]]:
    """(wall s of ``cvtbench sim`` with ``extra`` arguments, {file: SHA-256} of bus.log
    and signals.csv)."""
    out = folder / f"sim-{bus}"
    args = [sys.executable, "-m", "tools.cli", "sim", "--out", str(out), "--cycle",
            "manhattan_bus", "--no-plots", "--quiet", "--bus", bus, *extra]
    if duration_s is not None:
        args += ["--duration", f"{duration_s:g}"]
    start = time.perf_counter()
    subprocess.run(args, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    return wall, {name: digest(out / name) for name in ("bus.log", "signals.csv")}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="rounds (default 3)")
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated s (default: the whole cycle, 1089 s)")
    parser.add_argument("--fault", action="append", default=None,
                        help=f"a fault of the faulted loop (repeatable; default {' '.join(FAULTS)})")
    args = parser.parse_args()
    faults = tuple(args.fault) if args.fault else FAULTS
    run_sil(load_vehicle_params(),  # the kernels loaded from numba's cache first
            CycleFollower.from_csv(builtin_cycles()["manhattan_bus"], load_vehicle_params()),
            load_calibration(), SilConfig(duration_s=1.0))
    scratch = tempfile.TemporaryDirectory(prefix="cvtbench-lanes-")
    folder = Path(scratch.name)
    key = folder / "secoc.key"
    key.write_bytes(KEY)
    # (short name in a round's line, label in the table, a loop or the whole command,
    #  its arguments, a note after the row)
    measures: tuple[tuple[str, str, bool, dict[str, Any] | tuple[str, ...], str], ...] = (
        ("loop", "loop (x real time)", True, {}, ""),
        ("sim", "whole sim command (s)", False, (), ""),
        ("faulted loop", "loop with faults (x)", True, {"faults": faults},
         f"   ({' '.join(faults)})"),
        ("SecOC loop", "loop with SecOC (x)", True, {"secoc": True}, ""),
        ("SecOC sim", "whole sim, SecOC (s)", False, ("--secoc-key", str(key)), ""),
        ("plant alone", "loop, plant alone (x)", True, {"tcu": False}, "   (no TCU)"),
    )
    figures: dict[str, dict[str, list[float]]] = {
        m[0]: {lane: [] for lane in LANES} for m in measures}
    digests: dict[str, set[str]] = {m[0]: set() for m in measures}  # (both lanes': one)
    with scratch:
        for round_ in range(args.repeat):
            order = LANES if round_ % 2 == 0 else LANES[::-1]
            for lane in order:
                for name, _, is_loop, how, _ in measures:
                    if is_loop:
                        assert isinstance(how, dict)
                        value, fingerprint = loop_rate(lane, args.duration, folder, **how)
                    else:
                        assert isinstance(how, tuple)
                        value, hashes = whole_command(lane, args.duration, folder, *how)
                        fingerprint = " ".join(f"{k}={v}" for k, v in sorted(hashes.items()))
                    figures[name][lane].append(value)
                    digests[name].add(fingerprint)
            print(f"round {round_ + 1}: " + ", ".join(
                f"{lane} " + ", ".join(
                    f"{name} {figures[name][lane][-1]:.0f}x" if is_loop
                    else f"{name} {figures[name][lane][-1]:.2f} s"
                    for name, _, is_loop, _, _ in measures)
                for lane in LANES), flush=True)
    same = all(len(d) == 1 for d in digests.values())
    medians = {name: {lane: statistics.median(v) for lane, v in by_lane.items()}
               for name, by_lane in figures.items()}
    print(f"\nmanhattan_bus, {args.repeat} alternating rounds, medians:")
    print(f"{'':24s} {'virtual':>10s} {'lockstep':>10s} {'ratio':>7s}")
    for name, label, is_loop, _, note in measures:
        m = medians[name]
        # (a loop's rate: lock-step over virtual; a command's seconds: virtual over it)
        ratio = m["lockstep"] / m["virtual"] if is_loop else m["virtual"] / m["lockstep"]
        digits = 0 if is_loop else 2
        print(f"{label:24s} {m['virtual']:10.{digits}f} {m['lockstep']:10.{digits}f} "
              f"{ratio:7.2f}{note}")
    loop, whole = medians["loop"], medians["sim"]
    print(f"bus.log and signals.csv the same bytes on both lanes: {'yes' if same else 'NO'}")
    print(f"targets: loop >= {LOOP_TARGET_X:.0f}x: "
          f"{'met' if loop['lockstep'] >= LOOP_TARGET_X else 'not met'} "
          f"({loop['lockstep']:.0f}x); whole command >= {WHOLE_TARGET_RATIO:g}x faster: "
          f"{'met' if whole['virtual'] / whole['lockstep'] >= WHOLE_TARGET_RATIO else 'not met'}"
          f" ({whole['virtual'] / whole['lockstep']:.2f}x)")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
