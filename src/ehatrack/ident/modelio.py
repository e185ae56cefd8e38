"""Model files: TOML or JSON holding ``z^-1`` coefficients ``b``, ``a``, ``nk``, ``ts``.

The file describes ``y(k) = q^-nk B(q^-1)/A(q^-1) u(k)`` with
``B = b[0] + b[1] q^-1 + ...`` and ``A = 1 + a[1] q^-1 + ...`` (``a[0] = 1``),
sample time ``ts`` in s.  Layout (TOML shown; JSON has the same keys)::

    format = "ehatrack.model.discrete"
    version = 1

    [model]
    b = [-0.03093, 0.3836, -0.2738]
    a = [1.0, -1.887, 1.056, -0.1695]
    nk = 1
    ts = 0.005
    name = "eq. (10)"

    [identification]        # optional, informational only
    method = "armax"
    ...

:func:`load_model` also reads a document whose ``b, a, nk, ts`` are at the
top level, and the ``--json`` output of ``ehatrack identify``.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import tomli_w

from ehatrack.errors import EhatrackError
from ehatrack.model.discrete import DiscreteModel, as_model

__all__ = ["save_model", "load_model", "model_to_zinv", "FORMAT"]

#: Value of the ``format`` key.
FORMAT = "ehatrack.model.discrete"


def model_to_zinv(model) -> dict:
    """``{"b", "a", "nk", "ts", "name"}`` of a :class:`DiscreteModel` (or python-control model)."""
    m = as_model(model)
    num = np.asarray(m.num, dtype=float)
    nk = int(np.flatnonzero(num)[0])
    b = np.trim_zeros(num[nk:], "b")
    a = np.trim_zeros(np.asarray(m.den, dtype=float), "b")
    return {"b": [float(v) for v in b], "a": [float(v) for v in a], "nk": nk, "ts": float(m.ts), "name": m.name}


def _identification_table(res) -> dict:
    info = {
        "method": res.method,
        "orders": {k: int(v) for k, v in res.orders.items()},
        "loss": res.loss,
        "fpe": res.fpe,
        "aic": res.aic,
        "n_used": int(res.n_used),
        "input": res.input_name,
        "output": res.output_name,
        "operating_point_input": float(res.u_offset),
        "operating_point_output": float(res.y_offset),
        "noise_c": [float(v) for v in res.c],
        "noise_d": [float(v) for v in res.d],
        "parameter_std": {n: float(s) for n, s in zip(res.param_names, res.param_std, strict=True)},
    }
    if res.quality is not None:
        q = res.quality
        info.update(
            fit_simulation=q.fit_simulation,
            fit_prediction=q.fit_prediction,
            fit_definition=q.to_dict()["fit_definition"],
            residuals_white=q.resid.white,
            residuals_independent=q.resid.independent,
        )
        if q.fit_closed_loop is not None:
            info["fit_closed_loop_simulation"] = q.fit_closed_loop
    return {k: v for k, v in info.items() if not (isinstance(v, float) and not math.isfinite(v))}


def save_model(result_or_model, path) -> Path:
    """Write a model file; TOML for ``.toml``, JSON for ``.json``.

    Parameters
    ----------
    result_or_model : IdentResult, DiscreteModel or control.TransferFunction
        The model.  An :class:`~ehatrack.ident.result.IdentResult` adds an
        ``[identification]`` table (method, orders, fits, FPE, std devs).
    path : str or Path
        Destination; the extension chooses the format.

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in (".toml", ".json"):
        raise EhatrackError(f"{path}: a model file must end in .toml or .json")
    if hasattr(result_or_model, "params") and hasattr(result_or_model, "model"):
        res = result_or_model
        doc = {
            "format": FORMAT,
            "version": 1,
            "model": model_to_zinv(res.model),
            "identification": _identification_table(res),
        }
    else:
        doc = {"format": FORMAT, "version": 1, "model": model_to_zinv(result_or_model)}
    path.parent.mkdir(parents=True, exist_ok=True)
    if ext == ".toml":
        path.write_text(tomli_w.dumps(doc))
    else:
        path.write_text(json.dumps(doc, indent=2) + "\n")
    return path


def _coefficients(doc: dict, key: str, path) -> np.ndarray:
    if key not in doc:
        raise EhatrackError(f"{path}: the model has no '{key}' (needs b, a, nk, ts)")
    v = doc[key]
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        v = [v]
    if not isinstance(v, list) or not v or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        raise EhatrackError(f"{path}: '{key}' must be a non-empty list of numbers")
    arr = np.asarray(v, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise EhatrackError(f"{path}: '{key}' holds a non-finite number")
    return arr


def load_model(path) -> DiscreteModel:
    """Read and validate a model file written by :func:`save_model` (or by hand).

    Parameters
    ----------
    path : str or Path
        ``.toml`` or ``.json`` file.

    Returns
    -------
    DiscreteModel
        ``z^-nk B/A`` with sample time ``ts``.

    Raises
    ------
    EhatrackError
        If the file is missing or unreadable, a key is missing, a
        coefficient is not a finite number, ``a[0] != 1``, ``nk < 1`` or
        ``ts <= 0``.
    """
    path = Path(path)
    if not path.exists():
        raise EhatrackError(f"{path}: no such model file")
    ext = path.suffix.lower()
    text = path.read_text()
    try:
        if ext == ".toml":
            doc = tomllib.loads(text)
        elif ext == ".json":
            doc = json.loads(text)
        else:
            raise EhatrackError(f"{path}: a model file must end in .toml or .json")
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise EhatrackError(f"{path}: not valid {ext[1:].upper()} ({exc})") from None
    if not isinstance(doc, dict):
        raise EhatrackError(f"{path}: expected a table with b, a, nk, ts")
    fmt = doc.get("format", FORMAT)
    if fmt != FORMAT:
        raise EhatrackError(f"{path}: format '{fmt}' is not '{FORMAT}'")
    m = doc.get("model", doc)
    if not isinstance(m, dict):
        raise EhatrackError(f"{path}: 'model' must be a table with b, a, nk, ts")
    b = _coefficients(m, "b", path)
    a = _coefficients(m, "a", path)
    if abs(a[0] - 1.0) > 1e-12:
        raise EhatrackError(f"{path}: a[0] must be 1 (monic A(z^-1)), got {a[0]:g}")
    for key in ("nk", "ts"):
        if key not in m:
            raise EhatrackError(f"{path}: the model has no '{key}' (needs b, a, nk, ts)")
    nk, ts = m["nk"], m["ts"]
    if isinstance(nk, bool) or not isinstance(nk, (int, float)) or int(nk) != nk or nk < 1:
        raise EhatrackError(f"{path}: nk must be an integer >= 1 (samples of delay), got {nk!r}")
    if isinstance(ts, bool) or not isinstance(ts, (int, float)) or not (math.isfinite(ts) and ts > 0):
        raise EhatrackError(f"{path}: ts must be a positive number of seconds, got {ts!r}")
    name = m.get("name", path.stem)
    try:
        return DiscreteModel.from_zinv(b, a, int(nk), float(ts), str(name))
    except EhatrackError as exc:
        raise EhatrackError(f"{path}: {exc}") from None
