"""Nonlinear digital twin of the bench (DESIGN.md section 5).

The physics is C (``csrc/src/plant/twin.c``, equations in ``twin.h``); this package
holds its parameters (:mod:`.params`), the plant binding (:mod:`.plant`), the
small-signal linearisation (:mod:`.linearize`) and the calibration against
eq. (10) (:mod:`.calibrate`).
"""
from .params import TwinParams, default_params, load_params, params_from_dict, save_params
from .plant import TwinPlant

__all__ = ["TwinParams", "TwinPlant", "default_params", "load_params", "save_params",
           "params_from_dict"]
