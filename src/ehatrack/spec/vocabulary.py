"""The words and limits a spec may use, shared by design and run time.

The integer codes are the C runtime's (``eha/control/sfb.h``,
``eha/control/controller.h``); the size limits are those of
``eha/common.h``.  The binding checks at load time that the library it
loads agrees.
"""

from __future__ import annotations

__all__ = [
    "CONTROLLER_KINDS",
    "SWITCHING_MODES",
    "OBSERVER_KINDS",
    "FEEDFORWARD_METHODS",
    "MAX_ORDER",
    "MAX_FF_COEFS",
    "MAX_PREVIEW",
]

#: Controller kinds of ``eha_ctrl_kind_t``, by name.
CONTROLLER_KINDS = {"state": 0, "pid": 1}
#: Switching functions of ``eha_switch_t``, by name.
SWITCHING_MODES = {"none": 0, "sign": 1, "boundary": 2, "power": 3}
#: Observers a design may produce ("custom": a gain given by hand).
OBSERVER_KINDS = ("kalman", "deadbeat", "custom", "none")
#: Feedforward designs ("none": unit pass-through, "custom": given by hand).
FEEDFORWARD_METHODS = ("zpetc", "zmetc", "npz-ignore", "inverse", "none", "custom")

#: Largest plant / observer state order (EHA_MAX_ORDER).
MAX_ORDER = 8
#: Largest number of feedforward numerator or denominator coefficients (EHA_MAX_FF_COEFS).
MAX_FF_COEFS = 24
#: Largest feedforward preview, samples (EHA_MAX_PREVIEW).
MAX_PREVIEW = 16
