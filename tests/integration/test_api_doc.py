"""docs/API.md (and the README's example) runs as written, and its first run gives the
summary ``cvtbench sim`` gives for the same arguments."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

from tools.cli import main

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "API.md"
#: the summary keys that differ between two identical runs: how long they took,
#: and how they were started (the call or the command line)
DIFFERS = ("wall_time_s", "real_time_factor", "run_command")
#: the command line of the doc's first ``simulate`` call
CLI_ARGS = ["--cycle", "cbd_bus", "--duration", "40", "--probability", "0.5",
            "--fault", "drop@5-12:0.2"]


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```$", text, flags=re.S | re.M)


def comparable(summary: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in summary.items() if k not in DIFFERS}


def run_blocks(folder: Path, blocks: list[str]) -> dict[str, Any]:
    """Run the doc's ``blocks`` in order, in ``folder``, as a notebook would; its namespace."""
    namespace: dict[str, Any] = {"__name__": "__notebook__"}
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(folder)
        for number, block in enumerate(blocks, 1):
            try:
                exec(compile(block, f"{DOC.name} block {number}", "exec"), namespace)
            except Exception as exc:  # noqa: BLE001 - name the block that failed
                raise AssertionError(f"docs/API.md block {number} failed: "
                                     f"{type(exc).__name__}: {exc}\n{block}") from exc
    return namespace


@pytest.fixture(scope="module")
def doc_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """Every block of the doc (the slow step: a sweep, a comparison, a replay)."""
    folder = tmp_path_factory.mktemp("notebook")
    blocks = python_blocks(DOC.read_text(encoding="utf-8"))
    assert len(blocks) >= 8
    return folder, run_blocks(folder, blocks)


@pytest.fixture(scope="module")
def doc_first_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """The doc's blocks up to the one that writes its first run's files (``out/cbd``)."""
    folder = tmp_path_factory.mktemp("notebook_first")
    blocks = python_blocks(DOC.read_text(encoding="utf-8"))
    last = next(i for i, block in enumerate(blocks) if 'run.write("out/cbd"' in block)
    return folder, run_blocks(folder, blocks[:last + 1])


@pytest.mark.slow  # a long run: its own CI step (-m slow)
def test_every_block_of_the_doc_runs(doc_run: tuple[Path, dict[str, Any]]) -> None:
    folder, ns = doc_run
    assert ns["again"].agrees
    assert (folder / "out" / "cbd" / "summary.json").is_file()
    assert (folder / "out" / "compare" / "compare.json").is_file()
    # the plain map, then p = 0 and 1 in each control mode (sweep's default: both)
    assert [(row["control"], row["probability"]) for row in ns["trade"].rows] == [
        ("-", None), ("coordinated", 0.0), ("coordinated", 1.0), ("ratio-only", 0.0),
        ("ratio-only", 1.0)]


def test_the_doc_run_gives_the_summary_and_files_of_cvtbench_sim(
        doc_first_run: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    folder, ns = doc_first_run
    run = ns["run"]
    assert run.summary["run_command"] == (
        "cvtbench.simulate(cycle='cbd_bus', probability=0.5, faults=['drop@5-12:0.2'], "
        "duration=40)")
    cli = tmp_path / "cli"
    assert main(["sim", "--out", str(cli), "--no-plots", "--quiet", *CLI_ARGS]) == 0
    from_cli = json.loads((cli / "summary.json").read_text())
    assert from_cli["run_command"] == "cvtbench " + " ".join(
        ["sim", "--out", str(cli), "--no-plots", "--quiet", *CLI_ARGS])
    assert comparable(run.summary) == comparable(from_cli)
    # and what the doc's run wrote is what summary.json and the files of the command hold
    api = folder / "out" / "cbd"
    assert json.loads((api / "summary.json").read_text()) == run.summary
    for name in ("bus.log", "signals.csv", "cannot_follow.csv", "calibration.yaml"):
        assert (api / name).read_bytes() == (cli / name).read_bytes(), name


def test_the_readme_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocks = python_blocks((ROOT / "README.md").read_text(encoding="utf-8"))
    assert len(blocks) == 1
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, Any] = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    assert (tmp_path / "out" / "cbd" / "overview.png").is_file()
    assert namespace["run"].summary["run_drive_name"] == "cbd_bus"
