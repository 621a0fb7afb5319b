"""The static optimum's compiled search (tools.metrics.optimum_kernel.least_fuel) gives,
bit for bit, what the same arithmetic on numpy's arrays gives (the summary's code
before the kernel, kept here as the reference), on a real engine's fuel table and on
random samples: reachable and unreachable speeds, powers beyond the full-load curve."""

from __future__ import annotations

import numpy as np

from plant_emulator.params import load_vehicle_params
from tools.metrics.optimum_kernel import least_fuel
from tools.metrics.summary import OPTIMUM_SPEED_STEP_RPM, OPTIMUM_TORQUE_STEP_NM, _fuel_table


def _static_fuel(table: np.ndarray, row: np.ndarray, torque_nm: np.ndarray) -> np.ndarray:
    pos = np.clip(torque_nm / OPTIMUM_TORQUE_STEP_NM, 0.0, table.shape[1] - 1.0)
    j = np.minimum(np.floor(pos).astype(np.int64), table.shape[1] - 2)
    frac = pos - j
    return table[row, j] * (1.0 - frac) + table[row, j + 1] * frac


def reference(table, speeds, full, power_w, n_out, n_e, candidates, cvt):  # type: ignore[no-untyped-def]
    omega = speeds * (np.pi / 30.0)
    all_rows = np.arange(speeds.size)
    k = candidates
    need = power_w[k, None] / (cvt.efficiency * omega[None, :]) + cvt.oil_pump_torque_nm
    f = _static_fuel(table, np.broadcast_to(all_rows, need.shape), need)
    ok = ((speeds[None, :] >= cvt.ratio_min * n_out[k, None] - 1e-9)
          & (speeds[None, :] <= cvt.ratio_max * n_out[k, None] + 1e-9)
          & (need <= full[None, :]))
    least = np.where(ok, f, np.inf).min(axis=1)
    x = np.clip((n_e[k] - speeds[0]) / OPTIMUM_SPEED_STEP_RPM, 0.0, speeds.size - 1.0)
    i = np.minimum(np.floor(x).astype(np.int64), speeds.size - 2)
    w = x - i
    need_own = power_w[k] / (cvt.efficiency * n_e[k] * (np.pi / 30.0)) + cvt.oil_pump_torque_nm
    f_own = _static_fuel(table, i, need_own) * (1.0 - w) + _static_fuel(table, i + 1, need_own) * w
    own = np.where(need_own <= full[i] * (1.0 - w) + full[i + 1] * w, f_own, np.nan)
    return least, own


def test_the_compiled_search_is_the_numpy_arithmetic_bit_for_bit() -> None:
    rng = np.random.default_rng(4)
    for vehicle in ("table1", "overdrive"):
        params = load_vehicle_params(vehicle)
        speeds, table, full = _fuel_table(params.engine)
        n = 5000
        n_out = rng.uniform(0.0, 3000.0, n)
        n_e = rng.uniform(500.0, 7000.0, n)
        power_w = rng.uniform(0.0, 150_000.0, n)
        candidates = np.nonzero(n_out > 50.0)[0]
        want_least, want_own = reference(table, speeds, full, power_w, n_out, n_e, candidates,
                                         params.cvt)
        least = np.empty(candidates.size)
        own = np.empty(candidates.size)
        cvt = params.cvt
        least_fuel(table, speeds, full, speeds * (np.pi / 30.0), power_w, n_out, n_e,
                   candidates.astype(np.int64), float(cvt.efficiency),
                   float(cvt.oil_pump_torque_nm), float(cvt.ratio_min), float(cvt.ratio_max),
                   OPTIMUM_TORQUE_STEP_NM, OPTIMUM_SPEED_STEP_RPM, least, own)
        assert np.array_equal(least, want_least), vehicle
        assert np.array_equal(own, want_own, equal_nan=True), vehicle
        # the samples cover every case: served, none reachable, own beyond full load
        assert np.isfinite(least).any() and np.isinf(least).any()
        assert np.isnan(own).any() and np.isfinite(own).any()
