"""One closed-loop run of ``cvtbench sim`` into its output folder.

:func:`run_closed_loop` warms the compiled kernels up on a short run of
copies (so ``real_time_factor`` is the loop's own), runs the SIL
(:func:`tools.sim.sil.run_sil`) recording ``bus.log``, and writes
``signals.csv``, ``summary.json``, with a cycle ``cannot_follow.csv``, and
with matplotlib ``overview.png`` and ``tracking.png`` (see docs/OUTPUTS.md).
"""

from __future__ import annotations

import copy
import dataclasses
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tools.report.outputs import OutputDir, write_json

if TYPE_CHECKING:
    from ecu.calibration import Calibration
    from plant_emulator.params import VehicleParams


def run_closed_loop(
    params: VehicleParams,
    driver: Any,
    cycle: Any,
    calibration: Calibration | None,
    config: Any,
    out_dir: Path,
    frame_filter: Any = None,
    progress: Callable[[float], None] | None = None,
    plots: bool = True,
    vehicle: str | Path | None = None,
    calibration_file: str | Path | None = None,
) -> dict[str, Any]:
    """Run and write everything; returns the summary (with ``wall_time_s``).
    ``vehicle`` and ``calibration_file`` (the files given, None: the shipped ones)
    only name the run in the plots' titles."""
    from tools.sim.sil import run_sil
    from tools.sim.summary import (
        cannot_follow_intervals,
        sil_summary,
        write_cannot_follow_csv,
        write_signals_csv,
    )

    with OutputDir(out_dir) as out:
        # load the compiled kernels (numba's cache) outside the timed run: a 0.5 s run
        # on copies, so summary.json's real_time_factor is the loop's own
        run_sil(params, copy.deepcopy(driver), calibration,
                dataclasses.replace(config, duration_s=0.5, record_signals=False))
        wall_start = time.perf_counter()
        result = run_sil(
            params,
            driver,
            calibration,
            config,
            log_path=out.path("bus.log"),
            progress=progress,
            frame_filter=frame_filter,
        )
        wall_s = time.perf_counter() - wall_start
        summary = sil_summary(result, params, cycle)
        summary["force_mode"] = config.force_mode
        summary["probability_raw"] = config.probability_raw
        summary["wall_time_s"] = wall_s
        summary["real_time_factor"] = summary["duration_s"] / wall_s if wall_s > 0 else None
        write_signals_csv(out.path("signals.csv"), result.columns)
        if cycle is not None:
            intervals = cannot_follow_intervals(result.columns, cycle,
                                                params.driver.full_pedal_pct)
            write_cannot_follow_csv(out.path("cannot_follow.csv"), intervals)
            summary["cannot_follow_intervals"] = len(intervals)
        write_json(out.path("summary.json"), summary)
        if plots:
            info = run_info(driver, config, frame_filter, vehicle, calibration_file)
            _plots(out, result, result.tcu is not None, info,
                   ratio_limits(params, calibration, config))
    return summary


def run_info(driver: Any, config: Any, frame_filter: Any, vehicle: str | Path | None,
             calibration_file: str | Path | None) -> Any:
    """What the plots' titles say about this run (:class:`tools.report.plots_style.RunInfo`)."""
    from plant_emulator.params import default_vehicle_path
    from tools.report.plots_style import MODE_NAMES, RunInfo, faults_of, name_of

    source = getattr(driver, "source", None)
    cycle = hasattr(driver, "speed_kmh")
    use_tcu = config.use_tcu and config.transmission == "cvt"
    return RunInfo(
        command="sim",
        cycle=name_of(source, "(arrays)") if cycle else None,
        pedal=None if cycle else name_of(source, "(arrays)"),
        vehicle=name_of(vehicle or default_vehicle_path()),
        transmission=config.transmission,
        tcu=use_tcu,
        mode="auto" if config.force_mode == 0 else MODE_NAMES.get(config.force_mode, "?"),
        probability=None if config.probability_raw < 0 else config.probability_raw / 1000,
        faults=faults_of(frame_filter),
        calibration=name_of(calibration_file),
    )


def ratio_limits(params: Any, calibration: Any, config: Any) -> tuple[float, float] | None:
    """The ratio range drawn on the ratio panels: the TCU's (calibration ``ratio``)
    with the TCU, the CVT's own without it, none for the AT."""
    if config.transmission != "cvt":
        return None
    if config.use_tcu and calibration is not None:
        return calibration.ratio.min_raw / 1000.0, calibration.ratio.max_raw / 1000.0
    return float(params.cvt.ratio_min), float(params.cvt.ratio_max)


def _plots(out: OutputDir, result: object, use_tcu: bool, info: Any = None,
           limits: tuple[float, float] | None = None) -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print("sim: matplotlib not installed, no plots (pip install 'cvtbench[plot]')",
              file=sys.stderr)
        return
    from tools.report.plots_sim import plot_run, plot_tracking

    columns = result.columns  # type: ignore[attr-defined]
    plot_run(out.path("overview.png"), columns, use_tcu, info, limits)  # like Fig. 10
    if use_tcu:  # like one panel of Fig. 9: target vs actual, with both lines
        plot_tracking(out.path("tracking.png"), {"engine speed: target vs actual": columns},
                      info, limits)
