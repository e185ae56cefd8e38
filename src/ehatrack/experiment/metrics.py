"""Tracking metrics (DESIGN.md §3) and the quality status of a run.

Every metric is computed over one stated window ``[t0, t1)`` (s; the whole run
by default) and the result says which (``window``):

* RMSE of ``r - y`` on the measured position and of ``r - y_true`` on the true one;
* the largest absolute error, measured and true;
* the steady-state error of a point: mean error over the last second of its
  hold (NaN for a hold outside the window);
* the control total variation ``sum |u(k) - u(k-1)|`` (V, a measure of
  chattering) over the pairs of samples inside the window, the RMS command and
  the share of samples at the command limit;
* the true RMSE, true max error and total variation of the *moves* and of the
  *holds* apart (:func:`move_mask`): a move is every sample where the reference
  changes and the :data:`MOVE_SETTLE_S` after it stops, a hold the rest; the
  valve's overlap is crossed in the moves, the sensor noise dominates the holds.

The *quality status* (:func:`run_quality`) says whether the numbers describe
tracking at all: ``"ok"``, ``"oscillating"`` (a sustained ripple in the holds),
``"diverged"`` or ``"saturated"`` (:data:`QUALITY_STATUSES`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehatrack.experiment.trajectory import Trajectory
from ehatrack.runtime.simulate import SimulationResult

__all__ = [
    "rmse",
    "steady_state_errors",
    "tracking_metrics",
    "window_label",
    "run_quality",
    "Quality",
    "QUALITY_STATUSES",
    "OSCILLATION_MM",
    "SATURATION_LIMIT",
    "MOVE_SETTLE_S",
    "move_mask",
]

#: Quality statuses of a run, best first.
QUALITY_STATUSES = ("ok", "oscillating", "saturated", "diverged")

#: Hold ripple (rms of the true-position error about its mean over the last second
#: of a hold, mm) above which a run counts as oscillating.  A settled loop on the
#: bench shows about half the sensor noise there (0.01 mm at 0.02 mm rms noise);
#: the paper's DSMC on its own eq. (10) rides a two-cycle of 0.233 mm by design
#: (DESIGN.md §5); an unstable PID on a stiffer bench limit-cycles at 2.5-4 mm.
OSCILLATION_MM = 0.5

#: Share of samples at the command limit above which a run counts as saturated.
SATURATION_LIMIT = 0.5

#: Time after the reference stops that still belongs to its move, s: the transient
#: of the piston stopping (the valve's overlap crossed again) lies within it on this
#: bench (the traces of ``ehatrack study dsmc-vs-lqr``); the rest of a 22 s hold is
#: the sensor noise and the slow hunting of a settled loop.
MOVE_SETTLE_S = 1.0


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


def window_label(window) -> str:
    """``"0-200 s"``: how reports name a metric window ``[t0, t1]`` (s)."""
    return f"{float(window[0]):g}-{float(window[1]):g} s"


def _full_window(result: SimulationResult, traj: Trajectory, window) -> tuple[float, float]:
    if window is not None:
        return float(window[0]), float(window[1])
    end = float(result.time[-1]) + traj.ts if result.time.size else 0.0
    return 0.0, end


def _in_window(windows, win) -> list[tuple[float, float]]:
    """The hold windows inside ``win`` (others become NaN)."""
    return [(a, b) if a >= win[0] - 1e-9 and b <= win[1] + 1e-9 else (np.nan, np.nan) for a, b in windows]


def _saturated(result: SimulationResult, sel: np.ndarray) -> float:
    """Share of the selected samples where the safety block changed the command."""
    return float(np.mean(np.abs(result.u_raw[sel] - result.u[sel]) > 1e-12)) if np.any(sel) else float("nan")


def _max_abs(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else float("nan")


def move_mask(r, ts: float, settle_s: float = MOVE_SETTLE_S) -> np.ndarray:
    """Samples of the moves: where the reference changes, and ``settle_s`` after it stops.

    Parameters
    ----------
    r : array_like
        Reference, mm, one sample per ``ts``.
    ts : float
        Sample time, s.
    settle_s : float
        Time after the last change of the reference that still counts as the move, s.

    Returns
    -------
    ndarray of bool
        True for samples of a move; the holds are the rest.  Sample ``k`` moves
        when ``r[k] != r[k-1]`` (sample 0 when it differs from sample 1).
    """
    r = np.asarray(r, dtype=float)
    if r.size == 0:
        return np.zeros(0, bool)
    span = max(float(np.ptp(r)), 1.0)
    changed = np.abs(np.diff(r, prepend=r[1] if r.size > 1 else r[0])) > 1e-12 * span
    k = np.arange(r.size)
    last = np.maximum.accumulate(np.where(changed, k, -(10**12)))
    return (k - last) <= round(settle_s / ts)


@dataclass(frozen=True)
class Quality:
    """Whether a run's numbers describe tracking.

    Attributes
    ----------
    status : str
        One of :data:`QUALITY_STATUSES`.
    detail : str
        Why, in words with the numbers ("" when ok).
    hold_ripple : float
        Largest hold ripple of the true position, mm (see :data:`OSCILLATION_MM`).
    """

    status: str
    detail: str
    hold_ripple: float

    @property
    def ok(self) -> bool:
        """True when the run tracked."""
        return self.status == "ok"

    def describe(self) -> str:
        """``"ok"`` or ``"oscillating: ..."``."""
        return self.status if self.ok else f"{self.status}: {self.detail}"


def hold_ripple(result: SimulationResult, traj: Trajectory, win) -> float:
    """Largest rms of the true-position error about its mean over a hold's last second, mm."""
    e = result.r - result.y_true
    t = result.time
    out = []
    for a, b in _in_window(traj.hold_windows, win):
        sel = (t >= a - 1e-9) & (t < b - 1e-9)
        if np.count_nonzero(sel) > 1:
            out.append(float(np.std(e[sel])))
    return max(out) if out else float("nan")


def run_quality(result: SimulationResult, traj: Trajectory, window=None) -> Quality:
    """The quality status of one run over ``window`` (s).

    In order: ``"diverged"`` when the position or the command is not finite, or the
    true error reached half the trajectory's span (at least 1 mm); ``"saturated"``
    when over :data:`SATURATION_LIMIT` of the samples sit at the command limit;
    ``"oscillating"`` when the true position ripples over :data:`OSCILLATION_MM`
    rms in the last second of a hold; else ``"ok"``.

    Parameters
    ----------
    result : SimulationResult
        The run's log.
    traj : Trajectory
        Its reference (span and hold windows).
    window : tuple of float, optional
        ``(t0, t1)``, s; the whole run if None.
    """
    win = _full_window(result, traj, window)
    sel = (result.time >= win[0]) & (result.time < win[1])
    y, u = result.y_true[sel], result.u[sel]
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(u)) and np.all(np.isfinite(result.y[sel]))):
        return Quality("diverged", "non-finite position or command", float("nan"))
    span = max(float(np.ptp(traj.r)) if traj.r.size else 0.0, 1.0)
    worst = _max_abs(result.r[sel] - y)
    if worst > 0.5 * span:
        return Quality(
            "diverged", f"true error reached {worst:.3g} mm, over half the trajectory's {span:g} mm span", float("nan")
        )
    ripple = hold_ripple(result, traj, win)
    sat = _saturated(result, sel)
    if sat > SATURATION_LIMIT:
        return Quality("saturated", f"at the command limit {100 * sat:.0f} % of the time", ripple)
    if np.isfinite(ripple) and ripple > OSCILLATION_MM:
        return Quality(
            "oscillating",
            f"the true position ripples {ripple:.3g} mm rms in a hold (limit {OSCILLATION_MM:g} mm)",
            ripple,
        )
    return Quality("ok", "", ripple)


def tracking_metrics(result: SimulationResult, traj: Trajectory, window: tuple[float, float] | None = None) -> dict:
    """All metrics of one run, each over ``window``.

    Parameters
    ----------
    result : SimulationResult
        The run's log.
    traj : Trajectory
        Its reference.
    window : tuple of float, optional
        ``(t0, t1)``, s, samples with ``t0 <= t < t1``; the whole run if None.

    Returns
    -------
    dict
        ``rmse`` (mm, measured position), ``rmse_true`` (mm, true position),
        ``max_error`` and ``max_error_true`` (mm, largest ``|r - y|``),
        ``sse`` (mm, one per set-point, NaN for a hold outside the window),
        ``control_tv`` (V), ``u_rms`` (V), ``saturated_fraction`` (-),
        ``hold_ripple`` (mm), ``move_rmse_true``, ``move_max_error_true``,
        ``hold_rmse_true``, ``hold_max_error_true`` (mm, the true error of the
        moves and of the holds, :func:`move_mask`), ``move_control_tv`` and
        ``hold_control_tv`` (V, pairs of samples both in a move, both in a
        hold), ``rmse_window`` (s, the window every metric covers), ``quality``
        (a status of :data:`QUALITY_STATUSES`) and ``quality_detail`` (words).
    """
    win = _full_window(result, traj, window)
    sel = (result.time >= win[0]) & (result.time < win[1])
    e = result.error[sel]
    e_true = (result.r - result.y_true)[sel]
    u = result.u[sel]
    # total variation over pairs of samples that are both inside the window
    pair = sel[1:] & sel[:-1]
    du_all = np.abs(np.diff(result.u))
    du = du_all[pair]
    move = move_mask(result.r, traj.ts)
    hold = ~move
    err_true = result.r - result.y_true
    q = run_quality(result, traj, win)
    phases = {}
    for name, m in (("move", move), ("hold", hold)):
        s = sel & m
        phases[f"{name}_rmse_true"] = rmse(err_true[s])
        phases[f"{name}_max_error_true"] = _max_abs(err_true[s])
        phases[f"{name}_control_tv"] = float(np.sum(du_all[pair & s[1:] & s[:-1]]))
    return {
        "rmse": rmse(e),
        "rmse_true": rmse(e_true),
        "rmse_window": [win[0], win[1]],
        "sse": steady_state_errors(result.error, result.time, _in_window(traj.hold_windows, win)),
        "max_error": _max_abs(e),
        "max_error_true": _max_abs(e_true),
        "control_tv": float(np.sum(du)),
        "u_rms": float(np.sqrt(np.mean(u**2))) if u.size else float("nan"),
        "saturated_fraction": _saturated(result, sel),
        "hold_ripple": q.hold_ripple,
        **phases,
        "quality": q.status,
        "quality_detail": q.detail,
    }
