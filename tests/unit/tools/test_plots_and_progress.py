"""The figures' content (title, axes, reference line, shaded windows, limits,
difference panel) and the progress feedback on a non-TTY stream."""

from __future__ import annotations

import io
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from tools.report import plots_style as st  # noqa: E402
from tools.report.plots_sim import plot_run, plot_tracking  # noqa: E402
from tools.report.progress import (  # noqa: E402
    COMPILING,
    announce_compiling,
    case_progress,
    close,
    terminal_progress,
)


def _cols(n: int = 601) -> dict[str, np.ndarray]:
    t = np.arange(n) * 0.01 * 10
    state = np.ones(n)
    state[200:260] = 2  # DEGRADED
    ratio = np.clip(4.714 - t / 10, 0.974, 4.714)
    return {
        "time_s": t, "pedal_pct": np.full(n, 30.0), "brake_pct": np.zeros(n),
        "vehicle_speed_kmh": t, "reference_speed_kmh": t + 1.0,
        "engine_speed_rpm": np.full(n, 2000.0), "target_engine_speed_rpm": np.full(n, 1000.0),
        "ratio": ratio, "target_ratio": ratio, "ratio_command": ratio + 0.01,
        "target_probability": np.full(n, 0.5), "drive_mode": np.full(n, 2.0), "tcu_state": state,
        "sporty_engine_speed_rpm": np.full(n, 1500.0), "economy_engine_speed_rpm": np.full(n, 900.0),
    }


def _spans(ax) -> list:  # type: ignore[no-untyped-def]
    return [p for p in ax.patches if p.get_label() != "" and hasattr(p, "get_xy")]


INFO = st.RunInfo(cycle="cbd_bus", vehicle="vehicle_table1", faults=[("silence", 20.0, 22.0)])


def test_overview_has_title_reference_shades_limits_and_mode_axis(tmp_path: Path) -> None:
    fig = plot_run(tmp_path / "o.png", _cols(), True, INFO, (0.974, 4.714))
    assert (tmp_path / "o.png").stat().st_size > 0
    title = fig._suptitle.get_text()
    for words in ("cycle cbd_bus", "vehicle vehicle_table1", "mode auto", "p free",
                  "silence 20-22 s", "DEGRADED"):
        assert words in title
    axes = fig.axes
    assert len(axes) == 7  # pedal, speed, engine, ratio, ratio diff, p, mode: mode on its own
    labels = [[line.get_label() for line in ax.get_lines()] for ax in axes]
    assert "cycle reference" in labels[1]
    assert {"actual ratio", "target ratio", "ratio command"} <= set(labels[3])
    assert any(lbl.startswith("ratio limits 0.974 .. 4.714") for lbl in labels[3])
    styles = {line.get_label(): line.get_linestyle() for line in axes[3].get_lines()}
    assert len({styles["actual ratio"], styles["target ratio"], styles["ratio command"]}) == 3
    assert [t.get_text() for t in axes[6].get_yticklabels()] == ["none", "economy", "sporty"]
    shade_labels = {p.get_label() for p in axes[0].patches}
    assert {"fault injected (hatched)", "TCU DEGRADED"} <= shade_labels
    # every legend outside the axes (to the right of them)
    for ax in axes:
        legend = ax.get_legend()
        if legend is not None:
            assert legend.get_bbox_to_anchor().x0 >= ax.get_window_extent().x1 - 1


def test_overview_without_a_cycle_says_so() -> None:
    cols = _cols()
    cols["reference_speed_kmh"] = np.full(cols["time_s"].shape, np.nan)
    fig = plot_run(None, cols, True, st.RunInfo(pedal="launch"), None)
    assert "a pedal-driven run has no cycle" in fig._suptitle.get_text()
    assert "cycle reference" not in [line.get_label() for line in fig.axes[1].get_lines()]


def test_tracking_shades_and_says_where_the_ratio_is_at_its_limit() -> None:
    fig = plot_tracking(None, {"run": _cols()}, INFO, (0.974, 4.714))
    text = fig._suptitle.get_text()
    assert "the ratio at its limit" in text
    ax = fig.axes[0]
    assert "ratio at its smallest" in {p.get_label() for p in ax.patches}
    assert "at its smallest" in ax.get_title(loc="left")


def test_replay_mismatch_has_a_difference_panel() -> None:
    from tools.report.plots_replay import plot_mismatch

    t = np.arange(100) * 0.01
    rec = np.full(100, 4.0)
    rep = rec.copy()
    rep[40:] += 0.019
    diff = SimpleNamespace(signal="RatioCommand", agrees=False, mismatches=60, compared=100,
                           max_abs_diff=0.019, tolerance=0.0, first_mismatch_s=0.4)
    result = SimpleNamespace(diffs=[diff], time_s={"RatioCommand": t},
                             recorded={"RatioCommand": rec}, replayed={"RatioCommand": rep})
    fig = plot_mismatch(None, result, "replay of bus.log")
    assert len(fig.axes) == 2
    line = next(x for x in fig.axes[1].get_lines() if x.get_label() == "replayed - recorded")
    assert np.isclose(np.max(line.get_ydata()), 0.019)
    assert fig.axes[1].get_ylim()[1] < 0.1  # scaled to the difference, not to the signal
    assert "first differs at 0.400 s" in fig._suptitle.get_text()


def test_state_windows_and_fault_labels() -> None:
    t = np.arange(10.0)
    assert st.windows(t, t > 6) == [(7.0, 9.0)]
    assert st.state_windows(t, np.array([1, 1, 2, 2, 1, 3, 3, 1, 1, 1])) == {
        "degraded": [(2.0, 4.0)], "limp_home": [(5.0, 7.0)]}
    assert "faults drop:0.5 1-2 s" in st.RunInfo(faults=[("drop:0.5", 1, 2)]).title()
    assert "faults" not in st.RunInfo(faults=None).title()


def test_progress_bar_on_a_stream_ends_its_line_before_the_result() -> None:
    stream = io.StringIO()
    bar = terminal_progress("sim", enabled=True, total=60, unit="s simulated", stream=stream)
    assert bar is not None
    for k in range(0, 100, 7):  # stops short of 100 %, as the loop's last call may
        bar(k / 100)
    close(bar)
    stream.write("sim: result\n")
    text = stream.getvalue()
    assert text.endswith("\nsim: result\n")
    assert "s simulated" in text


def test_no_bar_off_a_terminal() -> None:
    assert terminal_progress("sim", stream=io.StringIO()) is None


def test_case_progress_off_a_terminal_is_plain_lines() -> None:
    stream = io.StringIO()
    report = case_progress("sweep", stream=stream)
    for done in range(1, 5):
        report(SimpleNamespace(done=done, skipped=0, total=4, failed=done // 4), 3.0)
    lines = stream.getvalue().splitlines()
    assert lines[-1] == "sweep: 4/4 cases, 1 failed" and "\r" not in stream.getvalue()


def test_compile_line_only_when_a_kernel_has_no_cache(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from cvtbase import jit

    stream = io.StringIO()
    monkeypatch.setattr(jit, "needs_compiling", lambda *k: True)
    assert announce_compiling(stream=stream) and stream.getvalue() == COMPILING + "\n"
    assert not announce_compiling(stream=stream, quiet=True)
    monkeypatch.setattr(jit, "needs_compiling", lambda *k: False)
    assert not announce_compiling(stream=io.StringIO())


def test_needs_compiling_until_a_kernel_is_compiled_and_cached(tmp_path: Path,
                                                              monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import importlib

    from cvtbase import jit

    if not jit.COMPILED:
        pytest.skip("numba not compiling here")
    (tmp_path / "fresh_kernel.py").write_text(
        "from cvtbase.jit import jit\n\n@jit\ndef twice(x):\n    return 2 * x\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    module = importlib.import_module("fresh_kernel")
    assert jit.needs_compiling(module.twice)  # no cache in a fresh folder
    assert module.twice(3) == 6
    assert not jit.needs_compiling(module.twice)  # compiled now (and cached)


def test_hil_log_tail_counts_frames_and_reads_the_tcu_state(tmp_path: Path) -> None:
    from dbc.codec import default_codec
    from tools.rt.hil import LogTail

    codec = default_codec()
    spec = codec.message("TCU_Command")

    def command(state: int) -> str:
        raws = [0] * len(spec.signals)
        raws[spec.index("TcuState")] = state
        data = codec.pack_raw(spec, raws)
        return f"(1.000000) vcan0 {spec.frame_id:03X}#{data.hex().upper()} R\n"

    log = tmp_path / "bus.log"
    log.write_text("(0.000000) vcan0 110#3D00000000000000 R\n" + command(1))
    tail = LogTail(log)
    assert tail.poll() == "2 frames, TCU RUN"
    with log.open("a") as handle:  # a block ending mid-line, as the recorder flushes
        text = command(2)
        handle.write(text + text[:10])
    assert tail.poll() == "3 frames, TCU DEGRADED"
    with log.open("a") as handle:
        handle.write(text[10:])
    assert tail.poll() == "4 frames, TCU DEGRADED"


def test_a_bar_left_open_takes_notes_and_ends_its_line_on_close() -> None:
    stream = io.StringIO()
    bar = terminal_progress("hil", enabled=True, total=10, unit="s", stream=stream,
                            auto_close=False)
    assert bar is not None
    bar(0.5)
    bar.note("120 frames, TCU RUN")
    bar(1.0)
    assert not stream.getvalue().endswith("\n")  # still open after its last step
    bar.close()
    assert stream.getvalue().endswith("\n") and "120 frames, TCU RUN" in stream.getvalue()


def test_reading_a_log_reports_the_fraction_read(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from tools.logio import logs

    log = tmp_path / "bus.log"
    log.write_text("".join(f"({i / 100:.6f}) vcan0 110#3D00000000000000 R\n" for i in range(500)))
    monkeypatch.setattr(logs, "READ_CHUNK", 4096)
    seen: list[float] = []
    frames, _ = logs.read_log(log, progress=seen.append)
    assert len(frames) == 500
    assert seen == sorted(seen) and seen[-1] == 1.0 and len(seen) > 3


def test_case_bar_ends_its_line_with_done_total_and_failures() -> None:
    stream = io.StringIO()
    report = case_progress("sweep", tty=True, stream=stream)
    report(SimpleNamespace(done=0, skipped=0, total=2, failed=0), None)
    report(SimpleNamespace(done=1, skipped=0, total=2, failed=0), 3.0)
    report(SimpleNamespace(done=2, skipped=0, total=2, failed=1), None)
    text = stream.getvalue()
    assert "1/2 cases, 0 failed, ~3 s left" in text
    assert text.endswith("\n") and "2/2 cases, 1 failed" in text.splitlines()[-1]


def test_run_info_from_the_flat_run_keys_of_a_summary() -> None:
    summary = {"run_drive_kind": "cycle", "run_drive_name": "cbd_bus",
               "run_vehicle_name": "table1", "run_transmission": "cvt", "run_tcu": True,
               "run_mode": "sporty", "run_probability": 0.25,
               "run_faults": "silence@30-32 value@1-2:PLANT_Powertrain.EngineSpeed=3000",
               "run_calibration_source": "file", "run_calibration_path": "/x/soft.yaml"}
    title = st.RunInfo.from_summary(summary, "analyze").title()
    for words in ("analyze: cycle cbd_bus", "vehicle table1", "CVT + TCU", "mode sporty",
                  "p = 0.25", "calibration soft",
                  "faults silence 30-32 s, value:PLANT_Powertrain.EngineSpeed=3000 1-2 s"):
        assert words in title
    pedal = st.RunInfo.from_summary({"run_drive_kind": "pedal", "run_drive_name": "tip_in",
                                     "run_tcu": False, "run_faults": ""}, "sim").title()
    assert "pedal trace tip_in" in pedal and "own shift map" in pedal and "no faults" in pedal
    # keys missing (not a run's summary): the parts unknown are left out
    assert "faults" not in st.RunInfo.from_summary({}, "analyze").title()
    assert st.fault_windows(["drop@5-20:0.2", "nonsense", "crc@x-2"]) == [("drop:0.2", 5.0, 20.0)]


def test_a_bar_sized_before_it_starts_counts_in_the_new_total() -> None:
    stream = io.StringIO()
    bar = terminal_progress("sim", enabled=True, total=100, unit="s simulated", stream=stream)
    assert bar is not None
    bar.resize(598)
    bar(0.5)
    bar.resize(10)  # too late: the bar has started
    bar(1.0)
    text = stream.getvalue()
    assert "598/598 s simulated" in text and "/10 " not in text


def test_sweep_plot_draws_one_map_level_where_the_map_runs_agree() -> None:
    from tools.report.plots_sweep import plot_sweep
    from tools.sim.sweep import sweep_run_info

    def row(kind: str, vehicle: str, p: float | None, fuel: float) -> dict[str, object]:
        return {"drive_kind": kind, "vehicle": vehicle, "p": "map" if p is None else f"{p:g}",
                "probability": p, "fuel_g_per_wheel_kWh": fuel, "engine_g_per_kWh": 250.0,
                "time_0_30_kmh_half_pedal_s": 12.0}

    rows = [row(k, v, p, f) for k in ("cycle", "pedal") for v in ("table1", "overdrive")
            for p, f in ((None, 366.70 if k == "cycle" else 366.71), (0.0, 340.0), (1.0, 360.0))]
    fig = plot_sweep(None, rows)
    labels = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert labels.count("CVT map, no TCU (every vehicle and drive)") == 1, labels
    assert len(labels) == 5  # four drives and the one map level
    rows[0]["fuel_g_per_wheel_kWh"] = 380.0  # one map run differs: its own level
    labels = [t.get_text() for t in plot_sweep(None, rows).axes[1].get_legend().get_texts()]
    assert "CVT map, no TCU: table1, cycle" in labels, labels
    # the title names every vehicle and each p once, the map as "map" (not NaN), no mode
    title = sweep_run_info("cbd_bus.csv", rows).title()
    assert title.startswith("sweep: cycle cbd_bus, vehicle table1, overdrive, CVT + TCU, "
                            "p 0, 1, map (one run each)"), title
    assert "mode" not in title and "nan" not in title
    # each run's static optimum: a hollow, dotted line in the fuel panel, one legend entry
    for r in rows:
        if r["probability"] is not None:
            r["optimum_fuel_g_per_wheel_kWh"] = float(r["fuel_g_per_wheel_kWh"]) - 5.0
    fig = plot_sweep(None, rows)
    labels = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert labels.count("hollow, dotted: the static optimum of that run's drive") == 1, labels
    dotted = [line for line in fig.axes[0].get_lines() if line.get_linestyle() == ":"
              and line.get_xdata().size]
    assert len(dotted) == 4
    assert sorted(dotted[0].get_ydata().tolist()) == [335.0, 355.0]


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_a_png_gets_the_mode_of_a_plain_write(tmp_path: Path, umask: int, mode: int) -> None:
    """As every other output (0666 less the umask), not mkstemp's 0600."""
    import os
    import stat

    old = os.umask(umask)
    try:
        plot_run(tmp_path / "overview.png", _cols(), True, st.RunInfo())
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "overview.png").stat().st_mode) == mode
    assert [p.name for p in tmp_path.iterdir()] == ["overview.png"]  # no temporary left


def test_a_drawn_bar_leaves_no_thread_behind() -> None:
    """hil forks its nodes from the process that may have drawn a bar: tqdm's monitor
    thread would be left running in it (in a fresh interpreter: a monitor started
    by another test of this process would stay)."""
    import subprocess
    import sys

    code = (
        "import io, threading\n"
        "from types import SimpleNamespace as S\n"
        "from tools.report.progress import case_progress, terminal_progress\n"
        "bar = terminal_progress('sim', enabled=True, total=5, unit='s', stream=io.StringIO())\n"
        "bar(0.5); bar(1.0)\n"
        "report = case_progress('sweep', tty=True, stream=io.StringIO())\n"
        "report(S(done=1, skipped=0, total=1, failed=0), None)\n"
        "print([t.name for t in threading.enumerate()])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).resolve().parents[3]).stdout
    assert out.strip() == "['MainThread']", out
