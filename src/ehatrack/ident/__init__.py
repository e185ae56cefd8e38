"""System identification: from input/output data to a discrete model design accepts.

Estimators (MATLAB System Identification Toolbox conventions, ``z^-1`` polynomials)::

    arx(data, na, nb, nk)          least squares
    oe(data, nf, nb, nk)           prediction-error method, Levenberg–Marquardt
    armax(data, na, nb, nc, nk)    prediction-error method, Levenberg–Marquardt
    identify(data, method, orders) any of them
    select_orders(data, ...)       orders by AIC or FPE

Each returns an :class:`IdentResult` with ``.b``, ``.a``, ``.nk``, ``.ts``,
``.model`` (a :class:`~ehatrack.model.DiscreteModel`), ``.tf()`` (python-control),
parameter standard deviations, loss, FPE, AIC and ``.quality`` (fit % by
simulation and by one-step prediction, residual tests).

Data: :func:`load_data` (CSV or ``.mat``), :func:`from_arrays`, :func:`detrend`,
:func:`split`.  Experiments: :func:`prbs`, :func:`multisine`,
:func:`run_closed_loop_experiment` and :func:`identify_closed_loop` (direct
ARMAX, correct for closed-loop data).  Files: :func:`save_model`, :func:`load_model`.
"""
from .arx import arx
from .data import IOData, detrend, from_arrays, load_csv, load_data, load_mat, split
from .estimate import identify
from .excitation import check_excitation, excitation_order, multisine, prbs
from .experiment import (ClosedLoopExperiment, closed_loop_simulation, identify_closed_loop,
                         run_closed_loop_experiment)
from .modelio import load_model, save_model
from .orders import parse_orders
from .pem import armax, oe
from .quality import (Quality, ResidualTest, evaluate, fit_percent, fpe, predict,
                      prediction_errors, residual_analysis, simulate)
from .result import IdentResult
from .selection import Selection, select_orders

__all__ = ["arx", "oe", "armax", "identify", "select_orders", "Selection", "IdentResult",
           "IOData", "from_arrays", "load_csv", "load_mat", "load_data", "detrend", "split",
           "prbs", "multisine", "excitation_order", "check_excitation",
           "ClosedLoopExperiment", "run_closed_loop_experiment", "identify_closed_loop",
           "closed_loop_simulation", "save_model", "load_model", "parse_orders",
           "Quality", "ResidualTest", "evaluate", "fit_percent", "fpe", "predict",
           "prediction_errors", "residual_analysis", "simulate"]
