"""The SIL's sample row from the compiled plant and TCU state, in compiled code.

:func:`sample_row` writes what ``tools.sim.sil``'s Python ``sample()`` builds
from the plant's and the TCU's attributes (the same columns, the same
arithmetic) straight from the plant's kernel vector
(:mod:`plant_emulator.kernel`) and the compiled TCU step's memory
(:mod:`ecu.core`); the SIL uses it when both run compiled, and
``tests/test_plant_kernel.py`` checks the columns are bit-identical to the
Python path's.
"""

from __future__ import annotations

import numpy as np

from cvtbase.jit import AVAILABLE as AVAILABLE  # numba is installed
from cvtbase.jit import jit as _jit
from ecu import core as tk
from plant_emulator import kernel as pk

#: the plant columns of tools.sim.sil.PLANT_COLUMNS after time_s, as kernel vector indices
PLANT_SOURCES = np.array([pk.S_IN_PEDAL, pk.S_IN_BRAKE, pk.S_SPEED_KMH, pk.S_ENGINE_RPM,
                          pk.S_TURBINE_RPM, pk.S_OUTPUT_RPM, pk.S_RATIO, pk.S_GEAR_OUT,
                          pk.S_ENGINE_TORQUE, pk.S_TRANS_TORQUE, pk.S_FUEL_RATE,
                          pk.S_WHEEL_FORCE, pk.S_ACCEL], dtype=np.int64)
N_PLANT = 13
OUT = tk.M_OUT
INP = tk.M_IN




@_jit
def sample_row(s: np.ndarray, mem: np.ndarray, sources: np.ndarray, data: np.ndarray,
               row: int, now_s: float) -> None:
    """Row ``row`` of ``data``: time, the plant's columns, the TCU's columns."""
    out = data[row]
    out[0] = now_s
    for j in range(N_PLANT):
        out[1 + j] = s[sources[j]]
    b = 1 + N_PLANT
    out[b] = mem[OUT + tk.OUT_RATIO_COMMAND] * 0.001
    out[b + 1] = mem[OUT + tk.OUT_TARGET_RATIO] * 0.001
    out[b + 2] = mem[OUT + tk.OUT_TARGET_RPM]
    out[b + 3] = mem[OUT + tk.OUT_SPORTY_RPM]
    out[b + 4] = mem[OUT + tk.OUT_ECONOMY_RPM]
    out[b + 5] = mem[OUT + tk.OUT_PROBABILITY] * 0.001
    out[b + 6] = mem[OUT + tk.OUT_DRIVE_MODE]
    out[b + 7] = mem[OUT + tk.OUT_TCU_STATE]
    out[b + 8] = 1.0 if mem[INP + tk.IN_VALID] != 0 else 0.0
    out[b + 9] = mem[INP + tk.IN_ACTUAL_RATIO] * 0.001
    out[b + 10] = mem[INP + tk.IN_VEHICLE_SPEED] * 0.01
