"""Model files: TOML or JSON holding ``z^-1`` coefficients ``b``, ``a``, ``nk``, ``ts``.

The file describes ``y(k) = q^-nk B(q^-1)/A(q^-1) u(k)`` with
``B = b[0] + b[1] q^-1 + ...`` and ``A = 1 + a[1] q^-1 + ...`` (``a[0] = 1``),
sample time ``ts`` in s.  Layout (TOML shown; JSON has the same keys)::

    format = "ehatrack.model"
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
top level, and the ``--json`` output of ``ehatrack identify``.  Files that say
``format = "ehatrack.model.discrete"`` (what releases between the package's
reorganisation and the naming of file kinds wrote) load with a note.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.fileformat import KINDS, header, read_header
from ehatrack.fileio import read_document, write_document
from ehatrack.model.discrete import DiscreteModel, as_model
from ehatrack.schema import REQUIRED, Field, Schema, Table, key_text, nearest, show

__all__ = ["save_model", "load_model", "model_to_zinv", "FORMAT", "MODEL_SCHEMA", "MAX_COEFFICIENTS", "MAX_DELAY"]

#: Value of the ``format`` key: the name of the file kind.
FORMAT = KINDS["model"].name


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
    if hasattr(result_or_model, "params") and hasattr(result_or_model, "model"):
        res = result_or_model
        doc = {**header("model"), "model": model_to_zinv(res.model), "identification": _identification_table(res)}
    else:
        doc = {**header("model"), "model": model_to_zinv(result_or_model)}
    return write_document(path, doc, "model")


#: Most coefficients of B or A a model file may hold.
MAX_COEFFICIENTS = 100
#: Longest input delay a model file may hold, samples.
MAX_DELAY = 1000
#: A model file is a few kB; a larger file is not one.
MAX_FILE_BYTES = 1 << 22

#: The ``[model]`` table (also accepted at the top level of a document).
MODEL_TABLE = Table(
    "model",
    (
        Field(
            "b",
            "floats",
            "mm/V",
            "B(z^-1) coefficients, b[0] first",
            REQUIRED,
            min_len=1,
            max_len=MAX_COEFFICIENTS,
        ),
        Field(
            "a",
            "floats",
            "-",
            "A(z^-1) coefficients, a[0] = 1",
            REQUIRED,
            min_len=1,
            max_len=MAX_COEFFICIENTS + 1,
        ),
        Field("nk", "int", "samples", "input delay", REQUIRED, 1, MAX_DELAY),
        Field("ts", "float", "s", "sample time", REQUIRED, 0.0, 3600.0, lo_open=True),
        Field("name", "str", "", "label in reports", None, min_len=1, max_len=200),
    ),
    "y(k) = q^-nk B(q^-1)/A(q^-1) u(k)",
    required=True,
)
#: The model file format (``ehatrack schema model``).
MODEL_SCHEMA = Schema(
    "model file",
    (MODEL_TABLE, Table("identification", (), "how the model was identified (informational)", open=True)),
    top=Table(
        "",
        (
            Field("format", "choice", "", "file kind", FORMAT, choices=(FORMAT, *KINDS["model"].aliases)),
            Field("version", "int", "", "layout version", KINDS["model"].version, 1, KINDS["model"].version),
        ),
    ),
    doc="A discrete model as `ehatrack identify` writes it and `--model` reads it. The `--json` output of "
    "`ehatrack identify` is read too: its result entries beside [model] are report content.",
)
#: Top-level entries of the ``--json`` document of ``ehatrack identify`` that mark it as one.
_REPORT_MARKS = ("method", "fpe", "loss", "orders")


def _number(m: dict, key: str, path) -> float:
    v = m[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return math.nan
    try:
        return float(v)
    except OverflowError:
        return math.inf


def _coefficients(doc: dict, key: str, path) -> np.ndarray:
    if key not in doc:
        raise EhatrackError(f"{path}: the model has no '{key}' (needs b, a, nk, ts)")
    v = doc[key]
    f = MODEL_TABLE.by_name[key]
    if not isinstance(v, list) or not v or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        raise EhatrackError(f"{path}: '{key}' must be a non-empty list of numbers, got {show(v)}")
    if len(v) > (f.max_len or 0):
        raise EhatrackError(f"{path}: '{key}' has {len(v)} coefficients; a model file holds at most {f.max_len}")
    try:
        arr = np.asarray([float(x) for x in v], dtype=float)
    except OverflowError:
        raise EhatrackError(f"{path}: '{key}' holds a number beyond the range of a double") from None
    if not np.all(np.isfinite(arr)):
        raise EhatrackError(f"{path}: '{key}' holds a non-finite number")
    return arr


def _model_table(doc: dict, path) -> dict:
    """The ``[model]`` table (or the top level) with unknown tables and keys refused."""
    if "model" in doc:
        m = doc["model"]
        if not isinstance(m, dict):
            raise EhatrackError(f"{path}: 'model' must be a table with b, a, nk, ts")
        known = {"model", "identification"}
        extra = [k for k in doc if k not in known]
        if extra and not any(k in doc for k in _REPORT_MARKS):
            near = nearest(extra[0], known)
            hint = f" (did you mean {near}?)" if near else f" (a model file has {', '.join(sorted(known))})"
            raise EhatrackError(f"{path}: unknown key {key_text(extra[0])}{hint}")
        if "identification" in doc and not isinstance(doc["identification"], dict):
            raise EhatrackError(f"{path}: [identification] must be a table")
    else:
        m = doc
    for key in m:
        if key not in MODEL_TABLE.by_name:
            near = nearest(key, MODEL_TABLE.by_name)
            hint = f" (did you mean {near}?)" if near else " (a model has b, a, nk, ts, name)"
            raise EhatrackError(f"{path}: unknown key {'model.' if 'model' in doc else ''}{key_text(key)}{hint}")
    return m


def load_model(path, max_order: int | None = None) -> DiscreteModel:
    """Read and validate a model file written by :func:`save_model` (or by hand).

    Parameters
    ----------
    path : str or Path
        ``.toml`` or ``.json`` file.
    max_order : int, optional
        Refuse a model of a higher order: a design model's limit is the C
        runtime's ``EHA_MAX_ORDER`` (:data:`ehatrack.spec.vocabulary.MAX_ORDER`).

    Returns
    -------
    DiscreteModel
        ``z^-nk B/A`` with sample time ``ts``.

    Raises
    ------
    EhatrackError
        If the file is missing, unreadable or not a regular file (a FIFO, a
        device), larger than ``MAX_FILE_BYTES``, a key is missing or unknown, a
        coefficient is not a finite number, ``a[0] != 1``, ``nk`` is not in
        ``1..MAX_DELAY``, there are more than ``MAX_COEFFICIENTS``
        coefficients, ``ts <= 0``, or the order is above ``max_order``.
    """
    path = Path(path)
    doc = read_document(path, "model", MAX_FILE_BYTES)
    _, body = read_header(doc, "model", str(path), hint=" (from `ehatrack identify`)")
    m = _model_table(body, path)
    b = _coefficients(m, "b", path)
    a = _coefficients(m, "a", path)
    if abs(a[0] - 1.0) > 1e-12:
        raise EhatrackError(f"{path}: a[0] must be 1 (monic A(z^-1)), got {a[0]:g}")
    for key in ("nk", "ts"):
        if key not in m:
            raise EhatrackError(f"{path}: the model has no '{key}' (needs b, a, nk, ts)")
    nk, ts = m["nk"], _number(m, "ts", path)
    if isinstance(nk, float) and nk.is_integer():
        nk = int(nk)
    if isinstance(nk, bool) or not isinstance(nk, int) or nk < 1:
        raise EhatrackError(f"{path}: nk must be an integer >= 1 (samples of delay), got {show(nk)}")
    if nk > MAX_DELAY:
        raise EhatrackError(f"{path}: nk = {show(nk)} samples of delay; a model file holds at most {MAX_DELAY}")
    if not (math.isfinite(ts) and ts > 0):
        raise EhatrackError(f"{path}: ts must be a positive number of seconds, got {show(m['ts'])}")
    if ts > 3600.0:
        raise EhatrackError(f"{path}: ts = {ts:g} s: a sample time of more than an hour is not a sample time")
    name = m.get("name", path.stem)
    if not isinstance(name, str) or not name.isprintable() or len(name) > 200:
        raise EhatrackError(f"{path}: model.name must be printable text of at most 200 characters, got {show(name)}")
    try:
        model = DiscreteModel.from_zinv(b, a, int(nk), ts, str(name))
    except EhatrackError as exc:
        raise EhatrackError(f"{path}: {exc}") from None
    if max_order is not None and model.order > max_order:
        raise EhatrackError(
            f"{path}: the model has order {model.order}; the runtime takes at most {max_order} "
            "(identify a lower-order model for control design)"
        )
    return model
