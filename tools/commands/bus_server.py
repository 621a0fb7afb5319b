"""``cvtbench bus-server``: a python-can-remote server for two processes on one machine.

Where there is no SocketCAN (no vcan0), run the plant and the TCU as two
processes on a shared virtual bus served over a loopback WebSocket::

    cvtbench bus-server --port 54701 &
    cvtbench plant -i remote -c ws://127.0.0.1:54701/
    cvtbench ecu   -i remote -c ws://127.0.0.1:54701/

The served bus is python-can's ``virtual`` bus ``cvtbench`` unless the bus
flags name another (``-i socketcan -c can0``: every client then gets its
own handle on that bus); python-can's tools join it too
(``python -m can.viewer -i remote -c ws://127.0.0.1:54701/``).

It serves the bus and nothing else: a plain HTTP request gets 404, a
WebSocket handshake from a web page (one with an ``Origin`` header) 403.
It listens on loopback only (``--host`` 127.0.0.1 or ::1); ``--allow-remote``
lets it listen on other addresses, with a warning and a token it prints,
which every client gives as the path of its channel URL::

    cvtbench bus-server --host 0.0.0.0 --port 54701 --allow-remote
    cvtbench plant --interface remote --channel ws://BENCH:54701/TOKEN/
"""

from __future__ import annotations

import argparse
import gc
import os
import re
import sys

from cvtbase.bounds import number_in
from cvtbase.errors import InputError
from tools.rt.bus import add_bus_arguments, open_bus_kwargs, resolved_bus_config
from tools.rt.bus_server import make_server, new_token
from tools.rt.realtime import set_realtime_priority

HELP = "serve a virtual CAN bus over a loopback WebSocket (python-can-remote)"
DEFAULT_PORT = 54701


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser("bus-server", help=HELP, description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to bind (default 127.0.0.1; other than loopback only "
                        "with --allow-remote)")
    parser.add_argument("--port", type=port_number, default=DEFAULT_PORT,
                        help=f"TCP port (default {DEFAULT_PORT}; 0 = any free)")
    parser.add_argument("--allow-remote", action="store_true",
                        help="allow a non-loopback --host; clients must then give the printed "
                        "token in their URL (ws://HOST:PORT/TOKEN/)")
    parser.add_argument("--token", default=None, metavar="TOKEN",
                        help="with --allow-remote: the token (default: a new random one)")
    parser.add_argument("--rt-priority", type=priority_number, default=0, metavar="N",
                        help="SCHED_FIFO priority for the server and every client's threads "
                        "(default 0 = normal scheduling; give it the nodes' priority, 10 as "
                        "hil's, when they run real-time: the bus is part of the bench, and at "
                        "normal priority other load starves it). Needs root or CAP_SYS_NICE; "
                        "without it a warning and normal scheduling")
    add_bus_arguments(parser, default_interface="virtual", default_channel="cvtbench")
    parser.add_argument("--bus-channel", dest="channel", metavar="CHANNEL",
                        help="the same as -c/--channel: the served bus (default cvtbench)")
    parser.set_defaults(handler=run)


port_number = number_in(0, 65535, "a TCP port 0..65535", whole=True)
priority_number = number_in(0, 99, "a SCHED_FIFO priority 0..99", whole=True)


def run(args: argparse.Namespace) -> int:
    token = None
    if args.token is not None and not args.allow_remote:
        raise InputError("--token is for --allow-remote (a loopback server needs none)")
    if args.token is not None and not args.token.strip():
        raise InputError("--token '': an empty token would let anyone in; leave --token out "
                         "for a new random one")
    if args.allow_remote:
        token = new_token() if args.token is None else args.token
        if not re.fullmatch(r"[A-Za-z0-9_-]{16,}", token):
            raise InputError("--token: expected at least 16 characters of A-Z a-z 0-9 - _")
    config = resolved_bus_config(args)
    interface, channel = str(config.pop("interface")), config.pop("channel")
    if interface != "virtual":  # an adapter that cannot be opened: one line, before serving
        open_bus_kwargs(interface=interface, channel=channel, **config).shutdown()
    server = make_server(args.host, args.port, interface, channel, token=token,
                         allow_remote=args.allow_remote, bus_kwargs=config)
    path = f"{token}/" if token else ""
    if args.allow_remote:
        print(f"bus-server: warning: listening on {args.host}, not loopback only: anyone who "
              "can reach this port and has the token can read and send frames on the bus",
              file=sys.stderr)
    # every thread of it now (the main one and its libraries'), before any client's
    # thread starts: each inherits it
    problem = set_realtime_priority(args.rt_priority, os.getpid())
    if problem:
        print(f"bus-server: warning: {problem}; normal scheduling", file=sys.stderr)
    # everything alive now is permanent: later collections stay short (less jitter)
    gc.collect()
    gc.freeze()
    # the server relays between a receive and a send thread per client: hand the
    # GIL over every 0.1 ms instead of 5 ms, or a frame waits for the other thread
    sys.setswitchinterval(0.0001)
    print(f"bus-server: serving {interface} bus {channel!r} on "
          f"ws://{_url_host(args.host)}:{server.server_port}/{path}  (Ctrl-C to stop)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass  # Ctrl-C / SIGTERM is the normal way to stop a server
    finally:
        server.server_close()
        print("bus-server: stopped", file=sys.stderr)
    return 0


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host
