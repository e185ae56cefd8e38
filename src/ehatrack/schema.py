"""File schemas: one declaration per file kind, used to load, check, save and document it.

Every file ehatrack reads (controller specs, experiment configs, twin
parameters, model files) is described once by a :class:`Schema`: its tables,
and in each table its keys with a type, a unit, an admissible range, a
default and a sentence of meaning.  The same declaration

* checks a parsed TOML/JSON document (:meth:`Schema.read`): unknown tables
  and keys are errors that name the key and the nearest valid one; booleans
  and strings are not numbers; integers beyond the range of a double, NaN and
  infinities are refused; every number is held to its range, with the unit
  and the reason for the range in the message;
* orders and re-checks a document before it is written (:meth:`Schema.dump`),
  so a saved file always loads;
* documents the format (:meth:`Schema.markdown`, :meth:`Schema.json_schema`;
  ``ehatrack schema KIND`` prints them).

Hand-written rather than pydantic: the checks are a few type tests and
comparisons, the messages must name TOML keys with their units and ranges
(pydantic's would have to be rewritten anyway), the cross-field rules
(stability, ordering) are code in either case, and this module imports in
well under a millisecond where pydantic costs about 170 ms at start-up.
Pure Python: no numpy, so the CLI can use it before anything heavy loads.
"""

from __future__ import annotations

import difflib
import json
import math
import re
from dataclasses import dataclass, field
from typing import Any

from ehatrack.errors import EhatrackError

__all__ = [
    "REQUIRED",
    "Field",
    "Table",
    "Schema",
    "nearest",
    "show",
    "key_text",
    "MAX_SAMPLES",
    "MAX_DURATION_S",
    "MAX_POINTS",
    "MAX_ENTRY_NAME",
]

# Resource limits every file kind and option shares: checked before anything is allocated.
#: Longest run, samples (about 14 h at 5 ms; its logs take about 0.6 GB).
MAX_SAMPLES = 10_000_000
#: Longest duration of a run or an experiment, s (one day).
MAX_DURATION_S = 86_400.0
#: Most set-points of a trajectory.
MAX_POINTS = 10_000
#: Longest name of an entry of a table of entries (``[controllers.NAME]``), characters.
MAX_ENTRY_NAME = 64


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: Default of a key that must be given.
REQUIRED: Any = _Required()

_KINDS = ("float", "int", "bool", "str", "choice", "floats", "strs", "matrix", "complexes", "table")
_TYPE_WORDS = {
    "float": "a number",
    "int": "an integer",
    "bool": "true or false",
    "str": "a string",
    "choice": "a string",
    "floats": "a list of numbers",
    "strs": "a list of strings",
    "matrix": "a square matrix (list of rows) or its diagonal (list of numbers)",
    "complexes": "a list of numbers or [re, im] pairs",
    "table": "a table",
}


def show(value: Any, limit: int = 40) -> str:
    """A value as a message shows it: short, and never 400 digits of an integer."""
    if isinstance(value, bool) or value is None:
        return {True: "true", False: "false", None: "null"}[value]
    if isinstance(value, int) and abs(value) >= 10**18:
        return f"an integer of {len(str(abs(value)))} digits"
    if isinstance(value, float):
        text = repr(value)  # nan, inf: as TOML writes them
    else:
        try:  # strings, lists and tables as TOML/JSON write them: "big", ["a", "b"], {"x": 1}
            text = json.dumps(value, ensure_ascii=False, default=repr).replace("NaN", "nan")
            text = text.replace("Infinity", "inf")
        except (TypeError, ValueError):
            text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


_BARE = re.compile(r"[A-Za-z0-9_-]+\Z")


def key_text(key: Any) -> str:
    """A key as TOML writes it: bare if it can be, else quoted with escapes (never a raw newline)."""
    key = str(key)
    return key if _BARE.match(key) else json.dumps(key[:40])


#: Keys an unknown-key message lists before it refers to ``ehatrack schema``.
_LISTED_KEYS = 20


def nearest(word: str, candidates) -> str | None:
    """The candidate closest to ``word`` (a likely typo), or None."""
    cands = [str(c) for c in candidates]
    same_letters = [c for c in cands if sorted(c.lower()) == sorted(str(word).lower())]
    if same_letters:  # a transposition ("kn" for "nk")
        return same_letters[0]
    hit = difflib.get_close_matches(str(word), cands, n=1, cutoff=0.6)
    if not hit:
        lowered = {c.lower(): c for c in cands}
        hit = difflib.get_close_matches(str(word).lower(), list(lowered), n=1, cutoff=0.6)
        hit = [lowered[h] for h in hit]
    return hit[0] if hit else None


def _fmt(x: float) -> str:
    if isinstance(x, int) and not isinstance(x, bool) and abs(x) < 10**18:
        return str(x)  # 4294967296, not 4.29497e+09: a wrapped integer shows as typed
    if isinstance(x, int) and abs(x) >= 10**18:
        try:
            return f"{float(x):.4g}"
        except OverflowError:
            return show(x)
    return f"{x:g}"


@dataclass(frozen=True)
class Field:
    """One key of a table.

    Attributes
    ----------
    name : str
        The key.
    kind : {"float", "int", "bool", "str", "choice", "floats", "strs", "matrix", "complexes", "table"}
        Its type: a number, an integer, a boolean, a string, one of
        ``choices``, a list of numbers, a list of strings (each one of
        ``choices`` if given), a square matrix or its diagonal, a list of
        real or complex numbers (``[re, im]`` pairs), or a sub-table
        (free-form unless ``sub`` is given).
    unit : str
        Unit of the value (or of each element), "" if none.
    doc : str
        What the key means.
    default : object
        Value when the key is left out; :data:`REQUIRED` if it must be given,
        None if leaving it out switches something off.
    lo, hi : float or None
        Admissible range (inclusive unless ``lo_open``/``hi_open``); for a
        list, of each element.
    lo_open, hi_open : bool
        Exclude the bound itself.
    choices : tuple of str
        The words a ``"choice"`` key (or each entry of a ``"strs"`` key) may take.
    min_len, max_len : int
        Length bounds of a list or string.
    reason : str
        Why the range is what it is; added to out-of-range messages.
    sub : Table or None
        Schema of a ``"table"`` key.
    default_doc : str
        The default in words where the value alone would not say it ("zeros").
    """

    name: str
    kind: str
    unit: str = ""
    doc: str = ""
    default: Any = REQUIRED
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = ()
    min_len: int = 0
    max_len: int | None = None
    reason: str = ""
    sub: Table | None = None
    default_doc: str = ""

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise ValueError(f"field {self.name}: unknown kind {self.kind!r}")

    @property
    def required(self) -> bool:
        """True if the key must be given."""
        return self.default is REQUIRED

    # --- text -----------------------------------------------------------
    def range_text(self) -> str:
        """The admissible values in words, e.g. ``"0 < x <= 60 s"``."""
        if self.kind == "choice" or (self.kind == "strs" and self.choices):
            words = " | ".join(f'"{c}"' for c in self.choices)
            return words if self.kind == "choice" else f"each {words}, {self.length_text()}"
        if self.kind == "bool":
            return "true | false"
        parts = []
        unit = f" {self.unit}" if self.unit and self.unit != "-" else ""
        if self.lo is not None and self.hi is not None:
            parts.append(
                f"{_fmt(self.lo)} {'<' if self.lo_open else '<='} x {'<' if self.hi_open else '<='} {_fmt(self.hi)}"
                + unit
            )
        elif self.lo is not None:
            parts.append(f"x {'>' if self.lo_open else '>='} {_fmt(self.lo)}{unit}")
        elif self.hi is not None:
            parts.append(f"x {'<' if self.hi_open else '<='} {_fmt(self.hi)}{unit}")
        elif self.kind in ("float", "floats"):
            parts.append("finite")
        if self.kind in ("floats", "strs", "str", "matrix", "complexes") and (self.min_len or self.max_len is not None):
            parts.append(self.length_text())
        return ", ".join(parts)

    def length_text(self) -> str:
        """The admissible length of a list or string in words."""
        what = {"str": "characters", "matrix": "rows"}.get(self.kind, "entries")
        if self.max_len is None:
            return f"at least {self.min_len} {what}"
        if self.min_len == self.max_len:
            return f"{self.min_len} {what}"
        return f"{self.min_len} to {self.max_len} {what}"

    def type_text(self) -> str:
        """The type in words for messages and documentation."""
        return _TYPE_WORDS[self.kind]

    # --- checks ---------------------------------------------------------
    def _in_range(self, x: float) -> bool:
        if self.lo is not None and (x < self.lo or (self.lo_open and x == self.lo)):
            return False
        return not (self.hi is not None and (x > self.hi or (self.hi_open and x == self.hi)))

    def _range_error(self, where: str, x: float, element: str = "") -> EhatrackError:
        unit = f" {self.unit}" if self.unit and self.unit != "-" else ""
        why = f" ({self.reason})" if self.reason else ""
        what = f"{where}{element}"
        return EhatrackError(f"{what} = {_fmt(x)}{unit} is outside the admissible range {self.range_text()}{why}")

    def _number(self, value: Any, where: str, integer: bool = False) -> float | int:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            word = "an integer" if integer else "a number"
            hint = " (write it without quotes)" if isinstance(value, str) and _looks_numeric(value) else ""
            return_unit = f" ({self.unit})" if self.unit and self.unit != "-" else ""
            raise EhatrackError(f"{where} must be {word}{return_unit}, got {show(value)}{hint}")
        if integer:
            if isinstance(value, float):
                if not (math.isfinite(value) and value == int(value)):
                    raise EhatrackError(f"{where} must be an integer, got {show(value)}")
                value = int(value)
            return value
        if isinstance(value, int):
            try:
                value = float(value)
            except OverflowError:
                raise EhatrackError(f"{where} is {show(value)}: beyond the range of a double") from None
        if not math.isfinite(value):
            raise EhatrackError(f"{where} must be a finite number, got {show(value)}")
        return value

    def check(self, value: Any, where: str) -> Any:
        """``value`` normalised (floats as float, ...) or :class:`EhatrackError` naming ``where``."""
        if value is None:
            if self.default is None:
                return None
            raise EhatrackError(f"{where} must be {self.type_text()}, got null")
        kind = self.kind
        if kind in ("float", "int"):
            x = self._number(value, where, integer=kind == "int")
            if not self._in_range(x):
                raise self._range_error(where, x)
            return x
        if kind == "bool":
            if not isinstance(value, bool):
                raise EhatrackError(f"{where} must be true or false, got {show(value)}")
            return value
        if kind in ("str", "choice"):
            if not isinstance(value, str):
                raise EhatrackError(f"{where} must be a string, got {show(value)}")
            if kind == "choice":
                if value not in self.choices:
                    near = nearest(value, self.choices)
                    hint = f" (did you mean {show(near)}?)" if near else ""
                    raise EhatrackError(
                        f"{where} must be one of {', '.join(map(show, self.choices))}; got {show(value)}{hint}"
                    )
                return value
            if len(value) < self.min_len or (self.max_len is not None and len(value) > self.max_len):
                raise EhatrackError(f"{where} must have {self.length_text()}, got {len(value)}")
            bad = [c for c in value if not c.isprintable()]
            if bad:
                raise EhatrackError(f"{where} holds a control character ({show(bad[0])}); use printable text")
            return value
        if kind == "floats":
            if isinstance(value, tuple):
                value = list(value)  # programmatic callers pass tuples
            if not isinstance(value, list):
                raise EhatrackError(f"{where} must be a list of numbers, got {show(value)}")
            if len(value) < self.min_len or (self.max_len is not None and len(value) > self.max_len):
                why = f" ({self.reason})" if self.reason else ""
                raise EhatrackError(f"{where} must have {self.length_text()}{why}; got {len(value)}")
            out = []
            for i, v in enumerate(value):
                if isinstance(v, list):
                    raise EhatrackError(f"{where} must be a flat list of numbers; entry {i} is a list")
                x = self._number(v, f"{where}[{i}]")
                if not self._in_range(x):
                    raise self._range_error(where, x, f"[{i}]")
                out.append(x)
            return out
        if kind == "strs":
            return self._check_strings(value, where)
        if kind in ("matrix", "complexes"):
            return self._check_nested(value, where)
        # table
        if not isinstance(value, dict):
            raise EhatrackError(f"{where} must be a table, got {show(value)}")
        if self.sub is not None:
            return self.sub.read(value, where)
        return value

    def _check_strings(self, value: Any, where: str) -> list:
        if isinstance(value, tuple):
            value = list(value)
        if not isinstance(value, list):
            raise EhatrackError(f"{where} must be a list of strings, got {show(value)}")
        if len(value) < self.min_len or (self.max_len is not None and len(value) > self.max_len):
            raise EhatrackError(f"{where} must have {self.length_text()}; got {len(value)}")
        for i, v in enumerate(value):
            if not isinstance(v, str):
                raise EhatrackError(f"{where}[{i}] must be a string, got {show(v)}")
            if self.choices and v not in self.choices:
                near = nearest(v, self.choices)
                hint = f" (did you mean {show(near)}?)" if near else ""
                raise EhatrackError(
                    f"{where}[{i}] must be one of {', '.join(map(show, self.choices))}; got {show(v)}{hint}"
                )
            if not v.isprintable() or not v:
                raise EhatrackError(f"{where}[{i}] must be printable text, got {show(v)}")
        return list(value)

    def _check_nested(self, value: Any, where: str) -> list:
        if not isinstance(value, (list, tuple)):
            raise EhatrackError(f"{where} must be {self.type_text()}, got {show(value)}")
        if len(value) < self.min_len or (self.max_len is not None and len(value) > self.max_len):
            raise EhatrackError(f"{where} must have {self.length_text()}; got {len(value)}")
        out: list = []
        rows = [v for v in value if isinstance(v, (list, tuple))]
        if self.kind == "matrix" and rows:
            if len(rows) != len(value) or any(len(r) != len(value) for r in rows):
                raise EhatrackError(f"{where} must be square: {len(value)} rows of {len(value)} numbers each")
            return [[self._number(x, f"{where}[{i}][{j}]") for j, x in enumerate(r)] for i, r in enumerate(rows)]
        for i, v in enumerate(value):
            if self.kind == "complexes" and isinstance(v, complex):
                if not (math.isfinite(v.real) and math.isfinite(v.imag)):
                    raise EhatrackError(f"{where}[{i}] must be finite, got {show(v)}")
                out.append(v)
            elif self.kind == "complexes" and isinstance(v, (list, tuple)):
                if len(v) != 2:
                    raise EhatrackError(f"{where}[{i}] must be a number or a pair [re, im], got {show(v)}")
                out.append(complex(self._number(v[0], f"{where}[{i}][0]"), self._number(v[1], f"{where}[{i}][1]")))
            else:
                x = self._number(v, f"{where}[{i}]")
                if not self._in_range(x):
                    raise self._range_error(where, x, f"[{i}]")
                out.append(x)
        return out


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


@dataclass(frozen=True)
class Table:
    """A table of a file (``[name]`` in TOML): its keys in the order they are written.

    Attributes
    ----------
    name : str
        Table name ("" for the top level).
    fields : tuple of Field
        The keys.
    doc : str
        What the table is for.
    required : bool
        The file must have this table.
    open : bool
        Free-form (notes): any keys, not checked.
    entries : Table or None
        A table of named entries (``[grid.NAME]``): every key is a name the
        file chooses, every value a table laid out as ``entries``.
    shorthand : str
        With ``entries``: the key of an entry that a bare value stands for
        (``NAME = "x.toml"`` for ``[controllers.NAME] spec = "x.toml"``).
    """

    name: str
    fields: tuple[Field, ...] = ()
    doc: str = ""
    required: bool = False
    open: bool = False
    style: str = "dotted"
    entries: Table | None = None
    shorthand: str = ""
    by_name: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "by_name", {f.name: f for f in self.fields})
        if self.entries is not None and self.fields:
            raise ValueError(f"table {self.name}: a table of entries has no keys of its own")

    def where(self, key: str) -> str:
        """How messages name ``key`` of this table (``law.k`` or ``[law] k``)."""
        if not self.name:
            return key
        return f"[{self.name}] {key}" if self.style == "bracket" else f"{self.name}.{key}"

    def read(self, table: Any, where: str | None = None, others: dict | None = None) -> dict:
        """Check one table; returns the given keys, normalised (defaults are not filled in).

        Parameters
        ----------
        table : dict
            The parsed table.
        where : str, optional
            How to name the table in messages.
        others : dict, optional
            Key -> the table it belongs to, for "belongs in [x]" hints.
        """
        label = where or (f"[{self.name}]" if self.name else "the file")
        if not isinstance(table, dict):
            raise EhatrackError(f"{label} must be a table, got {show(table)}")
        if self.open:
            return dict(table)
        if self.entries is not None:
            return self._read_entries(table, where if where is not None else self.name)
        out = {}
        for key, value in table.items():
            f = self.by_name.get(key)
            if f is None:
                raise EhatrackError(self._unknown(str(key), others or {}, where))
            out[key] = f.check(value, self.where(key) if where is None else f"{where}.{key}")
        for f in self.fields:
            if f.required and f.name not in out:
                raise EhatrackError(
                    f"missing key {self.where(f.name) if where is None else f'{where}.{f.name}'}"
                    f" ({f.type_text()}{', ' + f.unit if f.unit and f.unit != '-' else ''}: {f.doc})"
                )
        return out

    def _read_entries(self, table: dict, prefix: str) -> dict:
        entries = self.entries
        assert entries is not None
        out = {}
        for name, value in table.items():
            at = f"{prefix}.{key_text(name)}" if prefix else key_text(name)
            if not str(name) or len(str(name)) > MAX_ENTRY_NAME or not str(name).isprintable():
                raise EhatrackError(f"{at}: a name must be printable text of 1 to {MAX_ENTRY_NAME} characters")
            if self.shorthand and not isinstance(value, dict):
                value = {self.shorthand: value}
                at_short = f"{at}"
                f = entries.by_name[self.shorthand]
                out[name] = {self.shorthand: f.check(value[self.shorthand], at_short)}
                continue
            if not isinstance(value, dict):
                fields = ", ".join(f.name for f in entries.fields if f.required) or ", ".join(entries.by_name)
                raise EhatrackError(f"{at} must be a table ({fields} ...), got {show(value)}")
            out[name] = entries.read(value, at)
        return out

    def _unknown(self, key: str, others: dict, where: str | None) -> str:
        label = self.where(key_text(key)) if where is None else f"{where}.{key_text(key)}"
        home = others.get(key)
        if home is not None and home != self.name:
            return (
                f"key {key} belongs in [{home}], not in [{self.name}]"
                if self.name
                else (f"key {key} belongs in [{home}]")
            )
        near = nearest(key, self.by_name)
        if near:
            hint = self.where(near) if where is None else f"{where}.{near}"
            return f"unknown key {label} (did you mean {hint}?)"
        names = list(self.by_name)
        if len(names) > _LISTED_KEYS:  # a long table: the message stays one readable line
            shown = ", ".join(names[:_LISTED_KEYS])
            return f"unknown key {label} (valid keys: {shown}, ... {len(names)} in all: see `ehatrack schema`)"
        valid = ", ".join(names) or "none"
        return f"unknown key {label} (valid keys: {valid})"

    def value(self, given: dict, key: str) -> Any:
        """The given value of ``key``, or its default."""
        if key in given:
            return given[key]
        d = self.by_name[key].default
        return None if d is REQUIRED else d


@dataclass(frozen=True)
class Schema:
    """The layout of one file kind: top-level keys and tables.

    Attributes
    ----------
    kind : str
        What the file is, for messages and documentation ("controller spec").
    tables : tuple of Table
        The tables, in the order files are written.
    top : Table
        Keys at the top level (outside any table).
    doc : str
        A paragraph about the file kind.
    """

    kind: str
    tables: tuple[Table, ...]
    top: Table = Table("")
    doc: str = ""

    @property
    def table_names(self) -> tuple[str, ...]:
        """Names of the tables."""
        return tuple(t.name for t in self.tables)

    def table(self, name: str) -> Table:
        """The table called ``name``."""
        for t in self.tables:
            if t.name == name:
                return t
        raise KeyError(name)

    def _homes(self) -> dict:
        homes: dict = {}
        for t in self.tables:
            for f in t.fields:
                homes.setdefault(f.name, t.name)
        return homes

    def read(self, doc: Any, source: str) -> dict:
        """Check a parsed document: ``{table: {key: value}}`` plus the top-level keys.

        Raises
        ------
        EhatrackError
            ``"<source>: <what is wrong>"`` for the first problem found.
        """
        try:
            return self._read(doc)
        except EhatrackError as exc:
            raise EhatrackError(f"{source}: {exc}") from None

    def _read(self, doc: Any) -> dict:
        if not isinstance(doc, dict):
            raise EhatrackError(
                f"a {self.kind} must be a document of tables ({', '.join(f'[{n}]' for n in self.table_names)}), "
                f"got {show(doc)}"
            )
        homes = self._homes()
        names = self.table_names
        out: dict = {}
        top_given = {}
        for key, value in doc.items():
            if key in names:
                t = self.table(key)
                out[key] = t.read(value, others=homes)
                continue
            if key in self.top.by_name:
                top_given[key] = value
                continue
            if key in homes and not isinstance(value, dict):
                raise EhatrackError(f"key {key} belongs in [{homes[key]}]")
            near = nearest(key, [*names, *self.top.by_name])
            if isinstance(value, dict) or not self.top.fields:
                hint = f" (did you mean [{near}]?)" if near in names else ""
                valid = ", ".join(f"[{n}]" for n in names)
                raise EhatrackError(f"unknown table [{key_text(key)}]{hint or f' (valid tables: {valid})'}")
            hint = f" (did you mean {near}?)" if near else ""
            raise EhatrackError(f"unknown key {key_text(key)}{hint}")
        if self.top.fields:
            out.update(self.top.read(top_given))
        for t in self.tables:
            if t.required and t.name not in out:
                raise EhatrackError(f"missing table [{t.name}] ({t.doc})")
        return out

    def dump(self, doc: dict, source: str = "") -> dict:
        """``doc`` checked by :meth:`read` and ordered as the schema declares (for writing files)."""
        self.read(doc, source or f"the {self.kind} to write")
        ordered: dict = {k: doc[k] for k in self.top.by_name if k in doc}
        for t in self.tables:
            if t.name in doc:
                tab = doc[t.name]
                ordered[t.name] = dict(tab) if t.open else {f.name: tab[f.name] for f in t.fields if f.name in tab}
        return ordered

    # --- documentation ------------------------------------------------------
    def markdown(self) -> str:
        """The format as markdown: one table of keys per file table."""
        lines = [f"## {self.kind}", ""]
        if self.doc:
            lines += [self.doc, ""]
        groups = ([self.top] if self.top.fields else []) + list(self.tables)
        for t in groups:
            title = f"[{t.name}]" if t.name else "top level"
            lines += _markdown_table(t, title, t.required)
        return "\n".join(lines)

    def json_schema(self) -> dict:
        """JSON Schema (draft 2020-12) of the format, for editors that check TOML/JSON as you type."""

        def prop(f: Field) -> dict:
            p: dict = {"description": f.doc + (f" [{f.unit}]" if f.unit and f.unit != "-" else "")}
            num: dict = {}
            if f.lo is not None:
                num["exclusiveMinimum" if f.lo_open else "minimum"] = f.lo
            if f.hi is not None:
                num["exclusiveMaximum" if f.hi_open else "maximum"] = f.hi
            if f.kind == "float":
                p.update(type="number", **num)
            elif f.kind == "int":
                p.update(type="integer", **num)
            elif f.kind == "bool":
                p["type"] = "boolean"
            elif f.kind == "choice":
                p["enum"] = list(f.choices)
            elif f.kind == "str":
                p["type"] = "string"
                if f.max_len is not None:
                    p["maxLength"] = f.max_len
            elif f.kind == "floats":
                p.update(type="array", items={"type": "number", **num}, minItems=f.min_len)
                if f.max_len is not None:
                    p["maxItems"] = f.max_len
            elif f.kind == "strs":
                item = {"enum": list(f.choices)} if f.choices else {"type": "string"}
                p.update(type="array", items=item, minItems=f.min_len)
                if f.max_len is not None:
                    p["maxItems"] = f.max_len
            elif f.kind in ("matrix", "complexes"):
                inner = {"type": "array", "items": {"type": "number"}}
                p.update(type="array", items={"anyOf": [{"type": "number"}, inner]}, minItems=f.min_len)
                if f.max_len is not None:
                    p["maxItems"] = f.max_len
            else:
                p["type"] = "object"
                if f.sub is not None:
                    p.update(table(f.sub))
            if not f.required and f.default is not None:
                p["default"] = f.default
            return p

        def table(t: Table) -> dict:
            if t.open:
                return {"type": "object"}
            if t.entries is not None:
                entry = table(t.entries)
                if t.shorthand:
                    entry = {"anyOf": [prop(t.entries.by_name[t.shorthand]), entry]}
                return {"type": "object", "additionalProperties": entry}
            return {
                "type": "object",
                "additionalProperties": False,
                "properties": {f.name: prop(f) for f in t.fields},
                "required": [f.name for f in t.fields if f.required],
            }

        root = table(self.top)
        root["$schema"] = "https://json-schema.org/draft/2020-12/schema"
        root["title"] = f"ehatrack {self.kind}"
        for t in self.tables:
            root["properties"][t.name] = {**table(t), "description": t.doc}
        root["required"] = root["required"] + [t.name for t in self.tables if t.required]
        return root


def _markdown_table(t: Table, title: str, required: bool = False) -> list[str]:
    """One table of the format as markdown, followed by its sub-tables and entries."""
    req = " (required)" if required else ""
    if t.entries is not None:
        name = f"{title[:-1]}.NAME]"
        short = f" `NAME = value` is short for `{name} {t.shorthand} = value`." if t.shorthand else ""
        doc = (t.doc + "; one" if t.doc else "One") + " table per NAME (any number)." + short
        body = _markdown_table(t.entries, name)
        return [f"### `{name}`{req} — {doc}", "", *body[2:]]
    lines = [f"### `{title}`{req}" + (f" — {t.doc}" if t.doc else ""), ""]
    if t.open:
        return [*lines, "Free-form: any keys (not used at run time).", ""]
    lines.append("| key | type | unit | admissible | default | meaning |")
    lines.append("|---|---|---|---|---|---|")
    subs = []
    for f in t.fields:
        if f.required:
            default = "required"
        elif f.default_doc:
            default = f.default_doc
        elif f.default is None:
            default = "off"
        else:
            default = f"`{_toml(f.default)}`"
        doc = f.doc + (f" ({f.reason})" if f.reason else "")
        if f.sub is not None:
            doc += " (below)"
            subs.append(f)
        cells = [f"`{f.name}`", f.type_text(), f.unit or "-", f.range_text() or "-", default, doc]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    lines.append("")
    for f in subs:
        assert f.sub is not None
        lines += _markdown_table(f.sub, f"{title[:-1]}.{f.name}]")
    return lines


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)
