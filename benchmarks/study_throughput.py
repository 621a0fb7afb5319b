"""Study throughput: simulated seconds per wall second of a study on Dask, vs ``cvtbench sim``.

One study of 24 cases on the full Manhattan bus cycle (6 values of p x 2
vehicles (Table I and the built-in overdrive, its TCU ratio limits
widened) x 2 calibrations (shipped, Kp doubled)), no launch runs, so each case
is exactly one closed-loop run, timed in one run of this script as

1. the same 24 cases one after another, each a ``cvtbench sim --quiet
   --no-plots`` process (vehicle and complete calibration written to YAML files
   from the case): wall time with start-up, bus.log and signals.csv, and the
   loop's own ``real_time_factor`` from each summary.json (the reference);
2. ``cvtbench study``'s library (:func:`tools.sim.study.run_cases`) on a
   LocalCluster of 1 worker, then of 2 workers, each into a fresh folder:
   throughput over the whole run (cluster start and warm-up included) and over
   the cases alone (first submission to last result), and the per-case overhead
   (case wall time minus its SIL loop).

3. the 1-worker study once more with Dask's statistical profiler on (the
   study's default is off), to show what it costs.

With ``--rounds N`` the runs alternate N times (sim, study 1, study 1 with
the profiler, study 2, then again) and each keeps its best round, so a
machine whose load changes during the run weighs on every kind alike.

Prints a table and the goals: 2 workers >= 1.8 x 1 worker, 1 worker within
10 % of the loop's real-time factor.  Usage::

    PYTHONPATH=. python benchmarks/study_throughput.py [--duration S] [--skip-sim] [--rounds N]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tools.sim.study import ResultStore, run_cases, study_from_mapping  # noqa: E402


def the_study(duration: float | None) -> list[dict]:
    data = {
        "name": "throughput",
        "cycles": ["manhattan_bus"],
        "vehicles": ["table1", "overdrive"],  # the overdrive brings its TCU ratio limits
        "calibrations": ["default", {"name": "kp2", "set": {"pi.kp_q8": 256}}],
        "p": [0, 0.2, 0.4, 0.6, 0.8, 1],
        "durations": [duration],
        "launch_pedal_pct": [],
    }
    return study_from_mapping(data, "benchmark", ROOT).cases


def sim_one_after_another(cases: list[dict], folder: Path) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    simulated, rtfs = 0.0, []
    start = time.perf_counter()
    for i, case in enumerate(cases):
        vehicle, cal = folder / f"v{i}.yaml", folder / f"c{i}.yaml"
        vehicle.write_text(yaml.safe_dump(case["vehicle_data"]))
        cal.write_text(yaml.safe_dump(case["calibration_data"]))
        out = folder / f"sim{i}"
        cmd = [sys.executable, "-m", "tools.cli", "sim", "--out", str(out), "--quiet",
               "--no-plots", "--cycle", "manhattan_bus", "--vehicle", str(vehicle),
               "--calibration", str(cal), "--probability", str(case["probability"])]
        if case["duration_s"] is not None:
            cmd += ["--duration", str(case["duration_s"])]
        subprocess.run(cmd, check=True, env=env, cwd=ROOT, stdout=subprocess.DEVNULL)
        summary = json.loads((out / "summary.json").read_text())
        simulated += summary["duration_s"]
        rtfs.append(summary["real_time_factor"])
    wall = time.perf_counter() - start
    return {"simulated_s": simulated, "wall_s": wall, "throughput": simulated / wall,
            "loop_rtf": statistics.fmean(rtfs)}


def study(cases: list[dict], folder: Path, workers: int,
          profile: bool = False) -> dict[str, float]:
    store = ResultStore(folder)
    stats = run_cases([dict(c) for c in cases], store, workers=workers, profile=profile)
    rows = store.rows(cases)
    assert len(rows) == len(cases) and all(r["status"] == "ok" for r in rows), rows[:1]
    simulated = sum(r["simulated_s"] for r in rows)
    overhead = statistics.fmean(r["case_wall_time_s"] - r["wall_time_s"] for r in rows)
    loop = statistics.fmean(r["real_time_factor"] for r in rows)
    return {"simulated_s": simulated, "wall_s": stats.wall_s, "cases_s": stats.cases_s,
            "throughput": simulated / stats.wall_s, "throughput_cases": simulated / stats.cases_s,
            "case_overhead_s": overhead, "loop_rtf": loop,
            "workers": len({r["worker"] for r in rows})}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None,
                        help="limit each case (default: the whole cycle, 1089 s)")
    parser.add_argument("--skip-sim", action="store_true", help="no cvtbench sim reference")
    parser.add_argument("--rounds", type=int, default=1,
                        help="alternate the runs this many times, keep each one's best")
    args = parser.parse_args()
    cases = the_study(args.duration)
    print(f"{len(cases)} cases on manhattan_bus, {os.cpu_count()} CPUs, "
          f"{args.rounds} round(s)")
    results: dict[str, dict[str, float]] = {}

    def keep(name: str, r: dict[str, float]) -> None:
        print(f"  {name}: {r['throughput']:.1f} sim s per wall s", flush=True)
        if name not in results or r["throughput"] > results[name]["throughput"]:
            results[name] = r

    with tempfile.TemporaryDirectory(prefix="cvtbench-study-bench-") as tmp:
        for k in range(args.rounds):
            folder = Path(tmp) / f"round{k}"
            folder.mkdir()
            if not args.skip_sim:
                keep("cvtbench sim x24", sim_one_after_another(cases, folder))
            keep("study, 1 worker", study(cases, folder / "one", 1))
            keep("1 worker, profiler", study(cases, folder / "prof", 1, profile=True))
            keep("study, 2 workers", study(cases, folder / "two", 2))
    print(f"{'run':<20} {'sim s':>8} {'wall s':>8} {'sim s/wall s':>13} {'cases only':>11} "
          f"{'loop RTF':>9} {'overhead/case s':>16}")
    for name, r in results.items():
        print(f"{name:<20} {r['simulated_s']:8.0f} {r['wall_s']:8.1f} {r['throughput']:13.1f} "
              f"{r.get('throughput_cases', float('nan')):11.1f} {r['loop_rtf']:9.1f} "
              f"{r.get('case_overhead_s', float('nan')):16.3f}")
    one, two = results["study, 1 worker"], results["study, 2 workers"]
    print(f"2 workers / 1 worker: {two['throughput'] / one['throughput']:.2f}x whole run, "
          f"{two['throughput_cases'] / one['throughput_cases']:.2f}x cases only (goal >= 1.8x)")
    reference = results.get("cvtbench sim x24", one)["loop_rtf"]
    print(f"1 worker against the loop's own real-time factor ({reference:.1f}x, "
          f"cvtbench sim): {one['throughput'] / reference:.2f} whole run, "
          f"{one['throughput_cases'] / reference:.2f} cases only (goal >= 0.90)")
    prof = results["1 worker, profiler"]
    print(f"Dask's profiler on / off, 1 worker: {prof['throughput'] / one['throughput']:.3f} "
          f"whole run, {prof['loop_rtf'] / one['loop_rtf']:.3f} loop RTF inside the cases")
    if "cvtbench sim x24" in results:
        print(f"1 worker against 24 cvtbench sim one after another: "
              f"{one['throughput'] / results['cvtbench sim x24']['throughput']:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
