"""ehatrack: 2-DOF robust position control of non-minimum-phase electro-hydraulic actuators.

The package follows the product's flow, one subpackage per stage (see
ARCHITECTURE.md)::

    ident -> model -> design -> spec -> runtime (C) -> twin / realtime -> experiment -> study

Importing ``ehatrack`` is cheap: the names below load their module on first use.
"""

from ehatrack._version import __version__  # written by the build from csrc/include/eha/common.h
from ehatrack.errors import EhatrackError

__all__ = ["EhatrackError", "DiscreteModel", "as_model", "paper_model", "__version__"]

_LAZY = {
    "DiscreteModel": "ehatrack.model.discrete",
    "as_model": "ehatrack.model.discrete",
    "paper_model": "ehatrack.model.discrete",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ehatrack' has no attribute {name!r}")
