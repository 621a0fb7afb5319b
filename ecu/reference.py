"""Float reference of the TCU step: the same algorithm in physical units.

Same structure and the same :class:`~ecu.calibration.Calibration` as
:mod:`ecu.core`, but float math in %, rpm and plain ratios, exact ``dt / tau``
and gains as real numbers, and a brute-force classifier (plain lists scanned
every step instead of monotonic queues).  It is the yardstick for the
fixed-point step: ``tests/equivalence/test_tcu_reference_agreement.py`` requires the
ratio command within 0.005 and identical drive modes.

Pedal thresholds are compared with a tolerance of ``PEDAL_EPS_PCT``: a value
exactly at a threshold (say a rise of 200 raw = 20 %) is judged as the
integer step judges it, although ``0.1 %`` steps are not exact in binary.
Not for the real-time loop (it allocates and is slower).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cvtbase.timing import CONTROL_PERIOD_MS, CONTROL_PERIOD_S
from ecu.calibration import ACTUATOR_STEPS_PER_STEP, Calibration
from ecu.classifier import MODE_ECONOMY, MODE_NONE, MODE_SPORTY
from ecu.core import (
    COORDINATED,
    DEGRADED,
    INIT,
    LEAD_HISTORY,
    LIMP_HOME,
    PLAUSIBILITY_DYNAMICS,
    PLAUSIBILITY_ENGINE,
    PLAUSIBILITY_RATIO,
    PLAUSIBILITY_SPEED,
    RUN,
    TcuInputs,
)
from ecu.layout import IN, INPUTS

PEDAL_EPS_PCT = 1e-9
# the reference's view of the raw inputs: the declared physical scalings (ecu.layout)
PCT_PER_PEDAL_RAW = INPUTS[IN.pedal_raw].factor
RATIO_PER_RAW = INPUTS[IN.actual_ratio_raw].factor
RPM_PER_OUTPUT_SPEED_RAW = INPUTS[IN.output_speed_raw].factor
KMH_PER_VEHICLE_SPEED_RAW = INPUTS[IN.vehicle_speed_raw].factor


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _interp(x: float, xs: list[float], ys: list[float]) -> float:
    if x <= xs[0]:
        return ys[0]
    for i in range(1, len(xs)):
        if x <= xs[i]:
            return ys[i - 1] + (ys[i] - ys[i - 1]) * (x - xs[i - 1]) / (xs[i] - xs[i - 1])
    return ys[-1]


@dataclass
class ReferenceOutputs:
    ratio_command: float = 0.0
    target_ratio: float = 0.0
    target_engine_speed_rpm: float = 0.0
    sporty_engine_speed_rpm: float = 0.0
    economy_engine_speed_rpm: float = 0.0
    target_probability: float = 0.0
    drive_mode: int = MODE_NONE
    tcu_state: int = INIT
    engine_torque_request_nm: float = 0.0
    demanded_power_kw: float = 0.0
    engine_request_active: int = 0
    neutral_request: int = 0
    control_mode: int = 0
    p_term: float = 0.0
    i_term: float = 0.0
    implausible: int = 0
    ratio_limit_min: float = 0.0
    ratio_limit_max: float = 0.0


class ReferenceClassifier:
    """Brute force over the last ``window_steps + 1`` pedal samples."""

    def __init__(self, cal: Calibration) -> None:
        self.cal = cal.classifier
        self.history: list[float] = []
        self.rise_start_age: int | None = None
        self.dwell_age = self.cal.dwell_steps
        #: the last step's candidate and the steps since its evidence began
        self.candidate = MODE_NONE
        self.evidence_age = 0

    def reset(self) -> None:
        self.history = []
        self.rise_start_age = None
        self.candidate = MODE_NONE
        self.evidence_age = 0

    def _climb_steps(self) -> int:
        """Steps since the pedal last stood still or fell (the newest sample: 0)."""
        hist = self.history
        steps = 0
        while steps + 1 < len(hist) and hist[-1 - steps] > hist[-2 - steps]:
            steps += 1
        return steps

    def _evidence(self, candidate: int) -> None:
        """When the candidate's evidence began (see :func:`ecu.classifier._track_evidence`)."""
        cc = self.cal
        if candidate == self.candidate:
            self.evidence_age = min(self.evidence_age + 1, cc.window_steps + cc.dwell_steps)
            return
        self.candidate = candidate
        if candidate == MODE_SPORTY and self.rise_start_age is not None:
            # the rise began where the pedal began its climb, within the rise's window
            self.evidence_age = min(self.rise_start_age, self._climb_steps(), cc.rise_steps)
        elif candidate == MODE_ECONOMY:
            self.evidence_age = cc.window_steps  # the whole window was calm
        else:
            self.evidence_age = 0

    def classify(self, pedal_pct: float, force_mode: int, mode: int) -> int:
        cc = self.cal
        window = cc.window_steps
        self.history.append(pedal_pct)
        if len(self.history) > window + 1:
            del self.history[0]
        hist = self.history
        if self.rise_start_age is not None:
            self.rise_start_age += 1
        recent = hist[-(cc.rise_steps + 1):]
        low_recent = min(recent)
        if pedal_pct - low_recent > cc.rise_threshold_raw * PCT_PER_PEDAL_RAW + PEDAL_EPS_PCT:
            # latest position of the minimum of the last rise time
            last_pos = max(i for i, v in enumerate(recent) if v == low_recent)
            age = len(recent) - 1 - last_pos
            if self.rise_start_age is None or age < self.rise_start_age:
                self.rise_start_age = age
        if self.rise_start_age is not None and self.rise_start_age > window:
            self.rise_start_age = None
        low, high = min(hist), max(hist)
        sporty_above = cc.sporty_pedal_above_raw * PCT_PER_PEDAL_RAW
        if self.rise_start_age is not None or high > sporty_above + PEDAL_EPS_PCT:
            candidate = MODE_SPORTY
        elif (len(hist) > window
              and high - low <= cc.economy_max_change_raw * PCT_PER_PEDAL_RAW + PEDAL_EPS_PCT
              and low >= cc.economy_pedal_min_raw * PCT_PER_PEDAL_RAW - PEDAL_EPS_PCT
              and high <= cc.economy_pedal_max_raw * PCT_PER_PEDAL_RAW + PEDAL_EPS_PCT):
            candidate = MODE_ECONOMY
        else:
            candidate = MODE_NONE
        self._evidence(candidate)
        self.dwell_age = min(self.dwell_age + 1, cc.dwell_steps)
        if force_mode in (MODE_ECONOMY, MODE_SPORTY):
            new_mode = force_mode
        elif candidate != MODE_NONE and self.dwell_age >= cc.dwell_steps:
            new_mode = candidate
        else:
            new_mode = mode
        if new_mode != mode:
            self.dwell_age = 0
        return new_mode


class ReferenceTcu:
    """The TCU algorithm in floats; ``step(inputs)`` returns :class:`ReferenceOutputs`."""

    def __init__(self, cal: Calibration) -> None:
        self.cal = cal
        rc = cal.ratio
        self.ratio_min = rc.min_raw * RATIO_PER_RAW
        self.ratio_max = rc.max_raw * RATIO_PER_RAW
        self.rate = rc.rate_limit_raw_per_step * RATIO_PER_RAW
        self.pedal_pct = [x * PCT_PER_PEDAL_RAW for x in cal.lines.pedal_breakpoints_raw]
        lines = cal.lines
        coordinated = cal.engine_request.control_mode == COORDINATED
        self.sporty_rpm = [float(y) for y in (lines.sporty_engine_speed_rpm if coordinated
                                              else lines.throttle_sporty_engine_speed_rpm)]
        self.economy_rpm = [float(y) for y in (lines.economy_engine_speed_rpm if coordinated
                                               else lines.throttle_economy_engine_speed_rpm)]
        pc = cal.probability
        self.alpha = pc.block_ms / pc.horizon_ms
        self.block_steps = pc.block_steps
        self.block = [0, 0, 0, 0]  # steps, SPORTY steps, classified steps, moved to SPORTY
        #: classified steps counted in the drive mode since its selection (for back-dating)
        self.mode_steps = 0
        cc = cal.classifier
        self.back_most = cc.window_steps + cc.dwell_steps
        self.kp = cal.pi.kp_q8 / 256.0
        self.ki = cal.pi.ki_q16_per_step / 65536.0
        self.integral_limit = cal.pi.integral_limit_raw * RATIO_PER_RAW
        self.state = INIT
        self.last_command = rc.initial_raw * RATIO_PER_RAW
        self.target_ratio = self.last_command
        self.target_history = [self.last_command] * LEAD_HISTORY
        self.target_history_index = 0
        self.target_lead = 0.0
        self.integral = 0.0
        self.probability = cal.probability.initial_raw / 1000.0
        self.drive_mode = MODE_NONE
        self.classifier = ReferenceClassifier(cal)
        self.valid_steps = 0
        self.degraded_steps = 0
        self.out = ReferenceOutputs()
        # supervision and engine protection
        pl = cal.plausibility
        self.rpm_per_kmh = (pl.output_per_vehicle_speed_q12 / 4096.0 * RPM_PER_OUTPUT_SPEED_RAW
                            / KMH_PER_VEHICLE_SPEED_RAW)
        # the commands the actuator may be receiving (transport delay 0 .. ratio_delay)
        self.commands = [self.last_command] * (pl.ratio_delay_steps + 1)
        # the actuator model: the plant's lag integrated in 1 ms steps over one step
        self.actuator_alpha = 1.0 - (1.0 - 1.0 / pl.actuator_time_constant_ms) ** ACTUATOR_STEPS_PER_STEP
        self.actuator_rate = pl.actuator_rate_limit_raw_per_step * RATIO_PER_RAW
        #: the model driven by the lowest / highest of those commands; None: seed it
        self.model_lo: float | None = None
        self.model_hi = 0.0
        self.debounce = {PLAUSIBILITY_SPEED: 0, PLAUSIBILITY_ENGINE: 0, PLAUSIBILITY_RATIO: 0,
                         PLAUSIBILITY_DYNAMICS: 0}
        # physics: per signal (output rpm, the vehicle speed's output rpm, engine rpm) the
        # last plausible value (None: none yet) and how far it may have fallen and
        # risen since; the brake of the last step (%)
        self.dyn: list[list[float] | None] = [None, None, None]
        #: steps each repeated its last plausible value (a lost frame's hold)
        self.dyn_same = [0, 0, 0]
        self.dyn_last_brake = 0.0
        #: the most a speed may fall this step, tolerance included (output rpm)
        self.dyn_fall_step = 0.0
        self.faults = 0
        #: the protected speeds; None before the first valid inputs (no estimate)
        self.protect_high_rpm: float | None = None
        self.protect_low_rpm = 0.0
        self.ratio_lo = self.ratio_min
        self.ratio_hi = self.ratio_max
        # the set-point's engine speed (rpm) and its rate limit (rpm per step)
        self.target_engine_rpm = 0.0
        self.target_engine_rate = rc.target_engine_rate_rpm_per_s * CONTROL_PERIOD_MS / 1000.0
        self.economy_engine_rate = (rc.economy_target_engine_rate_rpm_per_s
                                    * CONTROL_PERIOD_MS / 1000.0)
        self.tipout_engine_rate = min(rc.tipout_engine_rate_rpm_per_s * CONTROL_PERIOD_MS / 1000.0,
                                      self.target_engine_rate)
        # inertia feed-forward: the engine-speed change the set-point commands (rpm
        # per step) and the same through the actuator's lag
        self.inertia = cal.engine_request.inertia_g_m2 / 1000.0
        self.ff_dn = 0.0
        self.ff_lag = 0.0
        # neutral at standstill: steps standing qualified, steps of engine hold left
        self.nas_steps = 0
        self.nas_hold = 0

    def _supervise(self, inputs: TcuInputs) -> int:
        """The plausibility checks (see :func:`ecu.core.supervise`), in rpm and km/h."""
        pl = self.cal.plausibility
        if not inputs.inputs_valid:
            self.debounce = dict.fromkeys(self.debounce, 0)
            self.faults = 0
            self.model_lo = None
            self._dynamics(None, 0.0, 0.0, 0.0)
            return 0
        output_rpm = _clamp(inputs.output_speed_raw, 0, 40000) * RPM_PER_OUTPUT_SPEED_RAW
        vehicle_kmh = _clamp(inputs.vehicle_speed_raw, 0, 25000) * KMH_PER_VEHICLE_SPEED_RAW
        engine_rpm = float(_clamp(inputs.engine_speed_raw, 0, 10000))
        actual = _clamp(inputs.actual_ratio_raw, 0, 5000) * RATIO_PER_RAW
        turbine_rpm = actual * output_rpm
        lo, hi = self._actuator_band(actual)
        failing = 0
        if (abs(output_rpm - vehicle_kmh * self.rpm_per_kmh)
                > pl.output_speed_tolerance_raw * RPM_PER_OUTPUT_SPEED_RAW):
            failing |= PLAUSIBILITY_SPEED
        if not (turbine_rpm - pl.engine_speed_below_rpm <= engine_rpm
                <= turbine_rpm + pl.engine_speed_above_rpm):
            failing |= PLAUSIBILITY_ENGINE
        if not lo <= actual <= hi:
            failing |= PLAUSIBILITY_RATIO
        brake_pct = _clamp(inputs.brake_raw, 0, 1000) * PCT_PER_PEDAL_RAW
        if not self._dynamics(output_rpm, min(vehicle_kmh * self.rpm_per_kmh, 10000.0),
                              engine_rpm, brake_pct,
                              not failing & (PLAUSIBILITY_SPEED | PLAUSIBILITY_ENGINE)):
            failing |= PLAUSIBILITY_DYNAMICS
        self.faults = 0
        for bit in self.debounce:
            steps = pl.ratio_debounce_steps if bit == PLAUSIBILITY_RATIO else pl.debounce_steps
            self.debounce[bit] = min(self.debounce[bit] + 1, steps) if failing & bit else 0
            if self.debounce[bit] >= steps:
                self.faults |= bit
        return failing

    def _dynamics(self, output_rpm: float | None, vehicle_rpm: float, engine_rpm: float,
                  brake_pct: float, accept: bool = False) -> bool:
        """Physics (see :func:`ecu.core._dynamics`): each speed within what the vehicle
        can do since its last plausible value; ``output_rpm`` None: no inputs."""
        pl = self.cal.plausibility
        per = RPM_PER_OUTPUT_SPEED_RAW
        if output_rpm is None:
            brake = 100.0
        else:
            brake = max(brake_pct, self.dyn_last_brake)
            self.dyn_last_brake = brake_pct
        fall = (pl.coast_fall_max_raw_per_step + brake / 100.0 * pl.brake_fall_max_raw_per_step) * per
        rise = pl.speed_rise_max_raw_per_step * per
        tol = pl.speed_step_tolerance_raw * per
        self.dyn_fall_step = fall + tol
        rate = float(pl.engine_speed_rate_max_rpm_per_step)
        bounds = ((output_rpm, fall, rise, tol, 10000.0),
                  (None if output_rpm is None else vehicle_rpm, fall, rise, tol, 10000.0),
                  (None if output_rpm is None else engine_rpm, rate, rate,
                   float(pl.engine_speed_step_tolerance_rpm), 10000.0))
        ok = True
        # output and engine speed come in one frame: held, both repeat
        held_frame = [self.dyn[i] is not None and bounds[i][0] == self.dyn[i][0]  # type: ignore[index]
                      for i in range(3)]
        hold = [pl.hold_steps if held_frame[0] and held_frame[2] else 0, pl.hold_steps,
                pl.hold_steps if held_frame[0] and held_frame[2] else 0]
        for i, (value, down, up, band, limit) in enumerate(bounds):
            track = self.dyn[i]
            if track is None:
                if value is not None:
                    self.dyn[i] = [value, 0.0, 0.0]
                continue
            track[1] = min(track[1] + down, limit)
            track[2] = min(track[2] + up, limit)
            if value is None:
                continue
            if track[0] - track[1] - band <= value <= track[0] + track[2] + band:
                if not accept:  # a cross-check fails: not the new last plausible value
                    continue
                if value == track[0] and self.dyn_same[i] < hold[i]:
                    self.dyn_same[i] += 1  # maybe a lost frame's values, held
                    continue
                self.dyn[i] = [value, 0.0, 0.0]
                self.dyn_same[i] = 0
            else:
                ok = False
        return ok

    def _actuator(self, model: float, goal: float) -> float:
        """One step of the actuator's lag and rate limit (see :func:`ecu.core._actuator`)."""
        rate = self.actuator_rate
        return _clamp(model + _clamp(self.actuator_alpha * (goal - model), -rate, rate),
                      0.0, 5.0)

    def _actuator_band(self, actual: float) -> tuple[float, float]:
        """The band the actual ratio must lie in (see :func:`ecu.core._actuator_band`)."""
        env_lo, env_hi = min(self.commands), max(self.commands)
        if self.model_lo is None:
            self.model_lo = self.model_hi = actual
        else:
            self.model_lo = self._actuator(self.model_lo, env_lo)
            self.model_hi = self._actuator(self.model_hi, env_hi)
        tol = self.cal.plausibility.ratio_tolerance_raw * RATIO_PER_RAW
        return min(self.model_lo, env_lo) - tol, max(self.model_hi, env_hi) + tol

    def _protection(self, inputs: TcuInputs, failing: int) -> None:
        """The engine-protection window (see :func:`ecu.core._protection`)."""
        en = self.cal.engine
        trusted = False
        known = self.protect_high_rpm is not None
        if inputs.inputs_valid:
            output_rpm = _clamp(inputs.output_speed_raw, 0, 40000) * RPM_PER_OUTPUT_SPEED_RAW
            vehicle_kmh = _clamp(inputs.vehicle_speed_raw, 0, 25000) * KMH_PER_VEHICLE_SPEED_RAW
            expected_rpm = min(vehicle_kmh * self.rpm_per_kmh, 10000.0)
            high, low = max(output_rpm, expected_rpm), min(output_rpm, expected_rpm)
            if (failing == 0 and self.faults == 0
                    and self.valid_steps >= self.cal.states.recovery_steps):
                trusted = True
                if self.protect_high_rpm is not None:  # it opens no faster than the bus brakes
                    high = max(high, self.protect_high_rpm - self.dyn_fall_step)
                self.protect_high_rpm, self.protect_low_rpm = high, low
            elif self.protect_high_rpm is None:  # the first valid inputs: the estimate
                self.protect_high_rpm, self.protect_low_rpm = high, low
            else:
                self.protect_high_rpm = max(self.protect_high_rpm, high)
                self.protect_low_rpm = min(self.protect_low_rpm, low)
        if self.protect_high_rpm is None:  # nothing known since start-up: the whole range
            self.ratio_lo, self.ratio_hi = self.ratio_min, self.ratio_max
            return
        if not trusted and known:  # the vehicle may be accelerating meanwhile
            self.protect_high_rpm = min(
                self.protect_high_rpm + self.cal.plausibility.max_output_speed_rise_raw_per_step
                * RPM_PER_OUTPUT_SPEED_RAW, 10000.0)
        hi = self.ratio_max
        if self.protect_high_rpm > 0.0:
            hi = _clamp(en.limit_rpm / self.protect_high_rpm, self.ratio_min, self.ratio_max)
        lo = self.ratio_min
        if self.protect_low_rpm >= en.min_speed_above_output_raw * RPM_PER_OUTPUT_SPEED_RAW:
            lo = _clamp(en.min_speed_rpm / self.protect_low_rpm, self.ratio_min, self.ratio_max)
        self.ratio_lo, self.ratio_hi = min(lo, hi), hi

    def _next_state(self, inputs: TcuInputs) -> int:
        st = self.cal.states
        valid = inputs.inputs_valid and self.faults == 0
        self.valid_steps = min(self.valid_steps + 1, st.recovery_steps) if valid else 0
        # a stranger on the bus: not RUN, the inputs' qualification runs on
        valid = valid and not inputs.id_conflict
        qualified = valid and self.valid_steps >= st.recovery_steps
        old = self.state
        if inputs.limp_home_request:
            new = LIMP_HOME
        elif old == INIT:
            new = RUN if valid else INIT
        elif old == RUN:
            new = RUN if valid else DEGRADED
        else:
            new = RUN if qualified else DEGRADED
        if new != old:
            if new == DEGRADED:
                self.degraded_steps = 0 if old == RUN else st.degraded_hold_steps
            elif new == RUN:
                self.classifier.reset()
        return new

    def _update_probability(self, inputs: TcuInputs, old_mode: int) -> None:
        """p, the EMA of the share of SPORTY; a selection of the classifier counts from
        when its evidence began (the steps since then, at most those of the old mode
        since its selection, move to the new mode)."""
        if inputs.probability_override_raw >= 0:
            self.probability = _clamp(inputs.probability_override_raw / 1000.0, 0.0, 1.0)
            return
        if self.state != RUN:
            return
        block = self.block
        mode = self.drive_mode
        if mode != old_mode:
            if (self.cal.probability.backdate and MODE_NONE not in (old_mode, mode)
                    and inputs.force_mode not in (MODE_ECONOMY, MODE_SPORTY)):
                moved = min(self.classifier.evidence_age, self.mode_steps)
                block[3] += moved if mode == MODE_SPORTY else -moved
            self.mode_steps = 0
        block[0] += 1
        if mode != MODE_NONE:
            block[2] += 1
            block[1] += mode == MODE_SPORTY
            self.mode_steps = min(self.mode_steps + 1, self.back_most)
        if block[0] < self.block_steps:
            return
        steps, sporty, classified, moved = block
        if classified:
            share = sporty / classified
            self.probability += self.alpha * classified / steps * (share - self.probability)
        # the moved steps: each counted as the other mode, a step's weight alpha / steps
        self.probability = _clamp(self.probability + self.alpha * moved / steps, 0.0, 1.0)
        self.block = [0, 0, 0, 0]

    def _engine_request(self, inputs: TcuInputs, out: ReferenceOutputs) -> None:
        """Pedal = power demand; the torque it takes at the engine's speed."""
        rq = self.cal.engine_request
        active = self.state == RUN and rq.control_mode == COORDINATED
        out.control_mode = rq.control_mode
        pedal = _clamp(inputs.pedal_raw * PCT_PER_PEDAL_RAW, 0.0, 100.0) / 100.0
        k = (rq.economy_progression_pct + self.probability
             * (rq.sporty_progression_pct - rq.economy_progression_pct)) / 100.0
        power_w = pedal * (1.0 + k * (1.0 - pedal)) * rq.power_max_10w * 10.0
        speed = _clamp(float(inputs.engine_speed_raw), rq.min_speed_rpm, 10000.0)
        torque = power_w / (speed * math.pi / 30.0)
        if active:  # + J x the engine's angular acceleration the set-point commands
            self.ff_lag += self.actuator_alpha * (self.ff_dn - self.ff_lag)
            torque += self.inertia * self.ff_lag * math.pi / 30.0 / CONTROL_PERIOD_S
            if self.nas_hold > 0:  # the forward clutch released or filling: idle
                torque = 0.0
        out.engine_torque_request_nm = _clamp(torque, 0.0, 800.0) if active else 0.0
        out.demanded_power_kw = _clamp(power_w / 1000.0, 0.0, 400.0) if active else 0.0
        out.engine_request_active = int(active)

    def _target_ratio(self, inputs: TcuInputs, entering: bool) -> float:
        pedal_pct = _clamp(inputs.pedal_raw * PCT_PER_PEDAL_RAW, 0.0, 100.0)
        sporty = _interp(pedal_pct, self.pedal_pct, self.sporty_rpm)
        economy = _interp(pedal_pct, self.pedal_pct, self.economy_rpm)
        target_rpm = self.probability * sporty + (1.0 - self.probability) * economy
        self.out.sporty_engine_speed_rpm = sporty
        self.out.economy_engine_speed_rpm = economy
        self.out.target_engine_speed_rpm = target_rpm
        rc = self.cal.ratio
        output_speed_raw = min(max(inputs.output_speed_raw, 0), 40000)
        output_rpm = output_speed_raw * RPM_PER_OUTPUT_SPEED_RAW
        if entering:
            self.target_engine_rpm = self.target_ratio * output_rpm
        if output_speed_raw < rc.launch_output_speed_raw:
            ratio = rc.launch_raw * RATIO_PER_RAW
            self.target_engine_rpm = ratio * output_rpm
            self.ff_dn = 0.0
        else:
            # the set-point's engine speed toward the line's at most at its rate, from
            # the last one taken into what the ratio range reaches at this speed
            lo, hi = self.ratio_min * output_rpm, self.ratio_max * output_rpm
            base = _clamp(self.target_engine_rpm, lo, hi)
            rate = self.economy_engine_rate + self.probability * (
                self.target_engine_rate - self.economy_engine_rate)
            fall = rate
            if min(max(inputs.pedal_raw, 0), 1000) <= rc.tipout_pedal_max_raw:  # released
                fall = self.tipout_engine_rate
            self.target_engine_rpm = _clamp(target_rpm, base - fall, base + rate)
            # the engine-speed change this step commands (what the ratio range lets it)
            self.ff_dn = _clamp(self.target_engine_rpm, lo, hi) - base
            ratio = self.target_engine_rpm / output_rpm
        ratio = _clamp(ratio, self.ratio_min, self.ratio_max)
        rate = self.cal.ratio.target_rate_limit_raw_per_step * RATIO_PER_RAW
        ratio = _clamp(ratio, self.target_ratio - rate, self.target_ratio + rate)
        self.target_ratio = ratio
        i = (self.target_history_index + 1) % LEAD_HISTORY
        self.target_history_index = i
        self.target_history[i] = ratio
        self.target_lead = ratio - self.target_history[(i - self.cal.pi.lead_steps) % LEAD_HISTORY]
        return ratio

    def _pi(self, target: float, actual: float, entering: bool) -> float:
        limit = self.integral_limit
        error = target - actual
        p_term = self.kp * error
        feed = target + self.target_lead
        held = self.integral
        if entering:
            i_term = _clamp(self.last_command - feed - p_term, -limit, limit)
            held = i_term
        else:
            i_term = _clamp(self.integral + self.ki * error, -limit, limit)
        i_lo = self.ratio_lo - feed - p_term
        i_hi = self.ratio_hi - feed - p_term
        if i_term < i_lo or i_term > i_hi:
            i_term = _clamp(_clamp(i_term, i_lo, i_hi), -limit, limit)
        u = _clamp(feed + p_term + i_term, self.ratio_lo, self.ratio_hi)
        command = _clamp(u, self.last_command - self.rate, self.last_command + self.rate)
        if command != u:
            i_term = held
        self.integral = i_term
        self.out.p_term = p_term
        self.out.i_term = i_term
        return command

    def step(self, inputs: TcuInputs) -> ReferenceOutputs:
        failing = self._supervise(inputs)
        self._protection(inputs, failing)
        old = self.state
        new = self._next_state(inputs)
        self.state = new
        last = self.last_command
        out = self.out
        if new == RUN:
            entering = old != RUN
            if entering:
                self.target_ratio = last
            pedal_pct = _clamp(inputs.pedal_raw * PCT_PER_PEDAL_RAW, 0.0, 100.0)
            old_mode = self.drive_mode
            self.drive_mode = self.classifier.classify(pedal_pct, inputs.force_mode, old_mode)
            self._update_probability(inputs, old_mode)
            target = self._target_ratio(inputs, entering)
            if entering:
                self.target_history = [target] * LEAD_HISTORY
                self.target_lead = 0.0
            actual = _clamp(inputs.actual_ratio_raw * RATIO_PER_RAW, 0.0, 5.0)
            command = self._pi(target, actual, entering)
        else:
            self._update_probability(inputs, self.drive_mode)
            safe = self.cal.states.safe_ratio_raw * RATIO_PER_RAW
            if new == INIT:
                goal = last
            elif new == DEGRADED and self.degraded_steps < self.cal.states.degraded_hold_steps:
                if not (inputs.id_conflict and inputs.inputs_valid):  # held while a stranger
                    self.degraded_steps += 1
                goal = last
            else:
                goal = safe
            goal = _clamp(goal, self.ratio_lo, self.ratio_hi)
            command = _clamp(goal, last - self.rate, last + self.rate)
            self.target_ratio = command
            self.integral = 0.0
            self.ff_dn = self.ff_lag = 0.0
            target = command
            out.p_term = 0.0
            out.i_term = 0.0
        command = _clamp(command, self.ratio_min, self.ratio_max)
        self.last_command = command
        self.commands = self.commands[1:] + [command]
        out.ratio_command = command
        out.implausible = self.faults
        out.ratio_limit_min = self.ratio_lo
        out.ratio_limit_max = self.ratio_hi
        out.target_ratio = target
        out.target_probability = self.probability
        out.drive_mode = self.drive_mode
        out.tcu_state = new
        self._neutral_at_stop(inputs, out)
        self._engine_request(inputs, out)
        return out

    def _neutral_at_stop(self, inputs: TcuInputs, out: ReferenceOutputs) -> None:
        """Released while standing braked with the pedal released for the delay, if p is
        at most ``probability_max_raw`` then (and so while standing); the engine held at
        idle while released and for the fill time after."""
        nas = self.cal.neutral_at_stop
        pedal = min(max(inputs.pedal_raw, 0), 1000)
        brake = min(max(inputs.brake_raw, 0), 1000)
        output = min(max(inputs.output_speed_raw, 0), 40000)
        standing = (self.state == RUN and nas.enabled != 0 and pedal <= nas.pedal_max_raw
                    and brake >= nas.brake_min_raw and output <= nas.output_speed_max_raw)
        steps = self.nas_steps + 1 if standing else 0
        self.nas_steps = min(steps, nas.delay_steps)
        released = self.nas_hold == nas.fill_steps + 1  # the step before: stays so
        # p as TCU_Target.TargetProbability carries it (0.1 %, rounded half up)
        p_raw = math.floor(self.probability * 1000.0 + 0.5)
        neutral = standing and steps >= nas.delay_steps and (
            released or p_raw <= nas.probability_max_raw)
        if neutral:
            self.nas_hold = nas.fill_steps + 1
        elif self.nas_hold > 0:
            self.nas_hold -= 1
        if self.state != RUN:
            self.nas_hold = 0
        out.neutral_request = int(neutral)
