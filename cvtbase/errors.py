"""Errors a user can act on.

Anything raised as :class:`InputError` (or a subclass) is reported by the
``cvtbench`` command as one readable line and exit code 2; a traceback is only
shown with ``--debug``.
"""

from __future__ import annotations


class InputError(Exception):
    """Bad input from the user: a file, a key, a value or a flag.

    The message must name where the problem is (file, line or key) and what
    was expected.
    """


class ConfigError(InputError):
    """A YAML configuration (vehicle parameters, calibration) is invalid."""


class CsvError(InputError):
    """A CSV input (pedal trace, drive cycle) is invalid."""


class LogError(InputError):
    """A recorded bus log cannot be read."""
