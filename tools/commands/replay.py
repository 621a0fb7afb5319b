"""``cvtbench replay LOG``: rerun the TCU on a recorded log and diff its outputs.

Like openpilot's ``process_replay``: a fresh :class:`ecu.node.EcuNode` (with
``--calibration``) gets every non-TCU frame of the log through
``on_frame(msg, t)`` in log order, with the log's own timestamps as the
clock, as fast as possible.  At each recorded ``TCU_Command`` frame time
``t`` it is ticked (``tick(t)``) and the signals of the ``TCU_Command`` and
``TCU_Target`` frames it sends are compared with the recorded ones.

Per signal: max absolute difference, Pearson r (eq. 3), number of
mismatching ticks and the first mismatching time.  A signal agrees when every
|difference| is within its tolerance; the default tolerance is 0 (exact, in
raw units: a log from ``cvtbench sim`` replays bit-exact since the TCU step
is integer-only and deterministic).  ``--tolerance SIGNAL=VALUE`` (physical
units) loosens one signal, e.g. for a log from a different build.

Exit 0 when every signal agrees, 1 when one does not (diff table on stdout),
2 for a user error.  Writes ``DIR/replay.json`` and, with matplotlib,
``DIR/replay_mismatch.png`` (recorded vs replayed of the mismatching signals).

``--mode``/``--probability`` must be those the log was made with.  Unless
given, they come from ``summary.json`` beside the log (keys ``force_mode``
and ``probability_raw``, as ``cvtbench sim`` records them); otherwise
``auto`` and no fixed p.  The source is printed.

Frames with IDs unknown to the DBC are skipped and counted (so the replayed
TCU's ``RxUnknownIdCount`` may differ; TCU_Status and TCU_RxErrors are not
compared).
"""

from __future__ import annotations

import argparse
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
from tools.commands.analyze import add_dbc_argument, load_codec
from tools.logio.decode import decode_frames
from tools.logio.logs import FrameArrays, known_frames, read_log
from tools.report.outputs import OutputDir, write_json
from tools.sim.scenario import probability

HELP = "rerun the TCU on a recorded log and diff its outputs against the recording"

COMPARED_MESSAGES = ("TCU_Command", "TCU_Target")
MODE_NAMES = {0: "auto", 1: "economy", 2: "sporty"}
MODE_CODES = {name: code for code, name in MODE_NAMES.items()}
#: at most this many rows in the stdout diff table
TABLE_ROWS = 20


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "replay",
        help=HELP,
        description=HELP + ". Exit 0 when every compared signal agrees within its tolerance "
        "(default exact), 1 when one does not, 2 on bad input.",
    )
    parser.add_argument("log", metavar="LOG", help="recorded bus log (candump -L .log, .asc, ...)")
    parser.add_argument("--calibration", metavar="YAML", help="TCU calibration (default: shipped)")
    parser.add_argument(
        "--out", metavar="DIR", help="output folder (default: <log stem>_replay beside LOG)"
    )
    parser.add_argument(
        "--mode", choices=tuple(MODE_CODES),
        help="forced classifier output the log was made with (default: from summary.json "
        "beside the log, else auto)",
    )
    parser.add_argument(
        "--probability", type=probability, metavar="P",
        help="fixed p the log was made with (default: from summary.json beside the log, else none)",
    )
    parser.add_argument(
        "--tolerance", action="append", default=[], metavar="SIGNAL=VALUE",
        help="allowed |recorded - replayed| of one signal, physical units (repeatable; default 0)",
    )
    parser.add_argument(
        "--skip-bad-lines", action="store_true",
        help="skip malformed log lines (counted, with a warning) instead of stopping",
    )
    add_dbc_argument(parser)
    parser.add_argument("--no-plots", action="store_true", help="do not draw the mismatch PNG")
    parser.set_defaults(handler=run)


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


def _plot(path: Path, result: ReplayResult) -> None:
    from tools.report.plots_sim import _pyplot

    bad = [d for d in result.diffs if not d.agrees]
    plt = _pyplot()
    fig, axes = plt.subplots(len(bad), 1, figsize=(11, 2.2 * len(bad)), sharex=True,
                             squeeze=False)
    for ax, d in zip(axes[:, 0], bad, strict=True):
        t = result.time_s[d.signal]
        ax.plot(t, result.recorded[d.signal], lw=0.9, label="recorded")
        ax.plot(t, result.replayed[d.signal], lw=0.9, ls="--", label="replayed")
        ax.set_ylabel(d.signal, fontsize=8)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from ecu.calibration import load_calibration
    from ecu.node import EcuNode

    codec = load_codec(args.dbc)
    log = Path(args.log)
    calibration = load_calibration(args.calibration)
    mode, prob_raw, source = overrides_from_summary(log)
    if args.mode is not None:
        mode, mode_source = MODE_CODES[args.mode], "--mode"
    else:
        mode_source = source if mode is not None else "default"
    if args.probability is not None:
        prob_raw, prob_source = round(args.probability * 1000), "--probability"
    else:
        prob_source = source if prob_raw is not None else "default"
    force_mode = mode or 0
    probability_raw = -1 if prob_raw is None else prob_raw
    try:
        node = EcuNode(codec, calibration, force_mode=force_mode, probability_raw=probability_raw)
    except (KeyError, ValueError) as exc:  # the DBC lacks a message or signal the TCU needs
        raise InputError(f"{args.dbc or dbc_path()}: not the layout the TCU needs "
                         f"({exc.args[0] if exc.args else exc})") from None
    tolerances = parse_tolerances(args.tolerance, codec)
    frames, report = read_log(log, skip_bad_lines=args.skip_bad_lines)
    for warning in report.warnings:
        print(f"cvtbench replay: warning: {warning}", file=sys.stderr)
    known = known_frames(frames, codec, report)
    print(f"replay: mode {MODE_NAMES[force_mode]} ({mode_source}), probability "
          f"{'none' if probability_raw < 0 else probability_raw / 1000} ({prob_source})")
    try:
        result = replay_frames(known, node, codec, tolerances)
    except InputError as exc:
        raise InputError(f"{log}: {exc}") from None
    out_dir = Path(args.out) if args.out else log.with_name(f"{log.stem}_replay")
    record: dict[str, Any] = {
        "agrees": result.agrees,
        "calibration": str(args.calibration) if args.calibration else "shipped default",
        "dbc": str(args.dbc) if args.dbc else "shipped default",
        "force_mode": force_mode,
        "force_mode_source": mode_source,
        "probability_raw": probability_raw,
        "probability_source": prob_source,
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
    with OutputDir(out_dir) as out:
        write_json(out.path("replay.json"), record)
        if not result.agrees and not args.no_plots:
            try:
                import matplotlib  # noqa: F401
            except ImportError:
                print("cvtbench replay: matplotlib not installed, no plot", file=sys.stderr)
            else:
                _plot(out.path("replay_mismatch.png"), result)
    print(diff_table(result))
    if result.agrees:
        print(f"replay: {result.info['ticks']} ticks, all {len(result.diffs)} signals agree "
              f"-> {out_dir}")
        return 0
    bad = [d.signal for d in result.diffs if not d.agrees]
    print(f"replay: {result.info['ticks']} ticks, {len(bad)} signal(s) differ: {', '.join(bad)} "
          f"-> {out_dir}")
    return 1
