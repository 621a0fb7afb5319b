"""Every fault syntax the documents show is the one the CLI takes: each ``--fault``
example of docs/*.md and README.md, and each row of docs/FAULTS.md's table (its
placeholders filled in), goes through the parser ``sim``, ``hil`` and ``plant``
use; a few run through a short ``sim``."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tools.cli import main
from tools.sim.faults import parse_fault

ROOT = Path(__file__).resolve().parents[2]
DOCS = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
#: a placeholder of the documents' templates and a value for it
FILL = [("START", "1"), ("END", "2"), ("MESSAGE.SIGNAL=X[,SIGNAL=Y...]",
                                         "PLANT_Driver.PedalPosition=10"),
        ("SIGNAL=X", "OutputSpeed=100"), ("SIGNAL=F", "OutputSpeed=0.6"), ("SIGNAL", "OutputSpeed"),
        ("RATIO", "1.5"),
        ("P", "0.2"), ("MS", "50"), ("HZ", "100"), ("S", "0.5")]
TEMPLATE_WORDS = ("KIND", "[:ARG]", "...")


def _examples() -> list[tuple[str, str]]:
    """(file, fault text) of every ``--fault TEXT`` in the documents."""
    out = []
    for path in DOCS:
        for match in re.finditer(r"--fault[= ]+['\"]?([^\s'\"`|]+)", path.read_text()):
            text = match.group(1).rstrip(",;)")
            if text.endswith(".") and not text.endswith("..."):
                text = text[:-1]  # the sentence's full stop
            out.append((path.name, text))
    return out


def _filled(text: str) -> str:
    for word, value in FILL:
        text = re.sub(rf"(?<![A-Za-z_]){re.escape(word)}(?![A-Za-z_])", value, text)
    return text


def _table_rows() -> list[str]:
    text = (ROOT / "docs" / "FAULTS.md").read_text()
    rows = []
    for line in text.splitlines():
        if line.startswith("| `"):
            rows += re.findall(r"`([a-z]+@START-END[^`]*)`", line.split("|")[1])
    return rows


EXAMPLES = _examples()
ROWS = _table_rows()


def test_the_documents_show_faults() -> None:
    assert len(EXAMPLES) >= 5 and len(ROWS) >= 12, (EXAMPLES, ROWS)


@pytest.mark.parametrize(("doc", "text"), EXAMPLES, ids=[f"{d}:{t}" for d, t in EXAMPLES])
def test_every_fault_example_parses(doc: str, text: str) -> None:
    if any(word in text for word in TEMPLATE_WORDS):
        assert text.startswith(("KIND@START-END", "spoof@START-END")), text
        return
    parse_fault(_filled(text), f"{doc} --fault")


@pytest.mark.parametrize("row", ROWS)
def test_every_row_of_the_fault_table_parses(row: str) -> None:
    parse_fault(_filled(row), "docs/FAULTS.md")


@pytest.mark.parametrize("text", ["drop@0.5-1.5:0.2", "spoof@0.5-1.5:1.5", "silence@0.5-1"])
def test_documented_faults_run_in_a_short_sim(tmp_path: Path, text: str) -> None:
    assert any(text.split("@")[0] == row.split("@")[0] for row in ROWS)
    assert main(["sim", "--out", str(tmp_path / "run"), "--duration", "2", "--fault", text,
                 "--no-plots", "--no-csv", "--no-log"]) == 0
