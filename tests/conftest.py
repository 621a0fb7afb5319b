"""Shared fixtures. Closed-loop runs are cached per session: they are deterministic."""

from __future__ import annotations

import gc
import json
from pathlib import Path
from typing import Any

import can
import pytest


@pytest.fixture(autouse=True)
def _no_bus_left_open() -> Any:
    """Fail a test that leaves a python-can bus open (as python-can's own suite does)."""
    yield
    gc.collect()
    open_buses = [
        obj for obj in gc.get_objects()
        if isinstance(obj, can.BusABC) and not getattr(obj, "_is_shutdown", True)
    ]
    for bus in open_buses:
        bus.shutdown()
    assert not open_buses, f"test left {len(open_buses)} bus(es) open"


@pytest.fixture(scope="session")
def sim_run(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """``sim_run(*args) -> (dir, summary)``: run ``cvtbench sim`` once per argument set."""
    from tools.cli import main

    cache: dict[tuple[str, ...], tuple[Path, dict[str, Any]]] = {}

    def run(*args: str) -> tuple[Path, dict[str, Any]]:
        if args not in cache:
            out = tmp_path_factory.mktemp("sim")
            code = main(["sim", "--out", str(out), "--no-plots", "--quiet", *args])
            assert code == 0, f"cvtbench sim {' '.join(args)} exited {code}"
            cache[args] = (out, json.loads((out / "summary.json").read_text()))
        return cache[args]

    return run
