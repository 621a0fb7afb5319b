"""The TCU's layout, declared once: its state, inputs, outputs and calibration.

Everything the step (:mod:`ecu.core`, :mod:`ecu.classifier`) reads and writes lives
in two ``int64`` vectors, as a C controller keeps it in structs at fixed addresses:

* ``mem``: the scalar state (:data:`STATE`), the classifier's state
  (:data:`CLASSIFIER_STATE`), the inputs (:data:`INPUTS`), the outputs
  (:data:`OUTPUTS`), the lead's ring of set-points and the ring of commands
  (:data:`HISTORY` cells each) and the classifier's queue buffers (their length
  from the calibration), in that order (:data:`MEM`);
* ``cal``: the calibration's scalar cells (:data:`CALIBRATION`), the classifier's
  (:data:`CLASSIFIER_CALIBRATION`), then the target lines' three tables
  (:data:`CAL_VECTOR`).

Each cell is declared here with what a measurement and calibration tool needs
(name, description, unit, physical value ``raw x factor + offset``, raw min/max,
the DBC signal that carries it where there is one); the calibration's cells come
from the fields of :mod:`ecu.calibration` (the YAML's schema: key, bounds, unit,
description and the cell the step reads, :func:`ecu.calibration.key`).  From this
declaration come the offsets the step indexes with (the named tuples :data:`ST`,
:data:`CLS`, :data:`IN`, :data:`OUT`, :data:`CAL`, :data:`CLS_CAL`; numba reads
them as constants), the sizes, :func:`calibration_vector`, the cells the SIL
samples (:func:`mem_offset`), the DBC binding of the step's inputs and outputs
(:data:`INPUT_SIGNALS`, :data:`OUTPUT_SIGNALS`) and docs/TCU_LAYOUT.md
(:func:`markdown`; ``python -m ecu.layout > docs/TCU_LAYOUT.md``).  No other file
writes an offset or a count.

Adding a cell: a line in the block here (state, input, output) or a field with a
``cell`` in :mod:`ecu.calibration` (calibration), and the step code that uses it.
"""

from __future__ import annotations

import dataclasses
import typing
from collections import namedtuple
from dataclasses import dataclass
from operator import attrgetter
from typing import Any

import numpy as np

from cvtbase.timing import CONTROL_PERIOD_MS
from ecu.calibration import LINE_TABLES, Calibration, ClassifierCal

#: ``cvtbase.jit`` stamps this file with the kernels': they compile its offsets in


@dataclass(frozen=True)
class Cell:
    """One named value of the step's memory or calibration (``size`` cells long)."""

    name: str
    doc: str
    #: the physical unit of ``raw x factor + offset``
    unit: str = ""
    factor: float = 1.0
    offset: float = 0.0
    #: raw limits
    min: int = 0
    max: int = 0
    #: the DBC signal that carries it (``Message.Signal``), where one does
    signal: str | None = None
    #: calibration: the Calibration attribute the cell holds (``group.field``) and the
    #: YAML key whose value it is in ``unit`` (None: derived, not linear in one key)
    attr: str | None = None
    key: str | None = None
    size: int = 1


def _c(name: str, doc: str, unit: str = "", factor: float = 1.0, lo: int = 0, hi: int = 0,
       signal: str | None = None, size: int = 1) -> Cell:
    return Cell(name, doc, unit, factor, 0.0, lo, hi, signal, size=size)


_RATIO = ("-", 0.001, 0, 5000)
_OUTPUT_SPEED = ("rpm", 0.25, 0, 40000)
_STEPS = ("ms", CONTROL_PERIOD_MS)

#: the lead's and the command history's rings (lead_steps <= 50, ratio_delay_steps <= 50)
HISTORY = 51

# -- the scalar state ---------------------------------------------------------------
STATE: tuple[Cell, ...] = (
    _c("tcu_state", "INIT 0, RUN 1, DEGRADED 2, LIMP_HOME 3", "", 1, 0, 3),
    _c("last_command", "the ratio command of the last step", *_RATIO),
    _c("target_ratio", "the set-point (rate-limited target ratio)", *_RATIO),
    _c("integral", "the PI's integral (Q16 raw ratio)", "-", 0.001 / 65536, -327680000, 327680000),
    _c("probability_q16", "p, the driver's share of sporty driving (Q16)", "-", 1 / 65536, 0, 65536),
    _c("drive_mode", "NONE 0, ECONOMY 1, SPORTY 2 (the classifier's, after the dwell)", "", 1, 0, 2),
    _c("valid_steps", "steps of valid inputs in a row (saturating at the recovery time)",
       *_STEPS, 0, 6000),
    _c("degraded_steps", "steps DEGRADED has held the last command", *_STEPS, 0, 6000),
    _c("sporty_rpm", "the sporty line at the pedal", "rpm", 1, 0, 8000),
    _c("economy_rpm", "the economy line at the pedal", "rpm", 1, 0, 8000),
    _c("target_rpm", "the lines' blend by p", "rpm", 1, 0, 8000),
    _c("target_history_index", "the newest set-point in the lead's ring", "", 1, 0, HISTORY - 1),
    _c("lead", "the set-point's change over lead_steps (the PI's lead)", "-", 0.001, -5000, 5000),
    _c("faults", "the plausibility checks failing, debounced (PLAUSIBILITY_* bits)", "", 1, 0, 15),
    _c("debounce_speed", "steps the speed check failed in a row", *_STEPS, 0, 100),
    _c("debounce_engine", "steps the engine-speed check failed in a row", *_STEPS, 0, 100),
    _c("debounce_ratio", "steps the ratio check failed in a row", *_STEPS, 0, 100),
    _c("debounce_dynamics", "steps a speed broke the vehicle's physics in a row", *_STEPS, 0, 100),
    _c("protect_output_high", "engine protection: the highest output speed to allow for "
       "(-1: none known yet)", "rpm", 0.25, -1, 40000),
    _c("protect_output_low", "engine protection: the lowest output speed to allow for",
       "rpm", 0.25, -1, 40000),
    _c("command_history_index", "the newest command in the command ring", "", 1, 0, HISTORY - 1),
    _c("window_ratio_min", "the engine-protection window: lowest ratio allowed", *_RATIO),
    _c("window_ratio_max", "the engine-protection window: highest ratio allowed", *_RATIO),
    _c("actuator_model_low_q8", "the actuator model driven by the lowest recent command (Q8)",
       "-", 0.001 / 256, 0, 5000 * 256),
    _c("actuator_model_high_q8", "the actuator model driven by the highest recent command (Q8)",
       "-", 0.001 / 256, 0, 5000 * 256),
    _c("actuator_model_seeded", "the actuator model has been seeded from the actual ratio",
       "", 1, 0, 1),
    _c("p_block_steps", "RUN steps of p's current block", *_STEPS, 0, 6000),
    _c("p_block_sporty", "SPORTY steps of p's current block", *_STEPS, 0, 6000),
    _c("p_block_classified", "classified (SPORTY or ECONOMY) steps of p's current block",
       *_STEPS, 0, 6000),
    _c("p_block_backdated", "steps p's current block moves to SPORTY (+) or from it (-): "
       "a selection's evidence began before it", *_STEPS, -13000, 13000),
    _c("p_mode_steps", "steps p counted in the current drive mode since it was selected "
       "(saturating at window_steps + dwell_steps)", *_STEPS, 0, 7000),
    _c("setpoint_engine_speed_q4", "the set-point's engine speed (rate-limited line target)",
       "rpm", 1 / 16, 0, 820000),
    _c("inertia_speed_change_q4", "the engine-speed change the set-point commands this step "
       "(within the ratio range's reach)", "rpm", 1 / 16, -16000, 16000),
    _c("inertia_speed_change_lag_q8", "the same through the actuator's lag", "rpm", 1 / 256,
       -256000, 256000),
    _c("setpoint_rate_remainder_q12", "the blended set-point rate's fraction below Q4, carried "
       "to the next step (error feedback: exact on average)", "rpm", 1 / 65536, 0, 4095),
    _c("dynamics_output_raw", "physics: the last plausible output speed (-1: none yet)",
       "rpm", 0.25, -1, 40000),
    _c("dynamics_output_fall", "physics: how far the output speed may have fallen since",
       "rpm", 0.25, 0, 40000),
    _c("dynamics_output_rise", "physics: how far it may have risen since", "rpm", 0.25, 0, 40000),
    _c("dynamics_vehicle_raw", "physics: the last plausible vehicle speed, as output speed "
       "(-1: none yet)", "rpm", 0.25, -1, 40000),
    _c("dynamics_vehicle_fall", "physics: how far the vehicle speed may have fallen since "
       "(as output speed)", "rpm", 0.25, 0, 40000),
    _c("dynamics_vehicle_rise", "physics: how far it may have risen since", "rpm", 0.25, 0, 40000),
    _c("dynamics_engine_rpm", "physics: the last plausible engine speed (-1: none yet)",
       "rpm", 1, -1, 10000),
    _c("dynamics_engine_move", "physics: how far the engine speed may have moved since",
       "rpm", 1, 0, 10000),
    _c("dynamics_output_same", "physics: steps the output speed repeated its last plausible "
       "value (a lost frame's hold)", *_STEPS, 0, 50),
    _c("dynamics_vehicle_same", "physics: the same for the vehicle speed", *_STEPS, 0, 50),
    _c("dynamics_engine_same", "physics: the same for the engine speed", *_STEPS, 0, 50),
    _c("dynamics_fall_step", "physics: the most a speed may fall in this step, tolerance "
       "included (the over-speed bound opens no faster)", "rpm", 0.25, 0, 4000),
    _c("dynamics_last_brake", "the brake pedal of the last step (the deceleration it allows "
       "reaches one step on)", "%", 0.1, 0, 1000),
    _c("standing_steps", "steps standing qualified for neutral in a row (saturating)",
       *_STEPS, 0, 6000),
    _c("neutral_hold_steps", "fill_steps + 1 while the clutch is released, counting down "
       "after; above 0 the torque request is 0", *_STEPS, 0, 501),
)

# -- the classifier's state (a rolling queue: head, size) ---------------------------
CLASSIFIER_STATE: tuple[Cell, ...] = (
    _c("sample_counter", "counter of the newest pedal sample (wraps)", "", 1, 0, 0xFFFF),
    _c("window_fill", "samples in the window so far (saturating at window_steps + 1)",
       "", 1, 0, 1001),
    _c("rise_age", "steps since the latest rise began (window_steps + 1: none)", *_STEPS, 0, 1001),
    _c("dwell_age", "steps since the last mode change (saturating at dwell_steps)",
       *_STEPS, 0, 6000),
    _c("last_pedal", "the previous pedal sample", "%", 0.1, 0, 1000),
    _c("climb_age", "steps since the pedal last stood still or fell (saturating at "
       "rise_steps)", *_STEPS, 0, 1000),
    _c("candidate", "the mode the window asks for: NONE 0, ECONOMY 1, SPORTY 2", "", 1, 0, 2),
    _c("evidence_age", "steps since the candidate's evidence began: its first step, "
       "back-dated to its rise's climb (SPORTY) or by the window (ECONOMY); saturating at "
       "window_steps + dwell_steps", *_STEPS, 0, 7000),
    _c("window_min", "the window minimum's queue (head, size)", "", 1, 0, 1001, size=2),
    _c("window_max", "the window maximum's queue (head, size)", "", 1, 0, 1001, size=2),
    _c("rise_min", "the rise time's minimum queue (head, size)", "", 1, 0, 1001, size=2),
)
#: the classifier's queues: rows of its step and value buffers
QUEUES = ("window_min", "window_max", "rise_min")

# -- inputs: raw DBC units, then supervision and bench ------------------------------
INPUTS: tuple[Cell, ...] = (
    _c("pedal_raw", "accelerator pedal", "%", 0.1, 0, 1000, "PLANT_Driver.PedalPosition"),
    _c("brake_raw", "brake pedal", "%", 0.1, 0, 1000, "PLANT_Driver.BrakePosition"),
    _c("vehicle_speed_raw", "vehicle speed", "km/h", 0.01, 0, 25000, "PLANT_Driver.VehicleSpeed"),
    _c("engine_speed_raw", "engine speed", "rpm", 1, 0, 10000, "PLANT_Powertrain.EngineSpeed"),
    _c("actual_ratio_raw", "the CVT's actual ratio", *_RATIO, "PLANT_Powertrain.ActualRatio"),
    _c("output_speed_raw", "CVT output speed", *_OUTPUT_SPEED, "PLANT_Powertrain.OutputSpeed"),
    _c("inputs_valid", "both plant frames received, fresh and checked (ecu.node)", "", 1, 0, 1),
    _c("force_mode", "0 classifier, 1 economy, 2 sporty (command line or bench)", "", 1, 0, 2),
    _c("probability_override_raw", "-1 none, else p fixed at this", "-", 0.001, -1, 1000),
    _c("limp_home_request", "the bench asks for limp home", "", 1, 0, 1),
    _c("id_conflict", "a stranger on the bus within 1 s: the TCU's own IDs from someone "
       "else or a second sender of a plant frame (ecu.node); not RUN while set", "", 1, 0, 1),
)

# -- outputs: raw DBC units, then the PI terms, supervision and limits ---------------
OUTPUTS: tuple[Cell, ...] = (
    _c("ratio_command_raw", "the ratio command", *_RATIO, "TCU_Command.RatioCommand"),
    _c("target_ratio_raw", "the set-point", *_RATIO, "TCU_Command.TargetRatio"),
    _c("target_engine_speed_raw", "the lines' blend by p", "rpm", 1, 0, 8000,
       "TCU_Target.TargetEngineSpeed"),
    _c("sporty_engine_speed_raw", "the sporty line at the pedal", "rpm", 1, 0, 8000,
       "TCU_Target.SportyEngineSpeed"),
    _c("economy_engine_speed_raw", "the economy line at the pedal", "rpm", 1, 0, 8000,
       "TCU_Target.EconomyEngineSpeed"),
    _c("target_probability_raw", "p", "-", 0.001, 0, 1000, "TCU_Target.TargetProbability"),
    _c("drive_mode", "NONE 0, ECONOMY 1, SPORTY 2", "", 1, 0, 2, "TCU_Command.DriveMode"),
    _c("tcu_state", "INIT 0, RUN 1, DEGRADED 2, LIMP_HOME 3", "", 1, 0, 3, "TCU_Command.TcuState"),
    _c("engine_torque_request_raw", "the engine torque request", "Nm", 0.1, 0, 8000,
       "TCU_EngineRequest.EngineTorqueRequest"),
    _c("demanded_power_raw", "the driver's power demand", "kW", 0.1, 0, 4000,
       "TCU_EngineRequest.DemandedPower"),
    _c("engine_request_active", "the engine follows the request (RUN only)", "", 1, 0, 1,
       "TCU_EngineRequest.EngineRequestActive"),
    _c("neutral_request", "neutral at standstill: the forward clutch released", "", 1, 0, 1,
       "TCU_Command.NeutralRequest"),
    _c("control_mode", "COORDINATED 0, RATIO_ONLY 1 (engine_request.control_mode)", "", 1, 0, 1,
       "TCU_Command.ControlMode"),
    _c("p_term_raw", "the PI's P term", "-", 0.001, -5000, 5000),
    _c("i_term_raw", "the PI's I term", "-", 0.001, -5000, 5000),
    _c("implausible", "the plausibility checks failing, debounced (PLAUSIBILITY_* bits)",
       "", 1, 0, 15),
    _c("ratio_limit_min_raw", "the engine-protection window the command was kept in: lowest",
       *_RATIO),
    _c("ratio_limit_max_raw", "... and highest", *_RATIO),
)


def _calibration_cells(group: str, cls: type) -> list[Cell]:
    cells = []
    for f in dataclasses.fields(cls):
        m = f.metadata
        if m.get("cell") is None:
            continue
        key = f"{group}.{f.name}" if f.init else m.get("source")
        cells.append(Cell(m["cell"], m["doc"], m["unit"], m.get("factor", 1.0), 0.0,
                          m["min"], m["max"], None, f"{group}.{f.name}", key))
    return cells


def _calibration_blocks() -> tuple[tuple[Cell, ...], tuple[Cell, ...]]:
    scalars: list[Cell] = []
    classifier: list[Cell] = []
    for group, cls in typing.get_type_hints(Calibration).items():
        (classifier if cls is ClassifierCal else scalars).extend(
            _calibration_cells(group, cls))
    return tuple(scalars), tuple(classifier)


#: the calibration's scalar cells (every group but the classifier's), in group order
#: then the classifier's
CALIBRATION, CLASSIFIER_CALIBRATION = _calibration_blocks()
#: the lines' tables, after the scalars (line_points each): the breakpoints, then the
#: coordinated mode's sporty and economy lines, then the ratio-only mode's
TABLES = ("lines.pedal_breakpoints_raw",) + tuple(f"lines.{t}" for t in LINE_TABLES)


def _size(cells: tuple[Cell, ...]) -> int:
    return sum(c.size for c in cells)


def _index(typename: str, cells: tuple[Cell, ...]) -> Any:
    names = [c.name for c in cells]
    if len(set(names)) != len(names):
        raise ValueError(f"{typename}: a name declared twice")
    offsets, at = [], 0
    for c in cells:
        offsets.append(at)
        at += c.size
    return namedtuple(typename, names)(*offsets)  # type: ignore[misc, arg-type]


#: offsets in the scalar state, the classifier's state, the inputs, the outputs
ST: Any = _index("State", STATE)
CLS: Any = _index("ClassifierState", CLASSIFIER_STATE)
IN: Any = _index("Inputs", INPUTS)
OUT: Any = _index("Outputs", OUTPUTS)
#: the classifier's queue rows
QUEUE: Any = namedtuple("Queue", QUEUES)(*range(len(QUEUES)))  # type: ignore[call-arg]
#: offsets in the calibration vector's scalars and the classifier's
CAL: Any = _index("Cal", CALIBRATION)
CLS_CAL: Any = _index("ClassifierCal", CLASSIFIER_CALIBRATION)

N_STATE = _size(STATE)
N_CLASSIFIER_STATE = _size(CLASSIFIER_STATE)
N_INPUTS = _size(INPUTS)
N_OUTPUTS = _size(OUTPUTS)
N_QUEUES = len(QUEUES)

_regions = (("state", N_STATE), ("classifier", N_CLASSIFIER_STATE), ("inputs", N_INPUTS),
            ("outputs", N_OUTPUTS), ("target_history", HISTORY),
            ("command_history", HISTORY), ("queues", 0))
#: where each region of ``mem`` starts (``queues``: 2 x N_QUEUES x queue_capacity cells,
#: the step rows then the value rows)
MEM: Any = namedtuple("Mem", [n for n, _ in _regions])(  # type: ignore[misc]
    *np.cumsum([0] + [s for _, s in _regions[:-1]]).tolist())
#: where each part of the calibration vector starts (``tables``: len(TABLES) x line_points)
CAL_VECTOR: Any = namedtuple("CalVector", ("scalars", "classifier", "tables"))(  # type: ignore[misc, call-arg]
    0, len(CALIBRATION), len(CALIBRATION) + len(CLASSIFIER_CALIBRATION))  # type: ignore[arg-type]

#: the DBC signals of the inputs that come from the bus, and their input offsets
INPUT_SIGNALS = tuple(c.signal for c in INPUTS if c.signal is not None)
INPUT_SIGNAL_CELLS = tuple(IN[i] for i, c in enumerate(INPUTS) if c.signal is not None)
#: the DBC signals the outputs go out in, and their output offsets
OUTPUT_SIGNALS = tuple(c.signal for c in OUTPUTS if c.signal is not None)
OUTPUT_SIGNAL_CELLS = tuple(OUT[i] for i, c in enumerate(OUTPUTS) if c.signal is not None)


def calibration_vector(cal: Calibration) -> np.ndarray:
    """``cal`` as the step's calibration vector (set-up, not in the step)."""
    values = [attrgetter(str(c.attr))(cal) for c in CALIBRATION + CLASSIFIER_CALIBRATION]
    for table in TABLES:
        values.extend(attrgetter(table)(cal))
    return np.array(values, dtype=np.int64)


def memory_size(cal: Any) -> int:
    """Cells of ``mem`` for the calibration vector ``cal``."""
    return MEM.queues + 2 * N_QUEUES * int(cal[CAL_VECTOR.classifier + CLS_CAL.queue_capacity])


def mem_offset(name: str) -> int:
    """Where the input or output ``name`` is in ``mem``."""
    if name in IN._fields:
        return MEM.inputs + getattr(IN, name)
    if name in OUT._fields:
        return MEM.outputs + getattr(OUT, name)
    raise KeyError(f"no TCU input or output named {name!r}")


def entries() -> list[tuple[str, int, Cell]]:
    """Every declared cell as (region, address in its vector, cell): ``mem`` for the
    state, inputs and outputs, ``cal`` for the calibration's scalars."""
    out: list[tuple[str, int, Cell]] = []
    for region, base, cells, index in (
            ("state", MEM.state, STATE, ST), ("classifier", MEM.classifier, CLASSIFIER_STATE, CLS),
            ("inputs", MEM.inputs, INPUTS, IN), ("outputs", MEM.outputs, OUTPUTS, OUT),
            ("calibration", CAL_VECTOR.scalars, CALIBRATION, CAL),
            ("classifier calibration", CAL_VECTOR.classifier, CLASSIFIER_CALIBRATION, CLS_CAL)):
        out.extend((region, base + index[i], c) for i, c in enumerate(cells))
    return out


def _number(x: float) -> str:
    return f"{x:.10g}"


def markdown() -> str:
    """docs/TCU_LAYOUT.md: every cell of the step's memory and calibration."""
    lines = [
        "# The TCU's memory and calibration",
        "",
        "Generated from `ecu/layout.py` (and the calibration fields of `ecu/calibration.py`) by",
        "`python -m ecu.layout > docs/TCU_LAYOUT.md`; `tests/unit/ecu/test_layout.py` checks",
        "that it is current. Physical value = raw x factor + offset; min and max are raw.",
        "",
        f"`mem` regions (cell offsets): {', '.join(f'{n} {v}' for n, v in MEM._asdict().items())}"
        f" (queues: 2 x {N_QUEUES} x `queue_capacity` cells). History rings: {HISTORY} cells.",
        f"`cal` parts: {', '.join(f'{n} {v}' for n, v in CAL_VECTOR._asdict().items())}"
        f" (tables: {', '.join(f'`{t}`' for t in TABLES)}, `line_points` each).",
    ]
    for region in ("state", "classifier", "inputs", "outputs", "calibration",
                   "classifier calibration"):
        cal = region.endswith("calibration")
        vector = "cal" if cal else "mem"
        lines += ["", f"## {region} ({vector})", ""]
        extra = "YAML key | holds" if cal else "DBC signal"
        lines.append(f"| address | name | unit | factor | min | max | {extra} | description |")
        lines.append("| --- | --- | --- | --- | --- | --- | --- | " + ("--- | " if cal else "")
                     + "--- |")
        for r, address, c in entries():
            if r != region:
                continue
            size = f" (+{c.size - 1})" if c.size > 1 else ""
            ref = (f"`{c.key}` | `{c.attr}`" if c.key else f"(derived) | `{c.attr}`") if cal \
                else (f"`{c.signal}`" if c.signal else "")
            lines.append(f"| {address}{size} | `{c.name}` | {c.unit} | {_number(c.factor)} | "
                         f"{c.min} | {c.max} | {ref} | {c.doc} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(markdown(), end="")
