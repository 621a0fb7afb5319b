"""Cost of one TCU step: median and p99 per call, fixed-point step, float reference, compiled.

    /tmp/venv/bin/python benchmarks/tcu_step.py [--calls N]

A varying pedal and speed trace keeps the classifier queues and the PI busy.
"""

from __future__ import annotations

import argparse
import statistics
import time

from ecu.calibration import load_calibration
from ecu.core import TcuInputs, TcuOutputs, new_state, step
from ecu.kernel import CompiledStep
from ecu.reference import ReferenceTcu


def _inputs(calls: int) -> list[TcuInputs]:
    trace = []
    for k in range(calls):
        phase = k % 1500
        pedal = 300 if phase < 500 else 700 if phase < 1000 else 150 + (k % 97)
        trace.append(TcuInputs(pedal_raw=pedal, output_speed_raw=400 + (k % 3000),
                               actual_ratio_raw=2500, inputs_valid=True))
    return trace


def _percentiles(samples_ns: list[int]) -> tuple[float, float]:
    ordered = sorted(samples_ns)
    return statistics.median(ordered) / 1000.0, ordered[int(0.99 * (len(ordered) - 1))] / 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=100_000)
    args = parser.parse_args()
    cal = load_calibration()
    trace = _inputs(args.calls)
    clock = time.perf_counter_ns

    state, out = new_state(cal), TcuOutputs()
    fixed_ns = []
    for inp in trace:
        t0 = clock()
        step(state, inp, cal, out)
        fixed_ns.append(clock() - t0)

    reference = ReferenceTcu(cal)
    ref_ns = []
    for inp in trace:
        t0 = clock()
        reference.step(inp)
        ref_ns.append(clock() - t0)

    compiled = CompiledStep(cal, new_state(cal))  # compiles (or loads) here
    out_c = TcuOutputs()
    compiled_ns = []
    for inp in trace:
        t0 = clock()
        compiled.run(inp, out_c)
        compiled_ns.append(clock() - t0)
    if out_c != out:
        raise SystemExit("the compiled step's last outputs differ from ecu.core.step's")

    for name, samples in (("fixed-point step", fixed_ns), ("float reference", ref_ns),
                          ("compiled step", compiled_ns)):
        median_us, p99_us = _percentiles(samples)
        print(f"{name:17s} calls {len(samples):7d}  median {median_us:6.2f} us  p99 {p99_us:6.2f} us")


if __name__ == "__main__":
    main()
