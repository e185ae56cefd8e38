"""Config structs the C library declares once (``csrc/include/eha/fields.h``), read from it.

A C config struct (``eha_rt_config_t``, ``eha_comedi_config_t``, ...) is an
X-macro list of fields with their type, range, default, unit, meaning and the
place a file sets them.  The library exports the list as a table of
``eha_field_t``; this module reads it, and from it builds

* the ctypes mirror of the struct (:func:`structure`, offsets checked against C),
* a filled struct whose every value was checked against its range *before* it
  was converted to a C type (:func:`fill`: ``4294967296`` for a C ``int`` is
  refused, not wrapped to 0),
* :class:`ehatrack.schema.Field` declarations of the file keys that set them
  (:func:`schema_field`), so a file's schema and the C checks are one list.

Messages of the C checks name fields as ``{name}``; :func:`c_message` puts the
caller's names there.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass
from functools import cache
from typing import Any

from ehatrack.errors import EhatrackError
from ehatrack.schema import Field

__all__ = ["CField", "fields", "structure", "fill", "schema_field", "c_message"]

_KINDS = ("double", "int", "bool", "u64", "str")
_CTYPES: dict[str, Any] = {"double": ctypes.c_double, "int": ctypes.c_int, "bool": ctypes.c_int, "u64": ctypes.c_uint64}
#: The C types' own ranges: a value outside is refused whatever the declared range says.
_TYPE_RANGE = {"int": (-(2**31), 2**31 - 1), "bool": (0, 1), "u64": (0, 2**64 - 1)}


class _EhaField(ctypes.Structure):
    """Mirror of ``eha_field_t`` (eha/fields.h)."""

    _fields_ = [
        ("name", ctypes.c_char_p),
        ("kind", ctypes.c_int),
        ("offset", ctypes.c_size_t),
        ("count", ctypes.c_int),
        ("lo", ctypes.c_double),
        ("hi", ctypes.c_double),
        ("flags", ctypes.c_uint),
        ("default", ctypes.c_double),
        ("unit", ctypes.c_char_p),
        ("file_key", ctypes.c_char_p),
        ("file_unit", ctypes.c_char_p),
        ("file_scale", ctypes.c_double),
        ("doc", ctypes.c_char_p),
        ("why", ctypes.c_char_p),
    ]


@dataclass(frozen=True)
class CField:
    """One field of a C config struct, as the library declares it.

    Attributes
    ----------
    name : str
        The member (and ``eharun``'s key).
    kind : {"double", "int", "bool", "u64", "str"}
        Its C type.
    offset, count : int
        Byte offset in the struct; elements (or a string's capacity).
    lo, hi : float
        Admissible range, inclusive, in ``unit``.
    required : bool
        ``eharun`` needs it given.
    default : float
        Value when not given; NaN: derived by the caller.
    unit, doc, why : str
        Unit, meaning, reason for the range.
    file_key : str
        Where a file sets it (``"watchdog.samples"``), "" if nowhere.
    file_unit : str
        The file's unit; ``file value * file_scale`` is the C value.
    file_scale : float
        See ``file_unit``.
    """

    name: str
    kind: str
    offset: int
    count: int
    lo: float
    hi: float
    required: bool
    default: float
    unit: str
    file_key: str
    file_unit: str
    file_scale: float
    doc: str
    why: str


def _text(b: bytes | None) -> str:
    return b.decode() if b else ""


@cache
def fields(so: ctypes.CDLL, symbol: str) -> tuple[CField, ...]:
    """The fields a library function ``const eha_field_t *symbol(size_t *n)`` exports (``so``: the library)."""
    if so.eha_sizeof_field() != ctypes.sizeof(_EhaField):
        raise EhatrackError("the C runtime does not match this ehatrack version (eha_field_t layout); reinstall")
    fn = getattr(so, symbol)
    fn.restype = ctypes.POINTER(_EhaField)
    fn.argtypes = [ctypes.POINTER(ctypes.c_size_t)]
    n = ctypes.c_size_t()
    table = fn(ctypes.byref(n))
    out = []
    for i in range(n.value):
        f = table[i]
        out.append(
            CField(
                _text(f.name),
                _KINDS[f.kind],
                int(f.offset),
                int(f.count),
                float(f.lo),
                float(f.hi),
                bool(f.flags & 1),
                float(f.default),
                _text(f.unit),
                _text(f.file_key),
                _text(f.file_unit),
                float(f.file_scale),
                _text(f.doc),
                _text(f.why),
            )
        )
    return tuple(out)


def structure(name: str, cfields: tuple[CField, ...], size: int) -> type[ctypes.Structure]:
    """A ctypes mirror of the struct, its offsets and size checked against the library's.

    Parameters
    ----------
    name : str
        The C struct's name (for messages).
    cfields : tuple of CField
        Its fields, from :func:`fields`.
    size : int
        The library's ``sizeof`` of the struct, bytes.
    """

    def ctype(f: CField):
        if f.kind == "str":
            return ctypes.c_char * f.count
        t = _CTYPES[f.kind]
        return t * f.count if f.count > 1 else t

    cls = type(name, (ctypes.Structure,), {"_fields_": [(f.name, ctype(f)) for f in cfields]})
    for f in cfields:
        if getattr(cls, f.name).offset != f.offset:
            raise EhatrackError(f"the C runtime does not match this ehatrack version ({name}.{f.name}); reinstall")
    if ctypes.sizeof(cls) != size:
        raise EhatrackError(f"the C runtime does not match this ehatrack version ({name} size); reinstall")
    cls.__doc__ = f"Mirror of the C struct {name}, generated from the library's declaration of its fields."
    return cls


def _check(f: CField, value, where: str):
    if f.kind == "str":
        if not isinstance(value, (str, bytes)):
            raise EhatrackError(f"{where} must be a string, got {value!r}")
        raw = value.encode() if isinstance(value, str) else value
        if len(raw) >= f.count or any(c < 0x20 or c == 0x7F for c in raw):
            raise EhatrackError(f"{where} must be printable text of at most {f.count - 1} bytes")
        return raw
    if isinstance(value, bool) and f.kind != "bool":
        raise EhatrackError(f"{where} must be a number, got {value!r}")
    if f.kind in _TYPE_RANGE:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int):
            raise EhatrackError(f"{where} must be an integer, got {value!r}")
        lo, hi = _TYPE_RANGE[f.kind]
        if not lo <= value <= hi:
            raise EhatrackError(f"{where} = {value} does not fit the C type of {f.name} ({f.kind})")
    elif not isinstance(value, (int, float)):
        raise EhatrackError(f"{where} must be a number, got {value!r}")
    if not (f.lo <= value <= f.hi):  # NaN fails too
        unit = f" {f.unit}" if f.unit else ""
        why = f" ({f.why})" if f.why else ""
        raise EhatrackError(
            f"{where} = {value:g}{unit} is outside the admissible range {f.lo:g} <= x <= {f.hi:g}{unit}{why}"
        )
    return value


def fill(struct_type: type[ctypes.Structure], cfields: tuple[CField, ...], values: dict, names=None):
    """A ``struct_type`` holding ``values`` (field name -> value), each checked before the C conversion.

    Parameters
    ----------
    struct_type : ctypes.Structure subclass
        From :func:`structure`.
    cfields : tuple of CField
        Its fields.
    values : dict
        Values by field name; fields left out keep their declared default (0 if none).
    names : callable, optional
        Field name -> how messages name it (a file's key); the field name if None.

    Raises
    ------
    EhatrackError
        For an unknown name, a wrong type, an integer the C type cannot hold, or
        a value outside the declared range.
    """
    by_name = {f.name: f for f in cfields}
    unknown = set(values) - set(by_name)
    if unknown:
        raise EhatrackError(f"unknown field(s) of {struct_type.__name__}: {', '.join(sorted(unknown))}")
    s = struct_type()
    for f in cfields:
        if f.name in values:
            v = _check(f, values[f.name], names(f.name) if names else f.name)
        elif f.kind != "str" and not math.isnan(f.default):
            v = int(f.default) if f.kind in _TYPE_RANGE else f.default
        else:
            continue
        setattr(s, f.name, v)
    return s


def schema_field(f: CField, default=None, default_doc: str = "") -> Field:
    """The :class:`ehatrack.schema.Field` of the file key that sets ``f`` (in the file's unit).

    Parameters
    ----------
    f : CField
        A field with a ``file_key``.
    default : object, optional
        The file's default when the C one is NaN (derived by the loader).
    default_doc : str
        The default in words, for such a derived default.
    """
    key = f.file_key.split(".", 1)[1]
    scale = f.file_scale

    def in_file_unit(x: float) -> float:
        return x if scale == 1.0 else float(f"{x / scale:.12g}")  # 1e-5 s is 0.01 ms, not 0.010000000000000002

    if f.kind == "bool":
        return Field(key, "bool", "", f.doc, bool(f.default))
    kind = "int" if f.kind in _TYPE_RANGE else "float"
    if math.isnan(f.default):
        d = default
    else:
        d = in_file_unit(f.default)
        d = round(d) if kind == "int" else d
    lo, hi = in_file_unit(f.lo), in_file_unit(f.hi)
    if kind == "int":
        lo, hi = int(lo), int(hi)
    return Field(key, kind, f.file_unit or "-", f.doc, d, lo, hi, reason=f.why, default_doc=default_doc)


def c_message(text: str, names) -> str:
    """A C check's message ``text`` with its ``{name}`` placeholders replaced by ``names(name)``."""
    import re

    return re.sub(r"\{(\w+)\}", lambda m: names(m.group(1)), text)
