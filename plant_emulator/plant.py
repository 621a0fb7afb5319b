"""The vehicle plant: engine, torque converter, CVT or 3-speed AT, road loads.

Usage (the lock-step simulator and the real-time runner drive it the same way)::

    plant = Plant(load_vehicle_params(), transmission="cvt")
    plant.reset()
    while ...:
        plant.pedal_pct, plant.brake_pct = driver.command(plant.time_s, plant.vehicle_speed_kmh)
        plant.ratio_command = tcu_ratio  # or None: the CVT's own shift map
        plant.step()                     # fixed step, params.sim.dt_s unless given
        frame = plant.vehicle_speed_kmh, plant.engine_speed_rpm, plant.ratio, ...

Dynamics (explicit Euler, deterministic, no I/O):

* Vehicle (eq. 2): ``m a = F_x - D_A - R_x - W sin(theta) - F_brake`` with
  ``D_A = 0.5 rho Cd A v^2`` and ``R_x = f_r W cos(theta)``.  Rolling
  resistance and brake act as static friction at standstill: the bus never
  rolls backwards (no reverse), it stays held until the drive force exceeds
  them.
* Powertrain (eq. 1): wheel, differential (``N_f^2 I_d``), transmission input
  and, with the lock-up closed, engine inertia (``N_tf^2 (I_e + I_t)``) are
  reflected to the wheel; a changing CVT ratio adds ``I N_f^2 r r' w_w``.
  Mechanical losses: the oil pump as a drag torque on the engine, and the
  gear/variator and final-drive efficiencies on the source torque (divided
  instead of multiplied when the wheels drive the engine).
* Torque converter unlocked: the engine speed is its own state,
  ``I_e w_e' = T_e - T_pump - T_pump_loss - T_lockup``; the lock-up clutch
  transmits its (ramping) capacity while slipping and locks when the slip
  crosses zero; it opens when the torque it must carry exceeds its capacity.
* AT shifts: upshift = torque phase (torque hands over from the old to the new
  ratio: the torque dip) then inertia phase (the on-coming clutch slips the
  input down to the new speed: input shaft is a free state, the engine-speed
  drop and the torque overshoot); downshift = inertia phase (the input is run
  up) then torque phase.  The lock-up opens for every shift.
* ``neutral = True`` decouples the transmission output (coast-down tests).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from plant_emulator import kernel
from plant_emulator.engine import Engine
from plant_emulator.params import VehicleParams
from plant_emulator.shift_maps import AtShiftLines, CvtShiftMap
from plant_emulator.torque_converter import TorqueConverter

RPM_PER_RAD_S = 30.0 / math.pi
KMH_PER_MPS = 3.6
TRANSMISSIONS = ("cvt", "at")
SHIFT_NONE, SHIFT_UP_TORQUE, SHIFT_INERTIA, SHIFT_DOWN_TORQUE = 0, 1, 2, 3
SHIFT_TIMEOUT_FACTOR = 3.0
MIN_ENGINE_SPEED_RAD_S = 300.0 / RPM_PER_RAD_S  # the idle governor keeps it far above


class Plant:
    """Step-by-step vehicle model; inputs and outputs are plain attributes."""

    def __init__(self, params: VehicleParams, transmission: str = "cvt", dt_s: float | None = None) -> None:
        if transmission not in TRANSMISSIONS:
            raise ValueError(f"transmission must be one of {TRANSMISSIONS}, got {transmission!r}")
        self.params = params
        self.transmission = transmission
        self.is_cvt = transmission == "cvt"
        self.dt_s = params.sim.dt_s if dt_s is None else float(dt_s)
        self.engine = Engine(params.engine)
        self.converter = TorqueConverter(params.torque_converter)
        self.at_lines = AtShiftLines(params.at)
        self.cvt_map = CvtShiftMap(params.at, params.cvt, params.vehicle)
        body = params.vehicle
        self._r_w = body.tyre_radius_m
        self._n_f = body.final_drive_ratio
        self._eta_fd = body.final_drive_efficiency
        self._mass = body.mass_kg
        self._j_out = body.mass_kg * self._r_w**2 + body.wheel_inertia_kgm2 \
            + body.differential_inertia_kgm2 * self._n_f**2
        self._j_rot_out = self._j_out - body.mass_kg * self._r_w**2
        self._aero = 0.5 * body.air_density_kg_per_m3 * body.drag_coefficient * body.frontal_area_m2
        self._weight = body.mass_kg * body.gravity_mps2
        self._brake_per_pct = body.max_brake_force_n * 0.01
        self._i_e = params.engine.inertia_kgm2
        tc = params.torque_converter
        self._lockup_cap_max = tc.lockup_capacity_nm
        self._lockup_rate = tc.lockup_capacity_nm / tc.lockup_engage_time_s
        if self.is_cvt:
            cvt = params.cvt
            self._i_in = cvt.input_inertia_kgm2
            self._pump_loss = cvt.oil_pump_torque_nm
            self._lu_on_kmh, self._lu_off_kmh = cvt.lockup_on_kmh, cvt.lockup_off_kmh
        else:
            at = params.at
            self._i_in = at.input_inertia_kgm2
            self._pump_loss = at.oil_pump_torque_nm
            self._lu_on_kmh, self._lu_off_kmh = 0.0, 0.0  # from the pedal-dependent schedule
        cvt = params.cvt
        self._cvt_limits = (cvt.ratio_min, cvt.ratio_max, 1.0 / cvt.time_constant_s,
                            cvt.max_ratio_rate_per_s, cvt.efficiency)
        self._rolling = body.rolling_resistance_coefficient
        self._grade_cache = (math.nan, 0.0, 0.0)  # grade_pct, weight sin, rolling weight cos
        self._ratios = (0.0,) + params.at.gear_ratios
        self._gear_eta = (1.0,) + params.at.gear_efficiency
        self._kernel: np.ndarray | None = None
        self._kernel_state = np.zeros(kernel.N_STATE)
        self.reset()

    # ------------------------------------------------------------------
    def reset(self) -> None:
        """Back to standstill, engine at idle, 1st gear / lowest CVT ratio, inputs cleared."""
        p = self.params
        # inputs
        self.pedal_pct = 0.0
        self.brake_pct = 0.0
        self.ratio_command: float | None = None
        self.grade_pct = p.vehicle.grade_pct
        self.neutral = False
        # states
        self._v = 0.0
        self._w_e = p.engine.idle_speed_rpm / RPM_PER_RAD_S
        self._w_in = 0.0
        self._r = p.cvt.ratio_max if self.is_cvt else p.at.gear_ratios[0]
        self._gear = 0 if self.is_cvt else 1
        self._shift = SHIFT_NONE
        self._shift_to = 1
        self._shift_t = 0.0
        self._shift_rate = 0.0
        self._time_in_gear = 0.0
        self._lu_cmd = False
        self._lu_cap = 0.0
        self._locked = False
        # outputs
        self.time_s = 0.0
        self.vehicle_speed_kmh = 0.0
        self.engine_speed_rpm = self._w_e * RPM_PER_RAD_S
        self.turbine_speed_rpm = 0.0
        self.output_speed_rpm = 0.0
        self.ratio = self._r
        self.gear = self._gear
        self.engine_torque_nm = 0.0
        self.trans_output_torque_nm = 0.0
        self.fuel_rate_gps = 0.0
        self.wheel_force_n = 0.0
        self.accel_mps2 = 0.0
        self.distance_m = 0.0
        self.fuel_g = 0.0
        self.wheel_energy_pos_j = 0.0
        self.lockup_engaged = False

    # ------------------------------------------------------------------
    def _at_schedule(self, dt: float, pedal: float, v_kmh: float, w_out: float) -> None:
        """Start, advance and finish AT shifts (no dynamics here)."""
        shift = self._shift
        if shift == SHIFT_NONE:
            self._time_in_gear += dt
            if self._time_in_gear < self.params.at.min_time_in_gear_s or self.neutral:
                return
            gear = self._gear
            target = self.at_lines.desired_gear(gear, pedal, v_kmh)
            if target == gear:
                return
            self._shift_to = target
            self._shift_t = 0.0
            self._lu_cmd = False
            if target > gear:
                self._shift = SHIFT_UP_TORQUE
            else:
                self._start_inertia_phase(w_out)
            return
        self._shift_t += dt
        at = self.params.at
        if shift == SHIFT_UP_TORQUE:
            if self._shift_t >= at.torque_phase_s:
                self._start_inertia_phase(w_out)
        elif shift == SHIFT_INERTIA:
            sync = w_out * self._ratios[self._shift_to]
            up = self._shift_to > self._gear
            done = (self._w_in <= sync) if up else (self._w_in >= sync)
            if done or self._shift_t > SHIFT_TIMEOUT_FACTOR * at.inertia_phase_s:
                self._w_in = sync
                if up:
                    self._finish_shift()
                else:
                    self._shift = SHIFT_DOWN_TORQUE
                    self._shift_t = 0.0
        elif self._shift_t >= at.torque_phase_s:
            self._finish_shift()

    def _start_inertia_phase(self, w_out: float) -> None:
        self._shift = SHIFT_INERTIA
        self._shift_t = 0.0
        self._w_in = w_out * self._ratios[self._gear]
        delta = abs(self._w_in - w_out * self._ratios[self._shift_to])
        self._shift_rate = delta / self.params.at.inertia_phase_s

    def _finish_shift(self) -> None:
        self._gear = self._shift_to
        self._shift = SHIFT_NONE
        self._time_in_gear = 0.0

    def _lockup_command(self, dt: float, v_kmh: float, pedal: float) -> None:
        if not self.is_cvt:
            lines = self.at_lines
            lines.update(pedal)
            self._lu_on_kmh, self._lu_off_kmh = lines.lockup_on_kmh, lines.lockup_off_kmh
        if self._lu_cmd:
            off = v_kmh < self._lu_off_kmh or self.neutral
            if not self.is_cvt:
                off = off or self._shift != SHIFT_NONE or self._gear < self.params.at.lockup_min_gear
            if off:
                self._lu_cmd = False
        else:
            on = v_kmh > self._lu_on_kmh and not self.neutral
            if not self.is_cvt:
                on = on and self._shift == SHIFT_NONE and self._gear >= self.params.at.lockup_min_gear
            self._lu_cmd = on
        if self._lu_cmd:
            cap = self._lu_cap + self._lockup_rate * dt
            self._lu_cap = cap if cap < self._lockup_cap_max else self._lockup_cap_max
        else:
            self._lu_cap = 0.0
            self._locked = False

    # ------------------------------------------------------------------
    def _road_forces(self) -> tuple[float, float]:
        """(grade force, rolling resistance) in N for the current grade, cached."""
        grade_pct, grade_force, rolling_force = self._grade_cache
        if grade_pct != self.grade_pct:
            grade = math.atan(self.grade_pct * 0.01)
            grade_force = self._weight * math.sin(grade)
            rolling_force = self._rolling * self._weight * math.cos(grade)
            self._grade_cache = (self.grade_pct, grade_force, rolling_force)
        return grade_force, rolling_force

    def advance(self, n_steps: int, dt_s: float | None = None) -> None:
        """``n_steps`` calls of :meth:`step` with the inputs held, in compiled code.

        Same results as the loop ``for _ in range(n_steps): plant.step(dt_s)``
        (bit for bit, see ``tests/test_plant_kernel.py``); falls back to that
        loop where numba is missing.
        """
        dt = self.dt_s if dt_s is None else dt_s
        if not kernel.AVAILABLE:
            for _ in range(n_steps):
                self.step(dt)
            return
        self._pack_kernel_state(n_steps, dt)
        kernel.advance(self._kernel_state, self._kernel)
        self._unpack_kernel_state(n_steps)

    def held_run(self, dt_s: float | None = None) -> HeldRun:
        """Many :meth:`advance` calls with the state kept in compiled form (the SIL).

        See :class:`HeldRun`; falls back to :meth:`advance` where numba is missing.
        """
        return HeldRun(self, self.dt_s if dt_s is None else dt_s)

    def _pack_kernel_state(self, n_steps: int, dt: float) -> None:
        """The plant's state and held inputs into ``_kernel_state`` (``kernel.S_*``)."""
        if self._kernel is None:
            self._kernel = kernel.kernel_data(self)
        grade_force, rolling_force = self._road_forces()
        command = self.ratio_command
        self._kernel_state[:] = (
                self._v, self._w_e, self._w_in, self._r, self._gear, self._shift,
                self._shift_to, self._shift_t, self._shift_rate, self._time_in_gear,
                self._lu_cmd, self._lu_cap, self._locked, self._lu_on_kmh, self._lu_off_kmh,
                self.time_s, self.vehicle_speed_kmh, self.engine_speed_rpm,
                self.turbine_speed_rpm, self.output_speed_rpm, self.ratio, self.gear,
                self.engine_torque_nm, self.trans_output_torque_nm, self.fuel_rate_gps,
                self.wheel_force_n, self.accel_mps2, self.distance_m, self.fuel_g,
                self.wheel_energy_pos_j,
                # inputs (kernel.S_IN_*)
                self.pedal_pct, self.brake_pct, 0.0 if command is None else command,
                command is not None, self.neutral, grade_force, rolling_force, dt, n_steps)

    def _unpack_kernel_state(self, n_steps: int) -> None:
        """``_kernel_state`` back into the plant's attributes (after ``n_steps`` steps)."""
        (self._v, self._w_e, self._w_in, self._r, gear, shift, shift_to, self._shift_t,
         self._shift_rate, self._time_in_gear, lu_cmd, self._lu_cap, locked,
         self._lu_on_kmh, self._lu_off_kmh, self.time_s, self.vehicle_speed_kmh,
         self.engine_speed_rpm, self.turbine_speed_rpm, self.output_speed_rpm, self.ratio,
         gear_out, self.engine_torque_nm, self.trans_output_torque_nm, self.fuel_rate_gps,
         self.wheel_force_n, self.accel_mps2, self.distance_m, self.fuel_g,
         self.wheel_energy_pos_j) = self._kernel_state[:kernel.S_IN_PEDAL].tolist()
        self._gear = int(gear)
        self._shift = int(shift)
        self._shift_to = int(shift_to)
        self.gear = int(gear_out)
        self._lu_cmd = lu_cmd != 0.0
        self._locked = locked != 0.0
        if n_steps > 0:
            self.lockup_engaged = self._locked

    def step(self, dt_s: float | None = None) -> None:
        """Advance the model by one fixed step (default ``dt_s`` of the plant)."""
        dt = self.dt_s if dt_s is None else dt_s
        pedal = self.pedal_pct
        pedal = 0.0 if pedal < 0.0 else (100.0 if pedal > 100.0 else pedal)
        brake = self.brake_pct
        brake = 0.0 if brake < 0.0 else (100.0 if brake > 100.0 else brake)
        r_w = self._r_w
        n_f = self._n_f
        v = self._v
        v_kmh = v * KMH_PER_MPS
        w_w = v / r_w
        w_out = w_w * n_f
        w_e = self._w_e
        neutral = self.neutral

        # -- transmission kinematics --------------------------------------
        free_input = False
        r_dot = 0.0
        if self.is_cvt:
            r_min, r_max, inv_tau, lim, eta = self._cvt_limits
            target = self.ratio_command
            if target is None:
                target = self.cvt_map.ratio(pedal, v_kmh)
            target = r_min if target < r_min else (r_max if target > r_max else target)
            r = self._r
            rate = (target - r) * inv_tau
            rate = lim if rate > lim else (-lim if rate < -lim else rate)
            r_new = r + rate * dt
            r_dot = rate
            r_kin = r_torque = r
        else:
            self._at_schedule(dt, pedal, v_kmh, w_out)
            shift = self._shift
            ratios = self._ratios
            gear = self._gear
            r_kin = r_torque = ratios[gear]
            eta = self._gear_eta[gear]
            if shift == SHIFT_UP_TORQUE or shift == SHIFT_DOWN_TORQUE:
                x = self._shift_t / self.params.at.torque_phase_s
                x = 1.0 if x > 1.0 else x
                r_to = ratios[self._shift_to]
                r_torque = r_torque + (r_to - r_torque) * x
                if shift == SHIFT_DOWN_TORQUE:
                    r_kin = r_to
            elif shift == SHIFT_INERTIA:
                free_input = True
            r_new = r_kin
        self._lockup_command(dt, v_kmh, pedal)

        # -- engine ---------------------------------------------------------
        torque_e, fuel = self.engine.torque_and_fuel(w_e * RPM_PER_RAD_S, pedal)
        torque_src = torque_e - self._pump_loss
        eta_total = eta * self._eta_fd
        i_e = self._i_e
        i_in = self._i_in

        # -- road loads -----------------------------------------------------
        grade_force, rolling_force = self._road_forces()
        f_fixed = self._aero * v * v + grade_force
        f_friction = rolling_force + brake * self._brake_per_pct

        locked = self._locked
        j = self._j_out
        drive_wheel = 0.0   # torque at the wheels from the transmission, Nm
        ratio_term = 0.0    # CVT ratio-change inertia torque at the wheel
        alpha_e = 0.0
        w_in = self._w_in
        if neutral:
            alpha_e = torque_src / (i_e + i_in)
            trans_torque = 0.0
        elif free_input:
            pump_t, turb_t = self.converter.torques(w_e, w_in)
            alpha_e = (torque_src - pump_t) / i_e
            r_i = self._ratios[self._gear]
            r_j = self._ratios[self._shift_to]
            rate = self._shift_rate
            if r_j < r_i:  # upshift: on-coming clutch drags the input down
                clutch = turb_t + i_in * rate
                clutch = clutch if clutch > 0.0 else 0.0
                r_cl = r_j
                alpha_in = -rate if clutch > 0.0 else turb_t / i_in
            else:  # downshift: off-going (or on-coming) clutch lets it run up
                clutch = turb_t - i_in * rate
                r_cl = r_i if clutch >= 0.0 else r_j
                alpha_in = rate
            trans_torque = clutch * r_cl * (eta if clutch > 0.0 else 1.0 / eta)
            drive_wheel = trans_torque * n_f * (self._eta_fd if trans_torque > 0.0 else 1.0 / self._eta_fd)
        else:
            if locked:
                src = torque_src
                i_tot = i_e + i_in
            else:
                pump_t, turb_t = self.converter.torques(w_e, w_out * r_kin)
                cap = self._lu_cap
                slip = w_e - w_out * r_kin
                lu = cap if slip > 0.0 else (-cap if slip < 0.0 else 0.0)
                alpha_e = (torque_src - pump_t - lu) / i_e
                src = turb_t + lu
                i_tot = i_in
            gain = r_torque * n_f
            drive_wheel = src * gain * (eta_total if src > 0.0 else 1.0 / eta_total)
            k_in = i_tot * n_f * n_f * r_kin
            j += k_in * r_kin
            ratio_term = k_in * r_dot * w_w
            trans_torque = 0.0  # set below, needs the acceleration

        # -- wheel ----------------------------------------------------------
        net = drive_wheel - ratio_term - f_fixed * r_w
        resist = f_friction * r_w
        if v <= 0.0:
            alpha_w = (net - resist) / j if net > resist else 0.0
        else:
            alpha_w = (net - resist) / j
        v_new = v + alpha_w * r_w * dt
        if v_new < 0.0:
            v_new = 0.0
        w_out_new = v_new / r_w * n_f

        # -- speeds after the step ------------------------------------------
        if neutral:
            w_e_new = w_e + alpha_e * dt
            w_in_new = w_e_new
        elif free_input:
            w_e_new = w_e + alpha_e * dt
            w_in_new = w_in + alpha_in * dt
        else:
            w_in_new = w_out_new * r_new
            alpha_in = n_f * (r_kin * alpha_w + r_dot * w_w)
            if locked:
                w_e_new = w_in_new
                clutch_torque = torque_src - i_e * alpha_in
                if abs(clutch_torque) > self._lu_cap:
                    self._locked = False
                src_in = torque_src - (i_e + i_in) * alpha_in
            else:
                w_e_new = w_e + alpha_e * dt
                if self._lu_cap > 0.0 and (w_e - w_out * r_kin) * (w_e_new - w_in_new) <= 0.0:
                    self._locked = True
                    w_e_new = w_in_new
                src_in = src - i_in * alpha_in
            trans_torque = src_in * r_torque * (eta if src_in > 0.0 else 1.0 / eta)
        if w_e_new < MIN_ENGINE_SPEED_RAD_S:
            w_e_new = MIN_ENGINE_SPEED_RAD_S

        # -- commit state and outputs ---------------------------------------
        self._v = v_new
        self._w_e = w_e_new
        self._w_in = w_in_new
        self._r = r_new
        f_x = (net + f_fixed * r_w - self._j_rot_out * alpha_w
               - (j - self._j_out) * alpha_w) / r_w if v > 0.0 or alpha_w > 0.0 else drive_wheel / r_w
        self.time_s += dt
        self.vehicle_speed_kmh = v_new * KMH_PER_MPS
        self.engine_speed_rpm = w_e_new * RPM_PER_RAD_S
        self.turbine_speed_rpm = w_in_new * RPM_PER_RAD_S
        self.output_speed_rpm = w_out_new * RPM_PER_RAD_S
        if self.is_cvt:
            self.ratio = r_new
        else:
            self.ratio = w_in_new / w_out_new if (free_input and w_out_new > 1.0) else r_new
            self.gear = self._gear
        self.engine_torque_nm = torque_e
        self.trans_output_torque_nm = trans_torque
        self.fuel_rate_gps = fuel
        self.wheel_force_n = f_x
        self.accel_mps2 = (v_new - v) / dt
        self.distance_m += 0.5 * (v + v_new) * dt
        self.fuel_g += fuel * dt
        power = f_x * v
        if power > 0.0:
            self.wheel_energy_pos_j += power * dt
        self.lockup_engaged = self._locked


class HeldRun:
    """A run of :meth:`Plant.advance` calls with the state kept in the kernel vector.

    :meth:`Plant.advance` packs the whole state into the kernel's vector and
    unpacks it again on every call (~30 attributes each way).  In a held run
    the vector stays the authority between calls: :meth:`advance` takes the
    inputs from the plant (``pedal_pct``, ``brake_pct``, ``ratio_command``,
    ``grade_pct``, ``neutral``), runs the kernel and writes back only the
    public outputs (``time_s`` .. ``wheel_energy_pos_j``, ``gear``);
    :meth:`close` writes everything back.  Results are bit-identical to the
    same :meth:`Plant.advance` calls (``tests/test_plant_kernel.py``).  While
    it is open, the plant's other attributes are stale and :meth:`Plant.step`
    / :meth:`Plant.advance` must not be called (the SIL does neither).
    """

    #: full-pedal times kept in compiled form before they go to the driver's list
    FULL_TIMES_CHUNK = 4096

    def __init__(self, plant: Plant, dt_s: float) -> None:
        self.plant = plant
        self.dt_s = dt_s
        self.compiled = kernel.AVAILABLE
        self.steps = 0
        self._driver: Any = None
        self._tx: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        if self.compiled:
            plant._pack_kernel_state(0, dt_s)
            self._state = plant._kernel_state
            self._data = plant._kernel
            self._grade = (plant.grade_pct, plant.neutral)

    def _held_inputs(self) -> np.ndarray:
        """The plant's current inputs into the vector (grade and neutral when changed)."""
        p = self.plant
        s = self._state
        if (p.grade_pct, p.neutral) != self._grade:
            self._grade = (p.grade_pct, p.neutral)
            s[kernel.S_IN_GRADE_FORCE], s[kernel.S_IN_ROLLING_FORCE] = p._road_forces()
            s[kernel.S_IN_NEUTRAL] = p.neutral
        command = p.ratio_command
        if command is None:
            s[kernel.S_IN_HAS_COMMAND] = 0.0
            s[kernel.S_IN_RATIO_COMMAND] = 0.0
        else:
            s[kernel.S_IN_HAS_COMMAND] = 1.0
            s[kernel.S_IN_RATIO_COMMAND] = command
        return s

    def advance(self, n_steps: int) -> None:
        """``n_steps`` plant steps with the plant's current inputs held."""
        p = self.plant
        if not self.compiled:
            p.advance(n_steps, self.dt_s)
            return
        s = self._held_inputs()
        s[kernel.S_IN_PEDAL] = p.pedal_pct
        s[kernel.S_IN_BRAKE] = p.brake_pct
        s[kernel.S_IN_STEPS] = n_steps
        kernel.advance(s, self._data)
        self._store_outputs(n_steps, with_pedals=False)

    def _store_outputs(self, n_steps: int, with_pedals: bool) -> None:
        """The public outputs (``time_s`` .. ``wheel_energy_pos_j``, ``gear``; with
        ``with_pedals`` also the driver's pedal and brake) from the vector."""
        p = self.plant
        end = kernel.S_IN_RATIO_COMMAND if with_pedals else kernel.S_IN_PEDAL
        values = self._state[kernel.S_TIME:end].tolist()
        (p.time_s, p.vehicle_speed_kmh, p.engine_speed_rpm, p.turbine_speed_rpm,
         p.output_speed_rpm, p.ratio, gear_out, p.engine_torque_nm, p.trans_output_torque_nm,
         p.fuel_rate_gps, p.wheel_force_n, p.accel_mps2, p.distance_m, p.fuel_g,
         p.wheel_energy_pos_j) = values[:kernel.S_IN_PEDAL - kernel.S_TIME]
        if with_pedals:
            p.pedal_pct, p.brake_pct = values[kernel.S_IN_PEDAL - kernel.S_TIME:]
        p.gear = int(gear_out)
        self.steps += n_steps

    def attach_driver(self, driver: object) -> bool:
        """Run ``driver`` in compiled code too, if it is exactly a ``CycleFollower``.

        Then :meth:`drive` replaces ``plant.pedal_pct, plant.brake_pct =
        driver.command(t, plant.vehicle_speed_kmh)`` followed by
        :meth:`advance` (bit-identical); the driver's own state is stale until
        :meth:`close` writes it back.  False (nothing attached) for any other
        driver or without numba.
        """
        from plant_emulator.drivers import CycleFollower

        if not self.compiled or type(driver) is not CycleFollower or self.steps < 0:
            return False
        self._driver = driver
        self._d = np.zeros(kernel.N_DRIVER_STATE)
        self._c, self._ts, self._ys = kernel.cycle_driver_arrays(driver, self._d)
        self._full = np.zeros(self.FULL_TIMES_CHUNK)  # emptied into the driver when full
        self._calls = 0
        return True

    def attach_frames(self, tx_i: np.ndarray, tx_f: np.ndarray, out: np.ndarray) -> None:
        """Pack the plant's frames in the same compiled call as :meth:`drive`
        (:class:`plant_emulator.node.CompiledFrames` sets this up)."""
        self._tx = (tx_i, tx_f, out)

    def drive(self, time_s: float, n_steps: int, frames: int = 0) -> None:
        """The attached driver's command at ``time_s``, then ``n_steps`` steps; with
        ``frames`` (1: the 10 ms frames, 2: and the 100 ms one) and attached frames,
        those frames packed from the new state (:func:`kernel.drive_pack`)."""
        if self._calls == len(self._full):  # at most one full-pedal time per call
            self._flush_full_times()
        self._calls += 1
        s = self._held_inputs()
        if self._tx is not None:
            tx_i, tx_f, out = self._tx
            kernel.drive_pack(s, self._data, self._c, self._d, self._ts, self._ys, self._full,
                              time_s, n_steps, tx_i, tx_f, out, frames)
        else:
            kernel.drive_advance(s, self._data, self._c, self._d, self._ts, self._ys,
                                 self._full, time_s, n_steps)
        self._store_outputs(n_steps, with_pedals=True)

    def _flush_full_times(self) -> None:
        n = int(self._d[kernel.D_N_FULL])
        self._driver.full_pedal_time_s.extend(self._full[:n].tolist())
        self._d[kernel.D_N_FULL] = 0
        self._calls = 0

    def close(self) -> None:
        """Write the whole state back into the plant and the driver (idempotent)."""
        if self._driver is not None:
            self._flush_full_times()
            kernel.cycle_driver_write_back(self._driver, self._d, self._full[:0])
            self._driver = None
        if self.compiled and self.steps >= 0:
            self.plant._unpack_kernel_state(self.steps)
            self.steps = -1
