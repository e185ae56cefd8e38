"""A ControllerSpec as a C header for deployment on a target.

The header defines one ``static const eha_controller_config_t`` with C99
designated initialisers; on the target::

    #include "eha/control/controller.h"
    #include "dsmc_config.h"
    static eha_controller_t ctl;
    eha_controller_init(&ctl, &EHA_CONFIG_DSMC);

Safe by construction: the spec's name reaches the text only through a
whitelist of characters (so it cannot close the comment it sits in), and the
symbol must be a C identifier that is not a keyword, not reserved and not a
name the included headers (``<math.h>``, the runtime's own) already use;
the header compiles under ``-std=c99 -Wall -Wextra -Werror -pedantic``.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ehatrack import __version__
from ehatrack.errors import EhatrackError
from ehatrack.spec.controller_spec import ControllerSpec
from ehatrack.spec.numbers import CONFIG_FIELDS, config_numbers

__all__ = ["spec_to_c_header", "check_symbol", "default_symbol", "comment_text", "C_KEYWORDS", "MAX_SYMBOL"]

#: Longest symbol: C99 guarantees 63 significant characters of an internal identifier.
MAX_SYMBOL = 63

#: Keywords of C89 to C23 (and the words C23 made keywords).
C_KEYWORDS = frozenset(
    [
        "auto",
        "break",
        "case",
        "char",
        "const",
        "continue",
        "default",
        "do",
        "double",
        "else",
        "enum",
        "extern",
        "float",
        "for",
        "goto",
        "if",
        "inline",
        "int",
        "long",
        "register",
        "restrict",
        "return",
        "short",
        "signed",
        "sizeof",
        "static",
        "struct",
        "switch",
        "typedef",
        "union",
        "unsigned",
        "void",
        "volatile",
        "while",
        "_Bool",
        "_Complex",
        "_Imaginary",
        "_Alignas",
        "_Alignof",
        "_Atomic",
        "_Generic",
        "_Noreturn",
        "_Static_assert",
        "_Thread_local",
        "_BitInt",
        "_Decimal32",
        "_Decimal64",
        "_Decimal128",
        "alignas",
        "alignof",
        "bool",
        "constexpr",
        "false",
        "nullptr",
        "static_assert",
        "thread_local",
        "true",
        "typeof",
        "typeof_unqual",
    ]
)

_MATH_FUNCTIONS = [
    "acos",
    "acosh",
    "asin",
    "asinh",
    "atan",
    "atan2",
    "atanh",
    "cbrt",
    "ceil",
    "copysign",
    "cos",
    "cosh",
    "drem",
    "erf",
    "erfc",
    "exp",
    "exp2",
    "expm1",
    "fabs",
    "fdim",
    "finite",
    "floor",
    "fma",
    "fmax",
    "fmin",
    "fmod",
    "frexp",
    "gamma",
    "hypot",
    "ilogb",
    "isinf",
    "isnan",
    "j0",
    "j1",
    "jn",
    "ldexp",
    "lgamma",
    "llrint",
    "llround",
    "log",
    "log10",
    "log1p",
    "log2",
    "logb",
    "lrint",
    "lround",
    "modf",
    "nan",
    "nearbyint",
    "nextafter",
    "nexttoward",
    "pow",
    "remainder",
    "remquo",
    "rint",
    "round",
    "scalb",
    "scalbln",
    "scalbn",
    "significand",
    "sin",
    "sinh",
    "sqrt",
    "tan",
    "tanh",
    "tgamma",
    "trunc",
    "y0",
    "y1",
    "yn",
]
#: Names that ``<math.h>``, ``<stddef.h>`` and the compiler already define (glibc, gcc; checked by a test).
LIBRARY_NAMES = frozenset(
    [f + s for f in _MATH_FUNCTIONS for s in ("", "f", "l")]
    + [
        "lgamma_r",
        "lgammaf_r",
        "lgammal_r",
        "fpclassify",
        "isfinite",
        "isgreater",
        "isgreaterequal",
        "isless",
        "islessequal",
        "islessgreater",
        "isnormal",
        "isunordered",
        "signbit",
        "double_t",
        "float_t",
        "math_errhandling",
        "signgam",
        "max_align_t",
        "ptrdiff_t",
        "size_t",
        "wchar_t",
        "NULL",
        "offsetof",
        "linux",
        "unix",
        "INFINITY",
        "NAN",
        "HUGE_VAL",
        "HUGE_VALF",
        "HUGE_VALL",
    ]
)
_RESERVED_PREFIXES = ("FP_", "MATH_ERR", "M_")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_SUFFIXES = ("_H", "_PREVIEW", "_TS")


def _name_problem(name: str) -> str | None:
    if not _IDENT.match(name):
        return "is not a C identifier (ASCII letters, digits and _, not starting with a digit)"
    if len(name) > MAX_SYMBOL:
        return f"is {len(name)} characters long; C guarantees {MAX_SYMBOL}"
    if name in C_KEYWORDS:
        return "is a C keyword"
    if name.startswith("_"):
        return "starts with an underscore (reserved for the compiler and C library)"
    if name in LIBRARY_NAMES or name.startswith(_RESERVED_PREFIXES) or name.endswith("_t"):
        return "is already used by the C library headers (<math.h>, <stddef.h>) or reserved by POSIX"
    upper = name.upper()
    if (upper.startswith("EHA_") and not upper.startswith("EHA_CONFIG_")) or upper == "EHA":
        return "clashes with the runtime's own names (EHA_*, eha_*); EHA_CONFIG_* is free"
    return None


def check_symbol(symbol: str) -> str:
    """``symbol`` if it can name the constant (and its ``_H``, ``_PREVIEW``, ``_TS`` macros).

    Raises
    ------
    EhatrackError
        If it is not a C identifier, is a keyword, reserved, too long or
        already defined by the headers the generated file includes.
    """
    if not isinstance(symbol, str):
        raise EhatrackError(f"the C symbol must be a string, got {symbol!r}")
    problem = _name_problem(symbol)
    if problem:
        raise EhatrackError(f"C symbol {symbol[:70]!r} {problem}")
    for suffix in _SUFFIXES:
        problem = _name_problem(symbol + suffix)
        if problem:
            raise EhatrackError(f"C symbol {symbol!r}: the macro {symbol + suffix} it defines {problem}")
    return symbol


def default_symbol(name: str) -> str:
    """``EHA_CONFIG_<NAME>``: the spec's name upper-cased, every other character an underscore."""
    body = re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_").upper() or "CONTROLLER"
    return check_symbol(("EHA_CONFIG_" + body)[: MAX_SYMBOL - len("_PREVIEW")].rstrip("_"))


def comment_text(name: str) -> str:
    """The spec's name as it may appear inside a C comment: letters, digits and ``space _ - . , + ( ) #``."""
    return re.sub(r"[^A-Za-z0-9 _\-.,+()#]", "_", name)[:64]


def _c_double(x: float) -> str:
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    if not math.isfinite(x):
        raise EhatrackError("a spec number is not finite: it cannot be written as C")
    return repr(float(x))


def _c_array(values, n: int) -> str:
    vals = [_c_double(v) for v in list(values)[:n]]
    return "{" + ", ".join(vals) + "}"


def spec_to_c_header(spec: ControllerSpec, symbol: str | None = None) -> str:
    """C header text defining the runtime configuration of ``spec``.

    Parameters
    ----------
    spec : ControllerSpec
        The controller.
    symbol : str, optional
        Name of the constant; ``EHA_CONFIG_<NAME>`` by default.  Checked by
        :func:`check_symbol`.

    Raises
    ------
    EhatrackError
        For a symbol that is not a usable C name.
    """
    if not isinstance(spec, ControllerSpec):
        raise EhatrackError("spec_to_c_header needs a ControllerSpec")
    name = default_symbol(spec.name) if symbol is None else check_symbol(symbol)
    numbers = config_numbers(spec)
    guard = name + "_H"
    fields = []
    for key in CONFIG_FIELDS:
        if key not in numbers:
            continue  # designated initialisers leave the rest zero
        value = numbers[key]
        if isinstance(value, np.ndarray):
            fields.append((key, _c_array(value, value.size)))
        elif isinstance(value, int):
            fields.append((key, str(value)))
        else:
            fields.append((key, _c_double(value)))
    body = ",\n".join(f"    .{k} = {v}" for k, v in fields)
    return (
        f"/* Generated by ehatrack {__version__} from controller spec '{comment_text(spec.name)}'"
        f" ({spec.kind}, Ts = {spec.ts!r} s). Do not edit. */\n"
        f'#ifndef {guard}\n#define {guard}\n\n#include <math.h>\n\n#include "eha/control/controller.h"\n\n'
        f"/** Reference preview the controller needs, samples. */\n"
        f"#define {name}_PREVIEW {int(spec.preview)}\n"
        f"/** Sample time, s. */\n#define {name}_TS {_c_double(spec.ts)}\n\n"
        f"static const eha_controller_config_t {name} = {{\n{body}\n}};\n\n#endif /* {guard} */\n"
    )
