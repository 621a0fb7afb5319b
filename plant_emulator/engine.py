"""Natural-gas spark-ignition engine: steady-state torque and fuel maps.

Model (all numbers in the vehicle YAML, ``engine:``):

* ``load`` (0..1) is the cylinder air charge relative to wide-open throttle.
  The throttle passes choked flow ~ ``(pedal/100)^progression``; the engine's
  demand rises with speed, so at a fixed part pedal the load falls roughly as
  1/speed (a throttled engine):  ``x = a(pedal) * margin * governor / n``,
  ``load = s(x) / s(x_full)`` with the smooth minimum ``s(x) = x/(1+x^k)^(1/k)``.
* idle governor: ``load >= (idle - n) / band``; top-speed governor: ``load <=
  (governor - n) / (governor - droop_start)`` between the two speeds.
* brake torque ``T = drag(n) + load * (T_wot(n) - drag(n))`` with the closed-
  throttle drag ``drag = -(friction + closed_throttle_pumping)``.
* indicated torque ``load * (T_wot + friction)``; fuel flow = indicated power /
  (indicated efficiency(n) * LHV).  Zero load (closed throttle, above the idle
  governor) is a deceleration fuel cut: no fuel.

The maps are :mod:`plant_emulator.physics` (the plant's step uses the same
functions); this class packs the parameters once and calls them.  The public
methods are the stable interface the TCU calibration tool uses.
"""

from __future__ import annotations

import math

import numpy as np

from plant_emulator import physics as ph
from plant_emulator.layout import E
from plant_emulator.params import EngineParams

RPM_PER_RAD_S = ph.RPM_PER_RAD_S


class Engine:
    def __init__(self, params: EngineParams) -> None:
        self.params = params
        self.idle_speed_rpm = params.idle_speed_rpm
        self.governor_speed_rpm = params.governor_speed_rpm
        self.governor_droop_start_rpm = params.governor_droop_start_rpm
        self.rated_speed_rpm = params.rated_speed_rpm
        self.rated_power_kw = params.rated_power_kw
        self.inertia_kgm2 = params.inertia_kgm2
        self.data = ph.pack_engine(params)
        #: :func:`plant_emulator.physics.pedal_ratio` at full pedal (the full-load curve)
        self._full_pedal = tuple(float(v) for v in ph.pedal_ratio(100.0, self.data, 0))

    def _table(self, row: int, speed_rpm: float) -> float:
        return float(ph.engine_table(row, float(speed_rpm), self.data, 0))

    # -- load ---------------------------------------------------------------
    def load(self, speed_rpm: float, pedal_pct: float) -> float:
        """Air charge 0..1 at this speed and pedal, governors included."""
        pr, pr_gamma = ph.pedal_ratio(float(pedal_pct), self.data, 0)
        return float(ph.engine_load(float(speed_rpm), pr, pr_gamma, self.data, 0))

    # -- public maps ----------------------------------------------------------
    def full_load_torque_nm(self, speed_rpm: float) -> float:
        """Brake torque at full pedal, governors included (80.9 kW at 2300 rpm)."""
        return self.torque_nm(speed_rpm, 100.0)

    def torque_nm(self, speed_rpm: float, pedal_pct: float) -> float:
        """Steady-state brake torque over (speed, pedal), incl. drag and governors."""
        return self.torque_and_fuel(speed_rpm, pedal_pct)[0]

    def torque_and_fuel(self, speed_rpm: float, pedal_pct: float) -> tuple[float, float]:
        """(brake torque Nm, fuel flow g/s) at this speed and pedal: one lookup."""
        pr, pr_gamma = ph.pedal_ratio(float(pedal_pct), self.data, 0)
        torque, fuel = ph.engine_torque_fuel(float(speed_rpm), pr, pr_gamma, self.data, 0)
        return float(torque), float(fuel)

    def load_for_torque(self, speed_rpm: float, torque_nm: float) -> float:
        """The load giving ``torque_nm`` at this speed (NaN above the governed full load)."""
        drag = self._table(E.drag_torque, speed_rpm)
        wot = self._table(E.full_load_torque, speed_rpm)
        load = (torque_nm - drag) / (wot - drag)
        if load > self.load(speed_rpm, 100.0) + 1e-9:
            return math.nan
        return max(load, 0.0)

    def fuel_rate_gps(self, speed_rpm: float, torque_nm: float) -> float:
        """Fuel mass flow in g/s at (speed, brake torque); 0 at or below the
        closed-throttle drag (fuel cut), NaN above the full-load curve."""
        return float(ph.steady_fuel(float(speed_rpm), float(torque_nm), *self._full_pedal,
                                    self.data, 0))

    def fuel_rate_grid(self, speeds_rpm: np.ndarray, torques_nm: np.ndarray) -> np.ndarray:
        """:meth:`fuel_rate_gps` at every (speed, torque) of the two grids, rows by
        speed: one compiled call."""
        speeds = np.ascontiguousarray(speeds_rpm, dtype=np.float64)
        torques = np.ascontiguousarray(torques_nm, dtype=np.float64)
        out = np.empty((speeds.size, torques.size))
        ph.steady_fuel_grid(speeds, torques, *self._full_pedal, self.data, 0, out)
        return out

    def bsfc_g_per_kwh(self, speed_rpm: float, torque_nm: float) -> float:
        """Brake-specific fuel consumption in g/kWh (NaN for torque <= 0 or above full load)."""
        if torque_nm <= 0.0 or speed_rpm <= 0.0:
            return math.nan
        power_kw = torque_nm * speed_rpm / RPM_PER_RAD_S / 1000.0
        return self.fuel_rate_gps(speed_rpm, torque_nm) * 3600.0 / power_kw

    def bsfc_nm3_per_kwh(self, speed_rpm: float, torque_nm: float) -> float:
        """BSFC in Nm^3/kWh (the paper's unit), via the fuel density in the YAML."""
        return self.bsfc_g_per_kwh(speed_rpm, torque_nm) / (self.params.fuel_density_kg_per_nm3 * 1000.0)
