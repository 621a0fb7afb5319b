"""Memory flat in simulated time: a 20-minute ``cvtbench sim`` run's peak resident
set within 1.5x of a 2-minute run's of the same drive (each in its own process, its
peak from ``os.wait4``), on both lanes.  Before the samples were streamed to disk a 1 h run peaked
at 2.9x a 2 min one (779 against 270 MB, docs/BENCHMARKS.md)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def peak_rss_mb(out: Path, duration_s: float, bus: str = "virtual") -> float:
    proc = subprocess.Popen([sys.executable, "-m", "tools.cli", "sim", "--out", str(out),
                             "--no-plots", "--quiet", "--duration", f"{duration_s:g}",
                             "--bus", bus],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    err = proc.stderr.read().decode() if proc.stderr is not None else ""
    assert os.waitstatus_to_exitcode(status) == 0, err
    assert (out / "signals.csv").stat().st_size > 0
    return usage.ru_maxrss / 1024.0


@pytest.mark.slow
@pytest.mark.parametrize("bus", ["virtual", "lockstep"])
def test_peak_memory_does_not_grow_with_the_run(bus: str, tmp_path: Path) -> None:
    peak_rss_mb(tmp_path / "warm", 1.0, bus)  # the kernels compiled, not measured
    short = peak_rss_mb(tmp_path / "short", 120.0, bus)
    long = peak_rss_mb(tmp_path / "long", 1200.0, bus)
    assert long <= 1.5 * short, f"peak RSS {long:.0f} MB at 1200 s, {short:.0f} MB at 120 s"
