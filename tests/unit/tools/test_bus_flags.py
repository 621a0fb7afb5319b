"""python-can's bus flags (tools.rt.bus): parsed as python-can's CLI parses them,
python-can's configuration read only when asked, errors as one line."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import can
import pytest

from cvtbase.errors import InputError
from tools.cli import main
from tools.logio.logs import EmptyLogError, read_log
from tools.report.outputs import OutputDir
from tools.rt.bus import add_bus_arguments, bus_argv, bus_config, open_bus
from tools.rt.hil import summarise_recording


def _parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_bus_arguments(parser)
    return parser.parse_args(list(argv))


def test_short_and_long_flags_and_bus_kwargs_as_can_logger_takes_them() -> None:
    args = _parse("-i", "virtual", "-c", "x", "-b", "500000", "--fd", "--data-bitrate",
                  "2000000", "--bus-kwargs", "receive_own_messages=True", "rx_queue_size=7")
    assert bus_config(args) == {"interface": "virtual", "channel": "x", "bitrate": 500000,
                                "fd": True, "data_bitrate": 2000000,
                                "receive_own_messages": True, "rx_queue_size": 7}
    long = _parse("--interface", "virtual", "--channel", "x", "--bitrate", "500000")
    assert bus_config(long) == {"interface": "virtual", "channel": "x", "bitrate": 500000}
    again = _parse(*bus_argv(args))  # what a child process is given
    assert bus_config(again) == bus_config(args)


def test_timing_goes_to_a_child_unchanged() -> None:
    args = _parse("-i", "virtual", "-c", "x", "--timing", "f_clock=8000000", "brp=1",
                  "tseg1=5", "tseg2=2", "sjw=1", "nof_samples=1")
    assert isinstance(args.timing, can.BitTiming)
    assert _parse(*bus_argv(args)).timing == args.timing


def test_home_files_and_environment_are_not_read_unless_asked(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("HOME", str(tmp_path))
    (tmp_path / ".canrc").write_text("[default]\ninterface = virtual\nchannel = from-canrc\n"
                                     "receive_own_messages = True\n")
    monkeypatch.setenv("CAN_BITRATE", "250000")
    assert bus_config(_parse()) == {}
    with pytest.raises(InputError, match="a bus needs --interface and --channel"):
        open_bus(_parse())
    asked = bus_config(_parse("--canrc"))
    assert asked["channel"] == "from-canrc" and asked["bitrate"] == 250000
    assert asked["receive_own_messages"] is True
    flags_win = bus_config(_parse("--canrc", "-c", "mine"))
    assert flags_win["channel"] == "mine" and flags_win["interface"] == "virtual"
    bus = open_bus(_parse("--canrc"))
    try:
        assert isinstance(bus, can.interfaces.virtual.VirtualBus)
        assert bus.channel_info == "Virtual bus channel from-canrc"
    finally:
        bus.shutdown()


def test_can_config_file_and_context(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CAN_CHANNEL", "from-env")  # never read with --can-config
    conf = tmp_path / "bench.conf"
    conf.write_text("[default]\nbustype = virtual\nchannel = a\n\n[bench]\ninterface = virtual\n"
                    "channel = b\nbitrate = 125000\n")
    assert bus_config(_parse("--can-config", str(conf)))["channel"] == "a"
    assert bus_config(_parse("--can-config", str(conf)))["interface"] == "virtual"
    bench = bus_config(_parse("--can-config", str(conf), "--can-context", "bench"))
    assert (bench["channel"], bench["bitrate"]) == ("b", 125000)
    with pytest.raises(InputError, match="no such file"):
        bus_config(_parse("--can-config", str(tmp_path / "none.conf")))
    conf.write_text("[default]\ninterface = nosuch\nchannel = a\n")
    with pytest.raises(InputError, match="--can-config"):
        bus_config(_parse("--can-config", str(conf)))


@pytest.mark.parametrize("argv, words", [
    (["ecu", "-i", "nosuchbus", "-c", "x"], "invalid choice"),
    (["ecu", "-i", "pcan", "-c", "PCAN_USBBUS1", "--duration", "0.1"], "cannot open pcan bus"),
    (["ecu", "-i", "kvaser", "-c", "0", "--duration", "0.1"], "kvaser"),
    (["plant", "-i", "slcan", "-c", "/dev/nosuchtty", "--duration", "0.1"], "slcan"),
    (["ecu", "-i", "remote", "-c", "ws://127.0.0.1:1/", "--duration", "0.1"], "remote"),
    (["tester", "-i", "socketcan", "-c", "nosuchcan0"], "socketcan"),
    (["ecu", "--bus-kwargs", "not a kwarg"], "bus keyword"),
    (["hil", "--out", "{tmp}/h", "-i", "virtual", "-c", "x"], "one process"),
    (["hil", "--out", "{tmp}/h", "-b", "500000"], "a bus needs"),
    (["sim", "--out", "{tmp}/s", "--no-log", "--log-format", "blf"], "--no-log"),
])
def test_a_bus_that_cannot_be_opened_is_one_line_and_exit_2(
    argv: list[str], words: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
) -> None:
    if argv[:3] == ["ecu", "-i", "kvaser"]:
        try:
            import canlib  # noqa: F401
            pytest.skip("Kvaser canlib is installed here")
        except ImportError:
            pass
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "internal error" not in err and "Traceback" not in err, err
    assert words in err
    assert not (tmp_path / "h").exists()


def test_an_empty_recording_is_told_apart(tmp_path: Path) -> None:
    with OutputDir(tmp_path / "out") as out:
        assert summarise_recording(out, out.path("bus.log")) == ({}, {}, True)  # never written
        out.path("bus.log").write_text("")
        assert summarise_recording(out, out.path("bus.log")) == ({}, {}, True)
        writer = can.BLFWriter(str(out.path("bus.blf")))  # a header, no frame
        writer.stop()
        with pytest.raises(EmptyLogError):
            read_log(out.path("bus.blf"))
        assert summarise_recording(out, out.path("bus.blf")) == ({}, {}, True)


def test_a_recorders_receive_queue_is_enlarged_on_a_real_socket() -> None:
    import socket

    from tools.rt.bus import enlarge_receive_buffer

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        before = sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        granted = enlarge_receive_buffer(sock, 4 * before)
        assert granted == sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        # root gets the size asked for (the kernel doubles it for its bookkeeping);
        # others up to net.core.rmem_max, never less than before
        assert granted >= before
        if os.geteuid() == 0:
            assert granted >= 4 * before
    assert enlarge_receive_buffer(None) is None  # e.g. the virtual bus: nothing to do


def test_hils_own_priority_is_held_for_the_run_and_not_inherited() -> None:
    import subprocess
    import sys

    from tools.rt.realtime import OwnPriority

    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    own = OwnPriority(5)
    try:
        if own.problem is not None:
            pytest.skip(own.problem)  # not root / no CAP_SYS_NICE here
        assert os.sched_getscheduler(0) & ~getattr(os, "SCHED_RESET_ON_FORK", 0) \
            == os.SCHED_FIFO
        # a child starts on normal scheduling: its imports must not starve the nodes
        child = subprocess.run([sys.executable, "-c", "import os; print(os.sched_getscheduler(0))"],
                               capture_output=True, text=True, check=True)
        assert int(child.stdout) == os.SCHED_OTHER
    finally:
        own.restore()
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    assert OwnPriority(0).problem is None  # nothing asked: nothing done


def _policies(pid: int) -> dict[int, int]:
    """Each thread of ``pid``: its scheduling policy (0 normal, 1 SCHED_FIFO)."""
    return {int(t): os.sched_getscheduler(int(t)) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)
            for t in os.listdir(f"/proc/{pid}/task")}


def test_raising_another_process_raises_every_thread_it_runs() -> None:
    import subprocess
    import sys

    from tools.rt.realtime import set_realtime_priority

    # a child with a thread of its own already running (as a bus server's per-client
    # handler when hil raises it): the call on its pid raises both
    child = subprocess.Popen(
        [sys.executable, "-c", "import sys, threading\n"
         "t = threading.Thread(target=sys.stdin.read, daemon=True); t.start()\n"
         "print('up', flush=True); sys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None and child.stdout.readline() == "up\n"
        assert len(_policies(child.pid)) >= 2
        problem = set_realtime_priority(3, child.pid)
        if problem is not None:
            pytest.skip(problem)  # not root / no CAP_SYS_NICE here
        assert set(_policies(child.pid).values()) == {os.SCHED_FIFO}
    finally:
        child.kill()
        child.wait()


def test_bus_server_rt_priority_covers_each_clients_threads(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import time

    import can

    from tools.rt.procs import python_module, start, stop, wait_for_output

    server = start("bus-server", python_module("tools.cli", "bus-server", "--port", "0",
                                               "--rt-priority", "4"),
                   tmp_path, capture_stdout=True)
    try:
        line = wait_for_output(server, "serving", 20)
        if "warning" in (tmp_path / ".bus-server.stderr").read_text():
            pytest.skip("no real-time scheduling here")
        url = line.split(" on ", 1)[1].split()[0]
        with can.Bus(interface="remote", channel=url):
            # the client's handler and its two relay threads, started after the raise
            deadline = time.monotonic() + 10
            while len(_policies(server.pid)) < 4:
                assert time.monotonic() < deadline
                time.sleep(0.01)
            policies = _policies(server.pid)
            assert policies[server.pid] == os.SCHED_FIFO
            assert os.sched_getparam(server.pid).sched_priority == 4
            assert set(policies.values()) == {os.SCHED_FIFO}, policies
    finally:
        stop(server)
