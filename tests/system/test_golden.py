"""Golden logs: every scenario of tests/golden/scenarios.py gives the bus.log and
signals.csv whose hashes are kept in tests/golden/hashes.json, compiled and
interpreted (NUMBA_DISABLE_JIT=1) alike.

The files themselves are kept gzipped beside the hashes
(tests/golden/data/<scenario>/bus.log.gz, signals.csv.gz), so a failure names
the scenario, the file and where it first differs: for signals.csv the first
time at which a signal differs, which signals, expected and actual values;
for bus.log the first differing line (and the message's differing signals).

Regenerate the hashes and the stored files after a change on purpose (and
say why in the commit):

    python -m tests.golden.scenarios --update [SCENARIO ...]

(``python -m tests.golden.scenarios`` alone reruns them and prints the first
difference of each that changed.)
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.golden.scenarios import (
    FILES,
    ROOT,
    SCENARIOS,
    differences,
    load_hashes,
    run_scenario,
    stored,
)

HASHES = load_hashes()


def test_every_scenario_has_hashes() -> None:
    assert sorted(HASHES) == sorted(SCENARIOS)


def test_the_stored_files_are_the_hashed_ones() -> None:
    """tests/golden/data/ and hashes.json in step: a failure shows a real difference."""
    for name in SCENARIOS:
        for file in FILES:
            data = stored(name, file)
            assert data is not None, f"{name}/{file}: not stored"
            assert hashlib.sha256(data).hexdigest() == HASHES[name][file], f"{name}/{file}"


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_golden(name: str, tmp_path: Path) -> None:
    got = run_scenario(name, tmp_path)
    changed = [f for f, h in HASHES[name].items() if got[f] != h]
    assert not changed, (
        f"golden scenario {name!r}: {', '.join(changed)} changed:\n  "
        + "\n  ".join(differences(name, tmp_path, HASHES[name]))
        + "\nif on purpose, run `python -m tests.golden.scenarios --update "
        f"{name}` and say why in the commit"
    )


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_golden_lockstep(name: str, tmp_path: Path) -> None:
    """The lock-step lane (``--bus lockstep``) writes the same bytes as the virtual bus."""
    got = run_scenario(name, tmp_path, ("--bus", "lockstep"))
    changed = [f for f, h in HASHES[name].items() if got[f] != h]
    assert not changed, (
        f"golden scenario {name!r} on the lock-step lane: {', '.join(changed)} differ from "
        "the virtual bus's:\n  " + "\n  ".join(differences(name, tmp_path, HASHES[name])))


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
