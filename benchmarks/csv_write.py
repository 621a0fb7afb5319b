"""signals.csv: the compiled writer against ``str.format`` row by row, same bytes.

Runs Manhattan once (the lock-step lane), then writes its signals.csv
``--repeat`` times each way, alternating: the baseline is the writer as it was
(one ``str.format`` per row over Python floats, a block at a time), the other
:func:`tools.metrics.summary.write_signals_csv` (the compiled
:mod:`tools.logio.csv_kernel`).  Checks the bytes are the same, prints the best
time of each and the ratio.  Usage::

    python benchmarks/csv_write.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tools.metrics.summary import CSV_FORMATS, write_signals_csv  # noqa: E402
from tools.sim.simulate import simulate  # noqa: E402


def baseline(path: Path, columns) -> None:  # type: ignore[no-untyped-def]
    names = list(columns)
    line = ",".join(CSV_FORMATS.get(name, "{:.6g}") for name in names) + "\r\n"
    with path.open("w", newline="", encoding="utf-8") as handle:
        csv.writer(handle).writerow(names)
        fmt = line.format
        for block in columns.blocks():
            lists = [block[name].tolist() for name in names]
            handle.writelines(fmt(*row) for row in zip(*lists, strict=True))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    run = simulate(cycle="manhattan_bus", bus="lockstep")
    columns = run.signals
    with tempfile.TemporaryDirectory() as scratch:
        old, new = Path(scratch) / "old.csv", Path(scratch) / "new.csv"
        write_signals_csv(new, columns)  # the kernel loaded
        times: dict[str, list[float]] = {"str.format": [], "compiled": []}
        for _ in range(args.repeat):
            start = time.perf_counter()
            baseline(old, columns)
            times["str.format"].append(time.perf_counter() - start)
            start = time.perf_counter()
            write_signals_csv(new, columns)
            times["compiled"].append(time.perf_counter() - start)
        same = old.read_bytes() == new.read_bytes()
        size = new.stat().st_size
    rows = len(columns["time_s"])
    best = {k: min(v) for k, v in times.items()}
    print(f"signals.csv of manhattan_bus: {rows} rows x {len(columns)} columns, "
          f"{size / 1e6:.1f} MB; best of {args.repeat}, alternating")
    for name, seconds in best.items():
        print(f"  {name:12s} {seconds:.3f} s")
    print(f"  ratio {best['str.format'] / best['compiled']:.1f}x; same bytes: "
          f"{'yes' if same else 'NO'}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
