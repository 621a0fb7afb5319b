"""Start-up cost of the processes that read and write no log file.

python-can imports asammdf, and with it pandas, at ``import can`` (its MF4 reader and
writer, ``can.io.mf4``), wherever asammdf is installed (the ``mf4`` and ``test``
extras): measured 0.93-0.99 s for ``import can`` against 0.18-0.22 s without it, on
this project's 2-core machine. A bus node (``cvtbench ecu``, ``plant``, the bus
server, a tester) pays it at every start and never writes MF4, and in the emulated
vcan guest it costs each process many seconds. :func:`without_mf4` keeps asammdf out
of such a process: python-can then behaves as where asammdf is not installed (MF4
unsupported in that process only).
"""

from __future__ import annotations

import sys


def without_mf4() -> bool:
    """Keep python-can's MF4 support (asammdf) out of this process, if python-can
    and asammdf are not imported yet. True when it was kept out."""
    if "can" in sys.modules or "asammdf" in sys.modules:
        return False
    sys.modules["asammdf"] = None  # type: ignore[assignment]  # import -> ImportError
    return True
