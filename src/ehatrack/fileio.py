"""Documents in files: TOML or JSON by extension, read and written one way, files written whole.

* :func:`read_document` parses a TOML or JSON file a user names (through
  :mod:`ehatrack.readfile`: regular files only, size capped) into a dict, with
  one-line errors; every loader of specs, models, configs and campaigns uses it.
* :func:`document_text` and :func:`write_document` write a dict as TOML or
  strict JSON (non-finite numbers become null; TOML keeps them), chosen by the
  extension, so a spec, a model file or a report's JSON is saved the same way.
* :func:`write_atomic` writes any text through a temporary file and a rename:
  a reader never sees half a file, a crash leaves the old one.
"""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path

import tomli_w

from ehatrack.errors import EhatrackError
from ehatrack.jsonutil import dumps, to_plain
from ehatrack.readfile import read_text, regular_file

__all__ = [
    "DOCUMENT_SUFFIXES",
    "MAX_DOCUMENT_BYTES",
    "suffix",
    "read_document",
    "document_text",
    "write_document",
    "write_atomic",
]

#: Document file extensions and their formats.
DOCUMENT_SUFFIXES = {".toml": "TOML", ".json": "JSON"}
#: Largest document read by default, bytes: specs and configs are a few kB.
MAX_DOCUMENT_BYTES = 1 << 20


def suffix(path: Path, what: str) -> str:
    """The lower-case extension of a document file, or a one-line error naming the two it may have."""
    ext = path.suffix.lower()
    if ext not in DOCUMENT_SUFFIXES:
        got = f"'{path.suffix}'" if path.suffix else "no extension"
        raise EhatrackError(f"{path}: a {what} file must end in .toml or .json, got {got}")
    return ext


def read_document(path, what: str = "spec", max_bytes: int = MAX_DOCUMENT_BYTES) -> dict:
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
    ext = suffix(path, what)
    text = read_text(path, what, max_bytes)
    try:
        doc = tomllib.loads(text) if ext == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise EhatrackError(f"{path.name}: not valid {DOCUMENT_SUFFIXES[ext]}: {exc}") from None
    except RecursionError:
        raise EhatrackError(f"{path.name}: nested too deeply to be a {what} file") from None
    if not isinstance(doc, dict):
        raise EhatrackError(f"{path.name}: a {what} file holds tables (a JSON object), got {type(doc).__name__}")
    return doc


def document_text(doc: dict, ext: str) -> str:
    """``doc`` as TOML (``ext`` ``.toml``; NaN and infinities kept) or strict JSON (``.json``; they become null)."""
    if ext == ".toml":
        return tomli_w.dumps(to_plain(doc, nonfinite="keep"))
    return dumps(doc) + "\n"


def write_document(path, doc: dict, what: str = "document") -> Path:
    """Write ``doc`` as TOML or JSON, chosen by the extension of ``path``, atomically.

    Parameters
    ----------
    path : str or Path
        Destination, ending in ``.toml`` or ``.json``; its folder is created.
    doc : dict
        The document (numpy values allowed).
    what : str
        What the file is, for messages.

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    ext = suffix(path, what)
    if path.is_dir():
        raise EhatrackError(f"{path}: is a folder; give a file name ending in .toml or .json")
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_atomic(path, document_text(doc, ext))


def write_atomic(path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file beside it and a rename.

    Parameters
    ----------
    path : str or Path
        Destination.
    text : str
        The whole content (UTF-8).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path
