"""Golden-log scenarios, in the style of openpilot's process_replay.

Each scenario is one ``cvtbench sim`` command line. Its ``bus.log`` and
``signals.csv`` are hashed (SHA-256) and the hashes kept in ``hashes.json``
beside this file; the files themselves are kept gzipped in
``data/<scenario>/bus.log.gz`` and ``signals.csv.gz`` (gzip -9, no name or
time in the header, so the same bytes give the same file), so a change is
shown where it starts (:mod:`tests.golden.diff`: the first signal that
differs, at what time, expected and actual values; the first differing line
of the log). ``tests/system/test_golden.py`` reruns every scenario and names
the ones whose outputs changed, with that first difference.

A change that alters behaviour on purpose updates the hashes and the stored
files in the same commit, with the reason in the commit message:

    python -m tests.golden.scenarios --update [SCENARIO ...]

Without ``--update`` it reruns the scenarios and prints ``same`` or
``CHANGED`` and the first difference of each.

The hashes in the first version of ``hashes.json`` were taken on the code
before the one-source-per-algorithm refactor (commit f2fab9a), so the
refactor is proven behaviour-preserving.
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import json
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
HASHES = HERE / "hashes.json"
#: the stored outputs, ``DATA/<scenario>/<file>.gz``
DATA = HERE / "data"

#: name -> arguments of ``cvtbench sim`` (paths relative to the repository root)
SCENARIOS: dict[str, list[str]] = {
    "pedal_tip_in_auto": ["--pedal", "tests/data/tip_in.csv"],
    "pedal_steady_sporty": ["--pedal", "tests/data/steady_50.csv", "--duration", "30",
                            "--mode", "sporty"],
    "cycle_manhattan_60s": ["--cycle", "manhattan_bus", "--duration", "60"],
    "cycle_nycc_p050": ["--cycle", "nycc", "--duration", "90", "--probability", "0.5"],
    "faults_cbd": ["--cycle", "cbd_bus", "--duration", "40",
                   "--fault", "drop@5-12:0.2", "--fault", "crc@14-15",
                   "--fault", "counter@17-18", "--fault", "range@20-21",
                   "--fault", "dlc@23-24", "--fault", "delay@26-27:30",
                   "--fault", "babble@28-29:500", "--fault", "silence@30-32"],
    "at_manhattan_60s": ["--cycle", "manhattan_bus", "--duration", "60",
                         "--transmission", "at"],
    "cvt_no_tcu_pedal": ["--pedal", "tests/data/steady_50.csv", "--duration", "30",
                         "--no-tcu"],
}

FILES = ("bus.log", "signals.csv")


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def run_scenario(name: str, out: Path, extra: tuple[str, ...] = ()) -> dict[str, str]:
    """Run one scenario into ``out`` (``extra``: more ``cvtbench sim`` arguments, such as
    ``--bus lockstep``); return ``{file: sha256}``."""
    from tools.cli import main

    args = [a if not a.startswith("tests/") else str(ROOT / a) for a in SCENARIOS[name]]
    code = main(["sim", "--out", str(out), "--no-plots", "--quiet", *args, *extra])
    if code != 0:
        raise RuntimeError(f"golden scenario {name}: cvtbench sim exited {code}")
    return {f: digest(out / f) for f in FILES}


def load_hashes() -> dict[str, dict[str, str]]:
    return json.loads(HASHES.read_text())


def stored_path(name: str, file: str) -> Path:
    return DATA / name / f"{file}.gz"


def stored(name: str, file: str) -> bytes | None:
    """The stored golden ``file`` of scenario ``name`` (None: not stored)."""
    try:
        return gzip.decompress(stored_path(name, file).read_bytes())
    except OSError:
        return None


def store(name: str, file: str, data: bytes) -> bool:
    """Keep ``data`` as the golden ``file``; False when it is already so (untouched)."""
    path = stored_path(name, file)
    packed = gzip.compress(data, compresslevel=9, mtime=0)
    if path.exists() and path.read_bytes() == packed:
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(packed)
    return True


def differences(name: str, out: Path, hashes: dict[str, str]) -> list[str]:
    """One line per file of ``out`` (a run of scenario ``name``) whose hash is not
    ``hashes``: the first difference to the stored file, or why there is none."""
    from tests.golden.diff import difference

    lines = []
    for file in FILES:
        actual = (out / file).read_bytes()
        if hashlib.sha256(actual).hexdigest() == hashes.get(file):
            continue
        expected = stored(name, file)
        if expected is None:
            lines.append(f"{file}: changed (no stored copy: {stored_path(name, file)})")
        elif hashlib.sha256(expected).hexdigest() != hashes.get(file):
            lines.append(f"{file}: changed; the stored copy is not the hashed one either "
                         "(hashes.json and data/ out of step: regenerate both)")
        else:
            lines.append(difference(file, expected, actual) or f"{file}: changed")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--update", action="store_true",
                        help="rewrite hashes.json and the stored files (data/)")
    parser.add_argument("names", nargs="*", help="scenarios (default: all)")
    args = parser.parse_args(argv)
    names = args.names or list(SCENARIOS)
    old = load_hashes() if HASHES.exists() else {}
    new = dict(old)
    changed = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            out = Path(tmp) / name
            new[name] = run_scenario(name, out)
            status = "same" if old.get(name) == new[name] else "CHANGED"
            if status != "same":
                changed.append(name)
            print(f"{name:24s} {status}")
            for line in differences(name, out, old.get(name, {})):
                print(f"    {line}")
            if args.update:
                for file in FILES:
                    if store(name, file, (out / file).read_bytes()):
                        print(f"    wrote {stored_path(name, file).relative_to(ROOT)}")
    if args.update:
        HASHES.write_text(json.dumps(new, indent=2, sort_keys=True) + "\n")
        print(f"wrote {HASHES}")
    return 1 if changed and not args.update else 0


if __name__ == "__main__":
    sys.exit(main())
