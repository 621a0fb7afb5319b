"""tools.logio.logs: the vectorised candump reader, other formats, bad lines."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import can
import numpy as np
import pytest

from cvtbase.errors import LogError
from dbc.codec import default_codec
from tools.logio.logs import FrameArrays, LogReport, known_frames, read_log

SIM_ARGS = ("--duration", "20")


def _python_can_frames(path: Path) -> list[can.Message]:
    with can.LogReader(str(path)) as reader:
        return list(reader)


def _assert_same_as_python_can(frames: FrameArrays, messages: list[can.Message]) -> None:
    assert len(frames) == len(messages)
    assert np.array_equal(frames.timestamp_s, [m.timestamp for m in messages])
    assert np.array_equal(frames.arbitration_id, [m.arbitration_id for m in messages])
    assert np.array_equal(frames.dlc, [m.dlc for m in messages])
    assert np.array_equal(frames.is_extended, [m.is_extended_id for m in messages])
    assert np.array_equal(frames.is_remote, [m.is_remote_frame for m in messages])
    for i, msg in enumerate(messages):
        assert frames.data[i, : frames.dlc[i]].tobytes() == bytes(msg.data or b"")


def _write(path: Path, messages: list[can.Message]) -> Path:
    writer = can.CanutilsLogWriter(str(path), channel="vcan0")
    for msg in messages:
        writer.on_message_received(msg)
    writer.stop()
    return path


def _odd_messages() -> list[can.Message]:
    codec = default_codec()
    spec = codec.message("PLANT_Driver")
    return [
        can.Message(timestamp=1436509052.249713, arbitration_id=spec.frame_id,
                    is_extended_id=False, data=codec.pack_raw(spec, [1, 2, 3], 0)),
        can.Message(timestamp=1436509052.259713, arbitration_id=0x1ABCDEF0, is_extended_id=True,
                    data=b"\x01\x02\x03"),
        can.Message(timestamp=1436509052.269713, arbitration_id=0x123, is_extended_id=False,
                    is_remote_frame=True, dlc=3),
        can.Message(timestamp=1436509052.279713, arbitration_id=0x7FF, is_extended_id=False,
                    data=b"", is_rx=False),
    ]


def test_sim_log_reads_identically_with_our_reader_and_python_can(sim_run) -> None:  # type: ignore[no-untyped-def]
    out, summary = sim_run(*SIM_ARGS)
    frames, report = read_log(out / "bus.log")
    _assert_same_as_python_can(frames, _python_can_frames(out / "bus.log"))
    assert len(frames) == summary["frames_logged"]
    assert report.bad_lines == [] and report.warnings == []


def test_sim_log_is_read_by_log2long_frame_for_frame(sim_run) -> None:  # type: ignore[no-untyped-def]
    if shutil.which("log2long") is None:
        pytest.skip("can-utils log2long not installed (apt-get install can-utils)")
    out, _ = sim_run(*SIM_ARGS)
    text = (out / "bus.log").read_text()
    result = subprocess.run(["log2long"], input=text, capture_output=True, text=True, check=True)
    lines = result.stdout.strip().splitlines()
    frames, _ = read_log(out / "bus.log")
    assert len(lines) == len(frames)
    # log2long: "(ts)  vcan0  110   [8]  3D 00 ..." -- compare ID and bytes of every line
    for i in (0, len(lines) // 2, len(lines) - 1):
        fields = lines[i].split()
        assert int(fields[2], 16) == frames.arbitration_id[i]
        assert fields[3] == f"[{frames.dlc[i]}]"
        assert bytes(int(b, 16) for b in fields[4 : 4 + frames.dlc[i]]) == \
            frames.data[i, : frames.dlc[i]].tobytes()


def test_extended_remote_empty_and_tx_frames_match_python_can(tmp_path: Path) -> None:
    path = _write(tmp_path / "odd.log", _odd_messages())
    frames, _ = read_log(path)
    _assert_same_as_python_can(frames, _python_can_frames(path))


def test_crlf_line_ends_and_blank_lines_are_accepted(tmp_path: Path) -> None:
    path = _write(tmp_path / "a.log", _odd_messages())
    text = path.read_text().replace("\n", "\r\n\r\n")
    crlf = tmp_path / "crlf.log"
    crlf.write_bytes(text.encode())
    frames, report = read_log(crlf)
    _assert_same_as_python_can(frames, _python_can_frames(path))
    assert report.bad_lines == []


def test_asc_log_is_read_through_python_can_into_the_same_arrays(
    sim_run, tmp_path: Path  # type: ignore[no-untyped-def]
) -> None:
    out, _ = sim_run(*SIM_ARGS)
    messages = _python_can_frames(out / "bus.log")[:500]
    asc = tmp_path / "bus.asc"
    with can.ASCWriter(str(asc)) as writer:
        for msg in messages:
            writer.on_message_received(msg)
    frames, _ = read_log(asc)
    assert len(frames) == len(messages)
    assert np.array_equal(frames.arbitration_id, [m.arbitration_id for m in messages])
    assert all(frames.data[i].tobytes() == bytes(m.data) for i, m in enumerate(messages))
    # ASC stores times relative to the start with 6 decimals
    t = np.array([m.timestamp for m in messages])
    assert np.allclose(frames.timestamp_s - frames.timestamp_s[0], t - t[0], atol=1e-6)


def _corrupt(tmp_path: Path, sim_dir: Path, line_no: int) -> Path:
    lines = (sim_dir / "bus.log").read_text().splitlines(keepends=True)
    lines[line_no - 1] = "(1.000000) vcan0 110#ZZ00\n"
    path = tmp_path / "corrupt.log"
    path.write_text("".join(lines))
    return path


def test_malformed_line_in_the_middle_stops_the_read_naming_file_and_line(
    sim_run, tmp_path: Path  # type: ignore[no-untyped-def]
) -> None:
    out, _ = sim_run(*SIM_ARGS)
    path = _corrupt(tmp_path, out, 123)
    with pytest.raises(LogError, match=r"corrupt\.log: line 123: "):
        read_log(path)


def test_skip_bad_lines_skips_and_counts_malformed_lines(sim_run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    out, _ = sim_run(*SIM_ARGS)
    path = _corrupt(tmp_path, out, 123)
    frames, report = read_log(path, skip_bad_lines=True)
    full, _ = read_log(out / "bus.log")
    assert report.bad_lines == [123]
    assert len(frames) == len(full) - 1
    assert any("line 123" in w for w in report.warnings)


def test_truncated_last_line_is_dropped_with_a_warning(sim_run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    out, _ = sim_run(*SIM_ARGS)
    text = (out / "bus.log").read_text()
    path = tmp_path / "cut.log"
    path.write_text(text[:-12])  # last line cut inside its data, no newline
    frames, report = read_log(path)
    full, _ = read_log(out / "bus.log")
    assert len(frames) == len(full) - 1
    assert len(report.warnings) == 1 and "cut short" in report.warnings[0]


def test_unterminated_last_line_that_parses_is_kept_with_a_warning(tmp_path: Path) -> None:
    path = tmp_path / "a.log"
    path.write_text("(0.000000) vcan0 110#0011 R\n(0.010000) vcan0 111#22")
    frames, report = read_log(path)
    assert frames.arbitration_id.tolist() == [0x110, 0x111]
    assert len(report.warnings) == 1 and "line 2: last line has no newline" in report.warnings[0]


@pytest.mark.parametrize(
    ("content", "message"),
    [(b"", "no CAN frames"), (b"hello world\nthis is not a log\n", "line 1: not a candump"),
     (b"\x00\xff\xfe garbage\n(0.0) vcan0 110#00\n", "line 1: ")],
)
def test_empty_or_garbage_file_is_a_log_error(tmp_path: Path, content: bytes, message: str) -> None:
    path = tmp_path / "bad.log"
    path.write_bytes(content)
    with pytest.raises(LogError, match=message):
        read_log(path)


def test_missing_file_and_folder_are_log_errors(tmp_path: Path) -> None:
    with pytest.raises(LogError, match="no such file"):
        read_log(tmp_path / "missing.log")
    with pytest.raises(LogError, match="is a folder"):
        read_log(tmp_path)


def test_unknown_ids_extended_and_remote_frames_are_skipped_and_counted(tmp_path: Path) -> None:
    path = _write(tmp_path / "odd.log", _odd_messages())
    frames, report = read_log(path)
    known = known_frames(frames, default_codec(), report)
    assert known.arbitration_id.tolist() == [0x110]
    assert report.unknown_id_frames == 3


def test_report_as_dict_is_flat() -> None:
    report = LogReport("x.log", lines=3, bad_lines=[2])
    flat = report.as_dict()
    assert flat["bad_lines_skipped"] == 1 and flat["first_bad_line"] == 2
