"""Shift maps: the AT's discrete shift lines (Fig. 4a) and the CVT's continuous
map interpolated from them (Fig. 4b).

AT: up- and down-shift lines are vehicle speed over pedal, with hysteresis
(downshift lines lie below the upshift lines).

CVT: for a pedal value the AT's upshift points give three knots in (output
speed, input speed): (v_12, in 1st), (v_23, in 2nd) and the speed where 3rd
gear reaches the same input speed.  The CVT's target input speed is
interpolated linearly in vehicle speed between these knots, held at the 1st /
3rd ratio outside, and the ratio is input over output speed.  So at full pedal
the CVT holds the engine where the AT would upshift instead of dropping after
each shift: the interpolation the paper describes, made continuous in both
pedal and speed.
"""

from __future__ import annotations

from plant_emulator.params import AtParams, BodyParams, CvtParams
from plant_emulator.tables import interp

KMH_PER_MPS = 3.6


class AtShiftLines:
    """Shift speeds (km/h) at a pedal value, cached per pedal value."""

    def __init__(self, at: AtParams) -> None:
        self.at = at
        self._pedal = -1.0
        self.up = (0.0, 0.0, 0.0)   # index: current gear 1..2 -> speed to go up
        self.down = (0.0, 0.0, 0.0)  # index: current gear 2..3 -> speed to go down
        self.lockup_on_kmh = 0.0
        self.lockup_off_kmh = 0.0

    def update(self, pedal_pct: float) -> None:
        if pedal_pct == self._pedal:
            return
        at = self.at
        p = at.shift_pedal_pct
        self.up = (0.0, interp(pedal_pct, p, at.upshift_12_kmh), interp(pedal_pct, p, at.upshift_23_kmh))
        self.down = (0.0, interp(pedal_pct, p, at.downshift_21_kmh), interp(pedal_pct, p, at.downshift_32_kmh))
        self.lockup_on_kmh = interp(pedal_pct, p, at.lockup_on_kmh)
        self.lockup_off_kmh = interp(pedal_pct, p, at.lockup_off_kmh)
        self._pedal = pedal_pct

    def desired_gear(self, gear: int, pedal_pct: float, speed_kmh: float) -> int:
        """The next gear (one step at a time) for this pedal and speed."""
        self.update(pedal_pct)
        if gear < 3 and speed_kmh > self.up[gear]:
            return gear + 1
        if gear > 1 and speed_kmh < self.down[gear - 1]:
            return gear - 1
        return gear


class CvtShiftMap:
    """Continuous ratio over (pedal, vehicle speed) from the AT upshift lines."""

    def __init__(self, at: AtParams, cvt: CvtParams, body: BodyParams) -> None:
        self.at = at
        self.ratio_min = cvt.ratio_min
        self.ratio_max = cvt.ratio_max
        self._mps_per_kmh = 1.0 / KMH_PER_MPS
        self._pedal = -1.0
        self._knots = (0.0, 0.0, 0.0, 0.0, 0.0)

    def _update(self, pedal_pct: float) -> None:
        at = self.at
        r1, r2, r3 = at.gear_ratios
        v_a = interp(pedal_pct, at.shift_pedal_pct, at.upshift_12_kmh)
        v_b = interp(pedal_pct, at.shift_pedal_pct, at.upshift_23_kmh)
        in_a = v_a * r1  # input speed in units of (km/h x ratio)
        in_b = v_b * r2
        v_c = in_b / r3
        self._knots = (v_a, in_a, v_b, in_b, v_c)
        self._pedal = pedal_pct

    def ratio(self, pedal_pct: float, speed_kmh: float) -> float:
        """Target ratio (without final drive) for this pedal and speed."""
        if pedal_pct != self._pedal:
            self._update(pedal_pct)
        v_a, in_a, v_b, in_b, v_c = self._knots
        if speed_kmh <= v_a:
            r = self.at.gear_ratios[0]
        elif speed_kmh < v_b:
            r = (in_a + (in_b - in_a) * (speed_kmh - v_a) / (v_b - v_a)) / speed_kmh
        elif speed_kmh < v_c:
            r = in_b / speed_kmh
        else:
            r = self.at.gear_ratios[2]
        return min(max(r, self.ratio_min), self.ratio_max)
