"""The inputs of a run as Python values: drive, vehicle, calibration, faults.

One resolver per choice, shared by ``cvtbench sim`` / ``compare`` and the
Python API (:mod:`cvtbench`).  Each returns what the run needs and a record
of where it came from (name, path, SHA-256 of the content), which
``summary.json`` keeps as flat ``run_*`` keys (:func:`prefixed`;
docs/OUTPUTS.md); the complete calibration the TCU ran with is written
beside it as ``calibration.yaml`` (:func:`calibration_yaml`).  A bad value is an
:class:`~cvtbase.errors.InputError` naming the argument (``cycle``,
``calibration``, ...).

Hashes: a file's SHA-256 is over its bytes (``sha256sum FILE``); a drive
given as arrays is hashed over its float64 columns' bytes (``time_s`` first,
then the values, each little-endian).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from cvtbase.bounds import MAX_DT_S, MAX_DURATION_S, MIN_DT_S, check_duration, is_plant_step
from cvtbase.config import build_dataclass, read_yaml
from cvtbase.errors import ConfigError, InputError
from cvtbase.timing import CONTROL_PERIOD_MS
from ecu.calibration import (
    Calibration,
    default_calibration_data,
    default_calibration_path,
    overlay,
)
from plant_emulator.drivers import STYLES, CycleFollower, PedalTrace
from plant_emulator.params import resolve_vehicle
from tools.sim.faults import parse_faults
from tools.sim.scenario import (
    builtin_cycles,
    load_checked_vehicle,
    resolve_csv,
    vehicle_calibration,
)
from tools.version import project_version

#: the columns of a drive given as arrays: kind -> (required, optional)
DRIVE_COLUMNS = {"cycle": (("time_s", "speed_kmh"), ()),
                 "pedal": (("time_s", "pedal_pct"), ("brake_pct",))}
DRIVE_RANGES = {"speed_kmh": (0.0, 200.0), "pedal_pct": (0.0, 100.0), "brake_pct": (0.0, 100.0)}


def file_sha256(path: str | Path) -> str:
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _is_path(value: Any) -> bool:
    return isinstance(value, str | Path)


@dataclass
class Drive:
    """The driver model of a run, and, for a cycle, the follower (for cycle metrics)."""

    kind: str  # "cycle" or "pedal"
    driver: Any
    cycle: Any
    record: dict[str, Any]
    path: Path | None = None  # the input file, if any


def drive_columns(value: Any, kind: str) -> dict[str, np.ndarray]:
    """Arrays of a drive: a mapping (dict, pandas DataFrame, numpy structured array)
    with the columns of :data:`DRIVE_COLUMNS`, or a tuple ``(time_s, values[, brake])``;
    checked like a CSV file (finite, time from 0 strictly increasing, values in range)."""
    required, optional = DRIVE_COLUMNS[kind]
    names = required + optional
    if isinstance(value, tuple | list):
        if not 2 <= len(value) <= len(names):
            raise InputError(f"{kind}: expected ({', '.join(names)}) arrays, got "
                             f"{len(value)} of them")
        source = dict(zip(names, value, strict=False))
    else:
        fields = getattr(getattr(value, "dtype", None), "names", None)
        keys = set(fields) if fields else set(value.keys()) if hasattr(value, "keys") else None
        if keys is None:
            raise InputError(f"{kind}: expected a built-in name, a CSV path, a mapping of "
                             f"arrays ({', '.join(required)}) or a tuple of arrays, got "
                             f"{type(value).__name__}")
        missing = [name for name in required if name not in keys]
        if missing:
            raise InputError(f"{kind}: missing column '{missing[0]}' (expected "
                             f"{', '.join(required)}; got {', '.join(map(str, sorted(keys)))})")
        source = {name: value[name] for name in names if name in keys}
    cols: dict[str, np.ndarray] = {}
    for name, column in source.items():
        try:
            array = np.asarray(column, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{kind}: column '{name}': expected numbers") from None
        if array.ndim != 1:
            raise InputError(f"{kind}: column '{name}': expected a 1-D array, got shape "
                             f"{array.shape}")
        if not np.all(np.isfinite(array)):
            bad = int(np.nonzero(~np.isfinite(array))[0][0])
            raise InputError(f"{kind}: column '{name}': row {bad}: expected a finite number, "
                             f"got {array[bad]}")
        cols[name] = array.copy()
    t = cols["time_s"]
    for name, array in cols.items():
        if array.size != t.size:
            raise InputError(f"{kind}: column '{name}' has {array.size} values, time_s has "
                             f"{t.size}")
    if t.size < 2:
        raise InputError(f"{kind}: {t.size} row(s); a trace needs at least two (a start and "
                         "an end)")
    if t[0] < 0.0:
        raise InputError(f"{kind}: time_s starts at {t[0]:g} s; expected a time from 0 on")
    back = np.nonzero(np.diff(t) <= 0)[0]
    if back.size:
        i = int(back[0])
        raise InputError(f"{kind}: time_s goes backwards or repeats at row {i + 1} "
                         f"({t[i]:g} then {t[i + 1]:g}); expected strictly increasing time")
    if t[-1] > MAX_DURATION_S:
        raise InputError(f"{kind}: time_s ends at {t[-1]:g} s, over the {MAX_DURATION_S:g} s "
                         "limit for a run")
    for name, (lo, hi) in DRIVE_RANGES.items():
        if name in cols:
            out = np.nonzero((cols[name] < lo) | (cols[name] > hi))[0]
            if out.size:
                i = int(out[0])
                raise InputError(f"{kind}: column '{name}': row {i}: value {cols[name][i]:g} "
                                 f"outside {lo:g}..{hi:g}")
    return cols


def arrays_sha256(cols: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256()
    for array in cols.values():
        digest.update(np.ascontiguousarray(array, dtype="<f8").tobytes())
    return digest.hexdigest()


def resolve_drive(cycle: Any, pedal: Any, params: Any, default_cycle: str | None,
                  driver: str | None = None) -> Drive:
    """The drive of a run: ``cycle`` or ``pedal`` (not both), each a built-in cycle
    name, a CSV path or arrays (:func:`drive_columns`); neither: ``default_cycle``.
    ``driver``: the cycle follower's style (:data:`plant_emulator.drivers.STYLES`;
    None: the default), for a cycle only."""
    check_driver_style(driver)
    if cycle is not None and pedal is not None:
        raise InputError("give cycle or pedal, not both")
    if cycle is None and pedal is None:
        if default_cycle is None:
            raise InputError("pedal: a pedal trace is needed (a CSV path or arrays)")
        cycle = default_cycle
    kind, value = ("cycle", cycle) if cycle is not None else ("pedal", pedal)
    if driver is not None and kind == "pedal":
        raise InputError("driver: a driving style is for a drive cycle's follower; a pedal "
                         "trace is its own driver")
    path: Path | None = None
    if _is_path(value):
        if not str(value).strip():
            raise InputError(f"{kind}: expected a name or a path, got an empty one")
        try:
            path = resolve_csv(str(value))
        except InputError as exc:
            raise InputError(f"{kind}: {exc}") from None
        builtin = builtin_cycles().get(str(value)) == path
        if kind == "cycle":
            model: Any = CycleFollower.from_csv(path, params, style=driver)
        else:
            model = PedalTrace.from_csv(path)
        record = {"kind": kind, "name": str(value) if builtin else path.stem,
                  "path": str(path), "sha256": file_sha256(path), "builtin": builtin,
                  "samples": None}
    else:
        cols = drive_columns(value, kind)
        if kind == "cycle":
            model = CycleFollower(cols["time_s"], cols["speed_kmh"], params, "<cycle arrays>",
                                  style=driver)
        else:
            model = PedalTrace(cols["time_s"], cols["pedal_pct"], cols.get("brake_pct"),
                               "<pedal arrays>")
        record = {"kind": kind, "name": "<arrays>", "path": None,
                  "sha256": arrays_sha256(cols), "builtin": False, "samples": int(cols["time_s"].size)}
    check_duration(model.duration_s, f"{kind} {record['name']}: the {kind}'s time span"
                   if kind == "cycle" else f"{kind} {record['name']}: the trace's time span")
    return Drive(kind, model, model if kind == "cycle" else None, record, path)


def check_driver_style(driver: Any) -> None:
    """``driver`` is None or a style's name; else an InputError naming the styles."""
    if driver is not None and driver not in STYLES:
        raise InputError(f"driver: expected one of {', '.join(STYLES)}, got {driver!r}")


def driver_record(drive: Drive) -> str | None:
    """summary.json's ``run_driver``: the follower's style (None for a pedal trace)."""
    return drive.driver.style if drive.kind == "cycle" else None


def vehicle_name(vehicle: Any) -> str:
    """A vehicle as ``run_vehicle_name`` and the plots' titles say it: a built-in
    name, or the file's stem (the file is not read)."""
    return _vehicle_source(vehicle).name


def vehicle_choice(vehicle: Any) -> tuple[Any, dict[str, Any], Path | None]:
    """(vehicle parameters, record, input file) of a run: ``None`` (the shipped
    Table I bus), a built-in name (``"table1"``, ``"overdrive"``) or a YAML path,
    resolved by :func:`plant_emulator.params.resolve_vehicle`; the input file is
    None for a built-in.  The record's SHA-256 is of the file itself (an overlay's
    own bytes, not its base's)."""
    source = _vehicle_source(vehicle)
    params = load_checked_vehicle(source)
    record = {"name": source.name, "path": str(source.path), "sha256": file_sha256(source.path)}
    return params, record, None if source.builtin else source.path


def _vehicle_source(vehicle: Any) -> Any:
    """The :class:`plant_emulator.params.VehicleSource` of a vehicle argument;
    an error names the argument (``vehicle: ...``)."""
    try:
        return resolve_vehicle(vehicle)
    except ConfigError as exc:
        raise InputError(f"vehicle: {exc}") from None


def dotted_to_nested(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``{"pi.kp_q8": 256}`` -> ``{"pi": {"kp_q8": 256}}``; nested groups pass as given."""
    out: dict[str, Any] = {}
    for key, value in overrides.items():
        if not isinstance(key, str):
            raise InputError(f"calibration: key {key!r}: expected a string")
        group, dot, name = key.partition(".")
        if dot:
            target = out.setdefault(group, {})
            if not isinstance(target, dict):
                raise InputError(f"calibration: key {key!r}: group {group!r} given twice")
            target[name] = value
        elif isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key].update(value)
        else:
            out[key] = dict(value) if isinstance(value, Mapping) else value
    return out


#: ``--control`` / ``control=``: the calibration's ``engine_request.control_mode``
#: (TCU_Command.ControlMode) by name
CONTROL_MODES = {"coordinated": 0, "ratio-only": 1}


def control_name(values: Mapping[str, Any] | None) -> str | None:
    """The control mode a complete calibration (by group) runs, by name; None: no TCU."""
    if values is None:
        return None
    code = values["engine_request"]["control_mode"]
    return next(name for name, c in CONTROL_MODES.items() if c == code)


def check_control(control: Any) -> str | None:
    """``control``: None (the calibration's) or one of :data:`CONTROL_MODES`."""
    if control is None or control in CONTROL_MODES:
        return control
    raise InputError(f"control: expected one of {', '.join(CONTROL_MODES)}, got {control!r}")


def resolve_calibration(calibration: Any, params: Any = None, control: str | None = None
                        ) -> tuple[Any, dict[str, Any], Path | None]:
    """(Calibration, record, input file): ``None`` (the shipped one), a YAML path
    (keys over the shipped calibration, as ``--calibration``) or a mapping of
    overrides, by group (``{"pi": {"kp_q8": 256}}``) or dotted key (``{"pi.kp_q8": 256}``).
    ``params``: the vehicle, whose values (the ratio limits of its CVT,
    :func:`tools.sim.scenario.vehicle_calibration`) go over the shipped ones first.
    ``control``: a :data:`CONTROL_MODES` name over the calibration's
    ``engine_request.control_mode`` (``--control``); None: the calibration's.

    The record keeps the complete values the TCU ran with (``values``), which
    ``cvtbench sim`` writes as ``calibration.yaml`` (:func:`calibration_yaml`) so
    ``cvtbench replay`` can rebuild the same TCU."""
    base = default_calibration_data()
    if params is not None:
        base = overlay(base, vehicle_calibration(params))
    path: Path | None = None
    overrides: dict[str, Any] | None = None
    if calibration is None:
        data, source = base, str(default_calibration_path())
    elif _is_path(calibration):
        if not str(calibration).strip():
            raise InputError("calibration: expected a YAML path, got an empty one")
        path = Path(calibration)
        data, source = overlay(base, read_yaml(path)), str(path)
    elif isinstance(calibration, Mapping):
        overrides = dotted_to_nested(calibration)
        data, source = overlay(base, overrides), "calibration (overrides)"
    else:
        raise InputError(f"calibration: expected a YAML path or a mapping of overrides, got "
                         f"{type(calibration).__name__}")
    chosen = check_control(control)
    if chosen is not None:
        data = overlay(data, {"engine_request": {"control_mode": CONTROL_MODES[chosen]}})
    cal = build_dataclass(data, Calibration, source)
    record = {
        "source": "shipped" if calibration is None else "file" if path else "overrides",
        "path": str(path) if path else None,
        "sha256": file_sha256(path) if path else None,
        "overrides": overrides,
        "values": data,
    }
    return cal, record, path


def prefixed(prefix: str, record: dict[str, Any]) -> dict[str, Any]:
    """``{"name": "nycc"}`` -> ``{"run_drive_name": "nycc"}`` for ``prefix`` ``run_drive``:
    a record as flat summary keys."""
    return {f"{prefix}_{key}": value for key, value in record.items()}


def run_keys(command: str, drive: dict[str, Any], vehicle: dict[str, Any],
             calibration: dict[str, Any] | None, calibration_text: str | None,
             transmission: str, tcu: bool, mode: str, probability: float | None,
             faults: list[str], seed: int | None, duration_s: float | None,
             dt_s: float, driver: str | None = None) -> dict[str, Any]:
    """What a run was, as the flat ``run_*`` keys of its summary.json (SPEC contract 3:
    summary.json is flat; the complete calibration goes into calibration.yaml beside
    it, hashed here): one definition for ``sim``, the API and ``hil``."""
    cal_keys = calibration or {"source": None, "path": None, "sha256": None}
    return {
        "run_version": project_version(),
        "run_command": command,
        **prefixed("run_drive", drive),
        "run_driver": driver,
        **prefixed("run_vehicle", vehicle),
        **prefixed("run_calibration", {k: cal_keys[k] for k in ("source", "path", "sha256")}),
        "run_calibration_yaml_sha256": None if calibration_text is None
        else hashlib.sha256(calibration_text.encode("utf-8")).hexdigest(),
        "run_transmission": transmission,
        "run_tcu": tcu,
        "run_control": control_name(calibration["values"]) if calibration else None,
        "run_mode": mode,
        "run_probability": probability,
        "run_faults": " ".join(faults),
        "run_seed": None if seed is None else int(seed),
        "run_duration_s": duration_s,
        "run_dt_s": dt_s,
    }


#: the complete calibration of a run with the TCU, beside its summary.json
CALIBRATION_FILE = "calibration.yaml"


class _CalibrationDumper(yaml.SafeDumper):
    """``yaml.SafeDumper`` that writes every value out: no ``&anchor``/``*alias``
    (the strict loader refuses aliases)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def _flow_list(dumper: yaml.SafeDumper, data: list[Any]) -> yaml.Node:
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True)


# groups as blocks, one key a line; tables on one (wrapped) line
_CalibrationDumper.add_representer(list, _flow_list)


CALIBRATION_HEADER = (
    "# The complete TCU calibration of this run (every group of\n"
    "# ecu/calibration_default.yaml, and the target lines), as `--calibration`\n"
    "# reads it: `cvtbench sim --calibration calibration.yaml ...` reruns the\n"
    "# same TCU; `cvtbench replay bus.log` beside it uses it.\n"
)


def calibration_yaml(values: Mapping[str, Any]) -> str:
    """The YAML text of a complete calibration (``record["values"]`` of
    :func:`resolve_calibration`), in the groups and keys ``--calibration`` reads;
    floats written exactly (``repr``), so loading it gives the same values."""
    def plain(value: Any) -> Any:
        if isinstance(value, Mapping):
            return {str(k): plain(v) for k, v in value.items()}
        if isinstance(value, list | tuple | np.ndarray):
            return [plain(v) for v in value]
        if isinstance(value, np.generic):
            return value.item()
        return value

    body = yaml.dump(plain(values), Dumper=_CalibrationDumper, sort_keys=False,
                     default_flow_style=False, width=100, allow_unicode=True)
    return CALIBRATION_HEADER + body


def fault_text(fault: Any) -> str:
    """A fault in the ``--fault`` syntax (``KIND@START-END[:ARG]``)."""
    if isinstance(fault, str):
        return fault.strip()
    kind, start, end = getattr(fault, "kind", None), getattr(fault, "start_s", None), \
        getattr(fault, "end_s", None)
    if not isinstance(kind, str) or start is None or end is None:
        raise InputError(f"faults: expected 'KIND@START-END[:ARG]' strings or Fault objects, "
                         f"got {fault!r}")
    arg = getattr(fault, "arg", None)
    spoof = getattr(fault, "spoof", ())
    if kind == "spoof" and spoof and arg is None:  # the long form
        message = spoof[0][0].partition(".")[0]
        return f"{kind}@{start:g}-{end:g}:{message}." + ",".join(
            f"{name.partition('.')[2]}={x:g}" for name, x in spoof)
    return f"{kind}@{start:g}-{end:g}" + (f":{arg:g}" if arg is not None else "")


def resolve_faults(faults: Any, seed: Any, duration_s: float | None = None
                   ) -> tuple[Any, list[str]]:
    """(fault injector or None, the faults as strings): strings in the ``--fault``
    syntax or :class:`tools.sim.faults.Fault` objects; one string alone is one fault.

    The strings come without blanks (the syntax has none that mean anything: the
    only place one parses is before ARG, which ``float`` skips), so the faults
    joined by a space (``run_faults``) split back with ``str.split()``."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise InputError(f"seed: expected an integer, got {seed!r}")
    if faults is None:
        faults = []
    elif isinstance(faults, str) or not hasattr(faults, "__iter__"):
        faults = [faults]
    texts = [fault_text(f) for f in faults]
    return (parse_faults(texts, seed=int(seed), duration_s=duration_s),
            ["".join(t.split()) for t in texts])


@dataclass
class RunChoices:
    """The TCU settings of a run, checked."""

    transmission: str = "cvt"
    tcu: bool = True
    mode: str = "auto"
    probability: float | None = None
    duration: float | None = None
    dt: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def use_tcu(self) -> bool:
        return self.transmission == "cvt" and self.tcu


MODES = ("auto", "sporty", "economy")


def check_choices(transmission: Any, tcu: Any, mode: Any, probability: Any, duration: Any,
                  dt: Any) -> RunChoices:
    if transmission not in ("cvt", "at"):
        raise InputError(f"transmission: expected 'cvt' or 'at', got {transmission!r}")
    if not isinstance(tcu, bool):
        raise InputError(f"tcu: expected True or False, got {tcu!r}")
    if mode not in MODES:
        raise InputError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
    if probability is not None:
        if isinstance(probability, bool) or not isinstance(probability, int | float) or \
                not 0.0 <= probability <= 1.0:
            raise InputError(f"probability: expected a number 0..1, got {probability!r}")
        probability = float(probability)
    if transmission == "at" and (mode != "auto" or probability is not None):
        raise InputError("mode and probability need the TCU, which the AT does not have "
                         "(transmission 'at', --transmission at)")
    if not tcu and (mode != "auto" or probability is not None):
        raise InputError("mode and probability need the TCU, which this run does not have "
                         "(tcu=False, --no-tcu)")
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, int | float):
            raise InputError(f"duration: expected seconds, got {duration!r}")
        duration = check_duration(float(duration), "duration")
    if dt is not None:
        if isinstance(dt, bool) or not isinstance(dt, int | float) or not is_plant_step(dt):
            raise InputError(f"dt: expected a step of {MIN_DT_S:g}..{MAX_DT_S:g} s that divides "
                             f"{CONTROL_PERIOD_MS} ms (e.g. 0.001, 0.0005, 0.002, 0.005), "
                             f"got {dt!r}")
        dt = float(dt)
    return RunChoices(transmission, tcu, mode, probability, duration, dt)
