"""``python -m tools.rt.record --out FILE BUS-FLAGS``: record a bus into a log file.

``cvtbench hil``'s recorder process: the bus opened from the same flags as
the nodes (:mod:`tools.rt.bus`, nothing read from home files unless asked),
every received frame written by python-can's writer for ``FILE``'s suffix
(``can.Logger``: candump -L for ``.log``, ``.asc``, ``.blf``, ``.mf4``), as
``python -m can.logger -f FILE`` does, in ``.asc``, ``.blf``, ``.mf4`` with
the TCU's frames marked Tx, the others Rx
(:func:`tools.logio.recorder.recording_writer`), on a socket whose kernel receive queue
is enlarged (:func:`tools.rt.bus.enlarge_receive_buffer`: a full queue drops
frames unseen).  Prints ``recording`` once the bus is
open; stops on SIGINT or SIGTERM with the file complete and closed.
"""

from __future__ import annotations

import sys

if __name__ == "__main__" and not any(a.lower().endswith(".mf4") for a in sys.argv[1:]):
    # recording no MF4: started without python-can's MF4 support (cvtbase.startup)
    from cvtbase.startup import without_mf4

    without_mf4()

import argparse  # noqa: E402 - after the start-up choice above
import signal  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from pathlib import Path  # noqa: E402

from cvtbase.errors import InputError  # noqa: E402
from tools.logio.recorder import recording_writer  # noqa: E402
from tools.rt.bus import add_bus_arguments, enlarge_receive_buffer, open_bus  # noqa: E402


def _stop(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:

    parser = argparse.ArgumentParser(prog="python -m tools.rt.record")
    parser.add_argument("--out", required=True, metavar="FILE", help="log file (by suffix)")
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, _stop)
    try:
        writer = recording_writer(Path(args.out))
        try:
            bus = open_bus(args)
        except BaseException:
            writer.stop()
            raise
    except InputError as exc:
        print(f"record: error: {exc}", file=sys.stderr)
        return 2
    granted = enlarge_receive_buffer(getattr(bus, "socket", None))
    queue = "" if granted is None else f" (kernel receive queue {granted // 1024} KiB)"
    print(f"record: recording {bus.channel_info} into {args.out}{queue}", flush=True)
    frames = 0
    try:
        while True:
            msg = bus.recv(0.5)
            if msg is not None:
                writer.on_message_received(msg)
                frames += 1
    except KeyboardInterrupt:
        pass
    finally:
        bus.shutdown()
        writer.stop()
        print(f"record: {frames} frames", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
