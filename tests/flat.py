"""SPEC contract 3: ``summary.json`` (and ``compare.json``) is a flat JSON object."""

from __future__ import annotations

from typing import Any


def nested_values(data: dict[str, Any]) -> dict[str, Any]:
    """The keys of ``data`` whose value is not a JSON scalar (number, string, boolean,
    null), with their values: ``{}`` for a flat object."""
    return {key: value for key, value in data.items()
            if not (value is None or isinstance(value, bool | int | float | str))}
