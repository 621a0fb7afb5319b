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

The algorithms (:func:`cycle_command`, :func:`pedal_command`) are written
once in the subset numba compiles; the classes hold their constants and
state in arrays (:attr:`Driver.arrays`), so a compiled loop
(:func:`drive_advance`, :func:`plant_emulator.run.run_driven`) runs the same
driver in the same state as ``command()``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cvtbase.csvio import check_range, read_columns
from cvtbase.jit import jit
from plant_emulator import physics as ph
from plant_emulator.layout import S
from plant_emulator.params import VehicleParams
from plant_emulator.styles import DEFAULT_STYLE, STYLES, DriverStyle

KMH_PER_MPS = 3.6
#: driver kinds (:attr:`DriverArrays.kind`)
DRIVER_CYCLE, DRIVER_PEDAL = 1, 2
#: cycle-follower constants (``c``)
(C_LOOKAHEAD, C_PERIOD, C_KP, C_KI, C_HOLD_BRAKE, C_FULL_PEDAL, C_MASS, C_AERO, C_ROLL,
 C_BRAKE_MAX, C_FORCE_LOW, C_POWER, C_INV_PROGRESSION, C_TAKEOVER_S,
 C_TAKEOVER_PEDAL, C_PEDAL_RATE, C_PEDAL_MAX, C_PEDAL_TAU, C_ACCEL_GAIN) = range(19)
N_DRIVER_CONST = 19
#: driver state (``d``): hints (indices stored exactly as floats), PI integral,
#: next update time, last update time (and whether there is one), output,
#: number of full-pedal times written
(D_HINT, D_HINT_AHEAD, D_INTEGRAL, D_NEXT_UPDATE, D_HAS_LAST, D_LAST_TIME, D_OUT_PEDAL,
 D_OUT_BRAKE, D_N_FULL) = range(9)
N_DRIVER_STATE = 9


@jit
def hint_interp(t: float, ts: np.ndarray, ys: np.ndarray, d: np.ndarray, h: int) -> float:
    """Linear interpolation with a moving index hint in ``d[h]`` (monotone time, O(1))."""
    n = ts.shape[0]
    if t <= ts[0]:
        return ys[0]
    if t >= ts[n - 1]:
        return ys[n - 1]
    i = int(d[h])
    if i >= n - 1 or ts[i] > t:
        i = 0
    while ts[i + 1] < t:
        i += 1
    d[h] = i
    return ys[i] + (ys[i + 1] - ys[i]) * (t - ts[i]) / (ts[i + 1] - ts[i])


@jit
def pedal_command(time_s: float, d: np.ndarray, ts: np.ndarray, ps: np.ndarray,
                  bs: np.ndarray) -> None:
    """The pedal trace at ``time_s`` into ``d[D_OUT_*]``."""
    d[D_OUT_PEDAL] = hint_interp(time_s, ts, ps, d, D_HINT)
    d[D_OUT_BRAKE] = hint_interp(time_s, ts, bs, d, D_HINT)


@jit
def _pedal_habits(pedal: float, dt: float, c: np.ndarray, d: np.ndarray) -> tuple[float, bool]:
    """A driving style's pedal habits on the follower's pedal: the deepest pedal it
    accepts (``C_PEDAL_MAX``), a first-order lag (``C_PEDAL_TAU``, s) and the fastest
    it presses (``C_PEDAL_RATE``, %/s; releasing is not limited).  Whether a habit
    held the pedal back (the PI then stops integrating).  The default follower
    (100 %, no lag, no rate limit) comes out unchanged."""
    wanted = pedal
    if pedal > c[C_PEDAL_MAX]:
        pedal = c[C_PEDAL_MAX]
    last = d[D_OUT_PEDAL]
    if c[C_PEDAL_TAU] > 0.0 and pedal > last:
        pedal = last + (pedal - last) * dt / (c[C_PEDAL_TAU] + dt)
    rise = c[C_PEDAL_RATE] * dt
    if pedal > last + rise:
        pedal = last + rise
    return pedal, pedal < wanted - 1e-9


@jit
def cycle_command(time_s: float, vehicle_speed_kmh: float, c: np.ndarray, d: np.ndarray,
                  ts: np.ndarray, vs: np.ndarray, full_times: np.ndarray) -> None:
    """The cycle follower's pedal and brake into ``d[D_OUT_*]`` (held between
    updates); full-pedal times appended to ``full_times`` (room for one needed)."""
    if time_s < d[D_NEXT_UPDATE]:
        return
    if time_s >= c[C_TAKEOVER_S]:  # a scripted pedal from here on (a tip-in at a speed)
        d[D_NEXT_UPDATE] = time_s + c[C_PERIOD] - 1e-9
        d[D_OUT_PEDAL] = c[C_TAKEOVER_PEDAL]
        d[D_OUT_BRAKE] = 0.0
        return
    dt = c[C_PERIOD] if d[D_HAS_LAST] == 0.0 else time_s - d[D_LAST_TIME]
    d[D_HAS_LAST] = 1.0
    d[D_LAST_TIME] = time_s
    d[D_NEXT_UPDATE] = time_s + c[C_PERIOD] - 1e-9
    v = vehicle_speed_kmh / KMH_PER_MPS
    v_now = hint_interp(time_s, ts, vs, d, D_HINT)
    la = c[C_LOOKAHEAD]
    v_ahead = hint_interp(time_s + la, ts, vs, d, D_HINT_AHEAD)
    if v_now <= 0.0 and v_ahead <= 0.0:
        d[D_INTEGRAL] = 0.0
        d[D_OUT_PEDAL] = 0.0
        d[D_OUT_BRAKE] = c[C_HOLD_BRAKE] if v < 0.5 else 2.0 * c[C_HOLD_BRAKE]
        return
    accel = (v_ahead - v_now) / la if la > 0.0 else 0.0
    if accel > 0.0:
        accel *= c[C_ACCEL_GAIN]       # how far: a style's take on the cycle's launches
    v_ref = 0.5 * (v_now + v_ahead) if la > 0.0 else v_now
    force_ff = c[C_MASS] * accel + c[C_AERO] * v_ref * v_ref + c[C_ROLL]
    error = v_now - v
    force = force_ff + c[C_KP] * error + c[C_KI] * d[D_INTEGRAL]
    v_min = 0.5 if 0.5 > v else v                     # max(v, 0.5)
    p_avail = c[C_POWER] / v_min
    available = p_avail if p_avail < c[C_FORCE_LOW] else c[C_FORCE_LOW]  # min(low, p)
    if force >= 0.0:
        # the driver's feel for the progressive pedal: force ~ throttle ~ pedal^gamma
        x = force / available
        x = 1.01 if 1.01 < x else x                   # min(x, 1.01)
        pedal = 100.0 * x ** c[C_INV_PROGRESSION]
        brake = 0.0
    else:
        pedal = 0.0
        brake = -100.0 * force / c[C_BRAKE_MAX]
    saturated = pedal >= 100.0 or brake >= 100.0
    pedal = 100.0 if 100.0 < pedal else pedal
    pedal, held = _pedal_habits(pedal, dt, c, d)
    saturated = saturated or held
    brake = 100.0 if 100.0 < brake else brake
    if not (saturated and error * force > 0.0):
        d[D_INTEGRAL] += error * dt   # anti-windup: freeze while saturated
    if pedal >= c[C_FULL_PEDAL]:
        n = int(d[D_N_FULL])
        full_times[n] = time_s
        d[D_N_FULL] = n + 1
    d[D_OUT_PEDAL] = pedal
    d[D_OUT_BRAKE] = brake


@jit
def command(kind: int, time_s: float, vehicle_speed_kmh: float, c: np.ndarray, d: np.ndarray,
            ts: np.ndarray, ys: np.ndarray, zs: np.ndarray, full_times: np.ndarray) -> None:
    """Either driver's command into ``d[D_OUT_*]`` (``ys``: speed m/s or pedal,
    ``zs``: brake of a pedal trace)."""
    if kind == DRIVER_CYCLE:
        cycle_command(time_s, vehicle_speed_kmh, c, d, ts, ys, full_times)
    else:
        pedal_command(time_s, d, ts, ys, zs)


@jit
def drive_advance(s: np.ndarray, k: np.ndarray, kind: int, c: np.ndarray, d: np.ndarray,
                  ts: np.ndarray, ys: np.ndarray, zs: np.ndarray, full_times: np.ndarray,
                  time_s: float, n_steps: int) -> None:
    """The driver's command at ``time_s`` into the plant's inputs, then ``n_steps``
    plant steps (:func:`plant_emulator.physics.advance`)."""
    command(kind, time_s, s[S.speed_kmh], c, d, ts, ys, zs, full_times)
    s[S.pedal_pct] = d[D_OUT_PEDAL]
    s[S.brake_pct] = d[D_OUT_BRAKE]
    ph.advance(s, k, n_steps)


def apply_style(style: DriverStyle, c: np.ndarray) -> None:
    """A style's habits into a follower's constants (the gains already the vehicle's)."""
    c[C_KP] *= style.gain_scale
    c[C_KI] *= style.gain_scale
    c[C_ACCEL_GAIN] = style.accel_gain
    c[C_PEDAL_RATE] = style.pedal_rate_pct_per_s
    c[C_PEDAL_MAX] = style.pedal_max_pct
    c[C_PEDAL_TAU] = style.pedal_tau_s


def driver_style(name: str | None) -> DriverStyle:
    """The style called ``name`` (None: :data:`DEFAULT_STYLE`); ValueError naming
    the styles for another."""
    key = DEFAULT_STYLE if name is None else name
    if key not in STYLES:
        raise ValueError(f"driver style {name!r}: expected one of {', '.join(STYLES)}")
    return STYLES[key]


class Driver:
    """Constants ``c``, state ``d``, the trace ``ts``/``ys``/``zs`` and the full-pedal
    times as arrays; ``command()`` and the compiled loops call the same functions."""

    kind = 0
    duration_s: float

    def __init__(self, consts: np.ndarray, ts: np.ndarray, ys: np.ndarray,
                 zs: np.ndarray) -> None:
        self.consts = consts
        self.state = np.zeros(N_DRIVER_STATE)
        self.ts, self.ys, self.zs = ts, ys, zs
        self.full_times = np.zeros(64)

    def reserve(self, n_commands: int) -> None:
        """Room for the full-pedal times of ``n_commands`` more commands."""
        need = int(self.state[D_N_FULL]) + n_commands
        if need > len(self.full_times):
            grown = np.zeros(max(need, 2 * len(self.full_times)))
            grown[:len(self.full_times)] = self.full_times
            self.full_times = grown

    @property
    def full_pedal_time_s(self) -> list[float]:
        """The times the driver was at full pedal (``params.driver.full_pedal_pct``)."""
        return self.full_times[:int(self.state[D_N_FULL])].tolist()

    def command(self, time_s: float, vehicle_speed_kmh: float) -> tuple[float, float]:
        d = self.state
        if d[D_N_FULL] >= len(self.full_times):
            self.reserve(1)
        command(self.kind, float(time_s), float(vehicle_speed_kmh), self.consts, d, self.ts,
                self.ys, self.zs, self.full_times)
        return float(d[D_OUT_PEDAL]), float(d[D_OUT_BRAKE])

    def drive(self, state: np.ndarray, data: np.ndarray, time_s: float, n_steps: int) -> None:
        """:meth:`command` at ``time_s`` into a plant's state (``Plant.state``,
        ``Plant.data``), then ``n_steps`` plant steps, in one compiled call."""
        if self.state[D_N_FULL] >= len(self.full_times):
            self.reserve(1)
        drive_advance(state, data, self.kind, self.consts, self.state, self.ts, self.ys,
                      self.zs, self.full_times, time_s, n_steps)


class PedalTrace(Driver):
    """Open-loop pedal (and brake) over time, linearly interpolated."""

    kind = DRIVER_PEDAL

    def __init__(self, time_s: np.ndarray, pedal_pct: np.ndarray, brake_pct: np.ndarray | None = None,
                 source: str = "<pedal trace>") -> None:
        self.time_s = np.asarray(time_s, dtype=float)
        self.pedal_pct = np.asarray(pedal_pct, dtype=float)
        self.brake_pct = (np.zeros_like(self.pedal_pct) if brake_pct is None
                          else np.asarray(brake_pct, dtype=float))
        self.source = source
        self.duration_s = float(self.time_s[-1])
        super().__init__(np.zeros(N_DRIVER_CONST), self.time_s.copy(), self.pedal_pct.copy(),
                         self.brake_pct.copy())

    @classmethod
    def from_csv(cls, path: str | Path) -> PedalTrace:
        cols = read_columns(path, ("time_s", "pedal_pct"), ("brake_pct",))
        check_range(path, cols, "pedal_pct", 0.0, 100.0)
        if "brake_pct" in cols:
            check_range(path, cols, "brake_pct", 0.0, 100.0)
        return cls(cols["time_s"], cols["pedal_pct"], cols.get("brake_pct"), str(path))


class CycleFollower(Driver):
    """Follows a speed-over-time cycle with pedal and brake (feed-forward + PI)."""

    kind = DRIVER_CYCLE

    def __init__(self, time_s: np.ndarray, speed_kmh: np.ndarray, params: VehicleParams,
                 source: str = "<cycle>", takeover_s: float = math.inf,
                 takeover_pedal_pct: float = 0.0, style: str | None = None) -> None:
        """``takeover_s``: from then on the pedal is ``takeover_pedal_pct`` (no brake)
        whatever the speed: a tip-in from the speed the cycle held (infinite: never).
        ``style``: a driving style of :data:`STYLES` (None: the vehicle's follower as
        it is, :data:`DEFAULT_STYLE`)."""
        habits = driver_style(style)
        self.style = habits.name
        self.time_s = np.asarray(time_s, dtype=float)       # untouched cycle
        self.speed_kmh = np.asarray(speed_kmh, dtype=float)
        self.source = source
        self.duration_s = float(self.time_s[-1])
        self.params = params
        d = params.driver
        body = params.vehicle
        e = params.engine
        #: the command changes only at multiples of this (from t = 0): callers may
        #: ask at those times only
        self.update_period_s = d.update_period_s
        c = np.zeros(N_DRIVER_CONST)
        c[C_LOOKAHEAD] = d.lookahead_s
        c[C_PERIOD] = d.update_period_s
        c[C_KP] = d.kp_n_per_kmh * KMH_PER_MPS     # N per m/s
        c[C_KI] = d.ki_n_per_kmh_s * KMH_PER_MPS
        c[C_HOLD_BRAKE] = d.standstill_brake_pct
        c[C_FULL_PEDAL] = d.full_pedal_pct
        c[C_MASS] = body.mass_kg * 1.08             # + rotating parts, a driver's feel
        c[C_AERO] = 0.5 * body.air_density_kg_per_m3 * body.drag_coefficient * body.frontal_area_m2
        c[C_ROLL] = body.rolling_resistance_coefficient * body.mass_kg * body.gravity_mps2
        c[C_BRAKE_MAX] = body.max_brake_force_n
        peak_torque = max(e.full_load_torque_nm)
        c[C_FORCE_LOW] = peak_torque * params.at.gear_ratios[0] * body.final_drive_ratio \
            / body.tyre_radius_m * 0.85
        c[C_POWER] = e.rated_power_kw * 1000.0 * 0.8
        c[C_INV_PROGRESSION] = 1.0 / e.throttle_progression_exponent
        c[C_TAKEOVER_S] = takeover_s
        c[C_TAKEOVER_PEDAL] = takeover_pedal_pct
        apply_style(habits, c)
        super().__init__(c, self.time_s.copy(), self.speed_kmh / KMH_PER_MPS, np.zeros(0))
        self.reset()

    @classmethod
    def from_csv(cls, path: str | Path, params: VehicleParams,
                 style: str | None = None) -> CycleFollower:
        cols = read_columns(path, ("time_s", "speed_kmh"))
        check_range(path, cols, "speed_kmh", 0.0, 200.0)
        return cls(cols["time_s"], cols["speed_kmh"], params, str(path), style=style)

    def reset(self) -> None:
        d = self.state
        d[:] = 0.0
        d[D_NEXT_UPDATE] = -math.inf
        d[D_OUT_BRAKE] = self.consts[C_HOLD_BRAKE]
