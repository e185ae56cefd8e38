"""Optional dependencies: which extra of ``pip install ehatrack[...]`` brings which package.

The base install holds what ``design``, ``export``, ``reproduce``, ``identify`` and ``run`` need.
The rest comes with an extra; whatever needs one says, in one line, which to install.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from ehatrack.errors import EhatrackError

__all__ = ["EXTRAS", "MissingExtraError", "missing_extra", "require"]

#: Top-level module -> the extra that installs it.
EXTRAS = {
    "pyarrow": "campaign",
    "dask": "dask",
    "distributed": "dask",
    "optuna": "tune",
    "nidaqmx": "nidaq",
    "h5py": "mat73",
}


class MissingExtraError(EhatrackError, ModuleNotFoundError):
    """An optional dependency is not installed (also a :class:`ModuleNotFoundError`)."""


def missing_extra(exc: ModuleNotFoundError, what: str = "this") -> MissingExtraError | None:
    """The one-line error for a missing optional package, or None if ``exc`` is about another module.

    Parameters
    ----------
    exc : ModuleNotFoundError
        The import error.
    what : str, optional
        What needs the package, e.g. ``"ehatrack campaign"``.
    """
    top = (exc.name or "").split(".")[0]
    extra = EXTRAS.get(top)
    if extra is None:
        return None
    err = MissingExtraError(f"{what} needs {top}, which is not installed: pip install 'ehatrack[{extra}]'")
    err.name = exc.name
    return err


def require(module: str, what: str) -> ModuleType:
    """Import an optional module, or raise :class:`MissingExtraError` naming the extra to install.

    Parameters
    ----------
    module : str
        The module, e.g. ``"h5py"``.
    what : str
        What needs it, for the message (e.g. ``"reading MATLAB v7.3 files"``).
    """
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        err = missing_extra(exc, what)
        if err is None:
            raise
        raise err from None
