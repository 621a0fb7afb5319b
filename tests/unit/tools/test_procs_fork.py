"""hil's children forked from it (tools.rt.procs.start_forked): set up as a started one.

Run in a fresh interpreter each (a fork keeps the calling thread alone, and a pytest
worker has threads of its own).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]

SCRIPT = r"""
import json, os, signal, sys, time
from pathlib import Path
from tools.rt.procs import python_module, start_forked, stop, wait_for_output

work = Path(sys.argv[1])
seen = {}

def child(args):
    try:
        print("to stderr", file=sys.stderr, flush=True)
        # what a node's main sees: its own session, stdin /dev/null, its name
        print("ready", json.dumps({
            "args": args, "sid": os.getsid(0) == os.getpid(),
            "stdin": os.path.realpath(f"/proc/self/fd/0"),
            "name": Path("/proc/self/comm").read_text().strip(),
            "sigint": signal.getsignal(signal.SIGINT) is signal.default_int_handler,
        }), flush=True)
        if args and args[0] == "wait":
            time.sleep(60)
        if args and args[0] == "raise":
            raise RuntimeError("boom")
        return 7
    except KeyboardInterrupt:
        return 130

entries = {"tools.cli": child}
signal.signal(signal.SIGINT, lambda *a: None)  # the parent's own handler (hil's)
a = start_forked("plant", python_module("tools.cli", "x", "y"), work, True, entries)
line = wait_for_output(a, "ready", 10)
seen["report"] = json.loads(line.split(" ", 1)[1])
seen["code"] = a.proc.wait(10)
seen["stderr"] = (work / ".plant.stderr").read_text()
b = start_forked("tcu", python_module("tools.cli", "wait"), work, True, entries)
wait_for_output(b, "ready", 10)
seen["stopped"] = stop(b, grace_s=5.0)
c = start_forked("rec", python_module("tools.cli", "raise"), work, True, entries)
seen["raised"] = c.proc.wait(10)
seen["raised_stderr"] = (work / ".rec.stderr").read_text()
# a module without an entry: a new interpreter, as start()
d = start_forked("other", [sys.executable, "-c", "print('hello')"], work, True, entries)
seen["other"] = type(d.proc).__name__
d.proc.wait(10)
print(json.dumps(seen))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork start: Linux")
def test_a_forked_child_is_set_up_as_a_started_one(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    seen = json.loads(proc.stdout.strip().splitlines()[-1])
    report = seen["report"]
    assert report["args"] == ["x", "y"]
    assert report["sid"] is True  # a session of its own: the terminal's Ctrl-C is hil's
    assert report["stdin"] == "/dev/null"
    assert report["name"] == "cvtbench-plant"
    assert report["sigint"] is True  # not the parent's handler
    assert seen["code"] == 7  # its function's return value is its exit code
    assert seen["stderr"] == "to stderr\n"
    assert seen["stopped"] == 130  # SIGINT reaches it as KeyboardInterrupt
    assert seen["raised"] == 1 and "RuntimeError: boom" in seen["raised_stderr"]
    assert seen["other"] == "Popen"


def test_the_start_method_follows_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    from tools.rt import procs

    monkeypatch.setenv(procs.START_METHOD_ENV, "exec")
    assert procs.fork_start_method() is False
    monkeypatch.setenv(procs.START_METHOD_ENV, "fork")
    assert procs.fork_start_method() is sys.platform.startswith("linux")
