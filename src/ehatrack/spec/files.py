"""Spec files: a ControllerSpec as TOML or JSON (by file extension), and back.

Both directions go through :data:`ehatrack.spec.schema.SPEC_SCHEMA`: a file
is checked key by key on load, and what :func:`save_spec` writes is checked
(and ordered) the same way, so a saved spec always loads.  A written file
starts with ``format = "ehatrack.spec"`` and its layout ``version``
(:mod:`ehatrack.fileformat`); a file without them is of version 1.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import tomli_w

from ehatrack.errors import EhatrackError
from ehatrack.fileformat import header
from ehatrack.jsonutil import to_plain
from ehatrack.readfile import read_text, regular_file
from ehatrack.spec.controller_spec import ControllerSpec
from ehatrack.spec.schema import SPEC_SCHEMA

__all__ = ["load_spec", "save_spec", "spec_text", "read_document", "SPEC_SUFFIXES", "MAX_FILE_BYTES"]

#: Spec file extensions and their formats.
SPEC_SUFFIXES = {".toml": "TOML", ".json": "JSON"}
#: Largest spec file read, bytes: a spec is a few kB; a bigger file is not one.
MAX_FILE_BYTES = 1 << 20


def _suffix(path: Path, what: str) -> str:
    ext = path.suffix.lower()
    if ext not in SPEC_SUFFIXES:
        got = f"'{path.suffix}'" if path.suffix else "no extension"
        raise EhatrackError(f"{path}: {what} files end in .toml or .json, got {got}")
    return ext


def read_document(path, what: str = "spec", max_bytes: int = MAX_FILE_BYTES) -> dict:
    """Parse a TOML or JSON file (by extension) into a dict, with one-line errors.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What the file is, for messages ("spec", "model", ...).
    max_bytes : int
        Larger files are refused (the read stops there).

    Raises
    ------
    EhatrackError
        If the file is missing, not a regular file (a folder, a FIFO, a
        device), too large (checked while reading), not UTF-8 text, not valid
        TOML/JSON, or its top level is not a table.
    """
    path = regular_file(path, what)
    ext = _suffix(path, what)
    text = read_text(path, what, max_bytes)
    try:
        if ext == ".toml":
            doc = tomllib.loads(text)
        else:
            doc = json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise EhatrackError(f"{path.name}: not valid {SPEC_SUFFIXES[ext]}: {exc}") from None
    except RecursionError:
        raise EhatrackError(f"{path.name}: nested too deeply to be a {what} file") from None
    if not isinstance(doc, dict):
        raise EhatrackError(f"{path.name}: a {what} file holds tables (a JSON object), got {type(doc).__name__}")
    return doc


def save_spec(spec: ControllerSpec, path) -> Path:
    """Write ``spec`` as TOML (``.toml``) or JSON (``.json``).

    Parameters
    ----------
    spec : ControllerSpec
        The controller.
    path : str or Path
        Destination; the extension chooses the format.

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    ext = _suffix(path, "spec")
    if path.is_dir():
        raise EhatrackError(f"{path}: is a folder; give a file name ending in .toml or .json")
    path.write_text(spec_text(spec, ext), encoding="utf-8")
    return path


def spec_text(spec: ControllerSpec, ext: str = ".toml") -> str:
    """The text :func:`save_spec` writes: ``spec`` as TOML (``ext`` ``.toml``) or JSON (``.json``)."""
    d = {**header("spec"), **SPEC_SCHEMA.dump(spec.to_dict(), f"spec {spec.name!r}")}
    if ext == ".toml":
        return tomli_w.dumps(d)
    if "info" in d:
        d["info"] = to_plain(d["info"], nonfinite="null")  # strict JSON: NaN notes become null
    return json.dumps(d, indent=2, allow_nan=False) + "\n"


def load_spec(path) -> ControllerSpec:
    """Read and check a spec written by :func:`save_spec` (or by hand).

    Parameters
    ----------
    path : str or Path
        A ``.toml`` or ``.json`` spec file.

    Raises
    ------
    EhatrackError
        Naming the file and the key for the first problem (see
        :meth:`ControllerSpec.from_dict`).
    """
    path = Path(path)
    return ControllerSpec.from_dict(read_document(path, "spec"), path.name)
