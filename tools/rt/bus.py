"""Opening a python-can bus from command-line flags, as python-can names them.

``--interface``, ``--channel`` and ``--bitrate`` go straight to
``can.Bus(...)``, so ``virtual``, ``socketcan``, ``remote`` (python-can-remote)
and real adapters all work the same way.  Nothing is read from home-folder
config files or the environment: an unset flag is an error here, not a
silent default from ``~/.canrc``.
"""

from __future__ import annotations

import argparse
import logging
import socket
from typing import Any

import can

from cvtbase.errors import InputError


def add_bus_arguments(
    parser: argparse.ArgumentParser, default_interface: str | None = None,
    default_channel: str | None = None,
) -> None:
    group = parser.add_argument_group("bus")
    group.add_argument(
        "--interface",
        default=default_interface,
        help="python-can interface: socketcan, virtual, remote, pcan, kvaser, ... "
        f"(default: {default_interface})",
    )
    group.add_argument(
        "--channel",
        default=default_channel,
        help="python-can channel: vcan0, can0, ws://127.0.0.1:54701/ for remote, ... "
        f"(default: {default_channel})",
    )
    group.add_argument("--bitrate", type=int, default=None, help="bit rate in bit/s (adapters)")


def open_bus(args: argparse.Namespace, **extra: Any) -> can.BusABC:
    """``can.Bus`` from the parsed flags; a failure is one readable InputError."""
    if not args.interface or not args.channel:
        raise InputError("a bus needs --interface and --channel (e.g. --interface socketcan --channel vcan0)")
    kwargs: dict[str, Any] = {"interface": args.interface, "channel": args.channel}
    if args.bitrate:
        kwargs["bitrate"] = args.bitrate
    kwargs.update(extra)
    return open_bus_kwargs(**kwargs)


def open_bus_kwargs(**kwargs: Any) -> can.BusABC:
    # ``can.Bus(...)`` merges ~/.canrc and CAN_* environment variables into
    # whatever is not given; to read nothing silently, take the bus class from
    # python-can's own interface registry and construct it with the flags only.
    interface = kwargs.pop("interface")
    channel = kwargs.pop("channel")
    try:
        from can.interfaces import BACKENDS
        if interface not in BACKENDS:
            raise InputError(
                f"unknown python-can interface {interface!r} (known: {', '.join(sorted(BACKENDS))})"
            )
        module_name, class_name = BACKENDS[interface]
        import importlib

        # a backend without its driver library says so on import through python-can's
        # logger (a second line); the error below says it once
        can_log = logging.getLogger("can")
        level = can_log.level
        can_log.setLevel(logging.CRITICAL)
        try:
            cls = getattr(importlib.import_module(module_name), class_name)
        finally:
            can_log.setLevel(level)
        bus = cls(channel=channel, **kwargs)
        no_delay(getattr(bus, "socket", None))
        return bus  # type: ignore[no-any-return]
    except InputError:
        raise
    except ImportError as exc:
        raise InputError(f"interface {interface!r} is not available here ({exc})") from None
    except (can.CanError, OSError, ValueError) as exc:
        raise InputError(f"cannot open {interface} bus {channel!r}: {exc}") from None
    except (NameError, AttributeError, TypeError) as exc:
        # python-can backends whose vendor library is missing fail on first use of it
        raise InputError(f"cannot open {interface} bus {channel!r}: its driver library is "
                         f"missing or does not work here ({type(exc).__name__}: {exc})") from None


def no_delay(sock: object) -> None:
    """Switch Nagle's algorithm off on a TCP socket (python-can-remote's websocket).

    With it on, the third of three small frames written back to back waits for
    the peer's delayed ACK: up to 40 ms on Linux, in a 10 ms schedule.
    """
    if isinstance(sock, socket.socket) and sock.family in (socket.AF_INET, socket.AF_INET6):
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
