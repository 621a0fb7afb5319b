"""Golden logs: every scenario of tests/golden/scenarios.py gives the bus.log and
signals.csv whose hashes are kept in tests/golden/hashes.json, compiled and
interpreted (NUMBA_DISABLE_JIT=1) alike. A failure names the scenario and file."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.golden.scenarios import ROOT, SCENARIOS, load_hashes, run_scenario

HASHES = load_hashes()


def test_every_scenario_has_hashes() -> None:
    assert sorted(HASHES) == sorted(SCENARIOS)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_golden(name: str, tmp_path: Path) -> None:
    got = run_scenario(name, tmp_path)
    changed = [f for f, h in HASHES[name].items() if got[f] != h]
    assert not changed, (
        f"golden scenario {name!r}: {', '.join(changed)} changed; if on purpose, "
        "run `python -m tests.golden.scenarios --update` and say why in the commit"
    )


@pytest.mark.slow  # a long run: its own CI step (-m slow)
@pytest.mark.parametrize("name", ["faults_cbd", "pedal_tip_in_auto"])
def test_golden_interpreted(name: str) -> None:
    """The same source run as plain Python gives the same bytes."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    proc = subprocess.run(
        [sys.executable, "-m", "tests.golden.scenarios", name],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f"{name:24s} same" in proc.stdout
