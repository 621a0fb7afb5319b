"""No client can poison the bus server: bad frames are refused to their sender only,
a client's failures, periodic tasks, slowness and silence end that client only.

Every test runs the server in a thread of the test on 127.0.0.1 and talks to it
with real sockets: python-can's ``remote`` clients and a raw WebSocket client
that sends what python-can never would.
"""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import threading
import time
from collections.abc import Iterator
from typing import Any

import can
import pytest

from tools.rt.bus_server import Limits, make_server

ID = 0x123


@pytest.fixture
def serve() -> Iterator[Any]:
    servers: list[Any] = []

    def start(**limits: Any) -> Any:
        server = make_server("127.0.0.1", 0, limits=Limits(**limits))
        threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True).start()
        servers.append(server)
        return server

    yield start
    for server in servers:
        deadline = time.monotonic() + 5
        while server.clients and time.monotonic() < deadline:
            time.sleep(0.02)
        server.shutdown()
        server.server_close()


class RawClient:
    """A WebSocket client written out by hand (masked frames, as RFC 6455 asks)."""

    def __init__(self, port: int, bus_request: bool = True) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(("GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                           "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: can.json.v1"
                           "\r\n\r\n").encode())
        self.buffer = b""
        while b"\r\n\r\n" not in self.buffer:
            chunk = self.sock.recv(4096)
            assert chunk, "closed during the handshake"
            self.buffer += chunk
        head, self.buffer = self.buffer.split(b"\r\n\r\n", 1)
        assert head.split()[1] == b"101", head
        if bus_request:
            self.send_json({"type": "bus_request", "payload": {"config": {}}})
            assert self.read_json()["type"] == "bus_response"

    def send_frame(self, opcode: int, data: bytes) -> None:
        mask = os.urandom(4)
        n = len(data)
        head = bytes([0x80 | opcode])
        if n < 126:
            head += bytes([0x80 | n])
        else:
            head += bytes([0x80 | 126]) + struct.pack(">H", n)
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def send_json(self, event: dict[str, Any]) -> None:
        self.send_frame(0x1, json.dumps(event).encode())

    def _exactly(self, n: int) -> bytes:
        while len(self.buffer) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise EOFError
            self.buffer += chunk
        out, self.buffer = self.buffer[:n], self.buffer[n:]
        return out

    def read_frame(self) -> tuple[int, bytes]:
        b1, b2 = self._exactly(2)
        n = b2 & 0x7F
        if n == 126:
            n = struct.unpack(">H", self._exactly(2))[0]
        elif n == 127:
            n = struct.unpack(">Q", self._exactly(8))[0]
        return b1 & 0xF, self._exactly(n)

    def read_json(self) -> dict[str, Any]:
        while True:
            opcode, data = self.read_frame()
            if opcode == 0x9:
                self.send_frame(0xA, data)
            elif opcode == 0x1:
                return dict(json.loads(data))

    def closed_by_server(self, timeout_s: float) -> bool:
        """True once the server has ended the connection (it reads all that is left)."""
        self.sock.settimeout(timeout_s)
        try:
            while self.sock.recv(65536):
                pass
        except TimeoutError:
            return False
        except OSError:
            return True
        return True

    def close(self) -> None:
        self.sock.close()


def _url(server: Any) -> str:
    return f"ws://127.0.0.1:{server.server_port}/"


def _gets_frames(listener: can.BusABC, sender: can.BusABC, n: int = 3) -> bool:
    """``sender``'s next ``n`` frames reach ``listener``."""
    for k in range(n):
        sender.send(can.Message(arbitration_id=ID, data=[k], is_extended_id=False))
        deadline = time.monotonic() + 5
        while True:
            msg = listener.recv(max(0.0, deadline - time.monotonic()))
            if msg is None:
                return False
            if msg.arbitration_id == ID and bytes(msg.data) == bytes([k]):
                break
    return True


POISON = [
    {"arbitration_id": 99999999999, "data": [1]},
    {"arbitration_id": "x", "data": [1]},
    {"arbitration_id": 0x10, "dlc": 300, "data": [1]},
    {"arbitration_id": 0x800, "data": [1]},  # 12 bits, not extended
    {"arbitration_id": 0x20000000, "is_extended_id": True, "data": []},
    {"arbitration_id": 0x10, "data": [256]},
    {"arbitration_id": 0x10, "data": list(range(9))},
    {"arbitration_id": 0x10, "data": [1], "is_extended_id": "yes"},
    {"arbitration_id": 0x10, "data": [1], "timestamp": "now"},
    {"arbitration_id": 0x10, "data": [1], "bogus": 1},
    {"arbitration_id": 0x10, "data": "abc"},
    {"arbitration_id": True, "data": [1]},
]


@pytest.mark.parametrize("payload", POISON, ids=[str(i) for i in range(len(POISON))])
def test_a_malformed_frame_is_refused_to_its_sender_only(serve: Any, payload: Any) -> None:
    server = serve()
    with can.Bus(interface="remote", channel=_url(server)) as a, \
            can.Bus(interface="remote", channel=_url(server)) as b:
        raw = RawClient(server.server_port)
        try:
            raw.send_json({"type": "message", "payload": payload})
            reply = raw.read_json()
            assert reply["type"] == "error" and reply["payload"].startswith("refused: ")
            # nothing reached the bus, both other clients still exchange frames
            assert _gets_frames(a, b) and _gets_frames(b, a)
            # the sender is still connected and its good frames are served
            raw.send_json({"type": "message", "payload": {"arbitration_id": ID, "data": [9]}})
            msg = a.recv(5)
            assert msg is not None and msg.arbitration_id == ID and bytes(msg.data) == b"\x09"
        finally:
            raw.close()


@pytest.mark.parametrize("event", [
    [1, 2], {"no": "type"}, {"type": "periodic_start", "payload": 5},
    {"type": "periodic_start", "payload": {"msg": {"arbitration_id": 1, "data": []},
                                           "period": 0}},
    {"type": "periodic_start", "payload": {"msg": {"arbitration_id": 1, "data": []},
                                           "period": float("nan")}},
    {"type": "periodic_stop", "payload": 77}, {"type": "shutdown"},
])
def test_bad_requests_are_refused_with_an_error(serve: Any, event: Any) -> None:
    server = serve()
    with can.Bus(interface="remote", channel=_url(server)) as a, \
            can.Bus(interface="remote", channel=_url(server)) as b:
        raw = RawClient(server.server_port)
        try:
            raw.send_frame(0x1, json.dumps(event).replace("NaN", "NaN").encode())
            assert raw.read_json()["type"] == "error"
            assert _gets_frames(a, b)
        finally:
            raw.close()


def test_a_binary_frame_out_of_range_is_refused(serve: Any) -> None:
    server = serve()
    with can.Bus(interface="remote", channel=_url(server)) as a, \
            can.Bus(interface="remote", channel=_url(server)) as b:
        raw = RawClient(server.server_port)
        try:
            # ID 0xFFFFFFFF, dlc 200, extended flag: python-can-remote's encoding
            raw.send_frame(0x2, b"\x01" + struct.pack(">dIBB", 0.0, 0xFFFFFFFF, 200, 1) + b"\0")
            assert raw.read_json()["type"] == "error"
            assert _gets_frames(a, b)
        finally:
            raw.close()


def test_periodic_tasks_end_with_their_connection(serve: Any) -> None:
    server = serve()
    with can.Bus(interface="remote", channel=_url(server)) as listener:
        raw = RawClient(server.server_port)
        raw.send_json({"type": "periodic_start", "payload": {
            "msg": {"arbitration_id": 0x55, "data": [1]}, "period": 0.001}})
        first = listener.recv(5)
        assert first is not None and first.arbitration_id == 0x55
        raw.close()
        deadline = time.monotonic() + 5
        while server.clients[1:] and time.monotonic() < deadline:
            time.sleep(0.02)
        assert len(server.clients) == 1  # the listener alone
        while listener.recv(0.2) is not None:  # frames sent before the end drain
            pass
        assert listener.recv(0.5) is None  # and no more come


def test_a_client_that_never_reads_is_dropped_not_queued(serve: Any) -> None:
    server = serve(max_queued=200, send_timeout_s=2.0, send_buffer_bytes=16384)
    with can.Bus(interface="remote", channel=_url(server)) as sender, \
            can.Bus(interface="remote", channel=_url(server)) as listener:
        raw = RawClient(server.server_port)
        raw.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        try:
            sender.send_periodic(can.Message(arbitration_id=0x66, data=bytes(8),
                                             is_extended_id=False), 0.001)
            deadline = time.monotonic() + 20
            while len(server.clients) > 2 and time.monotonic() < deadline:
                assert listener.recv(1) is not None  # a reading client keeps getting frames
            assert len(server.clients) == 2, "the client that does not read is still served"
            assert raw.closed_by_server(5)
            sender.stop_all_periodic_tasks()
        finally:
            raw.close()


def test_a_silent_half_open_connection_is_closed_after_the_idle_timeout(serve: Any) -> None:
    server = serve(idle_timeout_s=0.6, ping_interval_s=0.2)
    with can.Bus(interface="remote", channel=_url(server)) as a, \
            can.Bus(interface="remote", channel=_url(server)) as b:
        raw = RawClient(server.server_port)  # then sends and reads nothing: as a peer gone
        try:
            deadline = time.monotonic() + 5
            # python-can clients that read answer the pings that come with the frames: kept
            while not raw.closed_by_server(0.05):
                assert _gets_frames(a, b, 1)
                assert time.monotonic() < deadline, "the silent client is still connected"
            while len(server.clients) > 2 and time.monotonic() < deadline:
                assert _gets_frames(a, b, 1)
            for _ in range(20):  # over three idle timeouts more
                assert _gets_frames(a, b, 1) and _gets_frames(b, a, 1)
                time.sleep(0.05)
            assert len(server.clients) == 2
        finally:
            raw.close()


def test_a_listener_on_a_quiet_bus_is_not_pinged_out(serve: Any) -> None:
    """A ping only comes with a frame: a python-can client's recv(timeout) on a quiet bus
    returns None on time, and its recv loop ends only when the frames do."""
    server = serve(idle_timeout_s=5.0, ping_interval_s=0.2)
    with can.Bus(interface="remote", channel=_url(server)) as a, \
            can.Bus(interface="remote", channel=_url(server)) as b:
        start = time.monotonic()
        assert a.recv(1.0) is None and time.monotonic() - start < 3.0
        for k in range(200):
            b.send(can.Message(arbitration_id=ID, data=[k & 0xFF], is_extended_id=False))
        time.sleep(1.0)  # pings due while nobody reads
        frames = 0
        while a.recv(0.5) is not None:
            frames += 1
        assert frames == 200
        assert len(server.clients) == 2


def test_a_connection_that_never_does_the_handshake_is_closed(serve: Any) -> None:
    server = serve(handshake_timeout_s=0.5)
    with socket.create_connection(("127.0.0.1", server.server_port), timeout=5) as sock:
        assert sock.recv(100) == b""  # closed by the server after 0.5 s


def test_a_websocket_without_a_bus_request_is_closed(serve: Any) -> None:
    server = serve(handshake_timeout_s=0.5)
    raw = RawClient(server.server_port, bus_request=False)
    try:
        assert raw.closed_by_server(5)
    finally:
        raw.close()


def test_connections_over_the_limit_are_closed(serve: Any) -> None:
    server = serve(max_connections=2)
    with can.Bus(interface="remote", channel=_url(server)), \
            can.Bus(interface="remote", channel=_url(server)):
        with pytest.raises(Exception):  # noqa: B017 - python-can-remote asserts on the reply
            can.Bus(interface="remote", channel=_url(server))
    deadline = time.monotonic() + 5
    while server.connections and time.monotonic() < deadline:
        time.sleep(0.02)
    with can.Bus(interface="remote", channel=_url(server)) as again:  # room again
        assert again.channel_info


def test_disconnects_are_one_line_each(serve: Any, caplog: pytest.LogCaptureFixture,
                                      capfd: pytest.CaptureFixture[str]) -> None:
    server = serve()
    with can.Bus(interface="remote", channel=_url(server)) as a:
        for _ in range(3):
            raw = RawClient(server.server_port)
            raw.send_json({"type": "message", "payload": {"arbitration_id": -1, "data": []}})
            raw.read_json()
            raw.close()
        with can.Bus(interface="remote", channel=_url(server)) as b:
            assert _gets_frames(a, b)
    deadline = time.monotonic() + 5
    while server.clients and time.monotonic() < deadline:
        time.sleep(0.02)
    lines = [r.getMessage() for r in caplog.records if r.name == "cvtbench.bus_server"]
    assert sum("disconnected" in line for line in lines) == 5, lines
    assert all("\n" not in line for line in lines)
    assert not any(r.exc_info for r in caplog.records)
    assert "Traceback" not in capfd.readouterr().err
