"""Named metrics of one campaign run, computed from its closed-loop log.

Every metric is a number per run (a Parquet column).  They are computed by
:func:`ehatrack.experiment.metrics.tracking_metrics` (DESIGN.md §3), every one
over the campaign's window (``[metrics] rmse_window``, the whole run by
default): RMSE on the measured and on the true position, the steady-state
error of each point (mean error over the last second of its hold), and so on;
this module only names them and reduces the per-point list to numbers.

Beside the named metrics every run stores its quality status, the column
:data:`QUALITY_COLUMN` (``"ok"``, ``"oscillating"``, ``"saturated"`` or
``"diverged"``, :func:`ehatrack.experiment.metrics.run_quality`): a run that
ran but did not track is a failed-quality run in the campaign report.

To add a metric: a function ``(metrics_dict, result, trajectory) -> float``
registered in :data:`METRICS` with its unit in :data:`UNITS`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["METRICS", "UNITS", "DEFAULT_METRICS", "QUALITY_COLUMN", "compute_metrics", "unit_of"]

#: The run's quality status column (a string, not a metric).
QUALITY_COLUMN = "quality"


def _worst_sse(m, res, traj) -> float:
    sse = np.abs(np.asarray(m["sse"], dtype=float))
    return float(np.max(sse)) if sse.size else float("nan")


def _mean_sse(m, res, traj) -> float:
    sse = np.abs(np.asarray(m["sse"], dtype=float))
    return float(np.mean(sse)) if sse.size else float("nan")


def _named(key: str):
    """The metric that is ``tracking_metrics``'s ``key`` as it is."""

    def metric(m, res, traj) -> float:
        return float(m[key])

    return metric


#: name -> function of (tracking_metrics dict, SimulationResult, Trajectory).
METRICS = {
    "rmse": lambda m, res, traj: float(m["rmse"]),
    "rmse_true": lambda m, res, traj: float(m["rmse_true"]),
    "worst_sse": _worst_sse,
    "mean_sse": _mean_sse,
    "max_error": lambda m, res, traj: float(m["max_error"]),
    "max_error_true": lambda m, res, traj: float(m["max_error_true"]),
    "hold_ripple": lambda m, res, traj: float(m["hold_ripple"]),
    "control_tv": lambda m, res, traj: float(m["control_tv"]),
    "u_rms": lambda m, res, traj: float(m["u_rms"]),
    "saturated_fraction": lambda m, res, traj: float(m["saturated_fraction"]),
    **{
        k: _named(k)
        for k in (
            "move_rmse_true",
            "move_max_error_true",
            "hold_rmse_true",
            "hold_max_error_true",
            "move_control_tv",
            "hold_control_tv",
        )
    },
}

#: Units and meaning, for reports.
UNITS = {
    "rmse": "mm, RMSE of r - y (measured) over the window",
    "rmse_true": "mm, RMSE of r - y (true position) over the window",
    "worst_sse": "mm, largest |steady-state error| over the points",
    "mean_sse": "mm, mean |steady-state error| over the points",
    "max_error": "mm, largest |r - y| (measured) over the window",
    "max_error_true": "mm, largest |r - y| (true position) over the window",
    "hold_ripple": "mm, largest rms of the true error about its mean in a hold's last second",
    "control_tv": "V, control total variation sum |u(k) - u(k-1)| over the window",
    "u_rms": "V, RMS command over the window",
    "saturated_fraction": "-, share of samples at the command limit over the window",
    "move_rmse_true": "mm, true RMSE of the moves (reference changing and 1 s after) in the window",
    "move_max_error_true": "mm, largest true |r - y| of the moves in the window",
    "hold_rmse_true": "mm, true RMSE of the holds (the rest of the window)",
    "hold_max_error_true": "mm, largest true |r - y| of the holds in the window",
    "move_control_tv": "V, control total variation of the moves in the window",
    "hold_control_tv": "V, control total variation of the holds in the window",
}


def unit_of(metric: str) -> str:
    """The unit of ``metric`` (``"mm"``, ``"V"``, ``"-"``), from :data:`UNITS`."""
    return UNITS.get(metric, "").split(",")[0]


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
        name -> value, and :data:`QUALITY_COLUMN` -> the run's quality status.
    """
    from ehatrack.experiment.metrics import tracking_metrics

    m = tracking_metrics(result, traj, window)
    out: dict = {name: METRICS[name](m, result, traj) for name in names}
    out[QUALITY_COLUMN] = m["quality"]
    return out
