"""A third sender of either end's messages, measured: the table in docs/SECURITY.md.

``python -m tools.sim.spoof_report`` runs each ``spoof`` attack of :data:`ATTACKS`
in closed loop (simulated time, real frames through both ends' receive checks)
and prints a Markdown table: when each end saw the stranger (the TCU: the first
DEGRADED tick; the plant: the first tick it ignored engine requests), the TCU's
states, what each end rejected, and the worst engine and vehicle speeds from the
attack's start on.  ``tests/integration/test_spoof_guard.py`` checks the same
figures.

``--lies``: the lies of the speed signals instead (:data:`LIES`: frames of the
genuine sender, CRC and counter valid, whose speeds lie, alone or consistently
together), at full pedal at 40 km/h and while accelerating; the same columns
(``tests/integration/test_physics_lies.py`` checks the engine and the detection).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from ecu.calibration import load_calibration
from plant_emulator.drivers import PedalTrace
from plant_emulator.params import load_vehicle_params
from tools.sim.fault_report import STATE_NAMES
from tools.sim.faults import FaultInjector, parse_fault
from tools.sim.sil import SilConfig, SilResult, run_sil

#: (pedal %, attack start, end, run to): at 0 % the bus creeps (2 km/h) long before;
#: at 100 % it is at its top speed of 40 km/h
SCENARIOS = {0.0: (10.0, 20.0, 25.0), 100.0: (50.0, 55.0, 60.0)}
REQUEST_800 = "TCU_EngineRequest.EngineTorqueRequest=800,EngineRequestActive=1"
#: (spoof ARG, pedal %)
ATTACKS = (
    (REQUEST_800, 0.0),
    (REQUEST_800, 100.0),
    ("4.714", 100.0),
    ("0.974", 0.0),
    ("PLANT_Driver.PedalPosition=100", 0.0),
    ("PLANT_Powertrain.OutputSpeed=0", 100.0),
)

#: the lie scenarios: (pedal trace points, lie start, end, run to); ``top``: full pedal
#: from standstill, at its top speed of 40 km/h at 50 s; ``accelerating``: a 30 %
#: cruise, full pedal from 14.2 s, accelerating at 0.8 m/s2 through 27 km/h at 15 s
LIE_SCENARIOS = {
    "top": (((0.0, 100.0), (60.0, 100.0)), 50.0, 55.0, 60.0),
    "accelerating": (((0.0, 0.0), (1.0, 0.0), (2.0, 30.0), (14.0, 30.0), (14.2, 100.0),
                      (30.0, 100.0)), 15.0, 18.0, 22.0),
}
_ALL = ("OutputSpeed", "VehicleSpeed", "EngineSpeed")
#: (the lie: KIND:ARG per signal, with {} for the signal, the signals, scenario)
LIES = (
    ("value:{}=0", ("OutputSpeed",), "top"),
    ("value:{}=0", _ALL, "top"),
    ("scale:{}=0.6", ("OutputSpeed", "VehicleSpeed"), "top"),
    ("scale:{}=0.6", _ALL, "top"),
    ("scale:{}=1.5", _ALL, "top"),
    ("scale:{}=2", ("OutputSpeed", "VehicleSpeed"), "top"),
    ("scale:{}=0.6", ("EngineSpeed",), "top"),
    ("stuck:{}", _ALL, "top"),
    ("replay:41.6", (), "top"),
    ("value:{}=0", _ALL, "accelerating"),
    ("scale:{}=0.6", _ALL, "accelerating"),
    ("stuck:{}", ("OutputSpeed", "VehicleSpeed"), "accelerating"),
    ("stuck:{}", _ALL, "accelerating"),
    ("replay:5", (), "accelerating"),
)


@dataclass
class SpoofReaction:
    fault: str
    pedal_pct: float
    #: attack start -> the TCU's first DEGRADED tick / the plant's first untrusted tick
    tcu_detection_s: float | None
    plant_detection_s: float | None
    #: attack end -> RUN again
    recovery_s: float | None
    states: list[str]
    tcu_early: int
    tcu_own_id: int
    plant_early: int
    plant_own_id: int
    plant_counter: int
    injected: int
    engine_max_rpm: float
    speed_start_kmh: float
    speed_min_kmh: float
    speed_max_kmh: float


def run_spoof(arg: str, pedal_pct: float, seed: int = 1) -> tuple[SpoofReaction, SilResult]:
    start_s, end_s, duration_s = SCENARIOS[pedal_pct]
    driver = PedalTrace(np.array([0.0, duration_s]), np.array([pedal_pct, pedal_pct]))
    return _run([f"spoof@{start_s:g}-{end_s:g}:{arg}"], f"spoof:{arg}", driver, pedal_pct,
                start_s, end_s, duration_s, seed)


def lie_faults(lie: str, signals: tuple[str, ...], start_s: float, end_s: float) -> list[str]:
    """The ``--fault`` texts of a lie of :data:`LIES`."""
    kind, _, arg = lie.partition(":")
    if not signals:
        return [f"{kind}@{start_s:g}-{end_s:g}:{arg}"]
    return [f"{kind}@{start_s:g}-{end_s:g}:{arg.format(s)}" for s in signals]


def run_lie(lie: str, signals: tuple[str, ...], scenario: str,
            seed: int = 1) -> tuple[SpoofReaction, SilResult]:
    points, start_s, end_s, duration_s = LIE_SCENARIOS[scenario]
    t, pedal = zip(*points, strict=True)
    driver = PedalTrace(np.array(t), np.array(pedal))
    name = lie.format("+".join(signals)) if signals else lie
    return _run(lie_faults(lie, signals, start_s, end_s), f"{name} ({scenario})", driver,
                100.0, start_s, end_s, duration_s, seed)


def _run(faults: list[str], name: str, driver: PedalTrace, pedal_pct: float, start_s: float,
         end_s: float, duration_s: float, seed: int) -> tuple[SpoofReaction, SilResult]:
    injector = FaultInjector([parse_fault(f) for f in faults], seed=seed)
    params = load_vehicle_params()
    result = run_sil(params, driver, load_calibration(), SilConfig(duration_s=duration_s),
                     frame_filter=injector)
    c = result.columns
    t = c["time_s"]
    after = t >= start_s
    states = c["tcu_state"]
    degraded = t[after & (states == 2)]
    back = t[(t >= end_s) & (states == 1)]
    tcu, plant = result.tcu, result.plant_node
    assert tcu is not None
    sequence: list[str] = []
    for value in states[after]:
        state_name = STATE_NAMES[int(value)]
        if not sequence or sequence[-1] != state_name:
            sequence.append(state_name)
    untrusted = plant.untrusted_first_s
    speed = c["vehicle_speed_kmh"]
    return SpoofReaction(
        fault=name, pedal_pct=pedal_pct,
        tcu_detection_s=float(degraded[0] - start_s) if degraded.size else None,
        plant_detection_s=None if untrusted is None else untrusted - start_s,
        recovery_s=float(back[0] - end_s) if back.size and degraded.size else None,
        states=sequence,
        tcu_early=tcu.rx.counts.early, tcu_own_id=tcu.rx.counts.own_id,
        plant_early=plant.rx.counts.early, plant_own_id=plant.rx.counts.own_id,
        plant_counter=plant.rx.counts.counter, injected=sum(injector.counts.values()),
        engine_max_rpm=float(c["engine_speed_rpm"][after].max()),
        speed_start_kmh=float(speed[after][0]),
        speed_min_kmh=float(speed[after].min()), speed_max_kmh=float(speed[after].max()),
    ), result


def _ms(x: float | None) -> str:
    return "-" if x is None else f"{x * 1000:.0f} ms"


def markdown(reactions: list[SpoofReaction]) -> str:
    lines = ["| attack | pedal | TCU detection | plant detection | TCU states | "
             "rejected (TCU / plant) | engine max | vehicle speed: start, min..max | "
             "recovery |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in reactions:
        rejected = []
        for who, early, own in (("TCU", r.tcu_early, r.tcu_own_id),
                                ("plant", r.plant_early, r.plant_own_id)):
            parts = [f"{n} {k}" for n, k in (("early", early), ("own_id", own)) if k]
            rejected.append(f"{who}: {', '.join(parts) or 'none'}")
        if r.plant_counter:
            rejected.append(f"plant counter {r.plant_counter}")
        lines.append(
            f"| `{r.fault}` | {r.pedal_pct:.0f} % | {_ms(r.tcu_detection_s)} | "
            f"{_ms(r.plant_detection_s)} | {' -> '.join(r.states)} | {'; '.join(rejected)} | "
            f"{r.engine_max_rpm:.0f} rpm | {r.speed_start_kmh:.2f}, "
            f"{r.speed_min_kmh:.2f}..{r.speed_max_kmh:.2f} km/h | {_ms(r.recovery_s)} |")
    return "\n".join(lines) + "\n"


def lie_markdown(results: list[tuple[SpoofReaction, SilResult]]) -> str:
    lines = ["| lie (`--fault KIND@START-END:ARG` per signal) | TCU detection | TCU states | "
             "checks counted | engine max | vehicle speed: start, min..max | recovery |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r, result in results:
        assert result.tcu is not None
        counted = ", ".join(f"{k} {n}" for k, n in result.tcu.plausibility_counts.items() if n)
        lines.append(
            f"| `{r.fault}` | {_ms(r.tcu_detection_s)} | {' -> '.join(r.states)} | "
            f"{counted or 'none'} | {r.engine_max_rpm:.0f} rpm | {r.speed_start_kmh:.2f}, "
            f"{r.speed_min_kmh:.2f}..{r.speed_max_kmh:.2f} km/h | {_ms(r.recovery_s)} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.sim.spoof_report",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--lies", action="store_true",
                        help="the speed signals' lies (LIES) instead of the third senders")
    args = parser.parse_args(argv)
    if args.lies:
        print(lie_markdown([run_lie(*lie) for lie in LIES]), end="")
        return 0
    reactions = [run_spoof(arg, pedal)[0] for arg, pedal in ATTACKS]
    print(markdown(reactions), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
