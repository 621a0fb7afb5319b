"""The CAN contract: the DBC file and the one codec both ends use."""

from __future__ import annotations

from functools import lru_cache
from importlib import resources
from pathlib import Path

import cantools
import cantools.database

DBC_NAME = "cvtbench.dbc"


def dbc_path() -> Path:
    """Path of the shipped DBC (works from a checkout and from an installed wheel)."""
    return Path(str(resources.files(__name__).joinpath(DBC_NAME)))


@lru_cache(maxsize=4)
def load_database(path: str | None = None) -> cantools.database.Database:
    """Load the DBC strictly (cantools ``strict=True``)."""
    from cvtbase.errors import InputError

    target = path or str(dbc_path())
    try:
        db = cantools.database.load_file(target, strict=True)
    except FileNotFoundError:
        raise InputError(f"{target}: DBC file not found") from None
    except Exception as exc:  # cantools raises many parser errors; name the file
        raise InputError(f"{target}: not a valid DBC file ({exc})") from None
    if not isinstance(db, cantools.database.Database):
        raise InputError(f"{target}: not a CAN database")
    return db
