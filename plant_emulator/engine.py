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

The public methods are the stable interface the TCU calibration tool uses.
"""

from __future__ import annotations

import math

from plant_emulator.params import EngineParams
from plant_emulator.tables import UniformTable

RPM_PER_RAD_S = 30.0 / math.pi
GRID_STEP_RPM = 10.0
MIN_MAP_SPEED_RPM = 100.0


class Engine:
    def __init__(self, params: EngineParams) -> None:
        self.params = params
        self.idle_speed_rpm = params.idle_speed_rpm
        self.governor_speed_rpm = params.governor_speed_rpm
        self.governor_droop_start_rpm = params.governor_droop_start_rpm
        self.rated_speed_rpm = params.rated_speed_rpm
        self.rated_power_kw = params.rated_power_kw
        self.inertia_kgm2 = params.inertia_kgm2
        speeds = params.map_speed_rpm
        n_grid = int(math.ceil(speeds[-1] / GRID_STEP_RPM)) + 2

        def table(values: tuple[float, ...]) -> UniformTable:
            return UniformTable(0.0, GRID_STEP_RPM, n_grid, speeds, values)

        self.wot_torque = table(params.full_load_torque_nm)
        drag = tuple(
            -(f + p) for f, p in zip(params.friction_torque_nm,
                                     params.closed_throttle_pumping_torque_nm, strict=True)
        )
        self.drag_torque = table(drag)
        self.friction_torque = table(params.friction_torque_nm)
        joule_per_g = params.fuel_lower_heating_value_mj_per_kg * 1000.0
        self.fuel_per_indicated_joule = table(
            tuple(1.0 / (eta * joule_per_g) for eta in params.indicated_efficiency)
        )
        self._k = params.throttle_transition_exponent
        self._inv_k = 1.0 / self._k
        self._gamma = params.throttle_progression_exponent
        self._x_scale = params.throttle_flow_margin * params.governor_speed_rpm
        # s(x_full(n)) on the grid: the full-pedal normaliser
        self.full_pedal_flow = UniformTable(0.0, GRID_STEP_RPM, n_grid, self._s_full)
        self._inv_idle_band = 1.0 / params.idle_governor_band_rpm
        self._inv_droop = 1.0 / (params.governor_speed_rpm - params.governor_droop_start_rpm)

    def _s(self, x: float) -> float:
        return x / (1.0 + x**self._k) ** self._inv_k

    def _s_full(self, speed_rpm: float) -> float:
        return self._s(self._x_scale / max(speed_rpm, MIN_MAP_SPEED_RPM))

    # -- load ---------------------------------------------------------------
    def load(self, speed_rpm: float, pedal_pct: float) -> float:
        """Air charge 0..1 at this speed and pedal, governors included."""
        n = max(speed_rpm, MIN_MAP_SPEED_RPM)
        p = min(max(pedal_pct, 0.0), 100.0) * 0.01
        if p > 0.0:
            x = p**self._gamma * self._x_scale / n
            load = x / (1.0 + x**self._k) ** self._inv_k / self.full_pedal_flow(n)
        else:
            load = 0.0
        idle = (self.idle_speed_rpm - n) * self._inv_idle_band
        if idle > load:
            load = idle if idle < 1.0 else 1.0
        if n > self.governor_droop_start_rpm:
            cap = (self.governor_speed_rpm - n) * self._inv_droop
            cap = cap if cap > 0.0 else 0.0
            if load > cap:
                load = cap
        return load

    # -- public maps ----------------------------------------------------------
    def full_load_torque_nm(self, speed_rpm: float) -> float:
        """Brake torque at full pedal, governors included (80.9 kW at 2300 rpm)."""
        return self.torque_nm(speed_rpm, 100.0)

    def closed_throttle_torque_nm(self, speed_rpm: float) -> float:
        """Drag torque (negative) with the throttle closed and fuel cut."""
        return self.drag_torque(speed_rpm)

    def torque_nm(self, speed_rpm: float, pedal_pct: float) -> float:
        """Steady-state brake torque over (speed, pedal), incl. drag and governors."""
        load = self.load(speed_rpm, pedal_pct)
        drag = self.drag_torque(speed_rpm)
        return drag + load * (self.wot_torque(speed_rpm) - drag)

    def torque_and_fuel(self, speed_rpm: float, pedal_pct: float) -> tuple[float, float]:
        """(brake torque Nm, fuel flow g/s) at this speed and pedal: one lookup."""
        load = self.load(speed_rpm, pedal_pct)
        drag = self.drag_torque(speed_rpm)
        wot = self.wot_torque(speed_rpm)
        torque = drag + load * (wot - drag)
        if load <= 0.0:
            return torque, 0.0
        indicated = load * (wot + self.friction_torque(speed_rpm))
        fuel = indicated * speed_rpm / RPM_PER_RAD_S * self.fuel_per_indicated_joule(speed_rpm)
        return torque, fuel

    def load_for_torque(self, speed_rpm: float, torque_nm: float) -> float:
        """The load giving ``torque_nm`` at this speed (NaN above the governed full load)."""
        drag = self.drag_torque(speed_rpm)
        wot = self.wot_torque(speed_rpm)
        load = (torque_nm - drag) / (wot - drag)
        if load > self.load(speed_rpm, 100.0) + 1e-9:
            return math.nan
        return max(load, 0.0)

    def fuel_rate_gps(self, speed_rpm: float, torque_nm: float) -> float:
        """Fuel mass flow in g/s at (speed, brake torque); 0 at or below the
        closed-throttle drag (fuel cut), NaN above the full-load curve."""
        load = self.load_for_torque(speed_rpm, torque_nm)
        if math.isnan(load) or load <= 0.0:
            return load if math.isnan(load) else 0.0
        wot = self.wot_torque(speed_rpm)
        indicated = load * (wot + self.friction_torque(speed_rpm))
        return indicated * speed_rpm / RPM_PER_RAD_S * self.fuel_per_indicated_joule(speed_rpm)

    def bsfc_g_per_kwh(self, speed_rpm: float, torque_nm: float) -> float:
        """Brake-specific fuel consumption in g/kWh (NaN for torque <= 0 or above full load)."""
        if torque_nm <= 0.0 or speed_rpm <= 0.0:
            return math.nan
        power_kw = torque_nm * speed_rpm / RPM_PER_RAD_S / 1000.0
        return self.fuel_rate_gps(speed_rpm, torque_nm) * 3600.0 / power_kw

    def bsfc_nm3_per_kwh(self, speed_rpm: float, torque_nm: float) -> float:
        """BSFC in Nm^3/kWh (the paper's unit), via the fuel density in the YAML."""
        return self.bsfc_g_per_kwh(speed_rpm, torque_nm) / (self.params.fuel_density_kg_per_nm3 * 1000.0)
