"""Helpers shared by sub-commands."""
from __future__ import annotations

import json
import math

import numpy as np

from ..errors import EhatrackError


def parse_floats(text: str, what: str) -> list[float]:
    """``"1,-1.0082,0.3284"`` -> floats, with a clear error."""
    try:
        vals = [float(x) for x in text.replace(" ", "").split(",") if x != ""]
    except ValueError:
        raise EhatrackError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise EhatrackError(f"{what} must be comma-separated finite numbers, got {text!r}")
    return vals


def _default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, complex):
        return [o.real, o.imag]
    raise TypeError(f"not serialisable: {type(o).__name__}")


def _finite(o):
    """Replace NaN/inf (not JSON) by None."""
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_finite(v) for v in o]
    return o


def dumps(doc) -> str:
    """Strict JSON (no NaN) of a document with numpy values."""
    return json.dumps(_finite(json.loads(json.dumps(doc, default=_default))), indent=2, allow_nan=False)
