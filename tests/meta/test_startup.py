"""Start-up: ``cvtbench --version``, ``--help``'s neighbours and a usage error load
neither numpy, numba, python-can nor the kernels (what made them take seconds).

Each call runs in a fresh interpreter, which reports the modules it loaded; no
timing here (benchmarks/startup_time.py measures it, docs/BENCHMARKS.md).
The bus commands (plant, ecu, hil, tester, bus-server) build python-can's own bus
flags into their parsers, so their usage errors load python-can (not numpy's
kernels): listed apart.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numpy", "numba", "can", "pandas", "matplotlib", "ecu.core", "plant_emulator.plant",
         "tools.sim.sil", "dask")
#: commands whose parser is python-can's bus flags (can.cli) plus their own
BUS_COMMANDS = ("plant", "ecu", "hil", "tester", "bus-server", "diag")
LIGHT_COMMANDS = ("sim", "compare", "calibrate", "sweep", "study", "replay", "analyze", "paper",
                  "a2l")

PROBE = """
import json, sys
from tools.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
print(json.dumps({"code": code, "modules": sorted(sys.modules)}), file=sys.__stderr__)
"""


def loaded(*args: str) -> tuple[int, set[str]]:
    proc = subprocess.run([sys.executable, "-c", PROBE, *args], cwd=ROOT, capture_output=True,
                          text=True, check=False, timeout=120)
    report = json.loads(proc.stderr.strip().splitlines()[-1])
    return int(report["code"] or 0), set(report["modules"])


def heavy_in(modules: set[str]) -> list[str]:
    return [m for m in HEAVY if m in modules]


@pytest.mark.parametrize("args", [("--version",), ("no-such-command",), ()])
def test_top_level_loads_nothing_heavy(args: tuple[str, ...]) -> None:
    code, modules = loaded(*args)
    assert code in (0, 2)
    assert heavy_in(modules) == []


@pytest.mark.parametrize("command", LIGHT_COMMANDS)
def test_a_usage_error_loads_nothing_heavy(command: str) -> None:
    code, modules = loaded(command, "--no-such-flag")
    assert code == 2
    assert heavy_in(modules) == []
    assert f"tools.commands.{command.replace('-', '_')}" in modules
    # only the command named is imported
    others = [m for m in modules if m.startswith("tools.commands.")
              and m != f"tools.commands.{command.replace('-', '_')}"]
    assert others == []


@pytest.mark.parametrize("command", BUS_COMMANDS)
def test_a_bus_commands_usage_error_loads_no_kernels(command: str) -> None:
    code, modules = loaded(command, "--no-such-flag")
    assert code == 2
    assert [m for m in ("numba", "ecu.core", "plant_emulator.plant", "tools.sim.sil")
            if m in modules] == []


def test_every_command_is_checked_here() -> None:
    from tools.cli import SUBCOMMANDS

    assert sorted(BUS_COMMANDS + LIGHT_COMMANDS) == sorted(SUBCOMMANDS)


def test_help_still_lists_every_command() -> None:
    proc = subprocess.run([sys.executable, "-m", "tools.cli", "--help"], cwd=ROOT,
                          capture_output=True, text=True, check=False, timeout=120)
    assert proc.returncode == 0
    for command in LIGHT_COMMANDS + BUS_COMMANDS:
        assert command in proc.stdout
