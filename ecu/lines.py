"""Target lines from the engine maps (paper Figs. 7, 8), made feasible after Bonsen.

Offline calibration code (float, numpy-free, runs on the plant's
:class:`plant_emulator.engine.Engine` and a :class:`Drivetrain` built from
the vehicle file); the TCU step only sees the integer tables it produces.
Definitions, for a pedal position ``x`` (%):

* **what the pedal asks for**: a power at the engine,
  ``P_dem(x) = x / 100 * P_max`` with ``P_max`` the maximum of the full-load
  power curve ``P_full(n) = T_full(n) * omega`` over idle .. governor (80.9 kW
  at 2300 rpm on Table I).  The engine torque the powertrain must then give
  at the speed ``n`` the TCU chooses is ``T_dem = P_dem / omega(n)``.
* **sporty = maximum engine performance line** (paper Fig. 7(a)): the speed
  of the *largest torque reserve* ``T_full(n) - P_dem / omega(n)`` for the
  demanded power, searched from idle to the speed of ``P_max``.  The reserve
  is what the engine adds at once when the driver asks for more, without a
  ratio change (which first costs inertia torque, see below).  The other
  reading, the largest available *power* ``P_full(n) - P_dem``, is the same
  speed (that of ``P_max``) for every pedal: a flat line, not a line over
  pedal as Fig. 7 draws it.  The torque-reserve line is at idle with
  no demand (below), 1680-1700 rpm from 5 % pedal, and reaches the ``P_max``
  speed at full pedal.
* **economy = minimum fuel consumption line** (paper Fig. 7(b)): the speed,
  idle .. governor, at which ``P_dem`` is made with the least fuel rate
  (``Engine.fuel_rate_gps`` at ``T_dem``, only where ``T_dem`` is within the
  full-load curve): the least-BSFC operating point for that power; idle at
  zero demand.
* **feasible lines** (Bonsen et al. 2005, paper Fig. 8): breakpoints every 5 %
  pedal, integer rpm, within ``[idle, governor]``, non-decreasing, and each
  5 % step ``n_k -> n_k+1`` one the drivetrain can make (:func:`max_rise_rpm`):

  - *inertia*: spinning the engine and the CVT input up from ``n_k`` to
    ``n_k+1`` takes ``1/2 J (omega_k+1^2 - omega_k^2)``; the step's extra
    demand ``P_dem(x_k+1) - P_dem(x_k)`` must pay it within the response time
    ``response_time_s`` (1 s), else the wheel sees less power after a pedal
    press than before it (Bonsen's point: the minimum-fuel line alone
    "accelerates the engine instead of the vehicle");
  - *ratio rate*: at the lowest output speed at which ``n_k+1`` is reachable
    (``n_k+1 / ratio_max``; below it the ratio is at its top and the engine
    follows the vehicle), the ratio rate limit must make the rise within the
    same response time: ``rise <= rate * n_out * response_time_s``;
  - *ratio range, on the output speed*: a line point ``n`` is reachable at
    output speeds ``n / ratio_max .. n / ratio_min`` only (:func:`reachable_output_rpm`);
    above that the ratio sits at its floor and the engine speed is
    ``ratio_min x`` output speed, so a line step of ``dn`` there asks the
    *output* speed to rise by ``dn / ratio_min`` (the paper's example: a
    < 5 % throttle change asking > 300 rpm of output speed is impossible;
    :func:`output_rise_at_floor_rpm`); so no 5 % step rises more than
    ``300 rpm x ratio_min`` (292 rpm on Table I).  The range itself bounds
    where a line acts, not its shape: the TCU's ratio limits hold it on the road.
* **no demand, idle**: at zero pedal both lines are at idle.  With no power
  asked there is no reserve to hold (the torque-reserve maximum at zero demand
  would be the peak-torque speed, 1522 rpm, and with the throttle closed
  holding it is engine braking at every lift-off: a separate choice this TCU
  does not make); the feasibility step keeps that point and the line rises
  from idle as fast as the drivetrain allows.

  Two passes make a raw line feasible: a forward pass (each point at most
  the largest feasible rise above the one before, never below it) lags the
  raw line, a backward pass (each point at least what the next one can be
  reached from) leads it; their mean stays centred on the raw line, and a
  last forward pass makes sure the mean is feasible too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

RPM_PER_RAD_S = 30.0 / math.pi
SPEED_GRID_STEP_RPM = 5.0
PEDAL_STEP_RAW = 50  # 5 %
#: the line step made within this time of the pedal step (the feasibility limits above)
RESPONSE_TIME_S = 1.0
#: the paper's example (Sec. III): a 5 % pedal step may not ask the output speed
#: for 300 rpm or more (at the ratio floor a line step dn asks dn / ratio_min)
MAX_OUTPUT_RISE_RPM = 300.0


class EngineMaps(Protocol):
    idle_speed_rpm: float
    governor_speed_rpm: float

    def full_load_torque_nm(self, speed_rpm: float) -> float: ...

    def fuel_rate_gps(self, speed_rpm: float, torque_nm: float) -> float: ...

    def torque_nm(self, speed_rpm: float, pedal_pct: float) -> float: ...


@dataclass(frozen=True)
class Drivetrain:
    """What the feasibility step needs of the vehicle besides the engine maps."""

    #: engine (with converter pump) + CVT input (turbine, primary pulley), kg m^2
    input_inertia_kgm2: float
    ratio_min: float
    ratio_max: float
    #: the CVT actuator's ratio rate limit, 1/s
    ratio_rate_per_s: float
    response_time_s: float = RESPONSE_TIME_S


@dataclass(frozen=True)
class ThrottleLines:
    """The ratio-only mode's lines over the pedal as the engine's throttle; rpm at
    ``pedal_raw`` (the same breakpoints as :class:`DerivedLines`)."""

    #: the power the throttle gives on each line, kW (what the feasibility step uses)
    sporty_power_kw: tuple[float, ...]
    economy_power_kw: tuple[float, ...]
    sporty_raw_rpm: tuple[float, ...]
    economy_raw_rpm: tuple[float, ...]
    sporty_rpm: tuple[int, ...]
    economy_rpm: tuple[int, ...]


@dataclass(frozen=True)
class DerivedLines:
    """Raw and feasible lines over pedal; tables in rpm at ``pedal_raw``."""

    pedal_raw: tuple[int, ...]
    #: the demand each line is drawn for: economy's (``power_kw``) and sporty's, kW
    power_kw: tuple[float, ...]
    sporty_power_kw: tuple[float, ...]
    sporty_raw_rpm: tuple[float, ...]
    economy_raw_rpm: tuple[float, ...]
    sporty_rpm: tuple[int, ...]
    economy_rpm: tuple[int, ...]
    idle_speed_rpm: float
    governor_speed_rpm: float
    max_power_kw: float
    max_power_speed_rpm: float
    drivetrain: Drivetrain
    #: the ratio-only mode's lines (:func:`throttle_lines`)
    throttle: ThrottleLines


def _speed_grid(lo_rpm: float, hi_rpm: float) -> list[float]:
    count = int(math.floor((hi_rpm - lo_rpm) / SPEED_GRID_STEP_RPM + 1e-9))
    grid = [lo_rpm + i * SPEED_GRID_STEP_RPM for i in range(count + 1)]
    if grid[-1] < hi_rpm:
        grid.append(hi_rpm)
    return grid


def omega(speed_rpm: float) -> float:
    return speed_rpm / RPM_PER_RAD_S


def full_load_power_kw(engine: EngineMaps, speed_rpm: float) -> float:
    return engine.full_load_torque_nm(speed_rpm) * omega(speed_rpm) / 1000.0


def max_power(engine: EngineMaps) -> tuple[float, float]:
    """(P_max kW, its speed rpm): the top of the full-load power curve, idle .. governor."""
    grid = _speed_grid(engine.idle_speed_rpm, engine.governor_speed_rpm)
    powers = [full_load_power_kw(engine, n) for n in grid]
    best = max(range(len(grid)), key=lambda i: powers[i])
    return powers[best], grid[best]


def demanded_power_kw(engine: EngineMaps, pedal_raw: int, progression_pct: int = 0) -> float:
    """``P_dem = x (1 + k (1 - x)) x P_max`` (``x`` the pedal, raw 0.1 %; ``k`` the
    demand map's progression, :class:`ecu.calibration.EngineRequestCal`)."""
    x = pedal_raw / 1000.0
    return x * (1.0 + progression_pct / 100.0 * (1.0 - x)) * max_power(engine)[0]


def sporty_speed_rpm(engine: EngineMaps, power_kw: float) -> float:
    """Speed of the largest torque reserve ``T_full(n) - P / omega`` for ``power_kw``
    (idle at zero power: no demand, nothing to hold a reserve for)."""
    top_kw, top_rpm = max_power(engine)
    if power_kw <= 0.0:
        return engine.idle_speed_rpm
    if power_kw >= top_kw:
        return top_rpm
    best_speed, best_reserve = top_rpm, -math.inf
    for n in _speed_grid(engine.idle_speed_rpm, top_rpm):
        reserve = engine.full_load_torque_nm(n) - power_kw * 1000.0 / omega(n)
        if reserve >= 0.0 and reserve > best_reserve + 1e-12:
            best_speed, best_reserve = n, reserve
    return best_speed


def economy_speed_rpm(engine: EngineMaps, power_kw: float) -> float:
    """Speed of least fuel rate for ``power_kw`` (idle at zero power)."""
    best_speed = engine.idle_speed_rpm
    best_fuel = math.inf
    if power_kw <= 0.0:
        return best_speed
    for n in _speed_grid(engine.idle_speed_rpm, engine.governor_speed_rpm):
        torque = power_kw * 1000.0 / omega(n)
        if torque > engine.full_load_torque_nm(n):
            continue
        fuel = engine.fuel_rate_gps(n, torque)
        if not math.isnan(fuel) and fuel < best_fuel - 1e-12:
            best_fuel, best_speed = fuel, n
    if math.isinf(best_fuel):  # not reachable anywhere: the maximum-power speed
        return max_power(engine)[1]
    return best_speed


def min_bsfc_g_per_kwh(engine: EngineMaps) -> tuple[float, float, float]:
    """(least BSFC g/kWh, its speed rpm, its torque Nm) over the map (5 rpm x 1 Nm grid)."""
    best = (math.inf, 0.0, 0.0)
    for n in _speed_grid(engine.idle_speed_rpm, engine.governor_speed_rpm):
        full = engine.full_load_torque_nm(n)
        torque = 1.0
        while torque <= full:
            fuel = engine.fuel_rate_gps(n, torque)
            if not math.isnan(fuel) and fuel > 0.0:
                bsfc = fuel * 3600.0 / (torque * omega(n) / 1000.0)
                if bsfc < best[0]:
                    best = (bsfc, n, torque)
            torque += 1.0
    return best


def max_rise_rpm(from_rpm: float, extra_power_kw: float, drive: Drivetrain) -> float:
    """The largest rise above ``from_rpm`` a pedal step asking ``extra_power_kw`` more can make.

    Inertia: ``1/2 J (w1^2 - w0^2) <= dP * t``; ratio rate: ``rise <= rate x
    (w1 / ratio_max) x t``, the rise made by the ratio alone at the lowest
    output speed where the new point is reachable; output speed: ``rise /
    ratio_min < 300 rpm`` (the paper's 5 % / 300 rpm example).
    """
    t = drive.response_time_s
    w0 = omega(from_rpm)
    w_inertia = math.sqrt(w0 * w0 + 2.0 * max(extra_power_kw, 0.0) * 1000.0 * t
                          / drive.input_inertia_kgm2)
    # rise <= k w1 with k = rate t / ratio_max  =>  w1 - w0 <= k w1  =>  w1 <= w0 / (1 - k)
    k = drive.ratio_rate_per_s * t / drive.ratio_max
    w_rate = w0 / (1.0 - k) if k < 1.0 else math.inf
    # the paper's example on the output speed: rise / ratio_min < 300 rpm
    w_output = w0 + (MAX_OUTPUT_RISE_RPM * drive.ratio_min - 1e-6) / RPM_PER_RAD_S
    return (min(w_inertia, w_rate, w_output) - w0) * RPM_PER_RAD_S


def reachable_output_rpm(engine_rpm: float, drive: Drivetrain) -> tuple[float, float]:
    """Output speeds (rpm) at which the ratio range can hold ``engine_rpm``."""
    return engine_rpm / drive.ratio_max, engine_rpm / drive.ratio_min


def output_rise_at_floor_rpm(engine_rise_rpm: float, drive: Drivetrain) -> float:
    """The output-speed rise an engine-speed rise asks at the ratio floor (ratio fixed)."""
    return engine_rise_rpm / drive.ratio_min


def make_feasible(raw_rpm: list[int], power_kw: list[float], lo_rpm: int, hi_rpm: int,
                  drive: Drivetrain) -> list[int]:
    """Limit to ``[lo, hi]``, non-decreasing, each step within :func:`max_rise_rpm`."""
    clipped = [min(max(v, lo_rpm), hi_rpm) for v in raw_rpm]
    n = len(clipped)

    def rise(i: int, from_rpm: float) -> int:  # step i -> i + 1
        return int(math.floor(max_rise_rpm(from_rpm, power_kw[i + 1] - power_kw[i], drive)))

    def forward(values: list[int]) -> list[int]:
        out = values[:]
        for i in range(1, n):
            out[i] = min(max(values[i], out[i - 1]), out[i - 1] + rise(i - 1, out[i - 1]))
        return out

    backward = clipped[:]
    for i in range(n - 2, -1, -1):
        # the lowest n_i from which backward[i + 1] is reachable, not above it
        lo = backward[i]
        if backward[i + 1] - lo > rise(i, lo):
            a, b = lo, backward[i + 1]  # bisect: rise(i, a) too small, b reaches
            while b - a > 1:
                mid = (a + b) // 2
                if backward[i + 1] - mid <= rise(i, mid):
                    b = mid
                else:
                    a = mid
            lo = b
        backward[i] = min(lo, backward[i + 1])
    if power_kw[0] <= 0.0:  # no demand: the engine gives no power, the point stays put
        backward[0] = clipped[0]
    fwd = forward(clipped)
    return forward([(f + b) // 2 for f, b in zip(fwd, backward, strict=True)])


def is_feasible(rpm: tuple[int, ...] | list[int], power_kw: tuple[float, ...] | list[float],
                lo_rpm: float, hi_rpm: float, drive: Drivetrain) -> bool:
    """True if within ``[lo, hi]``, non-decreasing, each step within :func:`max_rise_rpm`."""
    steps_ok = all(0 <= rpm[i + 1] - rpm[i] <= max_rise_rpm(rpm[i], power_kw[i + 1] - power_kw[i],
                                                             drive) + 1e-9
                   for i in range(len(rpm) - 1))
    return steps_ok and all(lo_rpm <= v <= hi_rpm for v in rpm)


#: the shipped sporty line (issue 22, docs/TRADEOFF.md): this share (%) of the way from
#: the speed of the largest torque reserve to that of the largest power reserve
#: ``P_full(n) - P_dem`` (the speed of ``P_max`` at every pedal); 0: the torque-reserve
#: speed alone
SPORTY_POWER_RESERVE_PCT = 80
#: the shipped ratio-only sporty line: at a lighter throttle, at least the knee of
#: this throttle (%), so a press to it finds its most power at once (a reserve, as
#: a sporty gear choice holds); 0: each throttle's own knee
THROTTLE_SPORTY_HOLD_PCT = 60


def derive_lines(engine: EngineMaps, drive: Drivetrain, sporty_progression_pct: int = 0,
                 economy_progression_pct: int = 0, sporty_power_reserve_pct: int = 0,
                 throttle_sporty_hold_pct: int = 0) -> DerivedLines:
    """Both lines on 5 % pedal breakpoints: raw (float) and feasible (int rpm), each
    drawn for its own demand map (:func:`demanded_power_kw` with its progression).

    ``sporty_power_reserve_pct`` (f) moves the raw sporty line from the torque-reserve
    speed ``n_T`` toward the power-reserve speed: ``n_T + f (n_Pmax - n_T)`` (with
    demand); ``throttle_sporty_hold_pct``: :func:`throttle_lines`.  The shipped lines
    use :data:`SPORTY_POWER_RESERVE_PCT` and :data:`THROTTLE_SPORTY_HOLD_PCT`."""
    pedal_raw = tuple(range(0, 1001, PEDAL_STEP_RAW))
    top_kw, top_rpm = max_power(engine)
    power_kw = tuple(demanded_power_kw(engine, x, economy_progression_pct) for x in pedal_raw)
    sporty_kw = tuple(demanded_power_kw(engine, x, sporty_progression_pct) for x in pedal_raw)
    f = sporty_power_reserve_pct / 100.0
    torque_reserve = tuple(sporty_speed_rpm(engine, p) for p in sporty_kw)
    sporty = tuple(n + f * (top_rpm - n) if p > 0.0 else n
                   for n, p in zip(torque_reserve, sporty_kw, strict=True))
    economy = tuple(economy_speed_rpm(engine, p) for p in power_kw)
    lo = int(math.ceil(engine.idle_speed_rpm))
    hi = int(math.floor(engine.governor_speed_rpm))
    economy_rpm = tuple(make_feasible([round(v) for v in economy], list(power_kw), lo, hi, drive))
    return DerivedLines(
        pedal_raw=pedal_raw,
        power_kw=power_kw,
        sporty_power_kw=sporty_kw,
        sporty_raw_rpm=sporty,
        economy_raw_rpm=economy,
        sporty_rpm=tuple(make_feasible([round(v) for v in sporty], list(sporty_kw), lo, hi,
                                       drive)),
        economy_rpm=economy_rpm,
        idle_speed_rpm=engine.idle_speed_rpm,
        governor_speed_rpm=engine.governor_speed_rpm,
        max_power_kw=top_kw,
        max_power_speed_rpm=top_rpm,
        drivetrain=drive,
        throttle=throttle_lines(engine, drive, pedal_raw, economy_rpm, throttle_sporty_hold_pct),
    )


# -- the ratio-only mode: the pedal is the engine's throttle ---------------------------

def throttle_power_kw(engine: EngineMaps, speed_rpm: float, pedal_raw: int) -> float:
    """The power the engine gives at ``speed_rpm`` with the throttle at the pedal."""
    return engine.torque_nm(speed_rpm, pedal_raw / 10.0) * omega(speed_rpm) / 1000.0


def throttle_sporty_speed_rpm(engine: EngineMaps, pedal_raw: int) -> float:
    """The speed of the most power at this throttle (the throttled engine's knee):
    what a pedal position can give at all; idle where the throttle gives no power
    (closed, or not above the drag)."""
    grid = _speed_grid(engine.idle_speed_rpm, engine.governor_speed_rpm)
    powers = [throttle_power_kw(engine, n, pedal_raw) for n in grid]
    best = max(range(len(grid)), key=lambda i: powers[i])
    return grid[best] if powers[best] > THROTTLE_MIN_POWER_KW else engine.idle_speed_rpm


def throttle_economy_speed_rpm(engine: EngineMaps, pedal_raw: int) -> float:
    """The speed of least fuel per unit of power at this throttle (its least BSFC);
    idle where the throttle gives no power."""
    best_speed, best_bsfc = engine.idle_speed_rpm, math.inf
    for n in _speed_grid(engine.idle_speed_rpm, engine.governor_speed_rpm):
        power = throttle_power_kw(engine, n, pedal_raw)
        if power <= THROTTLE_MIN_POWER_KW:
            continue
        fuel = engine.fuel_rate_gps(n, engine.torque_nm(n, pedal_raw / 10.0))
        if not math.isnan(fuel) and fuel / power < best_bsfc - 1e-12:
            best_speed, best_bsfc = n, fuel / power
    return best_speed


#: below this a throttle position gives no useful power (the line stays at idle)
THROTTLE_MIN_POWER_KW = 0.5


def throttle_lines(engine: EngineMaps, drive: Drivetrain, pedal_raw: tuple[int, ...],
                   demand_economy_rpm: tuple[int, ...], sporty_hold_pct: int = 0) -> ThrottleLines:
    """The ratio-only lines at ``pedal_raw``, raw and made feasible as the others
    (:func:`make_feasible`, with the power each throttle gives on its line).

    Economy is the lower of the throttle's least-BSFC speed and
    ``demand_economy_rpm`` (the coordinated mode's feasible economy line: the least
    fuel for the power the pedal asks).  The driver sets the throttle for the
    power the drive needs, so a lower speed at the same pedal is the same power at
    a higher load, nearer the least-fuel speed for it; the least-BSFC speed alone
    sits at 1500 rpm from 60 % throttle on Table I, above it.

    Sporty is each throttle's knee, and with ``sporty_hold_pct`` at least the knee of
    that throttle wherever the knee lies above idle (the feasibility step then
    lets the line rise from idle no faster than the drivetrain can follow)."""
    knee = tuple(throttle_sporty_speed_rpm(engine, x) for x in pedal_raw)
    hold = throttle_sporty_speed_rpm(engine, sporty_hold_pct * 10) if sporty_hold_pct else 0.0
    sporty = tuple(max(n, hold) if n > engine.idle_speed_rpm else n for n in knee)
    economy = tuple(min(throttle_economy_speed_rpm(engine, x), float(d))
                    for x, d in zip(pedal_raw, demand_economy_rpm, strict=True))
    sporty_kw = tuple(max(throttle_power_kw(engine, n, x), 0.0)
                      for n, x in zip(sporty, pedal_raw, strict=True))
    economy_kw = tuple(max(throttle_power_kw(engine, n, x), 0.0)
                       for n, x in zip(economy, pedal_raw, strict=True))
    lo = int(math.ceil(engine.idle_speed_rpm))
    hi = int(math.floor(engine.governor_speed_rpm))
    return ThrottleLines(
        sporty_power_kw=sporty_kw,
        economy_power_kw=economy_kw,
        sporty_raw_rpm=sporty,
        economy_raw_rpm=economy,
        sporty_rpm=tuple(make_feasible([round(v) for v in sporty], list(sporty_kw), lo, hi,
                                       drive)),
        economy_rpm=tuple(make_feasible([round(v) for v in economy], list(economy_kw), lo, hi,
                                        drive)),
    )
