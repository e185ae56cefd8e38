"""What a file says it is: the file kinds, their format names and versions, and reading older ones.

A file may start with ``format = "ehatrack.<kind>"`` and ``version = N``.  The
format name is the name of the file kind, never a module path, so moving code
cannot orphan a user's files; the files ehatrack writes (specs, model files,
twin parameter files) always carry both keys, and hand-written ones may.

Each kind lists every layout it has had (:attr:`FileKind.layouts`, oldest
first) and the other names earlier releases wrote for it
(:attr:`FileKind.aliases`).  :func:`read_header` accepts all of them: a file in
an older layout is upgraded in memory by its loader, never rewritten, and a
:class:`FileNote` warning says what was read and how (the command line prints
it as one ``note:`` line).  ``tests/corpus/released/`` keeps a file of each kind
from each layout, and a test loads them all.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

from ehatrack.errors import EhatrackError
from ehatrack.schema import show

__all__ = ["FileKind", "FileNote", "KINDS", "what_file", "read_header", "header", "note"]


class FileNote(UserWarning):
    """A file was read in an older layout (or under an older name) and upgraded in memory."""


@dataclass(frozen=True)
class FileKind:
    """One kind of file ehatrack reads.

    Attributes
    ----------
    key : str
        Short name (``ehatrack schema KEY``).
    what : str
        The kind in words, with its article, as messages name it ("a model file").
    layouts : tuple of str
        What each version holds, oldest first: version ``i + 1`` is ``layouts[i]``.
    aliases : dict
        Format names earlier releases wrote for this kind (same layout as a
        version) -> when they did, as a note says it.
    """

    key: str
    what: str
    layouts: tuple[str, ...]
    aliases: dict[str, str] = field(default_factory=dict)

    @property
    def name(self) -> str:
        """The format name (``format = ...``): ``"ehatrack.<key>"``."""
        return f"ehatrack.{self.key}"

    @property
    def version(self) -> int:
        """The layout this release writes."""
        return len(self.layouts)


#: Every file kind, by key.  A new layout is a new entry at the end of ``layouts``
#: (and an upgrade in the kind's loader); a format name is never renamed.
KINDS: dict[str, FileKind] = {
    k.key: k
    for k in (
        FileKind(
            "spec",
            "a controller spec",
            (
                "[controller] [model] [observer] [law] [feedforward] [pid] [limits] [info]; "
                "since the disturbance observer also observer.disturbance, since the compensation "
                "blocks also [compensation] and [ilc] (all optional, so every file of this version loads)",
            ),
        ),
        FileKind(
            "model",
            "a model file",
            ("[model] b, a, nk, ts, name and an informational [identification]",),
            aliases={
                "ehatrack.model.discrete": "the name from the package's reorganisation by stage until "
                "file kinds were named",
            },
        ),
        FileKind("twin", "a twin parameter file", ("[timing] [valve] [supply] [cylinder] [load] [sensor]",)),
        FileKind("experiment", "an experiment config", ("[model] [plant] [design] [limits] [trajectory] ...",)),
        FileKind("campaign", "a campaign file", ("[campaign], the experiment tables, [controllers] [grid] ...",)),
        FileKind("rig", "a rig file", ("[plant] [watchdog] [safe] [frozen] [scheduling] [comedi] [inject]",)),
    )
}


#: Tables that mark each file kind without a ``format`` key: a file given in the wrong
#: place is named for what it is.
_MARKS = (
    ("spec", {"controller", "law", "observer"}),
    ("campaign", {"campaign", "grid", "random", "trajectories", "tune"}),
    ("experiment", {"plant", "trajectory", "design", "metrics"}),
    ("twin", {"timing", "valve", "supply", "cylinder", "load", "sensor"}),
)


def _named(fmt: Any) -> FileKind | None:
    for k in KINDS.values():
        if isinstance(fmt, str) and (fmt == k.name or fmt in k.aliases):
            return k
    return None


def what_file(doc: Any) -> FileKind | None:
    """The kind a parsed document is: the one its ``format`` names, else the one its tables mark."""
    if not isinstance(doc, dict):
        return None
    named = _named(doc.get("format"))
    if named is not None:
        return named
    m = doc.get("model", doc)
    if isinstance(m, dict) and {"b", "a", "nk"} <= set(m):
        return KINDS["model"]
    for key, tables in _MARKS:
        if tables & set(doc):
            return KINDS[key]
    return None


def header(key: str) -> dict:
    """``{"format": ..., "version": ...}`` that a writer of kind ``key`` puts first."""
    k = KINDS[key]
    return {"format": k.name, "version": k.version}


def note(text: str) -> None:
    """Say (as a :class:`FileNote` warning) that a file was read in an older form."""
    warnings.warn(FileNote(text), stacklevel=3)


def read_header(
    doc: Any, key: str, source: str, also: tuple[str, ...] = (), hint: str = "", default_version: int = 1
) -> tuple[int, Any]:
    """Check that ``doc`` is of kind ``key`` and its ``format`` and ``version``; return the version and the rest.

    Parameters
    ----------
    doc : dict
        The parsed file.
    key : str
        The kind its loader reads (a key of :data:`KINDS`).
    source : str
        The file's name, for messages.
    also : tuple of str
        Other kinds whose tables this kind shares (a campaign holds an
        experiment's tables): a file that looks like one of them is read too.
    hint : str
        Added to the "this is another kind of file" message (where such files come from).
    default_version : int
        The version of a file without a ``version`` key.

    Returns
    -------
    version : int
        The file's layout version (1 .. the kind's current version).
    body : dict
        ``doc`` without the two keys.

    Raises
    ------
    EhatrackError
        If the file is of another kind, its ``format`` names no kind, or its
        ``version`` is not a whole number from 1 to the current version (a
        newer file says so).
    """
    kind = KINDS[key]
    if not isinstance(doc, dict):
        return default_version, doc  # the kind's schema says what a file must be
    fmt = doc.get("format")
    if fmt is not None and _named(fmt) is None:
        raise EhatrackError(
            f"{source}: format {show(fmt)} is no file kind ehatrack knows ({kind.what} says {show(kind.name)})"
        )
    other = what_file(doc)
    if other is not None and other is not kind and other.key not in also:
        raise EhatrackError(f"{source}: this is {other.what}, not {kind.what}{hint}")
    if fmt in kind.aliases:
        note(f"{source}: read as {show(kind.name)}: {show(fmt)} is {kind.aliases[fmt]} (the file is not changed)")
    version = doc.get("version", default_version)
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise EhatrackError(f"{source}: version must be a whole number from 1, got {show(version)}")
    if version > kind.version:
        raise EhatrackError(
            f"{source}: {kind.what} of version {show(version)}, written by a newer ehatrack "
            f"(this one reads versions 1 to {kind.version}): upgrade ehatrack to read it"
        )
    return version, {k: v for k, v in doc.items() if k not in ("format", "version")}
