"""``cvtbench calibrate``: derive the TCU target lines and write the calibration.

The two target lines come from the plant's engine and fuel maps
(:mod:`ecu.lines`); everything else in the calibration is the controller
choice in :data:`CONTROL_CALIBRATION` below (or taken from ``--base``).  The
shipped ``ecu/calibration_default.yaml`` is this command's output for the
shipped vehicle::

    cvtbench calibrate --out ecu/calibration_default.yaml --plot fig8.png
"""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from cvtbase.config import build_dataclass, dataclass_to_dict, read_yaml
from cvtbase.errors import InputError
from ecu.calibration import Calibration, TargetLines
from ecu.lines import SPORTY_TORQUE_FRACTION, DerivedLines, derive_lines

#: Controller choices (raw units of the DBC; ms are multiples of the 10 ms step).
CONTROL_CALIBRATION: dict[str, dict[str, int]] = {
    "classifier": {  # the paper, Sec. III
        "window_ms": 3000,
        "rise_threshold_raw": 200,  # 20 %-points ...
        "rise_time_ms": 800,  # ... within 0.8 s
        "sporty_pedal_above_raw": 800,  # above 80 %
        "economy_pedal_min_raw": 100,  # 10 % .. 80 %
        "economy_pedal_max_raw": 800,
        "economy_max_change_raw": 100,  # 10 %-points over the window
        "dwell_ms": 3000,  # next selection at least 3 s later
    },
    "probability": {
        "time_constant_ms": 1500,  # p moves 63 % of the way in 1.5 s: 3 s ~ 86 %
        "initial_raw": 500,  # no mode yet: half way between the lines
    },
    "ratio": {
        "min_raw": 974,  # AT range, paper Sec. II
        "max_raw": 4714,
        "rate_limit_raw_per_step": 30,  # command: 3.0 /s, the CVT actuator limit of the plant
        "target_rate_limit_raw_per_step": 20,  # set-point: 2.0 /s, headroom for lead and PI
        "initial_raw": 4714,  # a CVT rests at the launch ratio
        "launch_raw": 4714,
        "launch_output_speed_raw": 200,  # 50 rpm (~0.7 km/h): below it, launch ratio
    },
    "pi": {
        "kp_q8": 128,  # Kp 0.5: the lead does the ramps; P only trims (closed loop ~ 67 ms)
        "ki_q16_per_step": 1311,  # Ki 2 /s (1311 / 65536 per 10 ms): removes the offset in ~0.5 s
        "integral_limit_raw": 500,  # the I term corrects at most 0.5 of ratio
        "lead_steps": 5,  # lead over half the actuator lag (0.05 s of 0.10 s): more amplifies ratio noise
    },
    "states": {
        "degraded_hold_ms": 500,  # hold the last command through short bus loss
        "recovery_qualification_ms": 400,  # 0.4 s (~9 supervision timeouts) of clean inputs
        "safe_ratio_raw": 2341,  # the AT's 2nd gear: launches through the converter
    },
}

HEADER = """\
# TCU calibration, written by `cvtbench calibrate` (do not edit by hand:
# change the vehicle or tools/commands/calibrate.py and regenerate).
# Lines: engine speed (rpm) over pedal (raw 0.1 %), from the engine maps of
# {vehicle}: sporty = lowest speed with the requested power P = pedal x rated
# power at <= {fraction:g} of full-load torque; economy = least fuel rate for P;
# both made feasible (idle..governor, monotone, <= 300 rpm per 5 % pedal).
"""


def add_subparser(sub: Any) -> None:
    parser = sub.add_parser(
        "calibrate",
        help="derive the target lines from the engine maps and write a TCU calibration",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument("--vehicle", metavar="YAML", help="vehicle parameters (default: shipped)")
    parser.add_argument("--out", metavar="YAML", default="calibration.yaml",
                        help="calibration to write (default: calibration.yaml)")
    parser.add_argument("--base", metavar="YAML",
                        help="take the non-line calibration from this file")
    parser.add_argument("--plot", metavar="PNG", help="also draw the lines like the paper's Fig. 8")
    parser.set_defaults(handler=run)


def build_calibration(lines: DerivedLines, control: dict[str, Any]) -> Calibration:
    data = dict(control)
    data["lines"] = {
        "pedal_breakpoints_raw": list(lines.pedal_raw),
        "sporty_engine_speed_rpm": list(lines.sporty_rpm),
        "economy_engine_speed_rpm": list(lines.economy_rpm),
    }
    return build_dataclass(data, Calibration, "calibration")


def calibration_yaml(cal: Calibration, vehicle_name: str, fraction: float) -> str:
    """The calibration as YAML: one group per block, tables on one line each."""
    data = dataclass_to_dict(cal)
    out = [HEADER.format(vehicle=vehicle_name, fraction=fraction)]
    for group in ("lines", "classifier", "probability", "ratio", "pi", "states"):
        out.append(f"{group}:\n")
        for key, value in data[group].items():
            text = yaml.safe_dump(value, default_flow_style=True, width=1000).strip()
            text = text.removesuffix("\n...").strip()
            out.append(f"  {key}: {text}\n")
    return "".join(out)


def write_atomic(path: Path, text: str, before_replace: Callable[[], None] | None = None) -> None:
    """Write ``text`` to ``path`` through a temporary file beside it.

    ``before_replace`` (other outputs of the run) is called once the text is
    written; if anything fails, ``path`` keeps whatever it had before.
    """
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected a calibration file to write")
    folder = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=folder)
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        if before_replace is not None:
            before_replace()
        os.replace(tmp, path)
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror})") from None
    finally:
        Path(tmp).unlink(missing_ok=True)


def calibrate(vehicle: str | None, out: Path, base: str | None = None,
              plot: Path | None = None) -> Calibration:
    """Derive, write ``out`` (and ``plot``); return the calibration."""
    from plant_emulator.engine import Engine
    from plant_emulator.params import default_vehicle_path, load_vehicle_params

    params = load_vehicle_params(vehicle)
    lines = derive_lines(Engine(params.engine))
    control: dict[str, Any] = CONTROL_CALIBRATION
    if base is not None:
        base_data = read_yaml(base)
        if not isinstance(base_data, dict):
            raise InputError(f"{base}: expected a calibration mapping")
        control = {k: v for k, v in base_data.items() if k != "lines"}
        build_dataclass({**control, "lines": _lines_dict(lines)}, Calibration, str(base))
    cal = build_calibration(lines, control)
    vehicle_name = Path(vehicle).name if vehicle else default_vehicle_path().name

    def draw_plot() -> None:
        if plot is None:
            return
        from tools.report.plots_calibration import plot_fig8

        try:
            plot_fig8(lines, plot)
        except OSError as exc:
            raise InputError(f"{plot}: cannot write the plot ({exc.strerror})") from None

    # the calibration is moved into place only once the plot is written
    write_atomic(out, calibration_yaml(cal, vehicle_name, SPORTY_TORQUE_FRACTION), draw_plot)
    return cal


def _lines_dict(lines: DerivedLines) -> dict[str, list[int]]:
    return dataclass_to_dict(TargetLines(lines.pedal_raw, lines.sporty_rpm, lines.economy_rpm))


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    plot = Path(args.plot) if args.plot else None
    calibrate(args.vehicle, out, args.base, plot)
    print(f"wrote {out}" + (f" and {plot}" if plot else ""))
    return 0
