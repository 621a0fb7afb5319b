"""Calibration studies: many closed-loop cases as Dask tasks (``cvtbench study``).

A study is a YAML file (:func:`load_study`, checked strictly: unknown keys,
wrong types and bad values are one line naming the file and the key) whose
axes multiply into cases: drives (``cycles``, built-in names or CSV paths,
and ``pedals``, pedal-trace CSVs: one axis of two kinds), ``vehicles``,
``calibrations`` (the shipped one, files, or single values set by dotted
key), ``p`` (values 0..1 or the modes ``auto``, ``sporty``, ``economy``),
``transmissions``, ``faults`` and ``durations``; or an explicit ``cases``
list.  See docs/OUTPUTS.md, "cvtbench study", for every key.

Each case becomes a self-contained mapping (:func:`expand`: drive arrays,
vehicle and calibration data, all checked here, in the client), keyed by a
hash of its contents and the project version (:func:`case_key`).
:func:`run_cases` submits the cases not finished yet to a Dask cluster (a
``LocalCluster`` sized to the machine, or an existing scheduler) and stores
each result as it arrives (:class:`ResultStore`, ``DIR/cases/<key>.json``);
a rerun skips finished cases, a failed case is stored with its error (and
run again on the next rerun), Ctrl-C cancels what is still queued and keeps
what finished.  :func:`write_outputs` writes the table (``results.csv``,
``results.parquet`` with pyarrow), the trade-off plot and ``report.md``.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import logging
import math
import os
import signal
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cvtbase.config import build_dataclass, read_yaml
from cvtbase.csvio import check_range, read_columns
from cvtbase.errors import ConfigError, InputError
from ecu.calibration import Calibration, default_calibration_data, load_calibration, overlay
from plant_emulator.drivers import DEFAULT_STYLE, STYLES, PedalTrace
from plant_emulator.params import (
    DEFAULT_VEHICLE,
    VehicleParams,
    load_vehicle_params,
    resolve_vehicle,
    vehicle_data,
)
from plant_emulator.params import builtin_vehicles as shipped_vehicles
from tools.metrics.summary import TIPIN_DURATION_S, TIPIN_LABEL, launch_key
from tools.report.outputs import _json_value
from tools.report.study_report import write_report
from tools.sim.choices import CONTROL_MODES, control_name
from tools.sim.lanes import BATCH_DEFAULT, BUS_LANES, check_bus
from tools.sim.scenario import builtin_cycles, vehicle_calibration
from tools.version import project_version

#: study keys and what they hold (for the error messages)
AXES = ("cycles", "pedals", "drivers", "vehicles", "calibrations", "controls", "p",
        "transmissions", "faults", "durations")
OPTIONS = ("name", "launch_pedal_pct", "tradeoff_launch_pedal_pct", "tradeoff_performance",
           "seed", "trace", "write", "cases", "bus")
#: the trade-off's performance axis: the 0-30 km/h launch at ``tradeoff_launch_pedal_pct``,
#: or the tip-in's time to 5 km/h more (:func:`tools.metrics.summary.tipin_figures`)
PERFORMANCE = ("launch", "tipin")
CASE_KEYS = ("cycle", "pedal", "driver", "vehicle", "calibration", "control", "p", "transmission",
             "faults", "duration")
#: the ``controls`` axis: a control mode over the calibration's, or ``calibration`` (its own)
CONTROLS = ("coordinated", "ratio-only", "calibration")
MODES = ("auto", "sporty", "economy")
#: the p axis's value for the CVT on its own interpolated map, no TCU (``--no-tcu``)
NO_TCU = "map"
TRANSMISSIONS = ("cvt", "at")
WRITABLE = ("signals", "bus_log")
#: the case's parameters, first in the results table
PARAM_COLUMNS = ("case", "drive", "drive_kind", "driver", "vehicle", "calibration", "control", "p",
                 "probability", "mode", "transmission", "faults", "duration_limit_s")
RESULT_COLUMNS = ("status", "error", "worker", "case_wall_time_s", "simulated_s")
DEFAULT_LAUNCHES = (100.0, 50.0)
SCHEDULER_ENV = "DASK_SCHEDULER_ADDRESS"


def builtin_vehicles() -> dict[str, Path]:
    """Vehicle names the ``vehicles`` axis takes besides YAML paths."""
    return shipped_vehicles()


@dataclass
class Study:
    name: str
    cases: list[dict[str, Any]]
    source: str
    tradeoff_launch_pedal_pct: float | None
    launch_pedal_pct: tuple[float, ...] = DEFAULT_LAUNCHES
    folder: Path = field(default_factory=Path.cwd)
    tradeoff_performance: str = "launch"
    #: the lane every case runs on (:mod:`tools.sim.lanes`)
    bus: str = BATCH_DEFAULT


# ---------------------------------------------------------------- loading


class _Spec:
    """Reads a study mapping; every error names the file and the key."""

    def __init__(self, source: str, folder: Path) -> None:
        self.source = source
        self.folder = folder

    def fail(self, key: str, problem: str) -> ConfigError:
        return ConfigError(f"{self.source}: key '{key}': {problem}")

    def items(self, data: dict[str, Any], key: str, default: list[Any]) -> list[Any]:
        value = data.get(key, default)
        if not isinstance(value, list):
            raise self.fail(key, f"expected a list, got {value!r}")
        if not value:
            raise self.fail(key, "expected at least one entry")
        return value

    def number(self, value: Any, key: str, lo: float | None = None, hi: float | None = None,
               positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                value):
            raise self.fail(key, f"expected a number, got {value!r}")
        if positive and not value > 0:
            raise self.fail(key, f"value {value!r} must be > 0")
        if lo is not None and value < lo or hi is not None and value > hi:
            raise self.fail(key, f"value {value!r} must lie within {lo:g} .. {hi:g}")
        return float(value)

    def path(self, value: str) -> Path:
        path = Path(value).expanduser()
        return path if path.is_absolute() else self.folder / path

    def mapping(self, value: Any, key: str, allowed: tuple[str, ...]) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a mapping, got {value!r}")
        unknown = sorted(set(map(str, value)) - set(allowed))
        if unknown:
            raise ConfigError(f"{self.source}: unknown key '{key}.{unknown[0]}' "
                              f"(expected one of: {', '.join(allowed)})")
        return value

    # one entry of each axis -> (label, resolved value)

    def drive(self, value: Any, key: str, kind: str) -> tuple[str, dict[str, Any]]:
        if not isinstance(value, str):
            raise self.fail(key, f"expected a built-in cycle name or a CSV path, got {value!r}")
        cycles = builtin_cycles()
        if kind == "cycle" and value in cycles:
            path = cycles[value]
        elif value.endswith(".csv") or "/" in value:
            path = self.path(value)
        else:
            raise self.fail(key, f"{value!r} is not a CSV path" + (
                f" nor a built-in cycle ({', '.join(cycles)})" if kind == "cycle" else ""))
        if kind == "cycle":
            cols = read_columns(path, ("time_s", "speed_kmh"))
            check_range(path, cols, "speed_kmh", 0.0, 200.0)
            data = {"time_s": cols["time_s"].tolist(), "speed_kmh": cols["speed_kmh"].tolist()}
        else:
            cols = read_columns(path, ("time_s", "pedal_pct"), ("brake_pct",))
            check_range(path, cols, "pedal_pct", 0.0, 100.0)
            brake = cols.get("brake_pct", np.zeros_like(cols["pedal_pct"]))
            check_range(path, {"brake_pct": brake}, "brake_pct", 0.0, 100.0)
            data = {"time_s": cols["time_s"].tolist(), "pedal_pct": cols["pedal_pct"].tolist(),
                    "brake_pct": brake.tolist()}
        return Path(value).stem if value not in cycles else value, {
            "drive_kind": kind, "drive_data": data, "drive_duration_s": data["time_s"][-1]}

    def vehicle(self, value: Any, key: str) -> tuple[str, dict[str, Any]]:
        builtins = builtin_vehicles()
        cal_over: dict[str, Any] = {}
        if isinstance(value, str):
            ref, item = value, key
        else:
            entry = self.mapping(value, key, ("name", "path", "calibration"))
            ref, item = entry.get("path", DEFAULT_VEHICLE), f"{key}.path"
            if not isinstance(ref, str):
                raise self.fail(item, f"expected a YAML path or a built-in name, got {ref!r}")
            cal_over = entry.get("calibration", {})
            if not isinstance(cal_over, dict):
                raise self.fail(f"{key}.calibration", "expected a mapping of calibration groups, "
                                f"e.g. {{ratio: {{min_raw: 500}}}}, got {cal_over!r}")
        try:
            source = resolve_vehicle(ref, relative_to=self.folder)
        except ConfigError:
            raise self.fail(item, f"{ref!r}: no such file, and not a built-in vehicle "
                            f"({', '.join(builtins)})") from None
        name = source.name if isinstance(value, str) else str(entry.get("name", Path(ref).stem))
        path = source.path

        data = vehicle_data(source)  # complete: an overlay's base applied
        params = build_dataclass(data, VehicleParams, str(path))  # checked here, once
        # the TCU's ratio limits from the vehicle, then the entry's own calibration keys
        cal_over = overlay(vehicle_calibration(params), cal_over)
        return name, {"vehicle_data": data, "vehicle_source": str(path),
                      "vehicle_calibration": cal_over}

    def calibration(self, value: Any, key: str) -> tuple[str, dict[str, Any]]:
        layers: list[tuple[str, Any]] = []
        if isinstance(value, str):
            if value == "default":
                return "default", {"calibration_layers": []}
            path = self.path(value)
            return Path(value).stem, {"calibration_layers": [(str(path), read_yaml(path))]}
        entry = self.mapping(value, key, ("name", "path", "set"))
        if "path" in entry:
            if not isinstance(entry["path"], str):
                raise self.fail(f"{key}.path", f"expected a YAML path, got {entry['path']!r}")
            path = self.path(entry["path"])
            layers.append((str(path), read_yaml(path)))
        settings = entry.get("set", {})
        if not isinstance(settings, dict):
            raise self.fail(f"{key}.set", f"expected a mapping of dotted keys, e.g. "
                            f"{{pi.kp_q8: 256}}, got {settings!r}")
        nested: dict[str, Any] = {}
        for dotted, val in settings.items():
            group, _, name = str(dotted).partition(".")
            if not name or "." in name:
                raise self.fail(f"{key}.set.{dotted}", "expected GROUP.KEY, e.g. pi.kp_q8")
            nested.setdefault(group, {})[name] = val
        if nested:
            layers.append((f"{self.source}: {key}.set", nested))
        label = entry.get("name") or ("+".join(f"{k}={v}" for k, v in settings.items())
                                      or Path(str(entry.get("path", "default"))).stem)
        return str(label), {"calibration_layers": layers}

    def driver(self, value: Any, key: str) -> tuple[str, dict[str, Any]]:
        """A cycle follower's driving style (:data:`plant_emulator.drivers.STYLES`);
        the default (``normal``) leaves the case as it was before styles."""
        if value not in STYLES:
            raise self.fail(key, f"{value!r} is not one of {', '.join(STYLES)}")
        return str(value), {"driver_style": None if value == DEFAULT_STYLE else value}

    def control(self, value: Any, key: str) -> tuple[str, dict[str, Any]]:
        """A control mode (``coordinated``, ``ratio-only``) set over the case's
        calibration, or ``calibration``: the calibration's own
        (``engine_request.control_mode``)."""
        if value not in CONTROLS:
            raise self.fail(key, f"{value!r} is not one of {', '.join(CONTROLS)}")
        return str(value), {"control": None if value == "calibration" else value}

    def p(self, value: Any, key: str) -> tuple[str, dict[str, Any]]:
        from ecu.node import MODE_CODES  # start-up: the TCU's step not for --help

        if value == NO_TCU:
            return value, {"force_mode": 0, "probability_raw": -1, "probability": None,
                           "mode": "CVT map, no TCU", "no_tcu": True}
        if isinstance(value, str):
            if value not in MODES:
                raise self.fail(key, f"{value!r} is not a probability 0..1 nor a mode "
                                f"({', '.join(MODES)}) nor {NO_TCU!r} (the CVT's own map)")
            return value, {"force_mode": MODE_CODES[value], "probability_raw": -1,
                           "probability": None, "mode": value, "no_tcu": False}
        p = self.number(value, key, 0.0, 1.0)
        return f"{p:g}", {"force_mode": 0, "probability_raw": round(p * 1000),
                          "probability": p, "mode": "fixed p", "no_tcu": False}

    def transmission(self, value: Any, key: str) -> tuple[str, dict[str, Any]]:
        if value not in TRANSMISSIONS:
            raise self.fail(key, f"{value!r} is not one of {', '.join(TRANSMISSIONS)}")
        return str(value), {"transmission": value}

    def faults(self, value: Any, key: str) -> tuple[str, dict[str, Any]]:
        from tools.sim.faults import parse_faults  # start-up: not for `cvtbench --help`

        if value is None or value == "none":
            texts: list[str] = []
        elif isinstance(value, str):
            texts = [value]
        elif isinstance(value, list) and all(isinstance(v, str) for v in value):
            texts = list(value)
        else:
            raise self.fail(key, f"expected none, a fault KIND@START-END[:ARG] or a list of "
                            f"them, got {value!r}")
        try:
            parse_faults(texts)
        except InputError as exc:
            raise self.fail(key, str(exc)) from None
        return " ".join(texts) or "none", {"faults": texts}

    def duration(self, value: Any, key: str) -> tuple[str, dict[str, Any]]:
        if value is None or value == "full":
            return "full", {"duration_s": None}
        seconds = self.number(value, key, positive=True)
        return f"{seconds:g}", {"duration_s": seconds}


#: at most this many cases in one study (after ``--limit``): each is a run of its
#: drive and its launches; more are refused before any is expanded
MAX_STUDY_CASES = 10_000


def load_study(path: str | Path, limit: int | None = None,
               duration_s: float | None = None, bus: str | None = None) -> Study:
    """Read and check a study file; every case expanded (:func:`expand`).

    ``limit``: only the first ``limit`` cases (the axes' product in the
    order of :func:`_product`, drive .. duration, the last fastest; or the ``cases``
    list); ``duration_s``: every
    case's drive cut at that many simulated seconds (``--duration``; its
    launches and tip-in keep their own length); ``bus``: the lane over the file's
    ``bus`` (default :data:`tools.sim.lanes.BATCH_DEFAULT`, the lock-step lane).  More than
    :data:`MAX_STUDY_CASES` cases is a ConfigError naming the limit."""
    source = Path(path)
    data = read_yaml(source)
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping of study keys")
    return study_from_mapping(data, str(source), source.resolve().parent,
                              default_name=source.stem, limit=limit, duration_s=duration_s,
                              bus=bus)


def _check_case_count(source: str, count: int, limit: int | None) -> None:
    if count > MAX_STUDY_CASES:
        given = f" (--limit {limit})" if limit is not None else ""
        raise ConfigError(f"{source}: {count:,} cases{given}, over the limit of "
                          f"{MAX_STUDY_CASES:,} cases in one study (fewer values on the axes, "
                          "or --limit N)")


def study_from_mapping(data: dict[str, Any], source: str, folder: Path,
                       default_name: str = "study", limit: int | None = None,
                       duration_s: float | None = None, bus: str | None = None) -> Study:
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int)
                              or limit < 1):
        raise InputError(f"limit: expected a whole number of cases >= 1, got {limit!r}")
    if duration_s is not None and not (isinstance(duration_s, int | float)
                                       and math.isfinite(duration_s) and duration_s > 0):
        raise InputError(f"duration: expected a positive number of seconds, got {duration_s!r}")
    spec = _Spec(source, folder)
    unknown = sorted(set(map(str, data)) - set(AXES) - set(OPTIONS))
    if unknown:
        raise ConfigError(f"{source}: unknown key '{unknown[0]}' (expected one of: "
                          f"{', '.join(AXES + OPTIONS)})")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise spec.fail("name", f"expected a string, got {name!r}")
    launch_list = data.get("launch_pedal_pct", list(DEFAULT_LAUNCHES))
    if not isinstance(launch_list, list):
        raise spec.fail("launch_pedal_pct", f"expected a list, got {launch_list!r}")
    launches = tuple(spec.number(v, f"launch_pedal_pct[{i}]", 1.0, 100.0)
                     for i, v in enumerate(launch_list))
    tradeoff = data.get("tradeoff_launch_pedal_pct", min(launches) if launches else None)
    if tradeoff is not None:  # (no launches: no 0-30 km/h time, no trade-off plot)
        tradeoff = spec.number(tradeoff, "tradeoff_launch_pedal_pct", 1.0, 100.0)
        if tradeoff not in launches:
            raise spec.fail("tradeoff_launch_pedal_pct",
                            f"{tradeoff:g} is not one of launch_pedal_pct ({launches})")
    performance = data.get("tradeoff_performance", "launch")
    if performance not in PERFORMANCE:
        raise spec.fail("tradeoff_performance",
                        f"expected one of {', '.join(PERFORMANCE)}, got {performance!r}")
    if performance == "tipin" and not launches:
        raise spec.fail("tradeoff_performance",
                        "the tip-in runs with the launches: launch_pedal_pct is empty")
    seed = data.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise spec.fail("seed", f"expected an integer, got {seed!r}")
    trace = _trace_spec(spec, data.get("trace"))
    write = data.get("write", [])
    if not isinstance(write, list) or any(w not in WRITABLE for w in write):
        raise spec.fail("write", f"expected a list of {', '.join(WRITABLE)}, got {write!r}")
    lane = check_bus(bus, "--bus") if bus is not None else None
    if lane is None:
        lane = data.get("bus", BATCH_DEFAULT)
        if lane not in BUS_LANES:
            raise spec.fail("bus", f"expected one of {', '.join(BUS_LANES)}, got {lane!r}")
    common = {"launch_pedal_pct": list(launches), "seed": seed, "trace": trace,
              "write": sorted(set(write)), "bus": lane}
    if "cases" in data:
        clash = [k for k in AXES if k in data]
        if clash:
            raise spec.fail(clash[0], "give either the axes or an explicit 'cases' list")
        entries = spec.items(data, "cases", [])
        if limit is not None:
            entries = entries[:limit]
        _check_case_count(source, len(entries), limit)
        choices = [_explicit_case(spec, entry, f"cases[{i}]")
                   for i, entry in enumerate(entries)]
    else:
        choices = _product(spec, data, limit)
    if duration_s is not None:  # --duration: every drive cut there (a quick look)
        for choice in choices:
            own = choice["duration"][1]["duration_s"]
            cut = float(duration_s) if own is None else min(own, float(duration_s))
            choice["duration"] = (f"{cut:g}", {"duration_s": cut})
    cases = expand(choices, common)
    return Study(name=name, cases=cases, source=source, launch_pedal_pct=launches,
                 tradeoff_launch_pedal_pct=tradeoff, folder=folder,
                 tradeoff_performance=str(performance), bus=lane)


def _trace_spec(spec: _Spec, value: Any) -> dict[str, Any] | None:
    # start-up: the SIL (the TCU's step too) not for `cvtbench --help`
    from tools.sim.sil import DRIVER_COLUMNS, PLANT_COLUMNS, TCU_COLUMNS

    if value is None or value is False:
        return None
    entry = spec.mapping(value, "trace", ("every_s", "until_s", "columns"))
    names = entry.get("columns", ["time_s", "vehicle_speed_kmh", "engine_speed_rpm", "ratio",
                                  "target_probability"])
    known = PLANT_COLUMNS + DRIVER_COLUMNS + TCU_COLUMNS
    if not isinstance(names, list) or any(n not in known for n in names):
        raise spec.fail("trace.columns", f"expected signals.csv column names ({', '.join(known)})")
    if "time_s" not in names:
        names = ["time_s", *names]
    until = entry.get("until_s")
    return {"every_s": spec.number(entry.get("every_s", 0.1), "trace.every_s", positive=True),
            "until_s": None if until is None else spec.number(until, "trace.until_s",
                                                              positive=True),
            "columns": names}


Choice = dict[str, tuple[str, dict[str, Any]]]


def _product(spec: _Spec, data: dict[str, Any], limit: int | None = None) -> list[Choice]:
    drives = [spec.drive(v, f"cycles[{i}]", "cycle")
              for i, v in enumerate(data.get("cycles", []) or [])]
    drives += [spec.drive(v, f"pedals[{i}]", "pedal")
               for i, v in enumerate(data.get("pedals", []) or [])]
    for key in ("cycles", "pedals"):
        if key in data and not isinstance(data[key], list):
            raise spec.fail(key, f"expected a list, got {data[key]!r}")
    if not drives:
        raise ConfigError(f"{spec.source}: give at least one drive: 'cycles' (built-in names "
                          "or CSV paths) or 'pedals' (pedal-trace CSVs)")
    axes: dict[str, list[tuple[str, dict[str, Any]]]] = {
        "drive": drives,
        "driver": [spec.driver(v, f"drivers[{i}]")
                   for i, v in enumerate(spec.items(data, "drivers", [DEFAULT_STYLE]))],
        "vehicle": [spec.vehicle(v, f"vehicles[{i}]")
                    for i, v in enumerate(spec.items(data, "vehicles", [DEFAULT_VEHICLE]))],
        "calibration": [spec.calibration(v, f"calibrations[{i}]")
                        for i, v in enumerate(spec.items(data, "calibrations", ["default"]))],
        "control": [spec.control(v, f"controls[{i}]")
                    for i, v in enumerate(spec.items(data, "controls", ["calibration"]))],
        "p": [spec.p(v, f"p[{i}]") for i, v in enumerate(spec.items(data, "p", ["auto"]))],
        "transmission": [spec.transmission(v, f"transmissions[{i}]")
                         for i, v in enumerate(spec.items(data, "transmissions", ["cvt"]))],
        "faults": [spec.faults(v, f"faults[{i}]")
                   for i, v in enumerate(spec.items(data, "faults", ["none"]))],
        "duration": [spec.duration(v, f"durations[{i}]")
                     for i, v in enumerate(spec.items(data, "durations", [None]))],
    }
    names = list(axes)
    count = math.prod(len(values) for values in axes.values())
    if limit is not None:
        count = min(count, limit)
    _check_case_count(spec.source, count, limit)
    return [dict(zip(names, combo, strict=True))
            for combo in itertools.islice(itertools.product(*axes.values()), count)]


def _explicit_case(spec: _Spec, value: Any, key: str) -> Choice:
    entry = spec.mapping(value, key, CASE_KEYS)
    if ("cycle" in entry) == ("pedal" in entry):
        raise spec.fail(key, "give exactly one of 'cycle' and 'pedal'")
    kind = "cycle" if "cycle" in entry else "pedal"
    return {
        "drive": spec.drive(entry[kind], f"{key}.{kind}", kind),
        "driver": spec.driver(entry.get("driver", DEFAULT_STYLE), f"{key}.driver"),
        "vehicle": spec.vehicle(entry.get("vehicle", DEFAULT_VEHICLE), f"{key}.vehicle"),
        "calibration": spec.calibration(entry.get("calibration", "default"),
                                        f"{key}.calibration"),
        "control": spec.control(entry.get("control", "calibration"), f"{key}.control"),
        "p": spec.p(entry.get("p", "auto"), f"{key}.p"),
        "transmission": spec.transmission(entry.get("transmission", "cvt"),
                                          f"{key}.transmission"),
        "faults": spec.faults(entry.get("faults"), f"{key}.faults"),
        "duration": spec.duration(entry.get("duration"), f"{key}.duration"),
    }


def _calibration_data(vehicle_over: dict[str, Any], layers: list[tuple[str, Any]],
                      vehicle_source: str) -> tuple[dict[str, Any], str]:
    """The shipped calibration, the vehicle's calibration keys over it, then the
    candidate's layers (a file, then ``set``); checked, errors name the layer."""
    data = default_calibration_data()
    source = "shipped calibration"
    for where, layer in [(f"{vehicle_source} (the vehicle's calibration)", vehicle_over),
                         *layers]:
        if layer:
            data = overlay(data, layer)
            source = where
            build_dataclass(data, Calibration, where)
    return data, source


def expand(choices: list[Choice], common: dict[str, Any]) -> list[dict[str, Any]]:
    """Each choice as a self-contained case mapping, keyed (duplicates dropped)."""
    version = project_version()
    cases: list[dict[str, Any]] = []
    seen: set[str] = set()
    cal_cache: dict[str, tuple[dict[str, Any], str]] = {}
    for choice in choices:
        case: dict[str, Any] = dict(common)
        for _axis, (_label, values) in choice.items():
            case.update(values)
        labels = {axis: label for axis, (label, _values) in choice.items()}
        case["use_tcu"] = case["transmission"] == "cvt" and not case.pop("no_tcu", False)
        if case["drive_kind"] == "pedal":  # a pedal trace is its own driver: no style
            labels["driver"] = "-"
            case["driver_style"] = None
        if case["driver_style"] is None:  # the default: the case (and its key) as before
            del case["driver_style"]
        if not case["use_tcu"]:  # the AT or the CVT's map: no TCU, no calibration, no p
            no_tcu = case["transmission"] == "cvt"
            labels["calibration"] = labels["control"] = "-"
            labels["p"] = NO_TCU if no_tcu else "-"
            case.update(force_mode=0, probability_raw=-1, probability=None,
                        mode="CVT map, no TCU" if no_tcu else "-",
                        calibration_layers=[], vehicle_calibration={})
            case["calibration_data"], case["calibration_source"] = None, "-"
        else:
            if case["control"] is not None:  # the controls axis over the candidate's layers
                case["calibration_layers"] = [*case["calibration_layers"], (
                    f"controls: {case['control']}",
                    {"engine_request": {"control_mode": CONTROL_MODES[case["control"]]}})]
            memo = json.dumps([case["vehicle_calibration"], case["calibration_layers"]],
                              sort_keys=True, default=str)
            if memo not in cal_cache:
                cal_cache[memo] = _calibration_data(case["vehicle_calibration"],
                                                    case["calibration_layers"],
                                                    case["vehicle_source"])
            case["calibration_data"], case["calibration_source"] = cal_cache[memo]
            labels["control"] = str(control_name(case["calibration_data"]))
        del case["calibration_layers"], case["vehicle_calibration"], case["control"]
        case["params"] = {
            "drive": labels["drive"], "drive_kind": case["drive_kind"],
            "driver": labels["driver"],
            "vehicle": labels["vehicle"], "calibration": labels["calibration"],
            "control": labels["control"], "p": labels["p"], "probability": case["probability"], "mode": case["mode"],
            "transmission": labels["transmission"], "faults": labels["faults"],
            "duration_limit_s": case["duration_s"],
        }
        key = case_key(case, version)
        if key in seen:
            continue
        seen.add(key)
        case["key"] = key
        case["params"]["case"] = key
        case["version"] = version
        cases.append(case)
    return cases


#: simulated seconds per wall second of one worker, per lane, for the estimate of
#: ``--dry-run``: constants measured on this project's machine (docs/BENCHMARKS.md,
#: "Study throughput"; the lock-step lane's with its compiled ticks: "The lock-step
#: lane in one compiled call"), not on the machine that runs the estimate
STUDY_RATE_SIM_S_PER_S = {"virtual": 100.0, "lockstep": 500.0}
#: wall seconds a case costs besides its runs (the same measurement)
STUDY_CASE_OVERHEAD_S = 0.025


def case_simulated_s(case: dict[str, Any]) -> float:
    """The simulated seconds a case will run: its drive (its duration when it has one:
    the SIL runs that long, past the drive's end too), each launch and, with
    launches, the tip-in."""
    # start-up: the case runner's constant (it imports the SIL) only for an estimate
    from tools.sim.study_case import LAUNCH_DURATION_S

    own = case["duration_s"]
    drive = float(case["drive_duration_s"]) if own is None else float(own)
    launches = len(case["launch_pedal_pct"])
    return drive + launches * LAUNCH_DURATION_S + (TIPIN_DURATION_S if launches else 0.0)


def dry_run_lines(study: Study, store: ResultStore | None = None,
                  workers: int | None = None) -> list[str]:
    """What ``cvtbench study --dry-run`` prints: a line per case (its key and axes, done
    or to run) and the estimate of the time the cases to run take on ``workers``
    workers (default: the local cluster's, one per CPU), from
    :data:`STUDY_RATE_SIM_S_PER_S` (a constant, measured here)."""
    n = workers or os.cpu_count() or 1
    lines = []
    todo_s = 0.0
    todo = 0
    for case in study.cases:
        done = store is not None and store.finished(case["key"])
        simulated = case_simulated_s(case)
        p = case["params"]
        lines.append(f"{case['key']}  {'done' if done else 'to run'}  drive={p['drive']} "
                     f"driver={p['driver']} vehicle={p['vehicle']} "
                     f"calibration={p['calibration']} control={p['control']} p={p['p']} "
                     f"transmission={p['transmission']} faults={p['faults']} "
                     f"duration={'full' if p['duration_limit_s'] is None else p['duration_limit_s']}"
                     f"  {simulated:.0f} s simulated")
        if not done:
            todo += 1
            todo_s += simulated
    rate = STUDY_RATE_SIM_S_PER_S[study.bus]
    wall = todo_s / rate / min(n, max(todo, 1)) + todo * STUDY_CASE_OVERHEAD_S / n
    lines.append(f"{len(study.cases)} cases, {todo} to run on {lane_text(study.bus)}: "
                 f"{todo_s:,.0f} s simulated, about "
                 f"{wall:,.0f} s on {n} worker{'s' if n != 1 else ''} (estimate at "
                 f"{rate:g} simulated s per s per worker, a constant measured "
                 "on the project's machine, docs/BENCHMARKS.md; the Dask start and the "
                 "kernels' compiling not counted)")
    return lines


def lane_text(bus: str) -> str:
    """How the output names a lane: ``the lock-step lane`` / ``the virtual bus``."""
    return "the lock-step lane (--bus lockstep)" if bus == "lockstep" else \
        "python-can's virtual bus (--bus virtual)"


def case_key(case: dict[str, Any], version: str) -> str:
    """16 hex digits of SHA-256 over the case's contents and the project version
    (file contents, not paths: a changed vehicle file is a new case)."""
    content = {k: v for k, v in case.items()
               if k not in ("key", "files_dir", "vehicle_source", "calibration_source",
                            "version", "bus")}  # (both lanes give the same results)
    content["params"] = {k: v for k, v in case["params"].items() if k != "case"
                         and not (k == "driver" and v in (DEFAULT_STYLE, "-"))}
    text = json.dumps({"version": version, "case": content}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------- results


class ResultStore:
    """``DIR/cases/<key>.json`` per case (and ``<key>.trace.npz``), written atomically."""

    def __init__(self, out_dir: Path) -> None:
        self.folder = Path(out_dir) / "cases"
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{self.folder}: cannot create ({exc.strerror})") from None

    def path(self, key: str) -> Path:
        return self.folder / f"{key}.json"

    def load(self, key: str) -> dict[str, Any] | None:
        try:
            data = json.loads(self.path(key).read_text())
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) and data.get("key") == key else None

    def finished(self, key: str) -> bool:
        stored = self.load(key)
        return stored is not None and stored.get("status") == "ok"

    def save(self, case: dict[str, Any], result: dict[str, Any]) -> None:
        record = {"key": case["key"], "version": case["version"], "status": result["status"],
                  "error": result["error"], "params": case["params"],
                  "row": {k: _json_value(v) for k, v in result["row"].items()}}
        if result.get("trace") is not None:
            tmp = self.folder / f".{case['key']}.trace.npz"
            with tmp.open("wb") as handle:
                arrays: dict[str, Any] = {k: np.asarray(v) for k, v in result["trace"].items()}
                np.savez_compressed(handle, **arrays)
            os.replace(tmp, self.folder / f"{case['key']}.trace.npz")
        tmp = self.folder / f".{case['key']}.json"
        tmp.write_text(json.dumps(record, indent=1, sort_keys=True, allow_nan=False) + "\n")
        os.replace(tmp, self.path(case["key"]))

    def trace(self, key: str) -> dict[str, np.ndarray] | None:
        try:
            with np.load(self.folder / f"{key}.trace.npz") as data:
                return {name: data[name] for name in data.files}
        except OSError:
            return None

    def rows(self, cases: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """One table row per case with a stored result, in the study's order."""
        rows = []
        for case in cases:
            stored = self.load(case["key"])
            if stored is None:
                continue
            row = {name: case["params"].get(name) for name in PARAM_COLUMNS}
            row["status"], row["error"] = stored["status"], stored["error"]
            row.update(stored["row"])
            rows.append(row)
        return rows


@dataclass
class RunStats:
    total: int
    skipped: int = 0
    done: int = 0
    failed: int = 0
    interrupted: bool = False
    workers: list[str] = field(default_factory=list)
    dashboard: str | None = None
    wall_s: float = 0.0
    #: from the first submission to the last result (without cluster start and warm-up)
    cases_s: float = 0.0


Progress = Callable[[RunStats, float | None], None]
Info = Callable[[str], None]


def open_client(scheduler: str | None, workers: int | None, processes: bool = True,
                profile: bool = False) -> tuple[Any, Any]:
    """(client, cluster or None): connect to ``scheduler`` (or $DASK_SCHEDULER_ADDRESS),
    else start a LocalCluster on 127.0.0.1 with ``workers`` single-threaded workers
    (default: one per CPU).  The local workers run without Dask's statistical
    profiler unless ``profile``: it samples every worker thread's stack every
    10 ms for the dashboard's Profile page, which the cases' loop pays for
    (docs/BENCHMARKS.md, "Study throughput")."""
    try:
        # start-up: dask.distributed (~0.7 s) only when a study runs, not for --help
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError("study needs dask.distributed: pip install 'dask[distributed]'") \
            from None
    address = scheduler or os.environ.get(SCHEDULER_ENV) or None
    if address:
        try:
            return Client(address, timeout="10s"), None
        except (OSError, TimeoutError) as exc:
            raise InputError(f"cannot reach the Dask scheduler at {address} ({exc})") from None
        except ValueError as exc:
            raise InputError(f"--scheduler {address}: {exc}") from None
    n = workers or os.cpu_count() or 1
    # worker processes listen on 127.0.0.1 only; threads in this process talk in-process
    where = {"host": "127.0.0.1"} if processes else {}
    # Ctrl-C reaches the whole process group: the worker processes start with SIGINT
    # ignored (inherited), so only this process reacts, cancels and closes the cluster
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        previous = None
    try:
        import dask  # start-up: as distributed above

        # the Nannies hand this configuration to the worker processes they start
        with dask.config.set({"distributed.worker.profile.enabled": profile}):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=processes,
                                   dashboard_address="127.0.0.1:0",
                                   silence_logs=logging.ERROR, **where)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    return Client(cluster), cluster


def warm_up() -> str:
    """Load the compiled kernels (numba's cache) on a worker before its first case."""
    # start-up: the SIL and the case runner only on a worker, not for `cvtbench --help`
    from tools.sim.sil import SilConfig, run_sil
    from tools.sim.study_case import worker_name

    trace = PedalTrace(np.array([0.0, 0.5]), np.array([20.0, 20.0]))
    run_sil(load_vehicle_params(), trace, load_calibration(), SilConfig(duration_s=0.5))
    return worker_name()


def run_cases(cases: list[dict[str, Any]], store: ResultStore, scheduler: str | None = None,
              workers: int | None = None, processes: bool = True,
              progress: Progress | None = None, info: Info | None = None,
              client: Any = None, profile: bool = False) -> RunStats:
    """Run the cases ``store`` has not finished, as Dask tasks; store each result as
    it arrives.  Ctrl-C (KeyboardInterrupt) cancels the rest and returns with
    ``interrupted`` set; what finished is stored."""
    from tools.sim.study_case import run_case  # start-up: the SIL not for --help

    start = time.perf_counter()
    todo = [case for case in cases if not store.finished(case["key"])]
    stats = RunStats(total=len(cases), skipped=len(cases) - len(todo))
    if not todo:
        return stats
    for case in todo:
        case["files_dir"] = str((store.folder / case["key"]).resolve())
    own = client is None
    cluster = None
    if own:
        client, cluster = open_client(scheduler, workers, processes, profile)
    futures: list[Any] = []
    try:
        from distributed import as_completed  # start-up: see open_client

        stats.dashboard = client.dashboard_link
        try:
            import bokeh  # noqa: F401 - optional (the [dashboard] extra): Dask serves it
        except ImportError:
            stats.dashboard += " (served only with bokeh: pip install 'cvtbench[dashboard]')"
        stats.workers = sorted(client.scheduler_info()["workers"])
        if info is not None:
            where = "local cluster" if cluster is not None else f"scheduler {client.scheduler.address}"
            lanes = ", ".join(sorted({lane_text(case.get("bus", "virtual")) for case in todo}))
            info(f"{len(todo)} cases to run ({stats.skipped} already done) on {where}, "
                 f"{len(stats.workers)} workers, {lanes}; dashboard {stats.dashboard}")
        if not stats.workers:
            try:
                client.wait_for_workers(1, timeout=60)
            except TimeoutError:
                raise InputError(f"the Dask scheduler {client.scheduler.address} has no "
                                 "workers (start some: dask worker ADDRESS)") from None
        try:
            client.run(warm_up)
        except Exception as exc:  # noqa: BLE001 - one line: the workers cannot run a case
            raise InputError(f"the Dask workers cannot run a case ({type(exc).__name__}: "
                             f"{exc}); is cvtbench installed there?") from None
        by_key = {case["key"]: case for case in todo}
        run_start = time.perf_counter()
        token = uuid.uuid4().hex[:8]
        futures = [client.submit(run_case, case, key=f"cvtbench-case-{case['key']}-{token}",
                                 pure=False, priority=-i)
                   for i, case in enumerate(todo)]
        keys = {fut.key: case["key"] for fut, case in zip(futures, todo, strict=True)}
        for fut in as_completed(futures):
            case = by_key[keys[fut.key]]
            if fut.status == "finished":
                result = fut.result()
            elif fut.status == "cancelled":  # not run: stays to do
                continue
            else:  # the task itself died (worker lost, unpicklable result, ...)
                died = fut.exception()
                result = {"key": case["key"], "status": "error",
                          "error": f"{type(died).__name__}: {died}", "row": {}, "trace": None}
            store.save(case, result)
            stats.done += 1
            stats.failed += result["status"] != "ok"
            elapsed = time.perf_counter() - run_start
            eta = elapsed / stats.done * (len(todo) - stats.done)
            stats.cases_s = elapsed
            if progress is not None:
                progress(stats, eta)
    except KeyboardInterrupt:
        stats.interrupted = True
        if futures:
            client.cancel(futures, force=True)
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
        stats.wall_s = time.perf_counter() - start
    return stats


# ---------------------------------------------------------------- outputs


def pareto_front(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Mask of the points no other point beats in both ``x`` and ``y`` (both minimised;
    NaN points are never on the front)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    front = np.zeros(x.size, dtype=bool)
    for i in np.nonzero(ok)[0]:
        better = ok & (x <= x[i]) & (y <= y[i]) & ((x < x[i]) | (y < y[i]))
        front[i] = not better.any()
    return front


def table_columns(rows: list[dict[str, Any]]) -> list[str]:
    first = [*PARAM_COLUMNS, *RESULT_COLUMNS]
    rest = sorted({k for row in rows for k in row} - set(first))
    return first + rest


def write_table(out_dir: Path, rows: list[dict[str, Any]]) -> list[Path]:
    """``results.csv`` and, with pyarrow, ``results.parquet``; returns what it wrote."""
    columns = table_columns(rows)
    written = []
    tmp = out_dir / ".results.csv"
    with tmp.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, restval="")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
    os.replace(tmp, out_dir / "results.csv")
    written.append(out_dir / "results.csv")
    try:
        import pyarrow as pa  # optional: the [parquet] extra
        import pyarrow.parquet as pq
    except ImportError:
        return written
    arrays = {}
    for name in columns:
        values = [row.get(name) for row in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds <= {int, float} and float in kinds:
            values = [None if v is None else float(v) for v in values]
        elif len(kinds) > 1:
            values = [None if v is None else str(v) for v in values]
        arrays[name] = pa.array(values)
    tmp = out_dir / ".results.parquet"
    pq.write_table(pa.table(arrays), tmp)
    os.replace(tmp, out_dir / "results.parquet")
    written.append(out_dir / "results.parquet")
    return written


def tradeoff_columns(study: Study) -> tuple[str, str]:
    """(x, y) of the trade-off plot and the Pareto front: fuel per wheel energy and
    the 0-30 km/h time at the study's trade-off pedal, or the tip-in's time."""
    if study.tradeoff_performance == "tipin":
        return "fuel_g_per_wheel_kWh", "tipin_time_5_kmh_s"
    pedal = study.tradeoff_launch_pedal_pct
    return "fuel_g_per_wheel_kWh", launch_key(pedal if pedal is not None else 100.0)


def tradeoff_label(study: Study) -> str:
    """The trade-off's performance axis in words (plot axis, report)."""
    if study.tradeoff_performance == "tipin":
        return TIPIN_LABEL
    return f"0-30 km/h at {study.tradeoff_launch_pedal_pct or 100.0:g} % pedal [s]"


def mark_pareto(study: Study, rows: list[dict[str, Any]]) -> None:
    """Set ``pareto`` on each ok row: on the front of its drive's cases (only cases on
    the same drive compare)."""
    x_key, y_key = tradeoff_columns(study)
    ok = [r for r in rows if r["status"] == "ok"]
    for drive in sorted({r["drive"] for r in ok}):
        group = [r for r in ok if r["drive"] == drive]
        x = np.array([_num(r.get(x_key)) for r in group])
        y = np.array([_num(r.get(y_key)) for r in group])
        for row, on in zip(group, pareto_front(x, y), strict=True):
            row["pareto"] = bool(on)


def _num(value: Any) -> float:
    return float(value) if isinstance(value, int | float) else float("nan")


def write_outputs(study: Study, out_dir: Path, store: ResultStore, stats: RunStats,
                  plots: bool = True, warn: Info | None = None) -> list[dict[str, Any]]:
    """The table, the trade-off plot and report.md from what ``store`` holds; a failing
    plot is reported through ``warn`` and leaves the table and the report."""
    rows = store.rows(study.cases)
    mark_pareto(study, rows)
    write_table(out_dir, rows)
    plot_name = None
    if plots and study.tradeoff_launch_pedal_pct is not None:
        try:
            # start-up: the plotting modules only when plots are drawn
            from tools.report.plots_study import plot_tradeoff

            x_key, y_key = tradeoff_columns(study)
            if plot_tradeoff(out_dir / "tradeoff.png", rows, x_key, y_key,
                             tradeoff_label(study), study.name) is not None:
                plot_name = "tradeoff.png"
        except Exception as exc:  # noqa: BLE001 - the table is written; say what failed
            if warn is not None:
                warn(f"the trade-off plot failed ({type(exc).__name__}: {exc}); "
                     "results.csv is complete")
    write_report(out_dir / "report.md", study, rows, stats, tradeoff_columns(study), plot_name,
                 tradeoff_label(study))
    return rows
