"""Drivers: an open-loop pedal trace and a drive-cycle follower.

Both have ``command(time_s, vehicle_speed_kmh) -> (pedal_pct, brake_pct)`` and
``duration_s``.  They keep no reference to the plant: the caller passes the
time and the measured speed in.

The cycle follower drives like a person: it reads the cycle ``lookahead_s``
ahead, feeds forward the force the cycle's acceleration and the road load
need (from the vehicle parameters), and corrects the speed error with a PI
loop whose integral stops winding up when the pedal is saturated.  A positive
force demand becomes pedal (scaled by what the engine can deliver at that
speed), a negative one becomes brake.  It updates every ``update_period_s``
and logs the times at which it is at full pedal: there the vehicle cannot
follow (hardest accelerations, top speed).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cvtbase.csvio import check_range, read_columns
from plant_emulator.params import VehicleParams

KMH_PER_MPS = 3.6


def _interp(t: float, ts: list[float], ys: list[float], hint: list[int]) -> float:
    """Linear interpolation with a moving index hint (monotone time, O(1))."""
    n = len(ts)
    if t <= ts[0]:
        return ys[0]
    if t >= ts[-1]:
        return ys[-1]
    i = hint[0]
    if i >= n - 1 or ts[i] > t:
        i = 0
    while ts[i + 1] < t:
        i += 1
    hint[0] = i
    return ys[i] + (ys[i + 1] - ys[i]) * (t - ts[i]) / (ts[i + 1] - ts[i])


class PedalTrace:
    """Open-loop pedal (and brake) over time, linearly interpolated."""

    def __init__(self, time_s: np.ndarray, pedal_pct: np.ndarray, brake_pct: np.ndarray | None = None,
                 source: str = "<pedal trace>") -> None:
        self.time_s = np.asarray(time_s, dtype=float)
        self.pedal_pct = np.asarray(pedal_pct, dtype=float)
        self.brake_pct = (np.zeros_like(self.pedal_pct) if brake_pct is None
                          else np.asarray(brake_pct, dtype=float))
        self.source = source
        self.duration_s = float(self.time_s[-1])
        self._t = self.time_s.tolist()
        self._p = self.pedal_pct.tolist()
        self._b = self.brake_pct.tolist()
        self._hint = [0]

    @classmethod
    def from_csv(cls, path: str | Path) -> PedalTrace:
        cols = read_columns(path, ("time_s", "pedal_pct"), ("brake_pct",))
        check_range(path, cols, "pedal_pct", 0.0, 100.0)
        if "brake_pct" in cols:
            check_range(path, cols, "brake_pct", 0.0, 100.0)
        return cls(cols["time_s"], cols["pedal_pct"], cols.get("brake_pct"), str(path))

    def command(self, time_s: float, vehicle_speed_kmh: float) -> tuple[float, float]:
        return (_interp(time_s, self._t, self._p, self._hint),
                _interp(time_s, self._t, self._b, self._hint))


class CycleFollower:
    """Follows a speed-over-time cycle with pedal and brake (feed-forward + PI)."""

    def __init__(self, time_s: np.ndarray, speed_kmh: np.ndarray, params: VehicleParams,
                 source: str = "<cycle>") -> None:
        self.time_s = np.asarray(time_s, dtype=float)       # untouched cycle
        self.speed_kmh = np.asarray(speed_kmh, dtype=float)
        self.source = source
        self.duration_s = float(self.time_s[-1])
        self.params = params
        self._t = self.time_s.tolist()
        self._v = (self.speed_kmh / KMH_PER_MPS).tolist()
        d = params.driver
        body = params.vehicle
        e = params.engine
        self._lookahead = d.lookahead_s
        self._period = d.update_period_s
        #: the command changes only at multiples of this (from t = 0): callers may
        #: ask at those times only
        self.update_period_s = d.update_period_s
        self._kp = d.kp_n_per_kmh * KMH_PER_MPS     # N per m/s
        self._ki = d.ki_n_per_kmh_s * KMH_PER_MPS
        self._hold_brake = d.standstill_brake_pct
        self._full_pedal = d.full_pedal_pct
        self._mass = body.mass_kg * 1.08             # + rotating parts, a driver's feel
        self._aero = 0.5 * body.air_density_kg_per_m3 * body.drag_coefficient * body.frontal_area_m2
        self._roll = body.rolling_resistance_coefficient * body.mass_kg * body.gravity_mps2
        self._brake_max = body.max_brake_force_n
        peak_torque = max(e.full_load_torque_nm)
        self._force_low = peak_torque * params.at.gear_ratios[0] * body.final_drive_ratio \
            / body.tyre_radius_m * 0.85
        self._power = e.rated_power_kw * 1000.0 * 0.8
        self._inv_progression = 1.0 / e.throttle_progression_exponent
        self.reset()

    @classmethod
    def from_csv(cls, path: str | Path, params: VehicleParams) -> CycleFollower:
        cols = read_columns(path, ("time_s", "speed_kmh"))
        check_range(path, cols, "speed_kmh", 0.0, 200.0)
        return cls(cols["time_s"], cols["speed_kmh"], params, str(path))

    def reset(self) -> None:
        self._hint = [0]
        self._hint_ahead = [0]
        self._integral = 0.0
        self._next_update = -math.inf
        self._last_time: float | None = None
        self._out = (0.0, self._hold_brake)
        self.full_pedal_time_s: list[float] = []

    def target_speed_kmh(self, time_s: float) -> float:
        return _interp(time_s, self._t, self._v, [0]) * KMH_PER_MPS

    def command(self, time_s: float, vehicle_speed_kmh: float) -> tuple[float, float]:
        if time_s < self._next_update:
            return self._out
        dt = self._period if self._last_time is None else time_s - self._last_time
        self._last_time = time_s
        self._next_update = time_s + self._period - 1e-9
        v = vehicle_speed_kmh / KMH_PER_MPS
        v_now = _interp(time_s, self._t, self._v, self._hint)
        la = self._lookahead
        v_ahead = _interp(time_s + la, self._t, self._v, self._hint_ahead)
        if v_now <= 0.0 and v_ahead <= 0.0:
            self._integral = 0.0
            self._out = (0.0, self._hold_brake if v < 0.5 else 2.0 * self._hold_brake)
            return self._out
        accel = (v_ahead - v_now) / la if la > 0.0 else 0.0
        v_ref = 0.5 * (v_now + v_ahead) if la > 0.0 else v_now
        force_ff = self._mass * accel + self._aero * v_ref * v_ref + self._roll
        error = v_now - v
        force = force_ff + self._kp * error + self._ki * self._integral
        available = min(self._force_low, self._power / max(v, 0.5))
        if force >= 0.0:
            # the driver's feel for the progressive pedal: force ~ throttle ~ pedal^gamma
            pedal = 100.0 * min(force / available, 1.01) ** self._inv_progression
            brake = 0.0
        else:
            pedal = 0.0
            brake = -100.0 * force / self._brake_max
        saturated = pedal >= 100.0 or brake >= 100.0
        pedal = min(pedal, 100.0)
        brake = min(brake, 100.0)
        if not (saturated and error * force > 0.0):
            self._integral += error * dt   # anti-windup: freeze while saturated
        if pedal >= self._full_pedal:
            self.full_pedal_time_s.append(time_s)
        self._out = (pedal, brake)
        return self._out
