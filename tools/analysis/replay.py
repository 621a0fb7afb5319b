"""Replay: rerun the TCU on a recorded log and diff its outputs (``cvtbench replay``).

Like openpilot's ``process_replay``: a fresh :class:`ecu.node.EcuNode` gets
every non-TCU frame of the log through ``on_frame(msg, t)`` in log order,
with the log's own timestamps as the clock, as fast as possible.  At each
recorded ``TCU_Command`` frame time ``t`` it is ticked (``tick(t)``) and the
signals of the ``TCU_Command``, ``TCU_Target`` and ``TCU_EngineRequest`` frames it sends are
compared with the recorded ones (:func:`replay_frames`).

Per signal: max absolute difference, Pearson r (eq. 3), number of
mismatching ticks and the first mismatching time.  A signal agrees when every
|difference| is within its tolerance (default 0: exact, in raw units).

The forced mode and fixed p the log was made with come, unless given, from
``summary.json`` beside the log (:func:`overrides_from_summary`), the
calibration from ``calibration.yaml`` beside it (:func:`replay_calibration`).
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import numpy as np

from cvtbase.errors import InputError
from cvtbase.metrics import pearson_r
from dbc import dbc_path
from dbc.codec import Codec
from ecu.calibration import Calibration
from tools.analysis.analyze import load_codec
from tools.analysis.arguments import MODE_CODES as MODE_CODES
from tools.analysis.arguments import MODE_NAMES as MODE_NAMES
from tools.logio.decode import decode_frames
from tools.logio.logs import (
    FrameArrays,
    LogReport,
    check_time_order,
    known_frames,
    read_log,
)
from tools.report.outputs import OutputDir, json_clean, write_json

COMPARED_MESSAGES = ("TCU_Command", "TCU_Target", "TCU_EngineRequest")
#: at most this many rows in the stdout diff table
TABLE_ROWS = 20


@dataclass
class SignalDiff:
    message: str
    signal: str
    tolerance: float
    compared: int
    mismatches: int
    max_abs_diff: float
    pearson_r: float
    first_mismatch_s: float | None

    @property
    def agrees(self) -> bool:
        return self.mismatches == 0


@dataclass
class ReplayResult:
    diffs: list[SignalDiff]
    time_s: dict[str, np.ndarray]
    recorded: dict[str, np.ndarray]
    replayed: dict[str, np.ndarray]
    info: dict[str, Any]

    @property
    def agrees(self) -> bool:
        return all(d.agrees for d in self.diffs)


def overrides_from_summary(log: Path) -> tuple[int | None, int | None, str]:
    """(force_mode, probability_raw, source) from summary.json beside the log, if it has them."""
    path = log.with_name("summary.json")
    if not path.is_file():
        return None, None, "none (no summary.json beside the log)"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a readable JSON summary ({exc})") from None
    mode = data.get("force_mode") if isinstance(data, dict) else None
    prob = data.get("probability_raw") if isinstance(data, dict) else None
    if mode is None and prob is None:
        return None, None, f"none ({path} has no force_mode/probability_raw)"
    if mode is not None and mode not in MODE_NAMES:
        raise InputError(f"{path}: force_mode {mode!r}: expected one of {sorted(MODE_NAMES)}")
    if prob is not None and not (isinstance(prob, int) and -1 <= prob <= 1000):
        raise InputError(f"{path}: probability_raw {prob!r}: expected an integer -1..1000")
    return mode, prob, str(path)


def parse_tolerances(items: list[str], codec: Codec) -> dict[str, float]:
    names = {s.name for m in COMPARED_MESSAGES for s in codec.message(m).signals}
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in names:
            raise InputError(
                f"--tolerance {item!r}: expected SIGNAL=VALUE with SIGNAL one of {sorted(names)}"
            )
        try:
            out[name] = float(value)
        except ValueError:
            raise InputError(f"--tolerance {item!r}: {value!r} is not a number") from None
        if not out[name] >= 0:
            raise InputError(f"--tolerance {item!r}: must be >= 0")
    return out


def replay_frames(
    frames: FrameArrays,
    node: Any,
    codec: Codec,
    tolerances: dict[str, float],
) -> ReplayResult:
    """Feed ``frames`` (DBC IDs only, log order) to ``node``; compare its TCU frames."""
    decoded = decode_frames(frames, codec)
    if "TCU_Command" not in decoded:
        raise InputError("the log has no TCU_Command frame: nothing to replay against "
                         "(was it recorded with the TCU, not --no-tcu / --transmission at?)")
    specs = {name: codec.message(name) for name in COMPARED_MESSAGES}
    tcu_ids = {spec.frame_id for spec in codec.by_id.values() if "TCU" in spec.senders}
    command_id = specs["TCU_Command"].frame_id
    ids = frames.arbitration_id.tolist()
    times = frames.timestamp_s.tolist()
    dlcs = frames.dlc.tolist()
    data = frames.data
    replayed_raw: dict[str, list[list[int]]] = {name: [] for name in COMPARED_MESSAGES}
    replayed_time: dict[str, list[float]] = {name: [] for name in COMPARED_MESSAGES}
    by_id = {spec.frame_id: name for name, spec in specs.items()}
    fed = 0
    for i, frame_id in enumerate(ids):
        now_s = times[i]
        if frame_id == command_id:
            for msg in node.tick(now_s):
                name = by_id.get(msg.arbitration_id)
                if name is not None:
                    replayed_raw[name].append(codec.unpack_raw(specs[name], msg.data))
                    replayed_time[name].append(now_s)
        elif frame_id not in tcu_ids:
            node.on_frame(
                can.Message(timestamp=now_s, arbitration_id=frame_id, is_extended_id=False,
                            data=data[i, : dlcs[i]].tobytes()),
                now_s,
            )
            fed += 1
    log_start_s = float(times[0]) if times else 0.0
    diffs: list[SignalDiff] = []
    rec_cols: dict[str, np.ndarray] = {}
    rep_cols: dict[str, np.ndarray] = {}
    time_cols: dict[str, np.ndarray] = {}
    for name, spec in specs.items():
        recorded = decoded.get(name)
        rep_t = np.asarray(replayed_time[name])
        rep = np.asarray(replayed_raw[name], dtype=np.int64).reshape(-1, len(spec.signals))
        if recorded is None or rep_t.size == 0:
            continue
        rec_t = recorded.time_s
        # pair each recorded frame with the replayed tick at or before its time
        k = np.searchsorted(rep_t, rec_t, side="right") - 1
        valid = k >= 0
        k, rec_t = k[valid], rec_t[valid]
        for j, sig in enumerate(spec.signals):
            rec = recorded.raw[sig.name][valid] * sig.scale + sig.offset
            got = rep[k, j] * sig.scale + sig.offset
            raw_diff = np.abs(recorded.raw[sig.name][valid] - rep[k, j])
            tol = tolerances.get(sig.name, 0.0)
            bad = raw_diff > 0 if tol == 0.0 else np.abs(rec - got) > tol + 1e-12
            # times in the report count from the log's first frame (a HIL log is epoch time)
            first = float(rec_t[np.argmax(bad)] - log_start_s) if np.any(bad) else None
            r = pearson_r(rec, got) if rec.size >= 2 else float("nan")
            diffs.append(SignalDiff(
                name, sig.name, tol, int(rec.size), int(np.count_nonzero(bad)),
                float(np.max(raw_diff) * abs(sig.scale)) if rec.size else 0.0, r, first,
            ))
            rec_cols[sig.name], rep_cols[sig.name] = rec, got
            time_cols[sig.name] = rec_t - log_start_s
    info = {"frames_fed": fed, "ticks": len(replayed_time["TCU_Command"])}
    return ReplayResult(diffs, time_cols, rec_cols, rep_cols, info)


def diff_table(result: ReplayResult) -> str:
    header = f"{'signal':<20} {'max |diff|':>11} {'tolerance':>10} {'frames off':>10} " \
             f"{'first at [s]':>12} {'pearson r':>10}"
    lines = [header, "-" * len(header)]
    rows = sorted(result.diffs, key=lambda d: (d.agrees, d.message, d.signal))
    for d in rows[:TABLE_ROWS]:
        first = f"{d.first_mismatch_s:.3f}" if d.first_mismatch_s is not None else "-"
        r = f"{d.pearson_r:.6f}" if np.isfinite(d.pearson_r) else "n/a"
        lines.append(f"{d.signal:<20} {d.max_abs_diff:>11.6g} {d.tolerance:>10.4g} "
                     f"{d.mismatches:>10d} {first:>12} {r:>10}")
    return "\n".join(lines)


def plot_mismatch(path: Path, result: ReplayResult, title: str = "replay") -> Any:
    """Recorded vs replayed and their difference, per mismatching signal
    (:func:`tools.report.plots_replay.plot_mismatch`); returns the Figure."""
    # start-up: the plotting modules only when plots are drawn
    from tools.report.plots_replay import plot_mismatch as draw

    return draw(path, result, title)


@dataclass
class ReplaySetup:
    """The forced mode and fixed p of a replay, and where each came from."""

    force_mode: int
    mode_source: str
    probability_raw: int
    probability_source: str
    calibration_source: str = "shipped default"
    #: the version the log's run was made with (summary.json ``run_version``), if known
    recorded_version: str | None = None

    def describe(self) -> str:
        p = "none" if self.probability_raw < 0 else self.probability_raw / 1000
        text = (f"mode {MODE_NAMES[self.force_mode]} ({self.mode_source}), probability "
                f"{p} ({self.probability_source}), calibration {self.calibration_source}")
        if self.recorded_version is not None:
            text += f"; the log was made with cvtbench {self.recorded_version}"
        return text


def resolve_setup(log: Path, mode: str | None, probability: float | None) -> ReplaySetup:
    """``--mode`` / ``--probability`` if given, else summary.json beside the log, else auto."""
    summary_mode, summary_prob, source = overrides_from_summary(log)
    if mode is not None:
        force_mode, mode_source = MODE_CODES[mode], "--mode"
    else:
        force_mode = summary_mode or 0
        mode_source = source if summary_mode is not None else "default"
    if probability is not None:
        prob_raw, prob_source = round(probability * 1000), "--probability"
    else:
        prob_raw = -1 if summary_prob is None else summary_prob
        prob_source = source if summary_prob is not None else "default"
    return ReplaySetup(force_mode, mode_source, prob_raw, prob_source)


def recorded_summary(log: Path) -> tuple[dict[str, Any] | None, Path]:
    """The ``summary.json`` beside the log (None: no such file, or not an object)."""
    path = log.with_name("summary.json")
    if not path.is_file():
        return None, path
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a readable JSON summary ({exc})") from None
    return (data if isinstance(data, dict) else None), path


def replay_calibration(log: Path, calibration: Any = None,
                       vehicle: Any = None) -> tuple[Calibration, str]:
    """The TCU calibration of a replay and where it came from: ``calibration`` if given
    (a YAML path or a mapping of overrides), else the complete calibration the run
    wrote beside the log (``calibration.yaml``, as ``cvtbench sim`` writes it), else
    the shipped one.

    A ``calibration.yaml`` whose hash is not the one ``summary.json`` recorded
    (``run_calibration_yaml_sha256``) is used, with a warning; one the summary
    records but that is missing is named in the source (the shipped one is used).
    ``vehicle`` (a built-in name or a YAML path): the vehicle the log was made
    with, whose values (the TCU's ratio limits) go under the calibration."""
    # start-up: tools.sim.choices only when a replay runs, not for `cvtbench --help`
    from tools.sim.choices import (
        CALIBRATION_FILE,
        file_sha256,
        resolve_calibration,
        vehicle_choice,
    )

    params = vehicle_choice(vehicle)[0] if vehicle is not None else None
    if calibration is not None:
        cal, record, _ = resolve_calibration(calibration, params)
        return cal, str(record["path"] or "(overrides)")
    summary, summary_path = recorded_summary(log)
    recorded_hash = summary.get("run_calibration_yaml_sha256") if summary else None
    beside = log.with_name(CALIBRATION_FILE)
    if beside.is_file():
        cal, _, _ = resolve_calibration(beside, params)
        if isinstance(recorded_hash, str) and file_sha256(beside) != recorded_hash:
            print(f"cvtbench replay: warning: {beside} is not the file the run wrote "
                  f"({summary_path} records sha256 {recorded_hash[:12]}...)", file=sys.stderr)
        return cal, f"the run's, from {beside}"
    cal, _, _ = resolve_calibration(None, params)
    if isinstance(recorded_hash, str):
        return cal, (f"shipped default ({summary_path} records a {CALIBRATION_FILE} the run "
                     f"wrote, not found beside the log)")
    return cal, "shipped default"


def replay_node(codec: Codec, calibration: Calibration, setup: ReplaySetup,
                dbc: str | None = None) -> Any:
    """A fresh TCU for the replay; a DBC without what the TCU needs is an InputError."""
    from ecu.node import EcuNode  # start-up: the TCU's step only when a replay runs

    try:
        return EcuNode(codec, calibration, force_mode=setup.force_mode,
                       probability_raw=setup.probability_raw)
    except (KeyError, ValueError) as exc:  # the DBC lacks a message or signal the TCU needs
        raise InputError(f"{dbc or dbc_path()}: not the layout the TCU needs "
                         f"({exc.args[0] if exc.args else exc})") from None


def read_known_frames(log: Path, codec: Codec,
                      skip_bad_lines: bool = False) -> tuple[FrameArrays, LogReport]:
    """The frames of ``log`` with DBC IDs (warnings printed to stderr)."""
    frames, report = read_log(log, skip_bad_lines=skip_bad_lines)
    check_time_order(report)
    for warning in report.warnings:
        print(f"cvtbench replay: warning: {warning}", file=sys.stderr)
    return known_frames(frames, codec, report), report


def replay_log(log: Path, frames: FrameArrays, node: Any, codec: Codec,
               tolerances: dict[str, float]) -> ReplayResult:
    """:func:`replay_frames` on the frames of ``log``; errors name the log."""
    try:
        return replay_frames(frames, node, codec, tolerances)
    except InputError as exc:
        raise InputError(f"{log}: {exc}") from None


def replay_record(result: ReplayResult, report: LogReport, setup: ReplaySetup,
                  calibration: str | None, dbc: str | None) -> dict[str, Any]:
    """The content of ``replay.json``."""
    return {
        "agrees": result.agrees,
        "calibration": str(calibration) if calibration else setup.calibration_source,
        "dbc": str(dbc) if dbc else "shipped default",
        "force_mode": setup.force_mode,
        "force_mode_source": setup.mode_source,
        "probability_raw": setup.probability_raw,
        "probability_source": setup.probability_source,
        **report.as_dict(),
        **result.info,
        "signals": {
            d.signal: {
                "message": d.message, "tolerance": d.tolerance, "compared": d.compared,
                "mismatches": d.mismatches, "max_abs_diff": d.max_abs_diff,
                "pearson_r": d.pearson_r if np.isfinite(d.pearson_r) else None,
                "first_mismatch_s": d.first_mismatch_s, "agrees": d.agrees,
            }
            for d in result.diffs
        },
    }


def replay_title(record: dict[str, Any]) -> str:
    """``replay of bus.log: mode auto (default), p free (default), calibration cal``."""
    mode = MODE_NAMES.get(record.get("force_mode", 0), "?")
    raw = record.get("probability_raw", -1)
    p = "p free" if raw is None or raw < 0 else f"p = {raw / 1000:g}"
    log = Path(str(record.get("log_path") or record.get("log") or "the log")).name
    def source(key: str) -> str:
        return Path(str(record.get(key))).name  # "summary.json", "--mode", "default"

    cal = str(record.get("calibration"))
    cal = ("the run's calibration.yaml" if cal.startswith("the run's") else
           "shipped default" if cal.startswith("shipped default") else Path(cal).stem)
    return (f"replay of {log}: mode {mode} (from {source('force_mode_source')}), {p} "
            f"(from {source('probability_source')}), calibration {cal}")


def write_replay(out_dir: Path, record: dict[str, Any], result: ReplayResult,
                 plots: bool = True, inputs: list[Path] | None = None) -> list[str]:
    """``replay.json`` and, on a mismatch with matplotlib, ``replay_mismatch.png``;
    returns the names written."""
    with OutputDir(out_dir, inputs or []) as out:
        write_json(out.path("replay.json"), record)
        if not result.agrees and plots:
            try:
                import matplotlib  # noqa: F401 - optional: the [plot] extra
            except ImportError:
                print("cvtbench replay: matplotlib not installed, no plot", file=sys.stderr)
            else:
                plot_mismatch(out.path("replay_mismatch.png"), result, replay_title(record))
    return out.written


class ReplayRun:
    """A replay: the TCU rerun on a log, its frames compared with the recorded ones.

    ``agrees``   every compared signal within its tolerance;
    ``diffs``    one :class:`SignalDiff` per signal (max |diff|, mismatches, first
                 mismatch time, Pearson r);
    ``record``   exactly what ``replay.json`` holds;
    ``signals``  ``{signal: (time_s, recorded, replayed)}`` arrays;
    ``setup``    the mode, p and calibration used and where each came from;
    ``table()``  the diff table ``cvtbench replay`` prints;
    ``write(dir)`` the files of ``cvtbench replay LOG --out dir``.
    """

    def __init__(self, result: ReplayResult, record: dict[str, Any], setup: ReplaySetup,
                 inputs: list[Path]) -> None:
        self.result, self.setup, self._inputs = result, setup, inputs
        self.record = json_clean(record)

    @property
    def agrees(self) -> bool:
        return self.result.agrees

    @property
    def diffs(self) -> list[SignalDiff]:
        return self.result.diffs

    @property
    def signals(self) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        r = self.result
        return {name: (r.time_s[name], r.recorded[name], r.replayed[name]) for name in r.time_s}

    def table(self) -> str:
        return diff_table(self.result)

    def write(self, out: str | Path, plots: bool = True) -> list[str]:
        return write_replay(Path(out), self.record, self.result, plots, self._inputs)

    def __repr__(self) -> str:
        bad = [d.signal for d in self.diffs if not d.agrees]
        return (f"<ReplayRun {self.result.info['ticks']} ticks, "
                + ("all signals agree>" if not bad else f"differ: {', '.join(bad)}>"))


def replay(log: str | Path, *, calibration: Any = None, mode: str | None = None,
           probability: float | None = None, tolerances: Any = None,
           dbc: str | Path | None = None, skip_bad_lines: bool = False,
           vehicle: Any = None) -> ReplayRun:
    """Rerun the TCU on a recorded log and compare its TCU_Command / TCU_Target /
    TCU_EngineRequest frames with the recorded ones.

    Unless given, the mode, p and calibration are the run's own, from
    ``summary.json`` beside the log (``force_mode``, ``probability_raw``) and the
    ``calibration.yaml`` the run wrote beside it; ``calibration`` a YAML path or a mapping of
    overrides; ``tolerances`` ``{signal: allowed |diff|}`` in physical units or
    ``["SIGNAL=VALUE", ...]`` (default exact); ``dbc`` another DBC; ``vehicle`` the
    vehicle the log was made with (a built-in name or a YAML path: the TCU's ratio
    limits; default the run's calibration.yaml, else table1)."""
    if mode is not None and mode not in MODE_CODES:
        raise InputError(f"mode: expected one of {', '.join(MODE_CODES)}, got {mode!r}")
    if probability is not None and (isinstance(probability, bool) or not isinstance(
            probability, int | float) or not 0.0 <= probability <= 1.0):
        raise InputError(f"probability: expected a number 0..1, got {probability!r}")
    log = Path(log)
    dbc_text = None if dbc is None else str(dbc)
    codec = load_codec(dbc_text)
    cal, cal_source = replay_calibration(log, calibration, vehicle)
    setup = resolve_setup(log, mode, probability)
    setup.calibration_source = cal_source
    summary, _ = recorded_summary(log)
    if summary is not None and isinstance(summary.get("run_version"), str):
        setup.recorded_version = summary["run_version"]
    node = replay_node(codec, cal, setup, dbc_text)
    if isinstance(tolerances, dict):
        tolerances = [f"{k}={v}" for k, v in tolerances.items()]
    limits = parse_tolerances(list(tolerances or []), codec)
    frames, report = read_known_frames(log, codec, skip_bad_lines)
    result = replay_log(log, frames, node, codec, limits)
    record = replay_record(result, report, setup, None, dbc_text)
    inputs = [log] + ([Path(dbc)] if dbc is not None else []) + \
        ([Path(calibration)] if isinstance(calibration, str | Path) else
         [log.with_name("calibration.yaml")] if calibration is None else [])
    return ReplayRun(result, record, setup, inputs)
