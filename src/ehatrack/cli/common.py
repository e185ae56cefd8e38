"""Helpers shared by sub-commands: option values checked with one-line errors.

Everything here is pure Python (no numpy): sub-command modules import it at
the top, and ``ehatrack --help`` must stay instant.
"""

from __future__ import annotations

import math
from pathlib import Path

from ehatrack.errors import EhatrackError
from ehatrack.schema import MAX_DURATION_S, MAX_SAMPLES

__all__ = [
    "parse_floats",
    "dumps",
    "finite_float",
    "bounded_float",
    "bounded_int",
    "duration",
    "sample_count",
    "seed",
    "parse_port",
    "parse_host_port",
    "output_file",
    "output_folder",
    "MAX_SAMPLES",
    "MAX_DURATION_S",
    "MAX_LIST",
]

#: Most numbers a comma-separated option takes.
MAX_LIST = 64


def dumps(obj, indent: int | None = 2) -> str:
    """Strict JSON of a result document (see :func:`ehatrack.jsonutil.dumps`)."""
    from ehatrack.jsonutil import dumps as _dumps  # numpy: only once there is something to print

    return _dumps(obj, indent)


def parse_floats(text: str, what: str, max_count: int = MAX_LIST) -> list[float]:
    """``"1,-1.0082,0.3284"`` -> floats, with a clear error.

    Parameters
    ----------
    text : str
        Comma-separated numbers (spaces allowed).
    what : str
        The option, for messages (``"--c"``).
    max_count : int
        Most numbers accepted.
    """
    parts = [x for x in text.replace(" ", "").split(",") if x != ""]
    if len(parts) > max_count:
        raise EhatrackError(f"{what} takes at most {max_count} numbers, got {len(parts)}")
    try:
        vals = [float(x) for x in parts]
    except ValueError:
        raise EhatrackError(f"{what} must be comma-separated numbers, got {text[:60]!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise EhatrackError(f"{what} must be comma-separated finite numbers, got {text[:60]!r}")
    return vals


def finite_float(value, what: str, unit: str = "") -> float:
    """``value`` as a finite float (argparse gives ``nan``/``inf`` from ``type=float``)."""
    u = f" ({unit})" if unit else ""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise EhatrackError(f"{what} must be a number{u}, got {value!r}")
    if not math.isfinite(value):
        raise EhatrackError(f"{what} must be a finite number{u}, got {value!r}")
    return float(value)


def bounded_float(
    value, what: str, lo: float | None = None, hi: float | None = None, unit: str = "", lo_open: bool = False
) -> float:
    """A finite float within ``[lo, hi]`` (``(lo, hi]`` if ``lo_open``), else a message that says the range."""
    x = finite_float(value, what, unit)
    u = f" {unit}" if unit else ""
    if (lo is not None and (x < lo or (lo_open and x == lo))) or (hi is not None and x > hi):
        if lo is not None and hi is not None:
            rng = f"{'above' if lo_open else 'at least'} {lo:g} and at most {hi:g}{u}"
        elif lo is not None:
            rng = f"{'above' if lo_open else 'at least'} {lo:g}{u}"
        else:
            rng = f"at most {hi:g}{u}"
        raise EhatrackError(f"{what} must be {rng}, got {x:g}")
    return x


def bounded_int(value, what: str, lo: int | None = None, hi: int | None = None) -> int:
    """An integer within ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise EhatrackError(f"{what} must be an integer, got {value!r}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        if lo is not None and hi is not None:
            rng = f"between {lo} and {hi}"
        else:
            rng = f"at least {lo}" if lo is not None else f"at most {hi}"
        raise EhatrackError(f"{what} must be {rng}, got {value}")
    return value


def duration(value, what: str = "--duration", max_s: float = MAX_DURATION_S) -> float:
    """A positive, finite duration in seconds, at most ``max_s``."""
    return bounded_float(value, what, 0.0, max_s, "s", lo_open=True)


def sample_count(value, what: str = "--samples", lo: int = 1, hi: int = MAX_SAMPLES) -> int:
    """A number of samples within ``[lo, hi]`` (the bound keeps allocations sane)."""
    return bounded_int(value, what, lo, hi)


def seed(value, what: str = "--seed") -> int:
    """A noise seed: an integer in ``[0, 2**64)``."""
    return bounded_int(value, what, 0, 2**64 - 1)


def parse_port(value, what: str = "--port", allow_zero: bool = False) -> int:
    """A UDP/TCP port number: 1-65535 (0, "any free port", only if ``allow_zero``)."""
    if isinstance(value, str):
        text = value.strip()
        if not (text.isascii() and text.isdigit()):
            label = what if "port" in what else f"{what} port"
            raise EhatrackError(f"{label} must be a number between {0 if allow_zero else 1} and 65535, got {value!r}")
        value = int(text)
    return bounded_int(value, what if "port" in what else f"{what} port", 0 if allow_zero else 1, 65535)


def parse_host_port(text: str, what: str = "--hil") -> tuple[str, int]:
    """``"HOST:PORT"`` (``"[::1]:5555"`` for IPv6) -> ``(host, port)`` with a port in 1-65535."""
    if not isinstance(text, str) or ":" not in text:
        raise EhatrackError(f"{what} takes HOST:PORT, e.g. 127.0.0.1:5555; got {text!r}")
    host, _, port = text.rpartition(":")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if not host or any(c.isspace() for c in host):
        raise EhatrackError(f"{what} takes HOST:PORT, e.g. 127.0.0.1:5555; the host in {text!r} is empty or blank")
    return host, parse_port(port, what)


def output_folder(path: Path, what: str = "--out") -> Path:
    """An output folder that is a folder or can be one (checked before the work, not after it)."""
    path = Path(path)
    for p in (path, *path.parents):
        if p.exists():
            if not p.is_dir():
                raise EhatrackError(f"{what} {path}: {p} is a file, not a folder")
            break
    return path


def output_file(path: Path, suffixes, what: str = "--output") -> Path:
    """An output path that ends in one of ``suffixes``, is not a folder and whose folder exists."""
    path = Path(path)
    if path.is_dir():
        raise EhatrackError(f"{what} {path} is a folder; give a file name ending in {', '.join(suffixes)}")
    if path.suffix.lower() not in suffixes:
        got = f"'{path.suffix}'" if path.suffix else "no extension"
        raise EhatrackError(f"{what} must end in {', '.join(suffixes)}; {path.name} has {got}")
    parent = path.parent
    if not parent.is_dir():
        raise EhatrackError(f"{what}: the folder {parent} does not exist")
    return path


def column_separator(text: str) -> str:
    """A CSV delimiter as typed on a command line: ``\\t`` and ``tab`` mean a tab.

    Parameters
    ----------
    text : str
        The option's value.
    """
    return "\t" if text in ("\\t", "tab") else text
