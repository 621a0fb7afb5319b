"""Whole-run helper: drive a :class:`Plant` with a driver and record a trace.

``simulate`` steps the plant at its fixed step, asks the driver for pedal and
brake every ``params.driver.update_period_s`` and samples the outputs every
``sample_dt_s``.  ``summary`` turns a trace (and optionally the cycle it
followed) into the flat summary.json figures.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from cvtbase.metrics import max_abs_error, pearson_r
from plant_emulator import kernel as plant_kernel
from plant_emulator.drivers import CycleFollower, PedalTrace
from plant_emulator.params import VehicleParams
from plant_emulator.plant import Plant

SIGNAL_COLUMNS = (
    "time_s", "pedal_pct", "brake_pct", "vehicle_speed_kmh", "engine_speed_rpm",
    "turbine_speed_rpm", "ratio", "gear", "engine_torque_nm", "trans_output_torque_nm",
    "fuel_rate_gps", "wheel_force_n",
)
EXTRA_COLUMNS = ("accel_mps2", "distance_m", "lockup_engaged")
PLANT_OUTPUTS = SIGNAL_COLUMNS[3:] + EXTRA_COLUMNS[:2]
#: after a full-pedal moment the driver needs this long to catch up again
RECOVERY_S = 1.0


class Driver(Protocol):
    duration_s: float

    def command(self, time_s: float, vehicle_speed_kmh: float) -> tuple[float, float]: ...


@dataclass
class Trace:
    """Sampled signals (numpy columns) and run totals."""

    columns: dict[str, np.ndarray]
    transmission: str
    dt_s: float
    distance_m: float
    fuel_g: float
    fuel_density_kg_per_nm3: float
    wheel_energy_pos_j: float
    full_pedal_pct: float
    extra: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def time_s(self) -> np.ndarray:
        return self.columns["time_s"]

    def write_csv(self, path: Path) -> None:
        names = list(SIGNAL_COLUMNS) + list(EXTRA_COLUMNS)
        cols = [self.columns[n] for n in names]
        with path.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(names)
            for row in zip(*cols, strict=True):
                writer.writerow([_fmt(x) for x in row])


def _fmt(x: float) -> str:
    return repr(float(x)) if x != int(x) else str(int(x))


def simulate(
    params: VehicleParams,
    driver: Driver,
    transmission: str = "cvt",
    duration_s: float | None = None,
    dt_s: float | None = None,
    sample_dt_s: float = 0.01,
    progress: Callable[[float], None] | None = None,
    kernel: bool = True,
) -> Trace:
    """Run ``driver`` against a fresh plant for ``duration_s`` (default: the driver's).

    ``kernel``: advance the plant in compiled code between driver updates and
    samples (bit-identical to stepping :meth:`Plant.step`, which ``False`` does);
    with a :class:`CycleFollower` or a :class:`PedalTrace` the driver runs in
    compiled code too, for the whole run (:func:`plant_emulator.kernel.run_driven`,
    bit-identical as well, the driver's state written back at the end).
    """
    plant = Plant(params, transmission, dt_s)
    dt = plant.dt_s
    if hasattr(driver, "reset"):
        driver.reset()
    duration = driver.duration_s if duration_s is None else float(duration_s)
    n_steps = int(round(duration / dt))
    sample_every = max(1, int(round(sample_dt_s / dt)))
    drive_every = max(1, int(round(params.driver.update_period_s / dt)))
    names = ("time_s", "pedal_pct", "brake_pct") + PLANT_OUTPUTS + ("lockup_engaged",)
    progress_every = max(1, n_steps // 100)
    if kernel and plant_kernel.AVAILABLE and type(driver) in (CycleFollower, PedalTrace):
        data = _simulate_compiled(plant, driver, n_steps, sample_every, drive_every,
                                  progress_every, progress)
    else:
        data = _simulate_loop(plant, driver, n_steps, sample_every, drive_every,
                              progress_every, progress, kernel)
    if progress is not None:
        progress(1.0)
    columns = {name: data[:, i].copy() for i, name in enumerate(names)}
    return Trace(
        columns=columns, transmission=transmission, dt_s=dt, distance_m=plant.distance_m,
        fuel_g=plant.fuel_g, fuel_density_kg_per_nm3=params.engine.fuel_density_kg_per_nm3,
        wheel_energy_pos_j=plant.wheel_energy_pos_j, full_pedal_pct=params.driver.full_pedal_pct,
        extra={"full_pedal_time_s": list(getattr(driver, "full_pedal_time_s", []))},
    )


def _simulate_compiled(plant: Plant, driver: Driver, n_steps: int, sample_every: int,
                       drive_every: int, progress_every: int,
                       progress: Callable[[float], None] | None) -> np.ndarray:
    """The loop of :func:`_simulate_loop` with the driver in compiled code
    (:func:`plant_emulator.kernel.run_driven`): the same steps in the same
    order, bit-identical rows; the driver's and the plant's state are written
    back at the end (``full_pedal_time_s``, totals)."""
    k = plant_kernel
    plant.advance(0)  # builds the tables and packs the state (inputs included)
    data = plant._kernel
    assert data is not None
    s = plant._kernel_state
    d = np.zeros(k.N_DRIVER_STATE)
    d[k.D_LOCKUP] = float(plant.lockup_engaged)
    n_commands = n_steps // drive_every + 1
    full_times = np.zeros(n_commands if isinstance(driver, CycleFollower) else 0)
    rows = np.zeros((n_steps // sample_every + 1, k.N_ROW))
    if isinstance(driver, CycleFollower):
        kind = k.DRIVER_CYCLE
        c, ts, ys = k.cycle_driver_arrays(driver, d)
        zs = np.zeros(0)
    else:
        assert isinstance(driver, PedalTrace)
        kind = k.DRIVER_PEDAL
        c = np.zeros(k.N_DRIVER_CONST)
        d[k.D_HINT] = driver._hint[0]
        ts, ys, zs = np.array(driver._t), np.array(driver._p), np.array(driver._b)
    step = 0
    while True:
        stop = min(n_steps, step + progress_every) if progress is not None else n_steps
        step = k.run_driven(s, data, kind, c, d, ts, ys, zs, full_times, rows, step, stop,
                            n_steps, drive_every, sample_every)
        if step == n_steps:
            break
        if progress is not None:
            progress(step / n_steps)
    # the run totals (the plant is simulate's own and not used further)
    plant.distance_m = float(s[k.S_DISTANCE])
    plant.fuel_g = float(s[k.S_FUEL_G])
    plant.wheel_energy_pos_j = float(s[k.S_WHEEL_ENERGY])
    # the driver's state as its own command() calls would have left it
    if isinstance(driver, CycleFollower):
        k.cycle_driver_write_back(driver, d, full_times)
    else:
        driver._hint[0] = int(d[k.D_HINT])
    return rows


def _simulate_loop(plant: Plant, driver: Driver, n_steps: int, sample_every: int,
                   drive_every: int, progress_every: int,
                   progress: Callable[[float], None] | None, kernel: bool) -> np.ndarray:
    """The reference loop: the driver in Python, the plant stepped (``kernel``:
    advanced in compiled code from one event to the next)."""
    dt = plant.dt_s
    rows: list[tuple[float, ...]] = []
    command = driver.command
    # the driver is asked every ``drive_every`` steps and held in between: with
    # the kernel the plant advances from one event (driver update, sample) to
    # the next in one call: the same steps, the same results (see Plant.advance)
    step = plant.step
    advance = plant.advance
    k = 0
    next_progress = 0
    while True:
        if k % drive_every == 0:
            plant.pedal_pct, plant.brake_pct = command(plant.time_s, plant.vehicle_speed_kmh)
        if k % sample_every == 0:
            rows.append((k * dt, plant.pedal_pct, plant.brake_pct)
                        + tuple(getattr(plant, n) for n in PLANT_OUTPUTS)
                        + (float(plant.lockup_engaged),))
        if k == n_steps:
            break
        if kernel:
            nxt = min(n_steps, (k // drive_every + 1) * drive_every,
                      (k // sample_every + 1) * sample_every)
            advance(nxt - k)
            k = nxt
        else:
            step()
            k += 1
        if progress is not None and k >= next_progress:
            progress(k / n_steps)
            next_progress = k + progress_every
    return np.asarray(rows, dtype=float)


def cannot_follow_mask(trace: Trace, times_s: np.ndarray) -> np.ndarray:
    """True at ``times_s`` where the driver was at full pedal within the last RECOVERY_S."""
    t = trace.time_s
    full = trace["pedal_pct"] >= trace.full_pedal_pct
    counts = np.concatenate(([0], np.cumsum(full)))
    hi = np.searchsorted(t, times_s, side="right")
    lo = np.searchsorted(t, times_s - RECOVERY_S, side="left")
    return (counts[hi] - counts[lo]) > 0


def summary(trace: Trace, cycle: CycleFollower | None = None) -> dict[str, Any]:
    """summary.json figures of a run; with ``cycle`` also the following quality."""
    t = trace.time_s
    speed = trace["vehicle_speed_kmh"]
    out: dict[str, Any] = {
        "transmission": trace.transmission,
        "dt_s": trace.dt_s,
        "duration_s": float(t[-1]),
        "distance_km": trace.distance_m / 1000.0,
        "max_speed_kmh": float(speed.max()),
        "fuel_g": trace.fuel_g,
        "fuel_Nm3": trace.fuel_g / 1000.0 / trace.fuel_density_kg_per_nm3,
        "wheel_energy_pos_kWh": trace.wheel_energy_pos_j / 3.6e6,
        "full_pedal_s": float(np.count_nonzero(trace["pedal_pct"] >= trace.full_pedal_pct)
                              * (t[1] - t[0])) if t.size > 1 else 0.0,
    }
    if cycle is not None:
        inside = cycle.time_s <= t[-1] + 1e-9
        ct = cycle.time_s[inside]
        cv = cycle.speed_kmh[inside]
        achieved = np.interp(ct, t, speed)
        blocked = cannot_follow_mask(trace, ct)
        cycle_km = float(np.sum(0.5 * (cv[1:] + cv[:-1]) * np.diff(ct))) / 3600.0
        out.update({
            "speed_max_error_kmh": max_abs_error(cv, achieved),
            "speed_pearson_r": pearson_r(cv, achieved),
            "speed_max_error_followable_kmh": (max_abs_error(cv[~blocked], achieved[~blocked])
                                               if np.any(~blocked) else 0.0),
            "cannot_follow_s": float(np.count_nonzero(blocked) * (ct[1] - ct[0])) if ct.size > 1 else 0.0,
            "cycle_distance_km": cycle_km,
            "distance_error_pct": 100.0 * (out["distance_km"] - cycle_km) / cycle_km if cycle_km > 0 else 0.0,
        })
    return out
