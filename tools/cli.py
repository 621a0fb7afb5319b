"""The ``cvtbench`` console command.

One module per subcommand under :mod:`tools.commands`, each with
``add_subparser(subparsers)`` that registers its parser and sets ``handler``.
A subcommand whose optional dependency is missing fails alone, with a clear
line; the others keep working.
"""

from __future__ import annotations

import gc
import os
import signal
import sys


def _interrupted_while_starting(signum: int, frame: object) -> None:
    """Ctrl-C / SIGTERM before :func:`main` runs (its imports): nothing is open yet."""
    os.write(2, b"cvtbench: interrupted\n")
    os._exit(130)


def _run_as_the_command() -> bool:
    """``python -m tools.cli`` or the ``cvtbench`` script, not an import by a program."""
    return __name__ == "__main__" or os.path.basename(sys.argv[0]).startswith("cvtbench")


# run as the command, until main() installs its own handlers: a Ctrl-C while the
# imports below run is exit 130, not a traceback out of the middle of an import
if _run_as_the_command():
    for _sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_sig, _interrupted_while_starting)

import argparse  # noqa: E402 - after the start-up handler above
import errno  # noqa: E402
import importlib  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from typing import Any  # noqa: E402

from cvtbase import interrupt  # noqa: E402
from cvtbase.errors import InputError  # noqa: E402

#: subcommand name -> module under tools.commands (imported when parsing)
SUBCOMMANDS: dict[str, str] = {
    "sim": "sim",
    "compare": "compare",
    "plant": "plant",
    "ecu": "ecu",
    "calibrate": "calibrate",
    "sweep": "sweep",
    "study": "study",
    "hil": "hil",
    "replay": "replay",
    "analyze": "analyze",
    "bus-server": "bus_server",
    "tester": "tester",
    "diag": "diag",
    "paper": "paper",
    "a2l": "a2l",
}

#: the subcommands that read and write no log file: started without python-can's
#: MF4 support (:func:`cvtbase.startup.without_mf4`: ~0.7 s of every node's start)
NO_LOG_FILES = frozenset({"ecu", "plant", "bus-server", "tester", "diag", "a2l"})

#: the subcommands whose process ends with its heap frozen (:func:`main`): the offline
#: ones, which end when their files are written; not the nodes, the bus server and hil,
#: whose ends other processes wait on and time
FROZEN_AT_EXIT = frozenset({"sim", "compare", "calibrate", "sweep", "study", "replay",
                            "analyze", "paper", "a2l"})

EXIT_USER_ERROR = 2
#: OS errors that are the machine's state, not a bug: one line and exit 2
DISK_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG)


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line with exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {message} (see --help)\n")


class _VersionAction(argparse.Action):
    """``--version``: the version looked up when asked for (start-up: reading the
    installed distribution's metadata costs every other command ~0.1 s)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS,
                 default: str = argparse.SUPPRESS, help: str | None = None) -> None:
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0,
                         help=help)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        from tools.version import project_version  # start-up: only for --version

        sys.stdout.write(f"cvtbench {project_version()}\n")  # on stdout, as argparse's
        parser.exit()


def chosen_command(argv: Sequence[str]) -> str | None:
    """The subcommand ``argv`` names (its first word not an option), None without one."""
    for word in argv:
        if word == "--":
            return None
        if not word.startswith("-"):
            return word if word in SUBCOMMANDS else None
    return None


def needs_every_command(argv: Sequence[str]) -> bool:
    """True when the parser must describe every subcommand: ``cvtbench --help``
    (their one-line helps); not for ``--version``, an unknown command or none."""
    for word in argv:
        if word in ("--version", "--"):
            return False
        if word in ("-h", "--help"):
            return True
        if not word.startswith("-"):
            return False
    return False


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The ``cvtbench`` parser.  Start-up: only the subcommand ``argv`` names is
    imported (its module imports what it needs when it runs); the others get a bare
    parser of their name, enough for ``--version``, a usage error and an unknown
    command; ``--help`` and ``argv`` None (every command's parser) import them all."""
    wanted = None if argv is None or needs_every_command(argv) else chosen_command(argv)
    every = argv is None or needs_every_command(argv)
    # hil and sim: their bus log in MF4 only with --log-format mf4 (the recorder writes
    # it, hil reads it back; sim's result reads it for its frames)
    if wanted in NO_LOG_FILES or (wanted in ("hil", "sim")
                                  and not any("mf4" in a for a in argv or ())):
        from cvtbase.startup import without_mf4  # start-up: only for these commands

        without_mf4()
    parser = _Parser(
        prog="cvtbench",
        description="CVT transmission control bench: TCU, plant emulator and the CAN bus between them.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    parser.add_argument("--version", action=_VersionAction,
                        help="show program's version number and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, module_name in SUBCOMMANDS.items():
        if not every and name != wanted:
            sub.add_parser(name)
            continue
        try:
            module = importlib.import_module(f"tools.commands.{module_name}")
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.startswith("tools.commands"):
                continue  # not built yet
            raise
        module.add_subparser(sub)
    for command in sub.choices.values():
        if command.description:  # module docstrings quote code as ``x``
            command.description = command.description.replace("``", "")
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help="show tracebacks on errors")
    return parser


def _interrupt(signum: int, frame: object) -> None:
    """Ctrl-C and SIGTERM: a request that cannot be lost (:mod:`cvtbase.interrupt`:
    were the exception swallowed, the run's loop raises it again), then the
    exception, as Python's own handler."""
    interrupt.request()
    raise KeyboardInterrupt


def _quiet_interrupts(unraisable: Any) -> None:
    """``sys.unraisablehook`` while a command runs: an interrupt raised where Python
    cannot pass it on (a ctypes callback, such as llvmlite's object cache during a
    compile) is already recorded by :func:`_interrupt` and raised again by the run
    (:func:`cvtbase.interrupt.check`), so it prints nothing; anything else as
    Python prints it."""
    if isinstance(unraisable.exc_value, KeyboardInterrupt) and interrupt.requested():
        return
    sys.__unraisablehook__(unraisable)


def main(argv: Sequence[str] | None = None) -> int:
    """The command: its exit code (2 for bad input, 130 for Ctrl-C / SIGTERM at any
    point: while the subcommands are imported, during a run's start-up or its compile)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        # Ctrl-C and SIGTERM both end a run cleanly (logs flushed and closed),
        # even when started from a script that ignores SIGINT in background jobs.
        signal.signal(signal.SIGTERM, _interrupt)
        signal.signal(signal.SIGINT, _interrupt)
    except ValueError:
        pass  # not the main thread (tests)
    interrupt.reset()  # this run's requests only (a program may run main more than once)
    previous_hook = sys.unraisablehook
    sys.unraisablehook = _quiet_interrupts
    try:
        return _main(argv)
    except KeyboardInterrupt:
        if "--debug" in argv:
            raise
        name = next((a for a in argv if a in SUBCOMMANDS), "")
        print(f"cvtbench{' ' + name if name else ''}: interrupted", file=sys.stderr)
        return 130
    finally:
        interrupt.reset()
        sys.unraisablehook = previous_hook
        if _run_as_the_command() and chosen_command(argv) in FROZEN_AT_EXIT:
            # the process ends next, every output closed: its heap (numba's types, a
            # run's objects) not gone through by the collector at exit, a quarter to
            # half a second of a whole `cvtbench sim` (docs/BENCHMARKS.md)
            gc.freeze()


def _main(argv: list[str]) -> int:
    debug = "--debug" in argv
    parser = build_parser(argv)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage error (exit 2) or --help (exit 0)
        return int(exc.code or 0)
    args.command_line = ["cvtbench", *argv]  # recorded by the runs (summary.json "run_command")
    args.cli_main = main  # what a command that runs cvtbench commands runs them with (hil)
    try:
        result = args.handler(args)
    except InputError as exc:
        if debug:
            raise
        print(f"cvtbench {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        if debug:
            raise
        print(f"cvtbench {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - last line of defence, one readable line
        if debug:
            raise
        if isinstance(exc, OSError) and exc.errno in DISK_ERRNOS:
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"cvtbench {args.command}: error: {where}cannot write ({exc.strerror})",
                  file=sys.stderr)
            return EXIT_USER_ERROR
        print(
            f"cvtbench {args.command}: internal error: {type(exc).__name__}: {exc} "
            "(run with --debug for a traceback)",
            file=sys.stderr,
        )
        return 1
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
