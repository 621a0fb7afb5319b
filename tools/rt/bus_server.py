"""The bus server of ``cvtbench bus-server`` / ``hil``: a python-can-remote
WebSocket endpoint that serves the bus and nothing else.

python-can-remote's own ``RemoteServer`` also serves a trace web page from its
package folder by joining the request path onto it (``/../../etc/hostname``
is served), accepts a WebSocket from any web page (no ``Origin`` check) and
binds ``0.0.0.0`` by default.  :class:`BusServer` keeps its wire protocol
(the clients are python-can's unchanged ``remote`` interface) with its own
HTTP handler:

* a plain HTTP request gets 404: there is no file serving at all;
* a WebSocket handshake carrying an ``Origin`` header gets 403: browsers
  always send one, python-can's client never does, so a web page open on
  the bench PC cannot inject frames;
* with a token (``--allow-remote``), the handshake's path must be
  ``/TOKEN`` (or ``/TOKEN/``), compared in constant time, else 403; the
  clients give it in their channel URL, ``ws://HOST:PORT/TOKEN/`` (python-
  can-remote sends the URL's path, and nothing else, in its handshake);
* the client's bus configuration is ignored: it gets the served bus;
* a WebSocket frame over :data:`MAX_FRAME_BYTES` closes the connection.

:func:`check_bind_host` refuses any address but loopback unless remote
access is asked for.
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import logging
import math
import queue
import secrets
import select
import socket
import struct
import sys
import threading
import time
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, HTTPServer
from socketserver import ThreadingMixIn
from typing import Any

import can

from cvtbase.errors import InputError
from tools.rt.bus import no_delay, open_bus_kwargs

logger = logging.getLogger("cvtbench.bus_server")

#: the largest WebSocket frame a client may send (a CAN FD frame is < 100 bytes)
MAX_FRAME_BYTES = 64 * 1024
#: header lines and request line sizes are bounded by http.server already (64 KiB, 100 headers)
#: python-can-remote's binary frame after its type byte: timestamp, ID, DLC, flags
BINARY_HEADER = struct.Struct(">dIBB")
#: WebSocket opcodes (RFC 6455)
TEXT, BINARY, CLOSE, PING, PONG = 0x1, 0x2, 0x8, 0x9, 0xA
#: the shortest period of a client's periodic task (the bus's own frames are 10 ms)
MIN_PERIOD_S = 0.001


@dataclass(frozen=True)
class Limits:
    """What one client may hold of the server, and how long it may stay silent."""

    #: connections at once (handshaking or served); more are closed at once
    max_connections: int = 32
    #: frames (and error replies) waiting for one client; a client that lets more
    #: pile up is not reading and is dropped
    max_queued: int = 10_000
    #: periodic tasks one client may run
    max_tasks: int = 64
    #: seconds for the HTTP upgrade and the bus request
    handshake_timeout_s: float = 10.0
    #: a client that sends nothing (not even the pong to the server's ping) this long
    #: is idle or half-open, and is dropped
    idle_timeout_s: float = 30.0
    #: the server pings a client it has sent nothing for this long
    ping_interval_s: float = 5.0
    #: a send to a client's socket blocked this long drops the client
    send_timeout_s: float = 10.0
    #: the kernel's send buffer of a client's socket (bounded: a client that does not
    #: read holds at most this much of the kernel's memory, then its queue fills)
    send_buffer_bytes: int = 256 * 1024



def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind_host(host: str, allow_remote: bool) -> None:
    """A one-line error for a non-loopback address without ``allow_remote``."""
    if not allow_remote and not is_loopback(host):
        raise InputError(
            f"--host {host}: the bus server listens on loopback only (127.0.0.1, ::1); "
            "to serve other machines give --allow-remote (clients then need the token it prints)"
        )


def new_token() -> str:
    return secrets.token_urlsafe(18)


def _websocket_class() -> tuple[type, Any]:
    # start-up: python-can-remote (~50 ms) only when a bus server runs, not for --help
    from can_remote.websocket import WebSocket, WebsocketClosed, get_accept_key

    class BoundedWebSocket(WebSocket):  # type: ignore[misc]
        """python-can-remote's WebSocket, refusing frames over MAX_FRAME_BYTES."""

        def _read_exactly(self, n):  # type: ignore[no-untyped-def]
            if n > MAX_FRAME_BYTES:
                raise WebsocketClosed(1009, f"frame of {n} bytes is over {MAX_FRAME_BYTES}")
            return super()._read_exactly(n)

    return BoundedWebSocket, get_accept_key


class ClientRefused(Exception):
    """A message from a client that is not a valid CAN frame or request (one line)."""


#: the fields a client's frame may carry (python-can-remote's JSON message payload)
_BOOL_FIELDS = ("is_extended_id", "is_remote_frame", "is_error_frame", "is_fd",
                "bitrate_switch", "error_state_indicator")
_MESSAGE_FIELDS = frozenset(("timestamp", "arbitration_id", "dlc", "data", "channel",
                             "is_rx") + _BOOL_FIELDS)
#: the data lengths a CAN FD frame may have
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


def checked_frame(payload: object) -> can.Message:
    """A client's frame as a :class:`can.Message`, every field checked (ClientRefused).

    An ID in range for its kind (11 bits standard, 29 extended), data of 0..8
    bytes (a CAN FD length up to 64 with ``is_fd``), a ``dlc`` equal to it
    (remote frames: 0..8, no data), flags true or false, a finite timestamp:
    whatever python-can's own senders and the other clients' encoders accept.
    """
    if not isinstance(payload, dict):
        raise ClientRefused("a message payload must be an object")
    unknown = sorted(set(payload) - _MESSAGE_FIELDS)
    if unknown:
        raise ClientRefused(f"unknown message field(s): {', '.join(map(str, unknown))}")
    flags = {}
    for name in _BOOL_FIELDS:
        value = payload.get(name, False)
        if not isinstance(value, bool):
            raise ClientRefused(f"{name} must be true or false, not {value!r:.40}")
        flags[name] = value
    arb_id = payload.get("arbitration_id")
    if isinstance(arb_id, bool) or not isinstance(arb_id, int):
        raise ClientRefused(f"arbitration_id must be an integer, not {arb_id!r:.40}")
    limit = 0x1FFFFFFF if flags["is_extended_id"] else 0x7FF
    if not 0 <= arb_id <= limit:
        kind = "extended (29-bit)" if flags["is_extended_id"] else "standard (11-bit)"
        raise ClientRefused(f"arbitration_id {arb_id} is out of range for a {kind} ID "
                            f"(0..{limit:#x})")
    data = payload.get("data", [])
    if isinstance(data, (bytes, bytearray)):
        data = list(data)
    if not isinstance(data, list) or not all(
            isinstance(b, int) and not isinstance(b, bool) and 0 <= b <= 255 for b in data):
        raise ClientRefused("data must be a list of bytes (integers 0..255)")
    if flags["is_fd"]:
        if len(data) not in FD_LENGTHS:
            raise ClientRefused(f"a CAN FD frame of {len(data)} bytes: the lengths are "
                                f"{', '.join(map(str, FD_LENGTHS))}")
    elif len(data) > 8:
        raise ClientRefused(f"a classic CAN frame of {len(data)} bytes (at most 8)")
    dlc = payload.get("dlc", len(data))
    if isinstance(dlc, bool) or not isinstance(dlc, int):
        raise ClientRefused(f"dlc must be an integer, not {dlc!r:.40}")
    if flags["is_remote_frame"]:
        if data or flags["is_fd"] or not 0 <= dlc <= 8:
            raise ClientRefused("a remote frame has no data, is not CAN FD and has dlc 0..8")
    elif dlc != len(data):
        raise ClientRefused(f"dlc {dlc} does not match the {len(data)} data bytes")
    if (flags["bitrate_switch"] or flags["error_state_indicator"]) and not flags["is_fd"]:
        raise ClientRefused("bitrate_switch and error_state_indicator are CAN FD flags")
    timestamp = payload.get("timestamp", 0.0)
    if (isinstance(timestamp, bool) or not isinstance(timestamp, (int, float))
            or not math.isfinite(timestamp)):
        raise ClientRefused(f"timestamp must be a finite number, not {timestamp!r:.40}")
    return can.Message(timestamp=float(timestamp), arbitration_id=arb_id, dlc=dlc,
                       data=bytes(data), **flags)


def _binary_frame(data: bytes) -> can.Message:
    """A frame in python-can-remote's binary encoding, checked as :func:`checked_frame`."""
    if len(data) < 1 + BINARY_HEADER.size or data[0] != 1:
        raise ClientRefused("a binary message must be a type-1 frame of at least 15 bytes")
    timestamp, arb_id, dlc, bits = BINARY_HEADER.unpack_from(data, 1)
    if bits & ~0x3F:
        raise ClientRefused(f"unknown binary frame flags {bits:#x}")
    payload: dict[str, Any] = {"timestamp": timestamp, "arbitration_id": arb_id, "dlc": dlc,
                               "data": list(data[1 + BINARY_HEADER.size:])}
    for bit, name in enumerate(_BOOL_FIELDS):
        payload[name] = bool(bits & (1 << bit))
    return checked_frame(payload)


def checked_period(payload: dict[str, Any]) -> tuple[can.Message, float, float | None]:
    """(frame, period, duration) of a ``periodic_start`` request (ClientRefused)."""
    msg = checked_frame(payload.get("msg"))
    period = payload.get("period")
    if (isinstance(period, bool) or not isinstance(period, (int, float))
            or not math.isfinite(period) or period < MIN_PERIOD_S):
        raise ClientRefused(f"period must be a number of seconds >= {MIN_PERIOD_S}, "
                            f"not {period!r:.40}")
    duration = payload.get("duration")
    if duration is not None and (isinstance(duration, bool)
                                 or not isinstance(duration, (int, float))
                                 or not math.isfinite(duration) or duration <= 0):
        raise ClientRefused(f"duration must be a positive number of seconds or null, "
                            f"not {duration!r:.40}")
    return msg, float(period), None if duration is None else float(duration)


class BusRequestHandler(BaseHTTPRequestHandler):
    """WebSocket upgrades to the served bus; every other request is refused."""

    protocol_version = "HTTP/1.1"
    server_version = "cvtbench-bus"
    sys_version = ""
    disable_nagle_algorithm = True
    server: BusServer

    def setup(self) -> None:
        super().setup()
        # the HTTP request must come within the handshake timeout (a silent connection)
        self.connection.settimeout(self.server.limits.handshake_timeout_s)

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the base's name
        logger.debug(format, *args)

    def _refuse(self, code: int, why: str) -> None:
        logger.info("refused %s %r from %s: %s", self.command, self.path,
                    self.address_string(), why)
        self.close_connection = True
        self.send_error(code, why)

    def do_GET(self) -> None:
        if self.headers.get("Upgrade", "").lower() != "websocket":
            self._refuse(404, "not found: this server serves a CAN bus over WebSocket only")
            return
        if "Origin" in self.headers:
            self._refuse(403, "cross-origin WebSocket refused (a web page may not use the bus)")
            return
        if not self.server.path_allowed(self.path):
            self._refuse(403, "wrong or missing token")
            return
        key = self.headers.get("Sec-WebSocket-Key")
        if not key or self.headers.get("Sec-WebSocket-Version") != "13":
            self._refuse(400, "not a WebSocket version 13 handshake")
            return
        ws_cls, accept_key = _websocket_class()
        self.send_response(101)
        self.send_header("Upgrade", "WebSocket")
        self.send_header("Connection", "Upgrade")
        self.send_header("Sec-WebSocket-Accept", accept_key(key))
        offered = [p.strip() for p in self.headers.get("Sec-WebSocket-Protocol", "").split(",")]
        protocol = "can.binary+json.v1" if "can.binary+json.v1" in offered else "can.json.v1"
        self.send_header("Sec-WebSocket-Protocol", protocol)
        self.end_headers()
        self.wfile.flush()
        self.close_connection = True
        client = ServedClient(self.server, ws_cls(None, protocol, sock=self.request),
                              self.address_string() + f":{self.client_address[1]}")
        with self.server.lock:
            self.server.clients.append(client)
        try:
            client.serve()
        finally:
            with self.server.lock:
                self.server.clients.remove(client)

    def _not_allowed(self) -> None:
        self._refuse(405, "method not allowed")

    do_HEAD = do_POST = do_PUT = do_DELETE = do_OPTIONS = do_PATCH = _not_allowed


class BusServer(ThreadingMixIn, HTTPServer):
    """The served bus on ``(host, port)``; ``token`` None = no token needed."""

    daemon_threads = True

    def __init__(self, host: str, port: int, config: dict[str, Any],
                 token: str | None = None, limits: Limits | None = None) -> None:
        self.config = config
        self.token = token
        self.limits = limits or Limits()
        self.clients: list[ServedClient] = []
        self.lock = threading.Lock()
        #: accepted connections still open (handshaking or served)
        self.connections: set[int] = set()
        if ":" in host:
            self.address_family = socket.AF_INET6
        HTTPServer.__init__(self, (host, port), BusRequestHandler)

    def path_allowed(self, path: str) -> bool:
        wanted = "/" if self.token is None else f"/{self.token}"
        got = path.split("?", 1)[0]
        if self.token is not None:
            got = got.rstrip("/")
        return hmac.compare_digest(got.encode("utf-8", "replace"), wanted.encode())

    def get_request(self):  # type: ignore[no-untyped-def]
        sock, address = super().get_request()
        no_delay(sock)
        keep_alive(sock, self.limits.idle_timeout_s)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, self.limits.send_buffer_bytes)
        except OSError:
            pass
        return sock, address

    def verify_request(self, request: Any, client_address: Any) -> bool:
        with self.lock:
            if len(self.connections) >= self.limits.max_connections:
                refused = True
            else:
                refused = False
                self.connections.add(id(request))
        if refused:
            logger.warning("bus-server: refused %s:%s: %d connections open (the limit)",
                           *client_address[:2], self.limits.max_connections)
        return not refused

    def shutdown_request(self, request: Any) -> None:
        with self.lock:
            self.connections.discard(id(request))
        super().shutdown_request(request)

    def handle_error(self, request: Any, client_address: Any) -> None:
        """One line for a connection that failed (socketserver prints a traceback)."""
        exc = sys.exc_info()[1]
        logger.warning("bus-server: connection %s:%s ended: %s", *client_address[:2],
                       _why(exc) if exc is not None else "unknown error")


def make_server(host: str, port: int, interface: str = "virtual", channel: str = "cvtbench",
                token: str | None = None, allow_remote: bool = False,
                bus_kwargs: dict[str, Any] | None = None,
                limits: Limits | None = None) -> BusServer:
    """The bus server (:class:`tools.rt.bus_server.BusServer`) bound to ``host:port``.

    Loopback only unless ``allow_remote``; ``token`` (required with
    ``allow_remote``) is the path clients must give: ``ws://HOST:PORT/TOKEN/``.
    ``.server_port`` holds the port.  ``bus_kwargs`` (bitrate, fd, ...) go to
    the served bus, opened once per client.  ``limits``: per-client bounds and
    timeouts (:class:`Limits`).
    """
    check_bind_host(host, allow_remote)
    if allow_remote and not token:
        raise InputError("a bus server open to other machines needs a token")
    if not 0 <= port <= 65535:
        raise InputError(f"--port {port}: expected 0..65535")
    logging.getLogger("can_remote").setLevel(logging.WARNING)
    logging.getLogger("can.remote").setLevel(logging.WARNING)
    try:
        return BusServer(host, port, {**(bus_kwargs or {}), "interface": interface,
                                      "channel": channel}, token=token, limits=limits)
    except OSError as exc:
        raise InputError(f"cannot listen on {host}:{port} ({exc.strerror or exc})") from None


class ServedClient:
    """One client on the served bus: its frames checked onto the bus, the bus's frames
    through a bounded queue to it, its periodic tasks, its timeouts; every failure of
    its own ends its connection only (one line in the log)."""

    def __init__(self, server: BusServer, websocket: Any, name: str) -> None:
        from can_remote.protocol import RemoteProtocolBase  # start-up: as _websocket_class

        self.server = server
        self.ws = websocket
        self.name = name
        self.proto = RemoteProtocolBase(websocket)
        self.sock: socket.socket = websocket.socket
        self.queue: queue.Queue[Any] = queue.Queue(maxsize=server.limits.max_queued)
        self.tasks: dict[int, Any] = {}
        self.closed = threading.Event()
        self.reason: str | None = None
        self.refused = 0
        self.last_heard = time.monotonic()
        #: when the oldest ping the client has not answered (nor sent anything since) went
        self.unanswered_since: float | None = None
        self.bus: can.BusABC | None = None

    # -- the connection's end ------------------------------------------------------
    def close(self, reason: str) -> None:
        """End the connection (once): the socket shut, so every thread of it returns."""
        with self.server.lock:
            if self.closed.is_set():
                return
            self.reason = reason
            self.closed.set()
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass

    # -- the handler thread: handshake, then the client's frames onto the bus --------
    def serve(self) -> None:
        limits = self.server.limits
        self.sock.settimeout(limits.send_timeout_s)
        try:
            event = self._first_event(limits.handshake_timeout_s)
            if not isinstance(event, dict) or event.get("type") != "bus_request":
                raise ClientRefused("the first message was not a bus request")
            self.bus = open_bus_kwargs(**dict(self.server.config))
            self.proto.send("bus_response", {"channel_info": self.bus.channel_info})
        except (ClientRefused, InputError) as exc:
            self.close(str(exc))
            self._finish()
            return
        except Exception as exc:  # noqa: BLE001 - a socket error ends this client only
            self.close(_why(exc))
            self._finish()
            return
        threads = [threading.Thread(target=self._bus_to_queue, daemon=True,
                                    name=f"bus->{self.name}"),
                   threading.Thread(target=self._queue_to_client, daemon=True,
                                    name=f"->{self.name}")]
        for thread in threads:
            thread.start()
        try:
            self._client_to_bus()
        except Exception as exc:  # noqa: BLE001 - whatever it is, this client only
            self.close(_why(exc))
        finally:
            self.close("closed")
            for thread in threads:
                thread.join(2.0)
            self._finish()

    def _finish(self) -> None:
        for task in self.tasks.values():
            try:
                task.stop()
            except Exception:  # noqa: BLE001, S110 - a task that is gone is stopped
                pass
        self.tasks.clear()
        if self.bus is not None:
            self.bus.shutdown()
        logger.warning("bus-server: client %s disconnected (%s)%s", self.name, self.reason,
                       f"; {self.refused} message(s) refused" if self.refused else "")

    def _first_event(self, timeout_s: float) -> Any:
        ready, _, _ = select.select([self.sock], [], [], timeout_s)
        if not ready:
            raise ClientRefused(f"no bus request within {timeout_s:g} s")
        opcode, data = self.ws.read_frame()
        if opcode != TEXT:
            raise ClientRefused("the first message was not a bus request")
        return _json(data)

    def _client_to_bus(self) -> None:
        limits = self.server.limits
        while not self.closed.is_set():
            ready, _, _ = select.select([self.sock], [], [], min(limits.ping_interval_s, 0.5))
            if self.closed.is_set():
                return
            if not ready:
                since = self.unanswered_since
                silent = 0.0 if since is None else time.monotonic() - since
                if silent > limits.idle_timeout_s:
                    self.close(f"nothing heard for {silent:.1f} s (idle or half-open; "
                               f"limit {limits.idle_timeout_s:g} s)")
                    return
                continue
            opcode, data = self.ws.read_frame()
            self.last_heard = time.monotonic()
            self.unanswered_since = None
            if opcode == CLOSE:
                self.close("the client closed the connection")
                return
            if opcode == PING:
                self.ws.send_frame(PONG, bytes(data))
                continue
            if opcode == PONG:
                continue
            try:
                self._handle(opcode, data)
            except ClientRefused as exc:
                self.refused += 1
                self._to_client(("error", f"refused: {exc}"))
                if self.refused == 1 or self.refused % 1000 == 0:
                    logger.warning("bus-server: client %s: refused (%d so far): %s",
                                   self.name, self.refused, exc)

    def _handle(self, opcode: int, data: bytearray) -> None:
        assert self.bus is not None
        if opcode == BINARY:
            self._send(_binary_frame(bytes(data)))
            return
        if opcode != TEXT:
            raise ClientRefused(f"unknown WebSocket opcode {opcode}")
        event = _json(data)
        kind = event.get("type")
        payload = event.get("payload")
        if kind == "message":
            self._send(checked_frame(payload))
        elif kind == "periodic_start":
            if not isinstance(payload, dict):
                raise ClientRefused("periodic_start needs an object payload")
            msg, period, duration = checked_period(payload)
            task = self.tasks.get(msg.arbitration_id)
            if task is not None:
                task.modify_data(msg)
                return
            if len(self.tasks) >= self.server.limits.max_tasks:
                raise ClientRefused(f"at most {self.server.limits.max_tasks} periodic tasks "
                                    "per client")
            self.tasks[msg.arbitration_id] = self.bus.send_periodic(msg, period, duration)
        elif kind == "periodic_stop":
            task = self.tasks.pop(payload, None) if isinstance(payload, int) else None
            if task is None:
                raise ClientRefused(f"no periodic task for ID {payload!r:.40}")
            task.stop()
        else:
            raise ClientRefused(f"unknown message type {kind!r:.40}")

    def _send(self, msg: can.Message) -> None:
        assert self.bus is not None
        try:
            self.bus.send(msg)
        except (can.CanError, OSError, ValueError) as exc:
            raise ClientRefused(f"the bus did not take the frame ({exc})") from None

    # -- the bus's frames to the client ----------------------------------------------
    def _to_client(self, item: Any) -> None:
        try:
            self.queue.put_nowait(item)
        except queue.Full:
            self.close(f"not reading: {self.queue.maxsize} frames waiting for it")

    def _bus_to_queue(self) -> None:
        assert self.bus is not None
        try:
            while not self.closed.is_set():
                msg = self.bus.recv(0.2)
                if msg is not None:
                    self._to_client(msg)
        except Exception as exc:  # noqa: BLE001 - the served bus failed for this client
            self.close(f"the served bus failed: {_why(exc)}")

    def _queue_to_client(self) -> None:
        """Frames and replies to the client, a ping before a frame every
        ``ping_interval_s``: python-can-remote's client answers it when it reads, and
        then reads the frame right behind it (a ping alone, on a quiet bus, would hold
        its ``recv`` until the next frame). A client that does not answer within
        ``idle_timeout_s`` is dropped by the receive side (idle or half-open)."""
        interval = self.server.limits.ping_interval_s
        next_ping = time.monotonic() + interval
        try:
            while not self.closed.is_set():
                try:
                    item = self.queue.get(timeout=0.1)
                except queue.Empty:
                    continue
                now = time.monotonic()
                if now >= next_ping:
                    self.ws.send_frame(PING, b"")
                    if self.unanswered_since is None:
                        self.unanswered_since = now
                    next_ping = now + interval
                if isinstance(item, tuple):
                    self.proto.send(*item)
                else:
                    self.proto.send_msg(item)
        except Exception as exc:  # noqa: BLE001 - a send failure ends this client only
            self.close(_why(exc))


def _json(data: bytearray) -> dict[str, Any]:
    try:
        event = json.loads(bytes(data).decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise ClientRefused(f"not JSON ({exc})") from None
    if not isinstance(event, dict):
        raise ClientRefused("a message must be a JSON object")
    return event


def _why(exc: BaseException) -> str:
    if type(exc).__name__ == "WebsocketClosed":
        reason = getattr(exc, "reason", "")
        return "the connection closed" + (f" ({reason})" if reason
                                          else "")
    if isinstance(exc, socket.timeout):
        return "a send or receive timed out"
    if isinstance(exc, OSError):
        return exc.strerror or type(exc).__name__
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def keep_alive(sock: socket.socket, idle_s: float) -> None:
    """TCP keep-alive probes after ``idle_s`` of silence: a peer that vanished (a
    half-open connection) is then seen by the kernel too, not only by the pings."""
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE, 1)
        if hasattr(socket, "TCP_KEEPIDLE"):
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_KEEPIDLE, max(1, int(idle_s)))
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_KEEPINTVL, 1)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_KEEPCNT, 3)
    except OSError:
        pass
