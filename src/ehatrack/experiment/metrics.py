"""Tracking metrics (DESIGN.md §3).

* RMSE over a stated window (default: the whole run).
* Steady-state error of a point: mean error over the last second of its hold.
* Maximum absolute error, and the control total variation ``sum |u(k) - u(k-1)|``
  (V), a measure of chattering.
"""

from __future__ import annotations

import numpy as np

from ehatrack.experiment.trajectory import Trajectory
from ehatrack.runtime.simulate import SimulationResult

__all__ = ["rmse", "steady_state_errors", "tracking_metrics"]


def rmse(error, time=None, window: tuple[float, float] | None = None) -> float:
    """Root-mean-square of ``error`` within ``window = (t0, t1)`` (s), or over all samples."""
    e = np.asarray(error, dtype=float)
    if window is not None:
        t = np.asarray(time, dtype=float)
        e = e[(t >= window[0]) & (t < window[1])]
    return float(np.sqrt(np.mean(e**2))) if e.size else float("nan")


def steady_state_errors(error, time, windows) -> list[float]:
    """Mean error in each ``[t0, t1)`` window, mm."""
    e = np.asarray(error, dtype=float)
    t = np.asarray(time, dtype=float)
    out = []
    for t0, t1 in windows:
        sel = (t >= t0 - 1e-9) & (t < t1 - 1e-9)
        out.append(float(np.mean(e[sel])) if np.any(sel) else float("nan"))
    return out


def tracking_metrics(result: SimulationResult, traj: Trajectory, window: tuple[float, float] | None = None) -> dict:
    """All metrics of one run.

    Returns
    -------
    dict
        ``rmse`` (mm, measured position, over ``window``), ``rmse_true`` (mm,
        true position), ``sse`` (mm, one per set-point), ``max_error`` (mm),
        ``control_tv`` (V), ``u_rms`` (V), ``saturated_fraction``,
        ``rmse_window`` (s).
    """
    e = result.error
    e_true = result.r - result.y_true
    win = window if window is not None else (0.0, float(result.time[-1]) + traj.ts)
    sel = (result.time >= win[0]) & (result.time < win[1])
    u = result.u
    return {
        "rmse": rmse(e, result.time, win),
        "rmse_true": rmse(e_true, result.time, win),
        "rmse_window": [float(win[0]), float(win[1])],
        "sse": steady_state_errors(e, result.time, traj.hold_windows),
        "max_error": float(np.max(np.abs(e[sel]))) if np.any(sel) else float("nan"),
        "control_tv": float(np.sum(np.abs(np.diff(u)))),
        "u_rms": float(np.sqrt(np.mean(u**2))),
        "saturated_fraction": float(np.mean(np.abs(result.u_raw - u) > 1e-12)),
    }
