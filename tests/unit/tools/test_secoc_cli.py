"""``--secoc-key``: a bad key file is one line and exit 2, naming the file, on every node."""

from __future__ import annotations

from pathlib import Path

import pytest

from tools.cli import main


@pytest.mark.parametrize("command", ["sim", "ecu", "plant", "hil"])
def test_a_bad_key_file_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                               command: str) -> None:
    bad = tmp_path / "secoc.key"
    bad.write_text("not a key\n")
    out = tmp_path / "out"
    argv = [command, "--secoc-key", str(bad), "--duration", "1"]
    if command in ("sim", "hil"):
        argv += ["--out", str(out)]
    else:
        argv += ["--interface", "virtual", "--channel", "secoc-bad-key"]
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "secoc.key" in err
    assert not out.exists() or not [p for p in out.rglob("*") if p.is_file()]
