"""Named metrics of one campaign run, computed from its closed-loop log.

Every metric is a number per run (a Parquet column).  They are computed by
:func:`ehatrack.experiment.metrics.tracking_metrics` (DESIGN.md §3): RMSE over
the campaign's window on the measured position, the steady-state error of
each point (mean error over the last second of its hold), and so on; this
module only names them and reduces the per-point list to numbers.

To add a metric: a function ``(metrics_dict, result, trajectory) -> float``
registered in :data:`METRICS` with its unit in :data:`UNITS`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["METRICS", "UNITS", "DEFAULT_METRICS", "compute_metrics"]


def _worst_sse(m, res, traj) -> float:
    sse = np.abs(np.asarray(m["sse"], dtype=float))
    return float(np.max(sse)) if sse.size else float("nan")


def _mean_sse(m, res, traj) -> float:
    sse = np.abs(np.asarray(m["sse"], dtype=float))
    return float(np.mean(sse)) if sse.size else float("nan")


#: name -> function of (tracking_metrics dict, SimulationResult, Trajectory).
METRICS = {
    "rmse": lambda m, res, traj: float(m["rmse"]),
    "rmse_true": lambda m, res, traj: float(m["rmse_true"]),
    "worst_sse": _worst_sse,
    "mean_sse": _mean_sse,
    "max_error": lambda m, res, traj: float(m["max_error"]),
    "control_tv": lambda m, res, traj: float(m["control_tv"]),
    "u_rms": lambda m, res, traj: float(m["u_rms"]),
    "saturated_fraction": lambda m, res, traj: float(m["saturated_fraction"]),
}

#: Units and meaning, for reports.
UNITS = {
    "rmse": "mm, RMSE of r - y (measured) over the window",
    "rmse_true": "mm, RMSE of r - y (true position) over the window",
    "worst_sse": "mm, largest |steady-state error| over the points",
    "mean_sse": "mm, mean |steady-state error| over the points",
    "max_error": "mm, largest |r - y| over the window",
    "control_tv": "V, control total variation sum |u(k) - u(k-1)|",
    "u_rms": "V, RMS command",
    "saturated_fraction": "-, share of samples at the command limit",
}

#: What a campaign computes unless its file says otherwise.
DEFAULT_METRICS = ("rmse", "worst_sse", "max_error", "control_tv")


def compute_metrics(result, traj, names, window=None) -> dict[str, float]:
    """The named metrics of one run.

    Parameters
    ----------
    result : SimulationResult
        The run's log.
    traj : Trajectory
        Its reference (hold windows for steady-state errors).
    names : sequence of str
        Metric names (keys of :data:`METRICS`).
    window : tuple of float, optional
        RMSE window ``(t0, t1)``, s; the whole run if None.

    Returns
    -------
    dict
        name -> value.
    """
    from ehatrack.experiment.metrics import tracking_metrics

    m = tracking_metrics(result, traj, window)
    return {name: METRICS[name](m, result, traj) for name in names}
