"""Issue 12, case 8: outputs are complete or absent, and a rerun into the
same folder leaves only its own files."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from tools.cli import main
from tools.report.outputs import OutputDir, signals_held

REPO = Path(__file__).resolve().parents[2]
PEDAL = REPO / "tests" / "data" / "tip_in.csv"


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


def _sim(out: Path, *args: str) -> int:
    return main(["sim", "--out", str(out), "--quiet", *args])


def test_interrupted_while_writing_signals_leaves_nothing_new(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import tools.sim.simulate as simulate  # the module that writes signals.csv for sim

    real = simulate.write_signals_csv

    def cut(path: Path, columns: object) -> None:
        real(path, columns)
        with path.open("r+b") as fh:  # half written, as when Ctrl-C came mid-way
            fh.truncate(path.stat().st_size // 2)
        raise KeyboardInterrupt

    out = tmp_path / "o"
    monkeypatch.setattr(simulate, "write_signals_csv", cut)
    assert _sim(out, "--pedal", str(PEDAL), "--duration", "2", "--no-plots") == 130
    assert not out.exists() or not [p for p in out.rglob("*") if p.is_file()]


def test_interrupted_rerun_keeps_the_previous_run_whole(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "o"
    assert _sim(out, "--pedal", str(PEDAL), "--duration", "2", "--no-plots") == 0
    before = _files(out)
    assert {"bus.log", "signals.csv", "summary.json"} <= set(before)

    # the sim command takes its progress bar from here when it runs (start-up)
    import tools.report.progress as progress_module

    def progress_then_ctrl_c(label: str, **kw):  # type: ignore[no-untyped-def]
        def report(fraction: float) -> None:
            if fraction > 0.3:
                raise KeyboardInterrupt
        return report

    monkeypatch.setattr(progress_module, "terminal_progress", progress_then_ctrl_c)
    code = main(["sim", "--out", str(out), "--pedal", str(PEDAL), "--duration", "6",
                 "--no-plots"])
    assert code == 130
    assert _files(out) == before  # no new bus.log beside the old summary
    assert not [p for p in out.iterdir() if p.name.startswith(".partial")]


def test_a_rerun_removes_the_previous_runs_files(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("matplotlib")
    out = tmp_path / "o"
    assert _sim(out, "--cycle", "manhattan_bus", "--duration", "3") == 0
    first = set(_files(out))
    assert {"overview.png", "tracking.png", "cannot_follow.csv"} <= first
    assert _sim(out, "--pedal", str(PEDAL), "--duration", "2", "--no-plots") == 0
    names = {n for n in _files(out) if not n.startswith(".")}
    assert names == {"bus.log", "calibration.yaml", "dtc.json", "signals.csv", "summary.json"}
    # without the TCU there is no calibration nor DTC memory: the old files go too
    assert _sim(out, "--pedal", str(PEDAL), "--duration", "2", "--no-plots", "--no-tcu") == 0
    names = {n for n in _files(out) if not n.startswith(".")}
    assert names == {"bus.log", "signals.csv", "summary.json"}


def test_files_the_run_did_not_write_are_kept(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The other side of removing the previous run's files: nothing else goes."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert _sim(out, "--pedal", str(PEDAL), "--duration", "1", "--no-plots") == 0
    assert _sim(out, "--pedal", str(PEDAL), "--duration", "1", "--no-plots") == 0
    assert (out / "notes.txt").read_text() == "mine"


def test_a_signal_during_the_commit_waits_until_it_is_done(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "o"
    with pytest.raises(KeyboardInterrupt):
        with OutputDir(out) as staged:
            for name in ("a.txt", "b.txt", "c.txt"):
                staged.path(name).write_text(name)
            real_replace = os.replace
            calls: list[str] = []

            def replace_and_signal(src, dst):  # type: ignore[no-untyped-def]
                real_replace(src, dst)
                calls.append(str(dst))
                if len(calls) == 1:  # Ctrl-C after the first file moved
                    os.kill(os.getpid(), signal.SIGINT)

            os.replace = replace_and_signal  # type: ignore[assignment]
            try:
                staged.commit()
            finally:
                os.replace = real_replace  # type: ignore[assignment]
    # the interrupt came once the whole set was in place, not after the first file
    assert {"a.txt", "b.txt", "c.txt"} <= {Path(c).name for c in calls}
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == \
        ["a.txt", "b.txt", "c.txt"]


def test_signals_held_delivers_the_signal_afterwards() -> None:
    with pytest.raises(KeyboardInterrupt):
        with signals_held():
            os.kill(os.getpid(), signal.SIGINT)
            done = True
    assert done
