"""The bus server serves the bus and nothing else (issue 12, cases 5 and 6).

Every request goes to 127.0.0.1 only; the server runs in a thread of the test.
"""

from __future__ import annotations

import base64
import os
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import can
import pytest

from cvtbase.errors import InputError
from tools.cli import main
from tools.rt.bus_server import make_server


@pytest.fixture
def serve() -> Iterator[Any]:
    servers: list[Any] = []

    def start(**kwargs: Any) -> int:
        server = make_server("127.0.0.1", 0, **kwargs)
        threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True).start()
        servers.append(server)
        return int(server.server_port)

    yield start
    for server in servers:
        # each client's handler shuts its bus down, then leaves the list
        deadline = time.monotonic() + 5
        while server.clients and time.monotonic() < deadline:
            time.sleep(0.02)
        server.shutdown()
        server.server_close()


def _raw(port: int, request: str) -> bytes:
    """Send ``request`` as is (no path normalisation) and read the status line on."""
    with socket.create_connection(("127.0.0.1", port), timeout=5) as sock:
        sock.sendall(request.encode())
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = sock.recv(4096)
            if not chunk:
                break
            data += chunk
        return data


def _status(reply: bytes) -> int:
    return int(reply.split(b" ", 2)[1])


def _handshake(path: str = "/", origin: str | None = None) -> str:
    key = base64.b64encode(os.urandom(16)).decode()
    lines = [f"GET {path} HTTP/1.1", "Host: 127.0.0.1", "Upgrade: websocket",
             "Connection: Upgrade", f"Sec-WebSocket-Key: {key}", "Sec-WebSocket-Version: 13",
             "Sec-WebSocket-Protocol: can.binary+json.v1,can.json.v1"]
    if origin:
        lines.append(f"Origin: {origin}")
    return "\r\n".join(lines) + "\r\n\r\n"


@pytest.mark.parametrize("path", [
    "/../../../../../../../../etc/hostname",
    "/../../../../../../../../etc/passwd",
    "/", "/index.html", "/server.py", "/%2e%2e/%2e%2e/etc/hostname",
])
def test_no_file_is_served(serve: Any, path: str) -> None:
    port = serve()
    reply = _raw(port, f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
    assert _status(reply) == 404
    with open("/etc/hostname", "rb") as fh:
        hostname = fh.read().strip()
    assert not hostname or hostname not in reply.split(b"\r\n\r\n", 1)[-1]


def test_other_methods_are_refused(serve: Any) -> None:
    port = serve()
    reply = _raw(port, "POST / HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n")
    assert _status(reply) == 405


def test_websocket_from_a_web_page_is_refused(serve: Any) -> None:
    port = serve()
    assert _status(_raw(port, _handshake(origin="http://evil.example"))) == 403
    assert _status(_raw(port, _handshake(origin="null"))) == 403
    # the same handshake without Origin (python-can's client) is accepted
    assert _status(_raw(port, _handshake())) == 101


def test_token_is_required_when_given(serve: Any) -> None:
    token = "A" * 24
    port = serve(token=token)
    assert _status(_raw(port, _handshake("/"))) == 403
    assert _status(_raw(port, _handshake("/" + "B" * 24 + "/"))) == 403
    assert _status(_raw(port, _handshake(f"/{token}x/"))) == 403
    assert _status(_raw(port, _handshake(f"/{token}/"))) == 101


def test_python_can_clients_exchange_frames_with_the_token_in_the_url(serve: Any) -> None:
    token = "tok_" + "x" * 20
    port = serve(token=token)
    url = f"ws://127.0.0.1:{port}/{token}/"
    with can.Bus(interface="remote", channel=url) as a, \
            can.Bus(interface="remote", channel=url) as b:
        a.send(can.Message(arbitration_id=0x123, data=[1, 2, 3], is_extended_id=False))
        msg = b.recv(5)
        assert msg is not None and msg.arbitration_id == 0x123 and bytes(msg.data) == b"\1\2\3"
    with pytest.raises(Exception):  # noqa: B017 - python-can-remote asserts on the status
        can.Bus(interface="remote", channel=f"ws://127.0.0.1:{port}/")


def test_huge_websocket_frame_closes_the_connection(serve: Any) -> None:
    port = serve()
    with socket.create_connection(("127.0.0.1", port), timeout=5) as sock:
        sock.sendall(_handshake().encode())
        data = b""
        while b"\r\n\r\n" not in data:
            data += sock.recv(4096)
        assert _status(data) == 101
        # a masked binary frame announcing 2**40 bytes
        sock.sendall(bytes([0x82, 0xFF]) + (2**40).to_bytes(8, "big") + b"\0\0\0\0")
        sock.settimeout(5)
        rest = b""
        while True:
            chunk = sock.recv(4096)
            if not chunk:
                break  # closed by the server, which did not try to allocate 1 TiB
            rest += chunk


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.0.2.1", "example.com"])
def test_non_loopback_host_is_refused_without_allow_remote(host: str) -> None:
    with pytest.raises(InputError, match="--allow-remote"):
        make_server(host, 0)


def test_command_refuses_all_interfaces(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bus-server", "--host", "0.0.0.0", "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert "--allow-remote" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("port", ["99999", "-1", "x"])
def test_bad_port_is_one_line(capsys: pytest.CaptureFixture[str], port: str) -> None:
    assert main(["bus-server", "--port", port]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_allow_remote_needs_a_token() -> None:
    with pytest.raises(InputError, match="token"):
        make_server("127.0.0.1", 0, allow_remote=True)


def test_allow_remote_warns_and_prints_the_token_clients_need(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tools.rt.procs import python_module, start, stop, wait_for_output

    # loopback still (tests stay off the network); --allow-remote turns the token on
    server = start("bus-server", python_module("tools.cli", "bus-server", "--host", "127.0.0.1",
                                               "--port", "0", "--allow-remote"),
                   tmp_path, capture_stdout=True)
    try:
        line = wait_for_output(server, "serving", 30)
        url = line.split(" on ", 1)[1].split()[0]
        port = int(url.split(":")[2].split("/")[0])
        token = url.rstrip("/").rsplit("/", 1)[1]
        assert len(token) >= 16
        assert "warning" in server.stderr_path.read_text()
        assert _status(_raw(port, _handshake("/"))) == 403
        with can.Bus(interface="remote", channel=url) as a, \
                can.Bus(interface="remote", channel=url) as b:
            a.send(can.Message(arbitration_id=0x42, data=[7], is_extended_id=False))
            msg = b.recv(5)
            assert msg is not None and msg.arbitration_id == 0x42
    finally:
        stop(server)


@pytest.mark.parametrize("token", ["", "  "])
def test_an_empty_token_is_refused(capsys: pytest.CaptureFixture[str], token: str) -> None:
    assert main(["bus-server", "--port", "0", "--allow-remote", "--token", token]) == 2
    err = capsys.readouterr().err
    assert "empty token" in err and len(err.strip().splitlines()) == 1
