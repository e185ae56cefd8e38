"""Plain-Python views of results for JSON/TOML: one converter for the whole package."""

from __future__ import annotations

import json
import math

import numpy as np

__all__ = ["to_plain", "dumps"]


def to_plain(obj, nonfinite: str = "null"):
    """Numpy arrays and scalars to lists and Python numbers, complex to ``[re, im]``.

    Parameters
    ----------
    obj : object
        Nested dicts, lists, tuples, numpy values.
    nonfinite : {"null", "keep"}
        ``"null"`` turns NaN and infinities into None (strict JSON);
        ``"keep"`` leaves them (TOML can store them, JSON cannot).
    """
    if isinstance(obj, dict):
        return {str(k): to_plain(v, nonfinite) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return [to_plain(v, nonfinite) for v in obj.tolist()]
    if isinstance(obj, (list, tuple)):
        return [to_plain(v, nonfinite) for v in obj]
    if isinstance(obj, (complex, np.complexfloating)):
        z = complex(obj)
        return [to_plain(z.real, nonfinite), to_plain(z.imag, nonfinite)]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return None if nonfinite == "null" and not math.isfinite(x) else x
    return obj


def dumps(obj, indent: int | None = 2) -> str:
    """Strict JSON (non-finite numbers as null) of a document holding numpy values."""
    return json.dumps(to_plain(obj), indent=indent, allow_nan=False)
