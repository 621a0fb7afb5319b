"""tools.sim.warm: the loop's kernels compiled ahead, the TCU's and the plant's side by side."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tools.sim import warm

ROOT = Path(__file__).resolve().parents[3]


def test_nothing_is_compiled_again_once_the_cache_holds_the_kernels() -> None:
    from cvtbase import jit

    if not jit.COMPILED:
        pytest.skip("numba is disabled: there is nothing to compile")
    warm.warm_kernels()  # the test session did it already; here at most once more
    assert not warm.kernels_missing()
    assert warm.warm_kernels() is None


def test_an_unknown_group_is_refused() -> None:
    with pytest.raises(ValueError, match="tcu, plant"):
        warm._compile_group("gearbox")


@pytest.mark.slow  # compiles every kernel of a fresh copy of the tree (~20 s of CPU)
def test_a_fresh_tree_is_compiled_once_then_found_in_the_cache(tmp_path: Path) -> None:
    tree = tmp_path / "tree"
    for package in ("cvtbase", "dbc", "ecu", "plant_emulator", "tools"):
        shutil.copytree(ROOT / package, tree / package,
                        ignore=shutil.ignore_patterns("__pycache__"))
    env = {**os.environ, "PYTHONPATH": str(tree)}
    env.pop("NUMBA_DISABLE_JIT", None)

    def run(*args: str) -> str:
        done = subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True,
                              text=True, timeout=600)
        assert done.returncode == 0, done.stderr
        return done.stdout

    check = "from tools.sim.warm import kernels_missing; print(kernels_missing())"
    assert run("-c", check).strip() == "True"
    assert "compiled the TCU's and the plant's kernels in" in run("-m", "tools.sim.warm")
    assert run("-c", check).strip() == "False"
    assert "already" in run("-m", "tools.sim.warm")
    assert list((tree / "ecu").rglob("*.nbi")) and list((tree / "plant_emulator").rglob("*.nbi"))
