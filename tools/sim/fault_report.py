"""Fault reactions of the TCU in the loop, measured: the table in docs/FAULTS.md.

``python -m tools.sim.fault_report`` runs every fault kind once on the CBD bus
cycle (simulated time, fault from 30 s to 32 s) and prints a Markdown table:
detection time (fault start -> first DEGRADED tick), the TCU state sequence,
the ratio command's range and largest step, recovery time (fault end ->
RUN again) and the rejections counted by reason.  The tests in
``tests/unit/tools/test_faults.py`` check the same figures against the requirements.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from tools.sim.faults import FaultInjector, parse_fault

STATE_NAMES = {0: "INIT", 1: "RUN", 2: "DEGRADED", 3: "LIMP_HOME"}
FAULT_START_S = 30.0
FAULT_END_S = 32.0
RUN_TO_S = 40.0
MATRIX = ("silence", "crc", "counter", "range", "dlc", "drop:0.2", "delay:5", "babble:2000")


@dataclass
class Reaction:
    fault: str
    detection_s: float | None
    recovery_s: float | None
    states: list[str]
    ratio_min: float
    ratio_max: float
    ratio_max_step: float
    rejections: dict[str, int]
    injected: int


def _sequence(states: np.ndarray) -> list[str]:
    out: list[str] = []
    for value in states:
        name = STATE_NAMES.get(int(value), str(value))
        if not out or out[-1] != name:
            out.append(name)
    return out


def fault_reaction(kind: str, seed: int = 1, start_s: float = FAULT_START_S,
                   end_s: float = FAULT_END_S, duration_s: float = RUN_TO_S) -> Reaction:
    from ecu.calibration import load_calibration
    from plant_emulator.drivers import CycleFollower
    from plant_emulator.params import load_vehicle_params
    from tools.sim.scenario import builtin_cycles
    from tools.sim.sil import SilConfig, run_sil

    base, _, arg = kind.partition(":")
    text = f"{base}@{start_s}-{end_s}" + (f":{arg}" if arg else "")
    injector = FaultInjector([parse_fault(text)], seed=seed)
    params = load_vehicle_params()
    driver = CycleFollower.from_csv(builtin_cycles()["cbd_bus"], params)
    result = run_sil(params, driver, load_calibration(), SilConfig(duration_s=duration_s),
                     frame_filter=injector)
    cols = result.columns
    t, state, cmd = cols["time_s"], cols["tcu_state"], cols["ratio_command"]
    window = t >= start_s - 5.0
    degraded = np.nonzero((t >= start_s) & (state == 2))[0]
    detection = float(t[degraded[0]] - start_s) if degraded.size else None
    recovery = None
    if degraded.size:
        back = np.nonzero((t >= end_s) & (state == 1))[0]
        recovery = float(t[back[0]] - end_s) if back.size else None
    counts = result.tcu.rx.counts if result.tcu else None
    rejections = ({k: getattr(counts, k) for k in ("unknown_id", "length", "crc", "counter", "range")}
                  if counts else {})
    if counts:
        rejections["timeouts"] = counts.timeouts
    return Reaction(
        fault=kind,
        detection_s=detection,
        recovery_s=recovery,
        states=_sequence(state[window]),
        ratio_min=float(np.min(cmd)),
        ratio_max=float(np.max(cmd)),
        ratio_max_step=float(np.max(np.abs(np.diff(cmd)))),
        rejections=rejections,
        injected=sum(injector.counts.values()),
    )


def _ms(value: float | None) -> str:
    return "-" if value is None else f"{value * 1000:.0f} ms"


def markdown_table(reactions: list[Reaction]) -> str:
    lines = [
        "| fault (30-32 s) | frames hit | detection | TCU states | ratio command | largest step / 10 ms | recovery | rejections counted |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in reactions:
        rej = ", ".join(f"{k} {v}" for k, v in r.rejections.items() if v) or "none"
        lines.append(
            f"| `{r.fault}` | {r.injected} | {_ms(r.detection_s)} | {' -> '.join(r.states)} | "
            f"{r.ratio_min:.3f}..{r.ratio_max:.3f} | {r.ratio_max_step:.3f} | "
            f"{_ms(r.recovery_s)} | {rej} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    kinds = list(argv if argv is not None else sys.argv[1:]) or list(MATRIX)
    reactions: list[Any] = []
    for kind in kinds:
        print(f"fault_report: {kind}", file=sys.stderr)
        reactions.append(fault_reaction(kind))
    print(markdown_table(reactions))
    return 0


if __name__ == "__main__":
    sys.exit(main())
