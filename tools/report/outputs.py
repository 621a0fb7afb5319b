"""Output directories that never hold partial results.

:class:`OutputDir` stages every file in a hidden folder inside ``DIR`` and
moves them into place (``os.replace``) only when the run finishes or is
interrupted on purpose (Ctrl-C, SIGTERM: the files written so far are
complete and closed).  On an error the staging folder is removed and ``DIR``
keeps whatever it had before.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any

from cvtbase.errors import InputError


class OutputDir:
    def __init__(self, path: str | Path) -> None:
        self.final = Path(path)
        self.staging: Path | None = None

    def __enter__(self) -> OutputDir:
        try:
            self.final.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{self.final}: cannot create output folder ({exc.strerror})") from None
        if not self.final.is_dir():
            raise InputError(f"{self.final}: not a folder")
        self.staging = Path(tempfile.mkdtemp(prefix=".partial-", dir=self.final))
        return self

    def path(self, name: str) -> Path:
        assert self.staging is not None, "OutputDir used outside its with-block"
        return self.staging / name

    def commit(self) -> None:
        if self.staging is None:
            return
        for item in sorted(self.staging.iterdir()):
            os.replace(item, self.final / item.name)
        shutil.rmtree(self.staging, ignore_errors=True)
        self.staging = None

    def discard(self) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None or issubclass(exc_type, KeyboardInterrupt):
            self.commit()
        else:
            self.discard()


def _json_value(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item"):  # numpy scalar
        return _json_value(value.item())
    return value


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write a flat JSON object, NaN/inf as null, keys sorted."""
    clean = {key: _json_value(val) for key, val in data.items()}
    path.write_text(json.dumps(clean, indent=2, sort_keys=True) + "\n", encoding="utf-8")


def write_atomic(path: Path, text: str, before_replace: Callable[[], None] | None = None,
                 what: str = "file") -> None:
    """Write ``text`` to ``path`` through a temporary file beside it.

    ``before_replace`` (other outputs of the run) is called once the text is
    written; if anything fails, ``path`` keeps whatever it had before.
    ``what`` names the file in the error for a folder in its place.
    """
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected a {what} to write")
    folder = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=folder)
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        if before_replace is not None:
            before_replace()
        os.replace(tmp, path)
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror})") from None
    finally:
        Path(tmp).unlink(missing_ok=True)
