"""The processes that read and write no log file start without python-can's MF4
support (asammdf and pandas: most of ``import can``); the others keep it."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("asammdf")  # installed with the test extra: otherwise nothing to keep out

PROBE = ("import sys; from tools import cli; cli.build_parser({argv!r}); import can; "
         "print(sys.modules.get('asammdf') is not None, 'pandas' in sys.modules)")


def _probe(argv: list[str]) -> str:
    out = subprocess.run([sys.executable, "-c", PROBE.format(argv=argv)],
                         capture_output=True, text=True, check=True)
    return out.stdout.strip()


@pytest.mark.parametrize("command", ["ecu", "plant", "bus-server", "diag", "tester", "a2l", "hil"])
def test_a_bus_node_starts_without_asammdf(command: str) -> None:
    assert _probe([command, "--help"]) == "False False"


@pytest.mark.parametrize("argv", [["analyze", "--help"], ["replay", "--help"],
                                  ["hil", "--out", "x", "--log-format", "mf4"],
                                  ["sim", "--out", "x", "--log-format", "mf4"],
                                  ["sim", "--out", "x", "--log-format=mf4"]])
def test_a_command_with_log_files_keeps_mf4(argv: list[str]) -> None:
    assert _probe(argv) == "True True"


def test_sim_keeps_mf4_out_unless_its_log_is_mf4() -> None:
    """sim writes and reads its own bus log only: MF4 support only for an MF4 log."""
    assert _probe(["sim", "--out", "x", "--log-format", "asc"]) == "False False"
    assert _probe(["sim", "--help"]) == "False False"


def test_the_recorder_keeps_mf4_only_for_an_mf4_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    code = ("import runpy, sys; sys.argv = ['record', '--out', {out!r}, '--help']\n"
            "try:\n    runpy.run_module('tools.rt.record', run_name='__main__')\n"
            "except SystemExit:\n    pass\n"
            "print(sys.modules.get('asammdf') is not None)")
    for name, kept in (("bus.log", "False"), ("bus.mf4", "True")):
        out = subprocess.run([sys.executable, "-c", code.format(out=str(tmp_path / name))],
                             capture_output=True, text=True, check=True)
        assert out.stdout.strip().splitlines()[-1] == kept, out
