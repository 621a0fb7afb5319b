"""The bus log's formats and names, without python-can (a command's parser names them)."""

from __future__ import annotations

from cvtbase.errors import InputError

#: the channel label written in every line
LOG_CHANNEL = "vcan0"

#: the time a simulated run's log starts at: 2000-01-01T00:00:00Z in seconds since 1970
SIM_EPOCH_S = 946_684_800.0

#: ``--log-format`` choices: file suffixes python-can writes (``log`` is candump -L)
LOG_FORMATS = ("log", "asc", "blf", "mf4")


def log_name(log_format: str) -> str:
    """The bus log's file name in an output folder: ``bus.log``, ``bus.blf``, ..."""
    return f"bus.{log_format}"


def check_log_format(log_format: str) -> None:
    """InputError when ``log_format`` cannot be written here (mf4 without asammdf)."""
    if log_format not in LOG_FORMATS:
        raise InputError(f"--log-format {log_format!r}: expected one of {', '.join(LOG_FORMATS)}")
    if log_format == "mf4":
        try:
            import asammdf  # noqa: F401 - optional: the [mf4] extra
        except ImportError:
            raise InputError("--log-format mf4 needs asammdf (pip install 'cvtbench[mf4]')"
                             ) from None
