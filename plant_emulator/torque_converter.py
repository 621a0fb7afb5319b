"""Torque converter: capacity factor and torque ratio over speed ratio.

Drive (turbine slower than pump, ``SR = w_t / w_p < 1``):
``T_pump = (n_pump / K(SR))^2`` with K in rpm/sqrt(Nm), ``T_turbine =
TR(SR) * T_pump``.  The capacity ``1/K^2`` is interpolated linearly and falls
to zero at SR = 1 (no torque without slip).  Overrun (turbine drives pump, SR >
1): the mirror image at ``1/SR`` on the turbine speed, scaled by
``overrun_capacity_scale``, with torque ratio 1.  Both tables are resampled
onto a uniform speed-ratio grid so ``torques`` is a few multiply-adds.
"""

from __future__ import annotations

import math

from plant_emulator.params import TorqueConverterParams
from plant_emulator.tables import UniformTable

RAD_S_PER_RPM = math.pi / 30.0
SR_GRID_STEP = 0.0025


class TorqueConverter:
    def __init__(self, params: TorqueConverterParams) -> None:
        self.params = params
        # capacity coefficient in Nm/(rad/s)^2, with the zero at SR = 1
        capacity = [1.0 / (k * RAD_S_PER_RPM) ** 2 for k in params.k_factor_rpm_per_sqrt_nm]
        xs = list(params.speed_ratio) + [1.0]
        n = int(round(1.0 / SR_GRID_STEP)) + 1
        self.capacity = UniformTable(0.0, SR_GRID_STEP, n, xs, capacity + [0.0])
        self.torque_ratio = UniformTable(0.0, SR_GRID_STEP, n, xs,
                                         list(params.torque_ratio) + [params.torque_ratio[-1]])
        self.overrun_scale = params.overrun_capacity_scale

    def torques(self, pump_rad_s: float, turbine_rad_s: float) -> tuple[float, float]:
        """(pump torque, turbine torque) in Nm; positive = engine drives the vehicle."""
        cap = self.capacity
        if pump_rad_s <= 0.0:
            return 0.0, 0.0
        if turbine_rad_s <= pump_rad_s:
            x = (turbine_rad_s / pump_rad_s) * cap.inv_step
            if x <= 0.0:
                x = 0.0
            i = int(x)
            f = x - i
            c = cap.values[i] + f * cap.slopes[i]
            tr = self.torque_ratio
            pump = c * pump_rad_s * pump_rad_s
            return pump, pump * (tr.values[i] + f * tr.slopes[i])
        x = (pump_rad_s / turbine_rad_s) * cap.inv_step
        i = int(x)
        c = cap.values[i] + (x - i) * cap.slopes[i]
        pump = -self.overrun_scale * c * turbine_rad_s * turbine_rad_s
        return pump, pump

    def k_factor_rpm_per_sqrt_nm(self, speed_ratio: float) -> float:
        """Capacity factor at this speed ratio (inf at SR = 1)."""
        c = self.capacity(min(max(speed_ratio, 0.0), 1.0))
        return math.inf if c <= 0.0 else 1.0 / math.sqrt(c) / RAD_S_PER_RPM
