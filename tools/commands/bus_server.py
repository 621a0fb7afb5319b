"""``cvtbench bus-server``: a python-can-remote server for two processes on one machine.

Where there is no SocketCAN (no vcan0), run the plant and the TCU as two
processes on a shared virtual bus served over a loopback WebSocket::

    cvtbench bus-server --port 54701 &
    cvtbench plant --interface remote --channel ws://127.0.0.1:54701/
    cvtbench ecu   --interface remote --channel ws://127.0.0.1:54701/

Bound to 127.0.0.1 unless ``--host`` says otherwise.
"""

from __future__ import annotations

import argparse
import gc
import sys

from tools.rt.bus import make_server

HELP = "serve a virtual CAN bus over a loopback WebSocket (python-can-remote)"
DEFAULT_PORT = 54701


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser("bus-server", help=HELP, description=HELP + ".")
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"TCP port (default {DEFAULT_PORT}; 0 = any free)")
    parser.add_argument("--bus-channel", default="cvtbench", help="name of the served virtual bus")
    parser.add_argument("--interface", default="virtual",
                        help="python-can interface the server relays (default virtual)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    server = make_server(args.host, args.port, args.interface, args.bus_channel)
    # everything alive now is permanent: later collections stay short (less jitter)
    gc.collect()
    gc.freeze()
    # the server relays between a receive and a send thread per client: hand the
    # GIL over every 0.1 ms instead of 5 ms, or a frame waits for the other thread
    sys.setswitchinterval(0.0001)
    print(f"bus-server: serving {args.interface} bus {args.bus_channel!r} on "
          f"ws://{args.host}:{server.server_port}/  (Ctrl-C to stop)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass  # Ctrl-C / SIGTERM is the normal way to stop a server
    finally:
        server.server_close()
        print("bus-server: stopped", file=sys.stderr)
    return 0
