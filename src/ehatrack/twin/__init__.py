"""Nonlinear digital twin of the bench (DESIGN.md section 5).

The physics is C (``csrc/src/plant/twin.c``, equations in ``twin.h``); this package
holds its parameters (:mod:`.params`), the plant binding (:mod:`.plant`), the
small-signal linearisation (:mod:`.linearize`) and the calibration against
eq. (10) (:mod:`.calibrate`).  Inputs: physical parameters (TOML, SI);
outputs: a plant of the runtime and calibration results.

May import: :mod:`ehatrack.runtime` (the binding and the plant base),
:mod:`ehatrack.model`, :mod:`ehatrack.errors`, :mod:`ehatrack.reporting`.
"""

from ehatrack.twin.params import TwinParams, default_params, load_params, params_from_dict, save_params
from ehatrack.twin.plant import TwinPlant

__all__ = ["TwinParams", "TwinPlant", "default_params", "load_params", "save_params", "params_from_dict"]
