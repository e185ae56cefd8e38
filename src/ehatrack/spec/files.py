"""Spec files: a ControllerSpec as TOML or JSON (by file extension), and back.

Both directions go through :data:`ehatrack.spec.schema.SPEC_SCHEMA`: a file
is checked key by key on load, and what :func:`save_spec` writes is checked
(and ordered) the same way, so a saved spec always loads.  A written file
starts with ``format = "ehatrack.spec"`` and its layout ``version``
(:mod:`ehatrack.fileformat`); a file without them is of version 1.
"""

from __future__ import annotations

from pathlib import Path

from ehatrack.fileformat import header
from ehatrack.fileio import DOCUMENT_SUFFIXES, document_text, read_document, write_document
from ehatrack.spec.controller_spec import ControllerSpec
from ehatrack.spec.schema import SPEC_SCHEMA

__all__ = ["load_spec", "save_spec", "spec_text", "SPEC_SUFFIXES", "MAX_FILE_BYTES"]

#: Spec file extensions and their formats.
SPEC_SUFFIXES = DOCUMENT_SUFFIXES
#: Largest spec file read, bytes: a spec is a few kB; a bigger file is not one.
MAX_FILE_BYTES = 1 << 20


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
    return write_document(path, _document(spec), "spec")


def spec_text(spec: ControllerSpec, ext: str = ".toml") -> str:
    """The text :func:`save_spec` writes: ``spec`` as TOML (``ext`` ``.toml``) or JSON (``.json``)."""
    return document_text(_document(spec), ext)


def _document(spec: ControllerSpec) -> dict:
    """The file's document: the header, then the tables checked and ordered by the schema."""
    return {**header("spec"), **SPEC_SCHEMA.dump(spec.to_dict(), f"spec {spec.name!r}")}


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
    return ControllerSpec.from_dict(read_document(path, "spec", MAX_FILE_BYTES), path.name)
