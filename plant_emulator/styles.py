"""The cycle follower's driving styles (``--driver``): plain data, so that a command's
parser can name them without loading the follower (:mod:`plant_emulator.drivers`
applies them)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class DriverStyle:
    """A driver's pedal habits on top of the vehicle's follower (``driver:`` in the
    vehicle YAML): how fast and how far it presses.  docs/DRIVERS.md gives the
    sources of the numbers."""

    name: str
    #: the PI's gains, times the vehicle's ``kp_n_per_kmh`` / ``ki_n_per_kmh_s``
    gain_scale: float = 1.0
    #: the cycle's positive acceleration the feed-forward asks for, times this
    accel_gain: float = 1.0
    #: the fastest pedal press, %/s (inf: none)
    pedal_rate_pct_per_s: float = math.inf
    #: the deepest pedal the driver accepts, %
    pedal_max_pct: float = 100.0
    #: a first-order lag on pressing, s (0: none)
    pedal_tau_s: float = 0.0


#: the styles ``--driver`` names (docs/DRIVERS.md): ``normal`` is the vehicle's
#: follower unchanged (every habit neutral), so a run without a style is byte for
#: byte the run it was before styles existed
STYLES: dict[str, DriverStyle] = {
    "calm": DriverStyle("calm", gain_scale=0.5, accel_gain=1.0, pedal_rate_pct_per_s=15.0,
                        pedal_max_pct=75.0, pedal_tau_s=0.5),
    "normal": DriverStyle("normal"),
    "aggressive": DriverStyle("aggressive", gain_scale=2.0, accel_gain=1.3),
}
DEFAULT_STYLE = "normal"
