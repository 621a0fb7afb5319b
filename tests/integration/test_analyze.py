"""``cvtbench analyze``: metrics and columns from a log, bad input."""

from __future__ import annotations

import csv
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from dbc.codec import default_codec
from tools.analysis.analyze import SIM_COLUMNS, decode_log, grid_columns, grid_time_s
from tools.cli import main

SIM_ARGS = ("--duration", "20")
TCU_KEYS = ("mode_share_sporty", "mode_share_economy", "ratio_tracking_rmse",
            "engine_speed_tracking_rmse_rpm")


def _analyze(log: Path, out: Path, *extra: str) -> tuple[int, dict]:  # type: ignore[type-arg]
    code = main(["analyze", str(log), "--out", str(out), *extra])
    summary = json.loads((out / "summary.json").read_text()) if code == 0 else {}
    return code, summary


@pytest.mark.parametrize("sim_args", [SIM_ARGS, ("--cycle", "cbd_bus", "--duration", "40")])
def test_analyze_of_a_sim_log_reproduces_the_sims_tcu_metrics_within_1_percent(
    sim_run, tmp_path: Path, sim_args  # type: ignore[no-untyped-def]
) -> None:
    sim_dir, sim_summary = sim_run(*sim_args)
    code, summary = _analyze(sim_dir / "bus.log", tmp_path / "a", "--no-plots")
    assert code == 0
    for key in TCU_KEYS:
        assert summary[key] == pytest.approx(sim_summary[key], rel=0.01, abs=1e-9), key
    for key in ("duration_s", "distance_km", "max_speed_kmh", "fuel_g", "fuel_Nm3",
                "wheel_energy_pos_kWh"):
        assert summary[key] == pytest.approx(sim_summary[key], rel=0.02, abs=1e-3), key
    assert summary["e2e_rejected"] == 0 and summary["unknown_id_frames"] == 0
    assert summary["timing_TCU_Command_median_period_ms"] == pytest.approx(10.0)
    assert summary["timing_PLANT_Status_max_gap_ms"] == pytest.approx(100.0)


def test_signals_csv_columns_equal_cantools_decode_of_the_last_frame_at_each_tick(
    sim_run, tmp_path: Path  # type: ignore[no-untyped-def]
) -> None:
    sim_dir, _ = sim_run(*SIM_ARGS)
    codec = default_codec()
    decoded, _ = decode_log(sim_dir / "bus.log", codec)
    grid = grid_time_s(decoded)
    cols = grid_columns(decoded, grid)
    # reference: walk the log with cantools, keep the last decoded value per signal;
    # a tick's row is the state once every frame stamped with its time is read
    last: dict[str, float] = {}
    reference: dict[str, list[float]] = {name: [] for name in cols if name != "time_s"}
    command_id = codec.message("TCU_Command").frame_id
    lines = (sim_dir / "bus.log").read_text().splitlines()
    tick_has_command = False
    for i, line in enumerate(lines):
        stamp, _, frame = line.split()[:3]
        frame_id, data = frame.split("#")
        values = codec.db.decode_message(int(frame_id, 16), bytes.fromhex(data),
                                         decode_choices=False)
        for name, value in values.items():
            last[SIM_COLUMNS.get(name, name)] = value
        tick_has_command |= int(frame_id, 16) == command_id
        if i + 1 == len(lines) or lines[i + 1].split()[0] != stamp:
            if tick_has_command:
                for name in reference:
                    reference[name].append(last.get(name, float("nan")))
            tick_has_command = False
    for name, values in reference.items():
        assert np.array_equal(cols[name], np.array(values), equal_nan=True), name
    # and the CSV holds them (10 significant digits)
    main(["analyze", str(sim_dir / "bus.log"), "--out", str(tmp_path / "a"), "--no-plots"])
    with (tmp_path / "a" / "signals.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == grid.size
    for name in ("vehicle_speed_kmh", "ratio", "target_ratio", "target_probability",
                 "drive_mode", "tcu_state", "RxUnknownIdCount"):
        written = np.array([float(r[name]) for r in rows])
        assert np.allclose(written, cols[name], rtol=1e-9, equal_nan=True), name


def test_sim_column_names_are_used_where_a_signal_maps_to_one(sim_run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    sim_dir, _ = sim_run(*SIM_ARGS)
    main(["analyze", str(sim_dir / "bus.log"), "--out", str(tmp_path / "a"), "--no-plots"])
    header = (tmp_path / "a" / "signals.csv").read_text().splitlines()[0].split(",")
    sim_header = (sim_dir / "signals.csv").read_text().splitlines()[0].split(",")
    for name in ("time_s", "vehicle_speed_kmh", "engine_speed_rpm", "ratio", "pedal_pct",
                 "brake_pct", "ratio_command", "target_ratio", "target_engine_speed_rpm",
                 "sporty_engine_speed_rpm", "economy_engine_speed_rpm", "target_probability",
                 "drive_mode", "tcu_state"):
        assert name in header and name in sim_header, name
    assert "PedalPosition" not in header and "TransmissionType" in header


def test_default_output_folder_is_beside_the_log(sim_run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    sim_dir, _ = sim_run(*SIM_ARGS)
    log = tmp_path / "drive.log"
    shutil.copy(sim_dir / "bus.log", log)
    assert main(["analyze", str(log), "--no-plots"]) == 0
    assert (tmp_path / "drive_analysis" / "summary.json").is_file()


def test_e2e_rejections_in_the_log_equal_what_the_tcu_rejected(sim_run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    args = ("--duration", "20", "--fault", "crc@2-2.5", "--fault", "counter@5-5.6",
            "--fault", "range@8-8.3", "--fault", "dlc@11-11.2", "--fault", "babble@13-14:50")
    sim_dir, sim_summary = sim_run(*args)
    code, summary = _analyze(sim_dir / "bus.log", tmp_path / "a", "--no-plots")
    assert code == 0
    for reason in ("crc", "range", "length"):
        assert summary[f"e2e_rejected_{reason}"] == sim_summary[f"invalid_frames_{reason}"] > 0
    # the log decoder's counter rule has no clock: what the TCU calls stale (a frozen
    # counter that stops moving with time) it counts as repeated counters
    assert (summary["e2e_rejected_counter"] == sim_summary["invalid_frames_counter"]
            + sim_summary["invalid_frames_stale"] > 0)
    assert summary["unknown_id_frames"] == sim_summary["invalid_frames_unknown_id"] > 0
    # TCU_RxErrors carries the TCU's own counts
    assert summary["invalid_frames"] == sim_summary["invalid_frames"]


def test_plots_are_drawn_with_matplotlib(sim_run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("matplotlib")
    sim_dir, _ = sim_run(*SIM_ARGS)
    assert main(["analyze", str(sim_dir / "bus.log"), "--out", str(tmp_path / "a")]) == 0
    assert (tmp_path / "a" / "overview.png").stat().st_size > 10_000
    assert (tmp_path / "a" / "tracking.png").stat().st_size > 10_000


def test_without_matplotlib_one_line_says_so_and_the_rest_is_written(
    sim_run, tmp_path: Path, monkeypatch, capsys  # type: ignore[no-untyped-def]
) -> None:
    sim_dir, _ = sim_run(*SIM_ARGS)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    assert main(["analyze", str(sim_dir / "bus.log"), "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "matplotlib not installed" in err[0]
    assert sorted(p.name for p in (tmp_path / "a").iterdir()
                  if not p.name.startswith(".")) == ["signals.csv", "summary.json"]


@pytest.mark.parametrize(
    ("content", "expected"),
    [(None, "no such file"), (b"", "no CAN frames"),
     (b"\x89PNG\r\n\x1a\n\x00\x00garbage\n", "line 1: not a candump"),
     (b"(0.000000) vcan0 7FF#00 R\n", "no frame of the DBC")],
    ids=["missing", "empty", "garbage", "only-unknown-ids"],
)
def test_bad_input_is_one_line_exit_2_and_no_outputs(
    tmp_path: Path, capsys, content, expected  # type: ignore[no-untyped-def]
) -> None:
    log = tmp_path / "in.log"
    if content is not None:
        log.write_bytes(content)
    out = tmp_path / "out"
    assert main(["analyze", str(log), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0] and "Traceback" not in err[0]
    assert not out.exists() or not any(out.iterdir())
    assert not (tmp_path / "in_analysis").exists()


def test_corrupted_line_stops_with_its_number_unless_skip_bad_lines(
    sim_run, tmp_path: Path, capsys  # type: ignore[no-untyped-def]
) -> None:
    sim_dir, _ = sim_run(*SIM_ARGS)
    lines = (sim_dir / "bus.log").read_text().splitlines(keepends=True)
    lines[999] = "(9.990000) vcan0 0A0#12345\n"
    log = tmp_path / "bad.log"
    log.write_text("".join(lines))
    assert main(["analyze", str(log), "--out", str(tmp_path / "a"), "--no-plots"]) == 2
    assert "line 1000" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() or not any((tmp_path / "a").iterdir())
    code, summary = _analyze(log, tmp_path / "b", "--no-plots", "--skip-bad-lines")
    assert code == 0 and summary["bad_lines_skipped"] == 1 and summary["first_bad_line"] == 1000
    assert "skipped 1 malformed line" in capsys.readouterr().err


def test_a_log_without_tcu_frames_is_keyed_on_plant_driver(sim_run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    sim_dir, sim_summary = sim_run("--duration", "20", "--no-tcu")
    code, summary = _analyze(sim_dir / "bus.log", tmp_path / "a", "--no-plots")
    assert code == 0 and summary["grid_message"] == "PLANT_Driver" and summary["tcu"] is False
    assert "mode_share_sporty" not in summary
    assert summary["distance_km"] == pytest.approx(sim_summary["distance_km"], rel=0.02)


def test_plot_titles_name_the_run_from_the_summary_beside_the_log(
    sim_run, tmp_path: Path, monkeypatch  # type: ignore[no-untyped-def]
) -> None:
    pytest.importorskip("matplotlib")
    from tools.report import plots_sim

    sim_dir, _ = sim_run("--cycle", "cbd_bus", "--duration", "40", "--fault", "crc@14-15")
    titles: list[str] = []
    draw = plots_sim.plot_run

    def recording(*args, **kwargs):  # type: ignore[no-untyped-def]
        fig = draw(*args, **kwargs)
        titles.append(fig._suptitle.get_text())
        return fig

    monkeypatch.setattr(plots_sim, "plot_run", recording)
    assert main(["analyze", str(sim_dir / "bus.log"), "--out", str(tmp_path / "a")]) == 0
    assert "cycle cbd_bus" in titles[0] and "faults crc 14-15 s" in titles[0]
    # the same log alone: the title names the log, nothing it cannot know
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copyfile(sim_dir / "bus.log", alone / "bus.log")
    assert main(["analyze", str(alone / "bus.log"), "--out", str(tmp_path / "b")]) == 0
    assert "cycle cbd_bus" not in titles[1] and "log bus.log" in titles[1]
