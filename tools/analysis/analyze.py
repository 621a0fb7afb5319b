"""The analysis of a recorded bus log (``cvtbench analyze``, ``cvtbench hil``).

Every frame goes through the DBC (:mod:`tools.logio.decode`, vectorised, E2E
checked like the receiver does); unknown IDs are skipped and counted.
:func:`analyze` writes, in ``out_dir``:

``signals.csv``   one row per accepted ``TCU_Command`` frame (the 10 ms TCU
                  tick; ``PLANT_Driver`` when the log has no TCU), each signal
                  the last accepted value at or before that time (NaN before
                  its first frame).  Signals that have a column in
                  ``cvtbench sim``'s signals.csv use that name
                  (:data:`SIM_COLUMNS`); all others keep their DBC name.
                  A signal with a DBC value table (VAL_: ``drive_mode``,
                  ``tcu_state``, ``neutral_request``, ``TransmissionType``) keeps
                  its number there and gets ``<column>_label`` after all numeric
                  columns, the table's text for it (:func:`column_labels`).
``summary.json``  the contract-3 keys a log allows (see :func:`log_metrics`),
                  E2E rejections per reason and message timing, flat.
``*.png``         with matplotlib: the run overview (paper Fig. 10) and the
                  engine speed tracking (Fig. 9).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from cvtbase.errors import InputError
from dbc import load_database
from dbc.codec import Codec, default_codec
from ecu.calibration import load_calibration
from plant_emulator.params import load_vehicle_params
from tools.analysis.arguments import add_dbc_argument as add_dbc_argument
from tools.analysis.timing import message_timing
from tools.logio.columns import column_of_signal
from tools.logio.decode import REASONS, DecodedMessage, decode_frames, rejection_totals
from tools.logio.logs import LogReport, check_time_order, known_frames, read_log
from tools.metrics.tcu_metrics import tcu_metrics
from tools.report.outputs import OutputDir, json_clean, write_json

#: DBC signal -> column name of ``cvtbench sim``'s signals.csv (one table for both)
SIM_COLUMNS: dict[str, str] = column_of_signal()
#: messages that key the 10 ms grid, first present wins
GRID_KEYS = ("TCU_Command", "PLANT_Driver", "PLANT_Powertrain")
#: natural gas at 0 degC / 101.325 kPa when the plant parameters cannot be read
FALLBACK_GAS_DENSITY_KG_PER_NM3 = 0.75


def load_codec(dbc: str | None) -> Codec:
    """The codec of ``--dbc`` (None: the shipped DBC); a bad DBC is an InputError naming it."""
    if dbc is None:
        return default_codec()
    if Path(dbc).is_file() and Path(dbc).stat().st_size == 0:
        raise InputError(f"{dbc}: empty file, expected a DBC")
    try:
        db = load_database(dbc)
        check_database(db, dbc)
        codec = Codec(db)
    except InputError as exc:  # one printable line, whatever the parser quoted from the file
        text = "".join(c if c.isprintable() else " " for c in str(exc))
        raise InputError(" ".join(text.split())) from None
    except ValueError as exc:  # a layout the codec does not take (Motorola, CRC placement)
        raise InputError(f"{dbc}: DBC not supported ({exc})") from None
    if not codec.by_id:
        raise InputError(f"{dbc}: no messages in the DBC")
    return codec


def check_database(db: Any, dbc: str) -> None:
    """What the codec and the bus take: classic CAN frames (0..8 bytes), finite
    non-zero scales and offsets; else one InputError naming message and signal."""
    for msg in db.messages:
        if not 0 <= msg.length <= 8:
            raise InputError(f"{dbc}: message {msg.name}: {msg.length} bytes; expected a "
                             "classic CAN frame of 0..8 bytes")
        for sig in msg.signals:
            scale, offset = float(sig.scale), float(sig.offset)
            if not (math.isfinite(scale) and scale != 0.0 and math.isfinite(offset)):
                raise InputError(f"{dbc}: signal {msg.name}.{sig.name}: scale {sig.scale} and "
                                 f"offset {sig.offset}; expected a finite non-zero scale and a "
                                 "finite offset")
            if sig.start + sig.length > 8 * max(msg.length, 0) and sig.byte_order == "little_endian":
                raise InputError(f"{dbc}: signal {msg.name}.{sig.name}: bits {sig.start}.."
                                 f"{sig.start + sig.length - 1} outside the {msg.length}-byte "
                                 "frame")


# -- decoding into columns --------------------------------------------------------
def decode_log(
    path: str | Path, codec: Codec | None = None, skip_bad_lines: bool = False,
    progress: Any = None,
) -> tuple[dict[str, DecodedMessage], LogReport]:
    """The decode path: read (``progress(fraction)`` of the file read), drop unknown
    IDs, decode and check every message."""
    codec = codec or default_codec()
    frames, report = read_log(path, skip_bad_lines=skip_bad_lines, progress=progress)
    check_time_order(report)
    known = known_frames(frames, codec, report)
    return decode_frames(known, codec), report


def grid_time_s(decoded: dict[str, DecodedMessage]) -> np.ndarray:
    """The 10 ms grid: accepted frame times of the first present of GRID_KEYS."""
    for name in GRID_KEYS:
        msg = decoded.get(name)
        if msg is not None and np.any(msg.accepted):
            return msg.accepted_time_s()
    raise InputError(
        "the log has no accepted TCU_Command, PLANT_Driver or PLANT_Powertrain frame "
        "to build the 10 ms grid on"
    )


def grid_columns(decoded: dict[str, DecodedMessage], time_s: np.ndarray) -> dict[str, np.ndarray]:
    """Every application signal held at each grid time (last accepted value, NaN before)."""
    cols: dict[str, np.ndarray] = {"time_s": time_s}
    for msg in decoded.values():
        t = msg.accepted_time_s()
        idx = np.searchsorted(t, time_s, side="right") - 1
        before = idx < 0
        idx = np.maximum(idx, 0)
        for sig in msg.spec.signals:
            values = msg.physical(sig.name)
            if values.size == 0:
                col = np.full(time_s.size, np.nan)
            else:
                col = values[idx]
                col = np.where(before, np.nan, col)
            cols[SIM_COLUMNS.get(sig.name, sig.name)] = col
    return cols


def column_labels(codec: Codec, names: Any) -> dict[str, dict[int, str]]:
    """Column -> the DBC value table (VAL_) of the signal it holds, for the columns in
    ``names`` whose signal has one (``drive_mode`` -> ``{0: "NONE", 1: "ECONOMY", ...}``)."""
    present = set(names)
    out: dict[str, dict[int, str]] = {}
    for spec in codec.by_id.values():
        for sig in spec.signals:
            column = SIM_COLUMNS.get(sig.name, sig.name)
            if sig.choices and column in present:
                out.setdefault(column, dict(sig.choices))
    return out


def label_texts(values: np.ndarray, table: dict[int, str], cell: Any = None) -> list[str]:
    """Each value's text in ``table``; a value the table lacks as its number, NaN
    (before the signal's first frame) as an empty cell.  ``cell``: applied to each
    distinct text once (the CSV's quoting), not to every row."""
    values = np.asarray(values, dtype=float)
    distinct, inverse = np.unique(values, return_inverse=True)  # NaNs sort last, kept
    by_value = {float(k): text for k, text in table.items()}
    texts = [by_value.get(v, "" if v != v else f"{v:g}") for v in distinct.tolist()]
    if cell is not None:
        texts = [cell(text) for text in texts]
    return np.array(texts, dtype=object)[inverse.reshape(-1)].tolist()


def _csv_cell(text: str) -> str:
    """``text`` as one CSV cell (quoted where it holds a comma, quote or line break)."""
    if any(c in text for c in ',"\r\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


# -- metrics ------------------------------------------------------------------------
def gas_density_kg_per_nm3() -> tuple[float, str]:
    """Fuel gas density from the plant parameters, else the stated fallback."""
    try:
        engine = load_vehicle_params().engine
        for name in ("fuel_density_kg_per_nm3", "gas_density_kg_per_nm3"):
            if hasattr(engine, name):
                return float(getattr(engine, name)), f"plant_emulator vehicle params engine.{name}"
    except Exception:  # noqa: BLE001 - optional source; the fallback is stated in the output
        pass
    return FALLBACK_GAS_DENSITY_KG_PER_NM3, "fallback: natural gas 0.75 kg/Nm3 (0 degC, 1 atm)"


def _integral_hold_tail(t: np.ndarray, y: np.ndarray, end_s: float) -> float:
    """Trapezoid over the samples plus the last value held to ``end_s``."""
    if t.size == 0:
        return 0.0
    body = float(np.trapezoid(y, t)) if t.size > 1 else 0.0
    return body + float(y[-1]) * max(end_s - float(t[-1]), 0.0)


def _with_signals(
    decoded: dict[str, DecodedMessage], name: str, *signals: str
) -> DecodedMessage | None:
    """Message ``name`` if it has accepted frames and every one of ``signals`` (another
    DBC may lack some), else None."""
    msg = decoded.get(name)
    if msg is None or not np.any(msg.accepted) or not all(s in msg.raw for s in signals):
        return None
    return msg


def log_metrics(decoded: dict[str, DecodedMessage], cols: dict[str, np.ndarray]) -> dict[str, Any]:
    """Contract-3 keys the log allows.

    ``distance_km``/``max_speed_kmh`` from VehicleSpeed (trapezoid over its
    frames); ``fuel_g`` from FuelRate (PLANT_Status, trapezoid, last value held
    to the end of the grid) and ``fuel_Nm3`` with the gas density stated in
    ``gas_density_source``; ``wheel_energy_pos_kWh`` from WheelForce x
    VehicleSpeed at the PLANT_Status frames; the TCU keys through
    :func:`tools.metrics.tcu_metrics.tcu_metrics` on the grid columns (ActualRatio and
    VehicleSpeed as the TCU received them, EngineSpeed at 1 rpm).
    """
    t = cols["time_s"]
    out: dict[str, Any] = {"duration_s": float(t[-1] - t[0]) if t.size else 0.0}
    end_s = float(t[-1]) if t.size else 0.0
    driver = _with_signals(decoded, "PLANT_Driver", "VehicleSpeed")
    if driver is not None:
        ts = driver.accepted_time_s()
        v = driver.physical("VehicleSpeed")
        out["distance_km"] = (float(np.trapezoid(v, ts)) if ts.size > 1 else 0.0) / 3600.0
        out["max_speed_kmh"] = float(np.max(v))
    status = _with_signals(decoded, "PLANT_Status", "FuelRate")
    if status is not None:
        ts = status.accepted_time_s()
        fuel_g = _integral_hold_tail(ts, status.physical("FuelRate"), end_s)
        density, source = gas_density_kg_per_nm3()
        out["fuel_g"] = fuel_g
        out["fuel_Nm3"] = fuel_g / 1000.0 / density
        out["gas_density_kg_per_nm3"] = density
        out["gas_density_source"] = source
        if driver is not None and "WheelForce" in status.raw:
            v_mps = np.interp(ts, driver.accepted_time_s(), driver.physical("VehicleSpeed")) / 3.6
            power_w = np.maximum(status.physical("WheelForce") * v_mps, 0.0)
            out["wheel_energy_pos_kWh"] = _integral_hold_tail(ts, power_w, end_s) / 3.6e6
        if out.get("distance_km"):
            out["fuel_g_per_km"] = fuel_g / out["distance_km"]
    command = decoded.get("TCU_Command")
    out["tcu"] = command is not None
    needed = ("drive_mode", "tcu_state", "target_ratio", "ratio", "target_engine_speed_rpm",
              "engine_speed_rpm", "vehicle_speed_kmh")
    if command is not None and all(name in cols for name in needed):
        out.update(
            tcu_metrics(
                cols["drive_mode"], cols["tcu_state"], cols["target_ratio"], cols["ratio"],
                cols["target_engine_speed_rpm"], cols["engine_speed_rpm"],
                cols["vehicle_speed_kmh"], pedal_pct=cols.get("pedal_pct"),
                command=cols.get("ratio_command"),
            )
        )
    for name, signal, key in (
        ("TCU_Status", "DeadlineMissCount", "deadline_misses"),
        ("TCU_Status", "LoopOverrunCount", "loop_overruns"),
        ("TCU_Status", "RxTimeoutCount", "rx_timeouts"),
    ):
        msg = _with_signals(decoded, name, signal)
        if msg is not None:
            out[key] = int(msg.physical(signal)[-1])
    reasons = (("crc", "RxCrcErrorCount"), ("counter", "RxCounterErrorCount"),
               ("length", "RxLengthErrorCount"), ("range", "RxRangeErrorCount"),
               ("unknown_id", "RxUnknownIdCount"))
    errors = _with_signals(decoded, "TCU_RxErrors", *(signal for _, signal in reasons))
    if errors is not None:
        total = 0
        for reason, signal in reasons:
            value = int(errors.physical(signal)[-1])
            out[f"invalid_frames_{reason}"] = value
            total += value
        auth = (("auth_missing", "RxAuthMissingCount"), ("auth_mac", "RxAuthMacCount"),
                ("auth_freshness", "RxAuthFreshnessCount"))
        auth_errors = _with_signals(decoded, "TCU_AuthErrors", *(signal for _, signal in auth))
        if auth_errors is not None:  # sent only with SecOC on
            for reason, signal in auth:
                value = int(auth_errors.physical(signal)[-1])
                out[f"invalid_frames_{reason}"] = value
                total += value
        out["invalid_frames"] = total  # as the TCU counted them (saturating per reason)
    return out


def e2e_summary(decoded: dict[str, DecodedMessage]) -> dict[str, int]:
    totals = rejection_totals(decoded)
    out = {f"e2e_rejected_{reason}": totals[reason] for reason in REASONS}
    out["e2e_rejected"] = sum(totals.values())
    for name, msg in decoded.items():
        out[f"e2e_{name}_frames"] = msg.counts["frames"]
        out[f"e2e_{name}_rejected"] = msg.counts["rejected"]
        out[f"e2e_{name}_lost_frames"] = msg.counts["lost_frames"]
    return out


def timing_summary(decoded: dict[str, DecodedMessage], codec: Codec) -> dict[str, Any]:
    ids = np.concatenate([np.full(m.time_s.size, m.spec.frame_id) for m in decoded.values()])
    times = np.concatenate([m.time_s for m in decoded.values()])
    out: dict[str, Any] = {}
    for name, entry in message_timing(times, ids, codec).items():
        for key, value in entry.items():
            out[f"timing_{name}_{key}"] = value
    return out


def write_columns_csv(path: Path, cols: dict[str, np.ndarray],
                      labels: dict[str, dict[int, str]] | None = None) -> None:
    """The bytes ``np.savetxt(path, matrix, fmt=fmts, delimiter=",", header=...,
    comments="")`` writes, formatted a row per ``%`` on Python floats (savetxt
    formats numpy rows one at a time, which made it most of analyze's time); then,
    after the numeric columns, ``<column>_label`` for each column of ``labels``
    (:func:`column_labels`): the value table's text of that row's value."""
    names = list(cols)
    # the log's own clock to the microsecond (10 digits of an epoch time are seconds)
    formats = [{"time_s": "%.3f", "log_time_s": "%.6f"}.get(name, "%.10g") for name in names]
    lists: list[list[Any]] = [np.asarray(cols[name], dtype=float).tolist() for name in names]
    for name, table in (labels or {}).items():
        if name in cols:
            names.append(f"{name}_label")
            formats.append("%s")
            lists.append(label_texts(cols[name], table, _csv_cell))
    line = ",".join(formats) + "\n"
    with path.open("w", encoding="utf-8", newline="") as handle:
        handle.write(",".join(names) + "\n")
        handle.writelines(line % row for row in zip(*lists, strict=True))


# -- the whole analysis ----------------------------------------------------------------
def default_out_dir(log: Path) -> Path:
    return log.with_name(f"{log.stem}_analysis")


def analyze_log(
    log: Path, skip_bad_lines: bool = False, codec: Codec | None = None,
    progress: Any = None,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Decode a log into time-aligned columns and its summary (no files written);
    ``progress(fraction)`` while the log is read."""
    codec = codec or default_codec()
    decoded, report = decode_log(log, codec, skip_bad_lines, progress)
    getattr(progress, "note", lambda text: None)("decoding")
    for warning in report.warnings:
        print(f"cvtbench analyze: warning: {warning}", file=sys.stderr)
    if not decoded:
        raise InputError(f"{log}: no frame of the DBC in the log ({report.unknown_id_frames} "
                         "frames with unknown IDs skipped)")
    try:
        grid = grid_time_s(decoded)
    except InputError as exc:
        raise InputError(f"{log}: {exc}") from None
    cols = grid_columns(decoded, grid)
    summary: dict[str, Any] = log_metrics(decoded, cols)
    # time_s counts from the log's first frame (a HIL log has epoch timestamps);
    # log_time_s keeps the log's own clock
    start_s = float(min(m.time_s[0] for m in decoded.values() if m.time_s.size))
    cols["log_time_s"] = cols["time_s"]
    cols["time_s"] = cols["time_s"] - start_s
    summary["log_start_time_s"] = start_s
    summary.update(e2e_summary(decoded))
    summary.update(timing_summary(decoded, codec))
    summary.update(report.as_dict())
    summary["log_path"] = str(log)
    summary["frames_decoded"] = int(sum(m.counts["frames"] for m in decoded.values()))
    summary["grid_message"] = next(n for n in GRID_KEYS if n in decoded and
                                   np.any(decoded[n].accepted))
    summary["warnings"] = "; ".join(report.warnings)
    return cols, summary


class AnalysisResult:
    """A decoded log.

    ``signals``  the 10 ms grid columns ``{column: 1-D array}`` (signals.csv: sim's
                 column names where a signal has one, else the DBC name; ``time_s``
                 from the first frame, ``log_time_s`` the log's own clock);
    ``summary``  exactly what ``summary.json`` holds;
    ``labels``   column -> its signal's DBC value table (``drive_mode`` ->
                 ``{0: "NONE", 1: "ECONOMY", 2: "SPORTY"}``): signals.csv's
                 ``<column>_label`` columns (:func:`column_labels`);
    ``write(dir)`` the files of ``cvtbench analyze LOG --out dir``.
    """

    def __init__(self, log: Path, signals: dict[str, np.ndarray], summary: dict[str, Any],
                 inputs: list[Path], run: dict[str, Any] | None = None,
                 labels: dict[str, dict[int, str]] | None = None) -> None:
        self.log, self.signals, self.summary, self._inputs = log, signals, summary, inputs
        self.labels = labels if labels is not None else {}
        # the run_* keys of the summary.json beside the log (the plots' titles)
        self._run = run

    def write(self, out: str | Path, plots: bool = True, progress: Any = None) -> list[str]:
        """The files of ``cvtbench analyze``; ``progress.note(text)`` (a bar's) is told
        what is being written."""
        note = getattr(progress, "note", lambda text: None)
        with OutputDir(out, self._inputs) as folder:
            note("writing signals.csv")
            write_columns_csv(folder.path("signals.csv"), self.signals, self.labels)
            write_json(folder.path("summary.json"), self.summary)
            if plots:
                note("drawing the plots")
                _plots(folder, self.signals, bool(self.summary["tcu"]), self.log, self._run)
        return folder.written

    def __repr__(self) -> str:
        return (f"<AnalysisResult {self.log}: {self.summary['frames_decoded']} frames, "
                f"{self.summary['duration_s']:.1f} s>")


def recorded_run(log: Path) -> dict[str, Any] | None:
    """The ``run_*`` keys of the ``summary.json`` a run wrote beside ``log`` (its
    cycle, vehicle, mode, p, faults, calibration), read for the plots' titles only;
    None where there is none, it does not parse, or it is another log's."""
    path = log.with_name("summary.json")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or not any(k.startswith("run_") for k in data):
        return None
    return {k: v for k, v in data.items() if k.startswith("run_")}


def analysis(log: str | Path, *, dbc: str | Path | None = None,
             skip_bad_lines: bool = False, progress: Any = None) -> AnalysisResult:
    """Decode ``log`` (candump -L ``.log``, or ``.asc``, ``.blf``, ``.trc``, ... through
    python-can) with the DBC (``dbc``: a DBC path, default the shipped one): its
    signals on the 10 ms grid and the summary the log allows; ``progress(fraction)``
    while the log is read (a bar's ``note`` then says what it does)."""
    wall_start = time.perf_counter()
    log = Path(log)
    codec = load_codec(None if dbc is None else str(dbc))
    cols, summary = analyze_log(log, skip_bad_lines, codec, progress)
    summary["wall_time_s"] = time.perf_counter() - wall_start
    inputs = [log] + ([Path(dbc)] if dbc is not None else [])
    return AnalysisResult(log, cols, json_clean(summary), inputs, recorded_run(log),
                          column_labels(codec, cols))


def analyze(
    log: Path, out_dir: Path, skip_bad_lines: bool = False, plots: bool = True,
    codec: Codec | None = None, progress: Any = None,
) -> dict[str, Any]:
    """Run the whole analysis; returns the summary written to ``out_dir``
    (``progress(fraction)`` while the log is read)."""
    wall_start = time.perf_counter()
    codec = codec or default_codec()
    cols, summary = analyze_log(log, skip_bad_lines, codec, progress)
    summary["wall_time_s"] = time.perf_counter() - wall_start
    result = AnalysisResult(log, cols, json_clean(summary), [], recorded_run(log),
                            column_labels(codec, cols))
    result.write(out_dir, plots, progress)
    return result.summary


def _plots(out: OutputDir, cols: dict[str, np.ndarray], with_tcu: bool,
           log: Path | None = None, run: dict[str, Any] | None = None) -> None:
    try:
        import matplotlib  # noqa: F401 - optional: the [plot] extra
    except ImportError:
        print("cvtbench analyze: matplotlib not installed, no plots "
              "(pip install 'cvtbench[plot]')", file=sys.stderr)
        return
    # start-up: the plotting modules only when plots are drawn
    from tools.report.plots_sim import plot_run, plot_tracking
    from tools.report.plots_style import RunInfo

    plant = ("pedal_pct", "brake_pct", "vehicle_speed_kmh", "engine_speed_rpm", "ratio")
    tcu = ("target_engine_speed_rpm", "target_ratio", "ratio_command", "target_probability",
           "drive_mode", "tcu_state", "sporty_engine_speed_rpm", "economy_engine_speed_rpm")
    if not all(name in cols for name in plant):
        return
    with_tcu = with_tcu and all(name in cols for name in tcu)
    # a log does not say which cycle, vehicle, faults or calibration it ran: the
    # summary.json a run wrote beside it does (its run_* keys); without one the
    # title names the log alone.  The ratio limits: the shipped calibration's.
    extra = f"log {log.name if log else '?'}"
    if run is not None:
        info = RunInfo.from_summary(run, "analyze")
        info.tcu = info.tcu and with_tcu
        info.extra = extra + " (run from the summary.json beside it)"
    else:
        info = RunInfo(command="analyze", tcu=with_tcu, mode="from the log",
                       probability="from the log", faults=None, extra=extra)
    cal = load_calibration()
    limits = (cal.ratio.min_raw / 1000.0, cal.ratio.max_raw / 1000.0)
    plot_run(out.path("overview.png"), cols, with_tcu, info, limits)
    if with_tcu:
        plot_tracking(out.path("tracking.png"), {"engine speed tracking (from log)": cols},
                      info, limits)
