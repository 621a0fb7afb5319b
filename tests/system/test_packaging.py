"""An installed cvtbench finds its data (DBC, vehicle, calibration, cycles) without a checkout."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(ROOT)],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    return next(out.glob("cvtbench-*.whl"))


def test_wheel_carries_the_dbc_vehicle_calibration_and_cycles(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    for needed in ("dbc/cvtbench.dbc", "plant_emulator/vehicle_table1.yaml",
                   "ecu/calibration_default.yaml", "plant_emulator/cycles/manhattan_bus.csv",
                   "plant_emulator/cycles/README.md", "tools/cli.py", "cvtbench/__init__.py"):
        assert needed in names, needed


def test_installed_package_loads_its_dbc_outside_the_checkout(wheel: Path, tmp_path: Path) -> None:
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(target), str(wheel)], check=True, timeout=300)
    code = (
        "import dbc, ecu.calibration as c, plant_emulator.params as p, tools.sim.scenario as s;"
        "print(dbc.dbc_path()); dbc.load_database(); c.load_calibration(); "
        "p.load_vehicle_params(); print(sorted(s.builtin_cycles()));"
        "import cvtbench; print(cvtbench.__file__, cvtbench.__version__, cvtbench.cycles())"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                            text=True, env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"},
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert str(target) in result.stdout.splitlines()[0]
    assert "manhattan_bus" in result.stdout
    api = result.stdout.splitlines()[2]
    assert api.startswith(str(target / "cvtbench")) and "manhattan_bus" in api, api
