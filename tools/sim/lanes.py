"""The SIL's lanes (``--bus``; :mod:`tools.sim.sil`): what carries the frames between
the nodes in simulated time.  Light (no numpy): the command line reads it to build
its parser.

* ``virtual``: python-can's ``virtual`` bus (``cvtbench sim``'s default);
* ``lockstep``: the frames handed from node to node directly, in the order the
  virtual bus delivers them, the plain ticks many at a time in one compiled call
  (``sweep``'s and ``study``'s default).

Both run the same nodes, checks and recorder: the same bytes either way.
"""

from __future__ import annotations

from typing import Any

from cvtbase.errors import InputError

BUS_LANES = ("virtual", "lockstep")
#: ``cvtbench sim``'s lane (and the API's ``simulate``)
SIM_DEFAULT = "virtual"
#: ``sweep``'s and ``study``'s lane: many runs, each as fast as it can be
BATCH_DEFAULT = "lockstep"


def check_bus(bus: Any, where: str = "bus") -> str:
    """``bus``: one of :data:`BUS_LANES`, else an InputError naming ``where``."""
    if bus in BUS_LANES:
        return str(bus)
    raise InputError(f"{where}: expected one of {', '.join(BUS_LANES)}, got {bus!r}")
