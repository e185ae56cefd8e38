"""The ControllerSpec: the contract between design (Python) and run time (C).

Job: hold a complete controller as plain numbers, check it, and move it:
to and from TOML/JSON files (:mod:`.files`), to the numbers of the C
``eha_controller_config_t`` (:mod:`.numbers`) and to a C99 header for a
target (:mod:`.cheader`).  :mod:`.vocabulary` lists the words (kinds,
switching laws, feedforward methods) and size limits a spec may use, the
same as the C runtime's.  Inputs: design results or files; outputs: specs,
files, C text.

May import: :mod:`ehatrack.model`, :mod:`ehatrack.errors`,
:mod:`ehatrack.jsonutil`.  Never the design code nor the C binding: both sit
above it.
"""

from ehatrack.spec.controller_spec import ControllerSpec, Limits
from ehatrack.spec.files import load_spec, save_spec

__all__ = ["ControllerSpec", "Limits", "load_spec", "save_spec"]
