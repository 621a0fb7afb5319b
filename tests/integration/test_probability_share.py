"""p as the driver's proportion (issue #11, item 4): a mixed driver, sporty episodes
a known share of the time, through ``cvtbench sim`` (real frames on a virtual bus).

After a few horizons p stays within 0.1 of the share of SPORTY in the drive modes
the classifier reported (the DriveMode the TCU sent), for a mostly-economy and a
mostly-sporty driver: the blend sits between the lines, where the driver is.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cvtbase.csvio import read_columns
from ecu.calibration import load_calibration

HORIZON_S = load_calibration().probability.horizon_ms / 1000.0
PERIOD_S = 40.0
SPORTY, ECONOMY = 2, 1


def mixed_driver(path: Path, sporty_s: float, duration_s: float) -> Path:
    """Every PERIOD_S: ``sporty_s`` at 90 % pedal (> 80 %: SPORTY), the rest a steady
    30 % (within 10 .. 80 %, no change: ECONOMY once the 3 s window is clean)."""
    rows = ["time_s,pedal_pct"]
    t = 0.0
    while t < duration_s:
        rows += [f"{t:.2f},90", f"{t + sporty_s - 0.01:.2f},90", f"{t + sporty_s:.2f},30",
                 f"{t + PERIOD_S - 0.01:.2f},30"]
        t += PERIOD_S
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return path


@pytest.mark.slow  # a long run: its own CI step (-m slow)
@pytest.mark.parametrize("sporty_s", [6.0, 24.0])
def test_p_settles_within_0_1_of_the_share_of_sporty(sim_run: Any, tmp_path_factory: Any,
                                                     sporty_s: float) -> None:
    duration = 4 * HORIZON_S + 2 * PERIOD_S
    csv = mixed_driver(tmp_path_factory.mktemp("mixed") / "mixed.csv", sporty_s, duration)
    out, _ = sim_run("--pedal", str(csv), "--duration", f"{duration:g}")
    cols = read_columns(out / "signals.csv", ("time_s", "drive_mode", "target_probability"))
    t, mode, p = cols["time_s"], cols["drive_mode"], cols["target_probability"]
    classified = mode != 0
    share = np.count_nonzero(mode == SPORTY) / np.count_nonzero(classified)
    assert 0.1 < share < 0.9  # a mixed driver indeed
    settled = t >= 3 * HORIZON_S
    assert np.max(np.abs(p[settled] - share)) <= 0.1, (share, p[settled].min(), p[settled].max())
    # and p did move from the prior to get there
    assert abs(p[0] - share) > 0.1 or abs(p[np.argmax(t >= HORIZON_S)] - p[0]) > 0.01
