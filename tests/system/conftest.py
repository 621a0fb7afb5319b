"""Fixtures shared by the system tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from tools.rt.procs import python_module, start, stop, wait_for_output


@pytest.fixture
def remote_bus(tmp_path: Path):  # type: ignore[no-untyped-def]
    """A ``cvtbench bus-server`` on a free loopback port; yields its ws:// URL."""
    server = start("bus-server", python_module("tools.cli", "bus-server", "--port", "0",
                                         "--rt-priority", "10"),
                   tmp_path, capture_stdout=True)
    line = wait_for_output(server, "serving", 20)
    yield line.split(" on ", 1)[1].split()[0]
    stop(server)
