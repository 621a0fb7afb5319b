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
) -> dict[str, Any]:
    """Run and write everything; returns the summary (with ``wall_time_s``)."""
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
            _plots(out, result, config.use_tcu, params, calibration)
    return summary


def _plots(out: OutputDir, result: object, use_tcu: bool, params: Any = None,
           calibration: Any = None) -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print("sim: matplotlib not installed, no plots (pip install 'cvtbench[plot]')",
              file=sys.stderr)
        return
    from tools.report.plots_sim import plot_run, plot_tracking

    columns = result.columns  # type: ignore[attr-defined]
    plot_run(out.path("overview.png"), columns, use_tcu)  # like Fig. 10
    if use_tcu:  # like one panel of Fig. 9: target vs actual, with both lines
        plot_tracking(out.path("tracking.png"), {"engine speed: target vs actual": columns})
    if use_tcu and params is not None and calibration is not None:  # like Fig. 9's map
        import numpy as np

        from plant_emulator.engine import Engine
        from tools.report.plots_sweep import plot_engine_map

        driving = (columns["vehicle_speed_kmh"] >= 5.0) & (columns["pedal_pct"] > 1.0)
        p = float(np.median(columns["target_probability"][driving])) if driving.any() else 0.5
        plot_engine_map(out.path("engine_map.png"), Engine(params.engine), calibration.lines,
                        calibration.engine_request.power_max_10w / 100.0,
                        {round(p, 2): {name: columns[name][driving] for name in
                                       ("engine_speed_rpm", "engine_torque_nm")}})
