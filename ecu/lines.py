"""Target lines from the engine maps (paper Figs. 7, 8), made feasible after Bonsen.

Offline calibration code (float, numpy-free, runs on the plant's
:class:`plant_emulator.engine.Engine`); the TCU step only sees the integer
tables it produces.  Definitions, for a pedal position ``x`` (%):

* **power request** ``P(x) = x / 100 * rated_power_kw``: the pedal asks for a
  share of the rated power.
* **sporty (maximum-performance) line**: the lowest engine speed at which
  ``P(x)`` takes no more than ``torque_fraction`` (0.6) of the full-load
  torque, i.e. ``P(x) <= torque_fraction * P_full(n)`` with ``P_full(n) =
  T_full(n) * omega``, searched from idle up to the speed of maximum
  full-load power (the rated speed).  The engine then holds a torque reserve
  of ``1 - torque_fraction`` (40 %) of full load for instant acceleration; a
  request beyond ``torque_fraction * P_rated`` gets the maximum-power speed.
* **economy (minimum-fuel) line**: the engine speed, between idle and the
  governor speed, at which ``P(x)`` is produced with the least fuel rate
  (``Engine.fuel_rate_gps`` at ``T = P / omega``, feasible only below the
  full-load torque): the minimum-BSFC operating point for that power.
* **feasible lines** (Bonsen et al. 2005, paper Fig. 8): on breakpoints every
  5 % pedal, integer rpm, limited to ``[idle, governor]``, non-decreasing in
  pedal and rising no more than 300 rpm per 5 % pedal.  Two integer passes make
  the raw line feasible: a forward pass ``f[i] = clamp(raw[i], f[i-1], f[i-1] +
  300)`` and a backward pass ``b[i] = clamp(raw[i], b[i+1] - 300, b[i+1])``;
  each is feasible, so their mean (rounded down) is too, and it stays centred
  on the raw line instead of lagging (forward) or leading (backward) it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

RPM_PER_RAD_S = 30.0 / math.pi
SPEED_GRID_STEP_RPM = 5.0
PEDAL_STEP_RAW = 50  # 5 %
MAX_RISE_RPM_PER_STEP = 300  # per 5 % pedal (Bonsen, paper Fig. 8)
SPORTY_TORQUE_FRACTION = 0.6


class EngineMaps(Protocol):
    idle_speed_rpm: float
    governor_speed_rpm: float
    rated_speed_rpm: float
    rated_power_kw: float

    def full_load_torque_nm(self, speed_rpm: float) -> float: ...

    def fuel_rate_gps(self, speed_rpm: float, torque_nm: float) -> float: ...


@dataclass(frozen=True)
class DerivedLines:
    """Raw and feasible lines over pedal; tables in rpm at ``pedal_raw``."""

    pedal_raw: tuple[int, ...]
    sporty_raw_rpm: tuple[float, ...]
    economy_raw_rpm: tuple[float, ...]
    sporty_rpm: tuple[int, ...]
    economy_rpm: tuple[int, ...]
    idle_speed_rpm: float
    governor_speed_rpm: float


def _speed_grid(lo_rpm: float, hi_rpm: float) -> list[float]:
    count = int(math.floor((hi_rpm - lo_rpm) / SPEED_GRID_STEP_RPM + 1e-9))
    grid = [lo_rpm + i * SPEED_GRID_STEP_RPM for i in range(count + 1)]
    if grid[-1] < hi_rpm:
        grid.append(hi_rpm)
    return grid


def full_load_power_kw(engine: EngineMaps, speed_rpm: float) -> float:
    return engine.full_load_torque_nm(speed_rpm) * speed_rpm / RPM_PER_RAD_S / 1000.0


def sporty_speed_rpm(engine: EngineMaps, power_kw: float,
                     torque_fraction: float = SPORTY_TORQUE_FRACTION) -> float:
    """Lowest speed where ``power_kw`` needs at most ``torque_fraction`` of full load."""
    grid = _speed_grid(engine.idle_speed_rpm, engine.governor_speed_rpm)
    powers = [full_load_power_kw(engine, n) for n in grid]
    best = max(range(len(grid)), key=lambda i: powers[i])
    for i in range(best + 1):
        if power_kw <= torque_fraction * powers[i]:
            return grid[i]
    return grid[best]


def economy_speed_rpm(engine: EngineMaps, power_kw: float) -> float:
    """Speed of least fuel rate for ``power_kw`` (idle at zero power)."""
    best_speed = engine.idle_speed_rpm
    best_fuel = math.inf
    for n in _speed_grid(engine.idle_speed_rpm, engine.governor_speed_rpm):
        torque = power_kw * 1000.0 / (n / RPM_PER_RAD_S)
        if torque > engine.full_load_torque_nm(n):
            continue
        fuel = engine.fuel_rate_gps(n, torque)
        if not math.isnan(fuel) and fuel < best_fuel - 1e-12:
            best_fuel, best_speed = fuel, n
    if math.isinf(best_fuel):  # not reachable anywhere: the maximum-power speed
        return sporty_speed_rpm(engine, power_kw, 1.0)
    return best_speed


def make_feasible(raw_rpm: list[int], lo_rpm: int, hi_rpm: int,
                  max_rise_rpm: int = MAX_RISE_RPM_PER_STEP) -> list[int]:
    """Limit to ``[lo, hi]``, non-decreasing, rising at most ``max_rise_rpm`` per point."""
    clipped = [min(max(v, lo_rpm), hi_rpm) for v in raw_rpm]
    forward = clipped[:]
    for i in range(1, len(forward)):
        forward[i] = min(max(clipped[i], forward[i - 1]), forward[i - 1] + max_rise_rpm)
    backward = clipped[:]
    for i in range(len(backward) - 2, -1, -1):
        backward[i] = min(max(clipped[i], backward[i + 1] - max_rise_rpm), backward[i + 1])
    return [(f + b) // 2 for f, b in zip(forward, backward, strict=True)]


def is_feasible(rpm: tuple[int, ...] | list[int], lo_rpm: float, hi_rpm: float,
                max_rise_rpm: int = MAX_RISE_RPM_PER_STEP) -> bool:
    """True if within ``[lo, hi]``, non-decreasing, rising at most ``max_rise_rpm`` a point."""
    steps_ok = all(0 <= b - a <= max_rise_rpm for a, b in zip(rpm, rpm[1:], strict=False))
    return steps_ok and all(lo_rpm <= v <= hi_rpm for v in rpm)


def derive_lines(engine: EngineMaps, torque_fraction: float = SPORTY_TORQUE_FRACTION,
                 ) -> DerivedLines:
    """Both lines on 5 % pedal breakpoints: raw (float) and feasible (int rpm)."""
    pedal_raw = tuple(range(0, 1001, PEDAL_STEP_RAW))
    power_kw = [x / 1000.0 * engine.rated_power_kw for x in pedal_raw]
    sporty = tuple(sporty_speed_rpm(engine, p, torque_fraction) for p in power_kw)
    economy = tuple(economy_speed_rpm(engine, p) for p in power_kw)
    lo = int(math.ceil(engine.idle_speed_rpm))
    hi = int(math.floor(engine.governor_speed_rpm))
    return DerivedLines(
        pedal_raw=pedal_raw,
        sporty_raw_rpm=sporty,
        economy_raw_rpm=economy,
        sporty_rpm=tuple(make_feasible([round(v) for v in sporty], lo, hi)),
        economy_rpm=tuple(make_feasible([round(v) for v in economy], lo, hi)),
        idle_speed_rpm=engine.idle_speed_rpm,
        governor_speed_rpm=engine.governor_speed_rpm,
    )
