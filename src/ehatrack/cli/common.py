"""Helpers shared by sub-commands."""

from __future__ import annotations

import math

from ehatrack.errors import EhatrackError

__all__ = ["parse_floats", "dumps"]


def dumps(obj, indent: int | None = 2) -> str:
    """Strict JSON of a result (:func:`ehatrack.jsonutil.dumps`, imported here so that ``--help`` needs no numpy)."""
    from ehatrack.jsonutil import dumps as _dumps

    return _dumps(obj, indent)


def parse_floats(text: str, what: str) -> list[float]:
    """``"1,-1.0082,0.3284"`` -> floats, with a clear error."""
    try:
        vals = [float(x) for x in text.replace(" ", "").split(",") if x != ""]
    except ValueError:
        raise EhatrackError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise EhatrackError(f"{what} must be comma-separated finite numbers, got {text!r}")
    return vals
