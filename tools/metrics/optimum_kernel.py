"""The static optimum's search over engine speeds, compiled (:func:`least_fuel`, for
:func:`tools.metrics.summary.static_optimum`): per sample, the least steady fuel over
the engine speeds its ratio range reaches, and the steady fuel at its own speed.  The
arithmetic is the one the summary wrote with numpy's arrays (each value computed by
the same operations in the same order), without its samples-by-speeds temporaries."""

from __future__ import annotations

import numpy as np

from cvtbase.jit import jit


@jit
def fuel_at(table: np.ndarray, row: int, torque_nm: float, step_nm: float) -> float:
    """Fuel g/s from ``table`` at speed row ``row`` and ``torque_nm``: linear in torque
    between the grid's columns (``step_nm`` apart), clipped to the grid."""
    pos = min(max(torque_nm / step_nm, 0.0), table.shape[1] - 1.0)
    j = min(np.int64(np.floor(pos)), table.shape[1] - 2)
    frac = pos - j
    return table[row, j] * (1.0 - frac) + table[row, j + 1] * frac


@jit
def least_fuel(table: np.ndarray, speeds: np.ndarray, full: np.ndarray, omega: np.ndarray,
               power_w: np.ndarray, n_out: np.ndarray, n_e: np.ndarray,
               candidates: np.ndarray, efficiency: float, pump_nm: float, ratio_min: float,
               ratio_max: float, torque_step_nm: float, speed_step_rpm: float,
               least: np.ndarray, own: np.ndarray) -> None:
    """For each sample ``k`` of ``candidates``: into ``least`` the least fuel over the
    grid's engine speeds (rows of ``table``, ``speeds`` rpm, ``omega`` rad/s, full-load
    torque ``full``) within ``ratio_min .. ratio_max`` times its output speed at which
    the engine can give its power through the CVT (``efficiency``, the pump's
    ``pump_nm``), inf where none can (NaN if a reachable speed's fuel is NaN); into
    ``own`` the fuel at its own engine speed (between two rows), NaN beyond the
    full-load curve."""
    ns = speeds.shape[0]
    for c in range(candidates.shape[0]):
        k = candidates[c]
        lo = ratio_min * n_out[k] - 1e-9
        hi = ratio_max * n_out[k] + 1e-9
        best = np.inf
        for s in range(ns):
            need = power_w[k] / (efficiency * omega[s]) + pump_nm
            if speeds[s] >= lo and speeds[s] <= hi and need <= full[s]:
                f = fuel_at(table, s, need, torque_step_nm)
                if f != f:  # (numpy's min: NaN)
                    best = f
                    break
                if f < best:
                    best = f
        least[c] = best
        x = min(max((n_e[k] - speeds[0]) / speed_step_rpm, 0.0), ns - 1.0)
        i = min(np.int64(np.floor(x)), ns - 2)
        w = x - i
        need_own = power_w[k] / (efficiency * n_e[k] * (np.pi / 30.0)) + pump_nm
        f_own = (fuel_at(table, i, need_own, torque_step_nm) * (1.0 - w)
                 + fuel_at(table, i + 1, need_own, torque_step_nm) * w)
        own[c] = f_own if need_own <= full[i] * (1.0 - w) + full[i + 1] * w else np.nan
