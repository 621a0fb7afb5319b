"""Inputs shared by the run subcommands: vehicle, calibration, driver, cycles.

``--cycle`` and ``--pedal`` take a CSV path, or the name of a built-in
drive cycle (``manhattan_bus``, ``cbd_bus``, ``nycc``, ``new_york_bus``),
shipped under ``plant_emulator/cycles`` with their provenance.
"""

from __future__ import annotations

import argparse
import math
import time
from importlib import resources
from pathlib import Path
from typing import Any

from cvtbase.bounds import check_duration, number_in
from cvtbase.errors import ConfigError, InputError
from plant_emulator.styles import DEFAULT_STYLE, STYLES

# start-up: the commands' parsers use this module's arguments; what loads the vehicle,
# the driver, the calibration and the key (numpy, numba) is imported when used

DEFAULT_CYCLE = "manhattan_bus"


def builtin_cycles() -> dict[str, Path]:
    folder = Path(str(resources.files("plant_emulator").joinpath("cycles")))
    return {p.stem: p for p in sorted(folder.glob("*.csv"))}


def resolve_csv(value: str) -> Path:
    """A CSV path, or a built-in cycle name."""
    path = Path(value)
    if path.exists() or path.suffix.lower() == ".csv" or "/" in value:
        return path
    cycles = builtin_cycles()
    if value in cycles:
        return cycles[value]
    raise InputError(
        f"{value}: no such file, and not a built-in cycle (built-in: {', '.join(cycles)})"
    )


def add_secoc_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--secoc-key", metavar="FILE",
        help="authenticate TCU_Command and the plant's frames (SecOC-style AES-CMAC, "
        "docs/SECURITY.md) with the 128-bit key in FILE (16 bytes, or 32 hex digits); every "
        "node on the bus needs the same key. Needs the 'secoc' extra (cryptography)")


def load_secoc(args: argparse.Namespace, codec: Any, real_time: bool) -> Any:
    """The :class:`dbc.secoc.SecOc` of ``--secoc-key`` (None without it); a bad key
    file is an InputError naming it.  ``real_time``: freshness from the wall clock."""
    if getattr(args, "secoc_key", None) is None:
        return None
    from dbc.secoc import SecOc, load_key  # start-up

    key = load_key(args.secoc_key)
    return SecOc(key, codec, wall_ms=(lambda: time.time_ns() // 1_000_000) if real_time
                 else None)


VEHICLE_HELP = ("vehicle: a built-in name, table1 (default: the paper's Table I bus) or "
                "overdrive (the same bus with a 0.5 .. 4.714 CVT), or a vehicle YAML; the TCU's "
                "ratio limits follow it")


def add_fault_arguments(parser: argparse.ArgumentParser, where: str = "between plant and bus"
                        ) -> None:
    """``--fault`` (repeatable) and ``--seed``: one syntax (:mod:`tools.sim.faults`) for
    ``sim``, ``plant`` and ``hil``."""
    parser.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KIND@START-END[:ARG]",
        help=f"inject a fault {where} (repeatable): silence, drop:P, delay:MS, "
        "crc, counter, range, dlc, babble:HZ, value:SIGNAL=X, stuck:SIGNAL, replay:S, "
        "spoof:MESSAGE.SIGNAL=X[,SIGNAL=Y...] (a third sender of any message), spoof:RATIO "
        "(of TCU_Command); e.g. spoof@10-20:TCU_EngineRequest.EngineTorqueRequest=800",
    )
    parser.add_argument("--seed", type=int, default=1, help="seed of random faults (default 1)")


def check_faults(texts: list[str]) -> None:
    """Every ``--fault`` parsed (an InputError naming the flag), before anything runs."""
    # start-up: the fault parser only when a command runs, not for --help
    from tools.sim.faults import parse_fault

    for text in texts:
        parse_fault(text, where="--fault")


def add_vehicle_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vehicle", metavar="NAME|YAML", help=VEHICLE_HELP)


def vehicle_calibration(params: Any) -> dict[str, Any]:
    """The calibration values derived from the vehicle: the TCU's ratio limits.

    ``ratio.min_raw`` / ``max_raw`` are the CVT's range (``cvt.ratio_min`` /
    ``ratio_max``) in raw 0.001, rounded inwards, so the TCU commands the whole
    span of the vehicle selected and nothing beyond it.  Applied over the
    shipped calibration and under a ``--calibration`` file (which may still
    narrow them).  On Table I they equal the shipped 974 .. 4714.
    """
    return {"ratio": {"min_raw": int(math.ceil(params.cvt.ratio_min * 1000 - 1e-9)),
                      "max_raw": int(math.floor(params.cvt.ratio_max * 1000 + 1e-9))}}


def load_tcu_calibration(params: Any, path: str | Path | None) -> Any:
    """The TCU calibration for ``params``: shipped, the vehicle's values, then ``path``."""
    from ecu.calibration import load_calibration  # start-up

    return load_calibration(path, variant=vehicle_calibration(params))


def add_driver_arguments(parser: argparse.ArgumentParser, default_cycle: bool = True) -> None:
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--pedal", metavar="CSV", help="open-loop pedal trace, header time_s,pedal_pct[,brake_pct]"
    )
    group.add_argument(
        "--cycle",
        metavar="CSV",
        help="drive cycle, header time_s,speed_kmh, followed by a driver model; or a built-in "
        f"cycle name (default: {DEFAULT_CYCLE})" if default_cycle else
        "drive cycle, header time_s,speed_kmh; or a built-in cycle name",
    )
    parser.add_argument(
        "--driver", metavar="STYLE", choices=tuple(STYLES),
        help="the cycle follower's driving style: " + ", ".join(STYLES) + " (how fast and how "
        f"far it presses, docs/DRIVERS.md; default: {DEFAULT_STYLE}, the follower as it always "
        "was); not with --pedal")


def load_vehicle(args: argparse.Namespace) -> Any:
    return load_checked_vehicle(getattr(args, "vehicle", None))


def load_checked_vehicle(vehicle: Any) -> Any:
    """The vehicle parameters of ``vehicle`` (a built-in name, a YAML path, a
    resolved :class:`plant_emulator.params.VehicleSource`; None: the default),
    physically possible."""
    # start-up: the vehicle's loaders and checks
    from plant_emulator.params import VehicleSource, load_vehicle_params, resolve_vehicle
    from tools.sim.plausibility import check_vehicle

    source = vehicle if isinstance(vehicle, VehicleSource) else resolve_vehicle(vehicle)
    return check_vehicle(load_vehicle_params(source), str(source.path))


def load_driver(args: argparse.Namespace, params: Any) -> tuple[Any, Any]:
    """The driver and, with a cycle, the cycle follower (for cycle metrics)."""
    from plant_emulator.drivers import CycleFollower, PedalTrace  # start-up: numba

    style = getattr(args, "driver", None)
    if args.pedal:
        if style is not None:
            raise InputError("--driver: a driving style is for a drive cycle's follower; a "
                             "pedal trace (--pedal) is its own driver")
        trace = PedalTrace.from_csv(resolve_csv(args.pedal))
        check_duration(trace.duration_s, f"{args.pedal}: the trace's time span")
        return trace, None
    follower = CycleFollower.from_csv(resolve_csv(args.cycle or DEFAULT_CYCLE), params,
                                      style=style)
    check_duration(follower.duration_s, f"{args.cycle or DEFAULT_CYCLE}: the cycle's time span")
    return follower, follower


def input_files(args: argparse.Namespace) -> list[Path]:
    """The files a run reads (driver CSV, vehicle, calibration), for the output checks."""
    from plant_emulator.params import resolve_vehicle  # start-up

    files: list[Path] = []
    for name in ("pedal", "cycle"):
        value = getattr(args, name, None)
        if value and Path(value).exists():
            files.append(Path(value))
    vehicle = getattr(args, "vehicle", None)
    if vehicle:
        try:
            if not resolve_vehicle(vehicle).builtin:
                files.append(Path(vehicle))
        except ConfigError:
            files.append(Path(vehicle))  # the run reports it when it loads the vehicle
    calibration = getattr(args, "calibration", None)
    if calibration:
        files.append(Path(calibration))
    return files


#: argparse types: a positive number; a probability 0..1
positive_float = number_in(0.0, None, "a positive number", above_low=True)
probability = number_in(0.0, 1.0, "a probability 0..1")
