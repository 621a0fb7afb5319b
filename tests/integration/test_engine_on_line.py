"""The engine held on its line (issue #11, item 3): at a steady pedal from standstill,
wherever the target ratio has been strictly inside its range for 2 s, the engine
speed is within 50 rpm (median) and 150 rpm (95th percentile) of the blended target.

Parametrised over the built-in vehicles (``--vehicle table1``, ``overdrive``):
the TCU's ratio limits follow the vehicle's CVT.  Through ``cvtbench sim``: real
DBC frames on a virtual bus, the engine on the TCU's torque request.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cvtbase.csvio import read_columns
from plant_emulator.params import BUILTIN_VEHICLE_FILES, load_vehicle_params

PEDALS = (20, 35, 50, 65)
#: sporty and economy: p fixed at the line (and the classifier forced to agree)
MODES = {"sporty": ("--mode", "sporty", "--probability", "1"),
         "economy": ("--mode", "economy", "--probability", "0")}
HOLD_S = 2.0
DT_S = 0.01
COLUMNS = ("time_s", "engine_speed_rpm", "target_engine_speed_rpm", "target_ratio",
           "vehicle_speed_kmh", "tcu_state")


#: the built-in vehicles, by name (``--vehicle NAME``)
VEHICLES = tuple(sorted(BUILTIN_VEHICLE_FILES))


def _pedal_csv(tmp: Path, pedal: int) -> Path:
    path = tmp / f"pedal_{pedal}.csv"
    path.write_text(f"time_s,pedal_pct\n0,0\n1,0\n1.01,{pedal}\n40,{pedal}\n", encoding="utf-8")
    return path


def held_inside(target_ratio: np.ndarray, lo: float, hi: float, hold_s: float = HOLD_S,
                dt_s: float = DT_S) -> np.ndarray:
    """Samples where the target ratio has been strictly inside ``(lo, hi)`` for the
    last ``hold_s`` (this sample included)."""
    inside = (target_ratio > lo + 0.0015) & (target_ratio < hi - 0.0015)
    need = int(round(hold_s / dt_s))
    run = np.zeros(inside.size, dtype=np.int64)
    count = 0
    for k, flag in enumerate(inside):
        count = count + 1 if flag else 0
        run[k] = count
    return run > need


def line_errors(out: Path, lo: float, hi: float) -> np.ndarray:
    cols = read_columns(out / "signals.csv", COLUMNS)
    mask = held_inside(cols["target_ratio"], lo, hi) & (cols["tcu_state"] == 1)
    return np.abs(cols["engine_speed_rpm"] - cols["target_engine_speed_rpm"])[mask]


@pytest.fixture(scope="module")
def tmp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("on_line")


@pytest.mark.slow  # a long run: its own CI step (-m slow)
@pytest.mark.parametrize("vehicle", VEHICLES)
@pytest.mark.parametrize("mode", sorted(MODES))
@pytest.mark.parametrize("pedal", PEDALS)
def test_engine_within_50_rpm_of_the_line_where_the_ratio_is_free(
        sim_run: Any, tmp: Path, vehicle: str, mode: str, pedal: int) -> None:
    cvt = load_vehicle_params(vehicle).cvt
    out, _ = sim_run("--pedal", str(_pedal_csv(tmp, pedal)), *MODES[mode],
                     "--vehicle", vehicle)
    errors = line_errors(out, cvt.ratio_min, cvt.ratio_max)
    if errors.size == 0:
        pytest.skip(f"the target ratio is never inside its range for {HOLD_S} s "
                    f"({vehicle}, {mode}, {pedal} %)")
    assert np.median(errors) <= 50.0, np.median(errors)
    assert np.percentile(errors, 95) <= 150.0, np.percentile(errors, 95)


def test_the_free_ratio_windows_are_found() -> None:
    ratio = np.array([0.974] * 50 + [1.5] * 300 + [0.974] * 10 + [1.2] * 100)
    mask = held_inside(ratio, 0.974, 4.714)
    assert np.count_nonzero(mask) == 300 - 200 and mask[50 + 200] and not mask[50 + 199]
