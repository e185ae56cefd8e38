"""Reference trajectories: the paper's point-to-point sequence, user points, CSV.

A point-to-point trajectory visits set-points with smooth (quintic,
``10t^3 - 15t^4 + 6t^5``) transitions followed by holds; the last
``sse_window`` seconds of each hold are where steady-state errors are taken.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ehatrack.errors import EhatrackError

__all__ = ["Trajectory", "point_to_point", "paper_trajectory", "from_csv", "PAPER_POINTS"]

#: The set-points of the paper's experiment, mm.
PAPER_POINTS = (40.0, 60.0, 80.0, 100.0, 20.0, 90.0, 70.0, 50.0, 10.0)


@dataclass(frozen=True)
class Trajectory:
    """Reference samples with the set-point schedule.

    Attributes
    ----------
    time : ndarray
        Sample instants, s.
    r : ndarray
        Reference, mm.
    ts : float
        Sample time, s.
    points : tuple of float
        Set-points, mm (empty for a CSV reference).
    hold_windows : tuple of (float, float)
        Steady-state windows ``[t0, t1)``, s, one per point.
    """

    time: np.ndarray
    r: np.ndarray
    ts: float
    points: tuple = ()
    hold_windows: tuple = ()
    meta: dict = field(default_factory=dict, compare=False)

    @property
    def duration(self) -> float:
        """Length, s."""
        return self.r.size * self.ts


def _quintic(tau: np.ndarray) -> np.ndarray:
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


def point_to_point(
    points,
    start: float = 0.0,
    duration: float = 200.0,
    transition: float = 2.0,
    ts: float = 0.005,
    sse_window: float = 1.0,
    stroke: tuple[float, float] = (0.0, 300.0),
) -> Trajectory:
    """Smooth point-to-point trajectory with equal segments.

    Parameters
    ----------
    points : sequence of float
        Set-points, mm, visited in order.
    start : float
        Position at t = 0, mm.
    duration : float
        Total length, s; each point gets ``duration / len(points)``.
    transition : float
        Quintic transition time at the start of each segment, s.
    ts : float
        Sample time, s.
    sse_window : float
        Steady-state window at the end of each hold, s.
    stroke : tuple of float
        Allowed positions, mm; every point and ``start`` must lie within.

    Raises
    ------
    EhatrackError
        For points outside the stroke, a transition that leaves no hold, etc.
    """
    pts = np.array(points, dtype=float).ravel()
    if pts.size == 0:
        raise EhatrackError("give at least one set-point")
    if not np.all(np.isfinite(pts)) or not np.isfinite(start):
        raise EhatrackError("set-points must be finite numbers (mm)")
    lo, hi = stroke
    bad = [p for p in [start, *pts] if not lo <= p <= hi]
    if bad:
        raise EhatrackError(
            f"set-point(s) {', '.join(f'{b:g}' for b in bad)} mm lie outside the stroke [{lo:g}, {hi:g}] mm"
        )
    for name, val in (("duration", duration), ("ts", ts), ("sse_window", sse_window)):
        if not (np.isfinite(val) and val > 0):
            raise EhatrackError(f"{name} must be positive, got {val!r}")
    if not (np.isfinite(transition) and transition >= 0):
        raise EhatrackError(f"transition must be >= 0 s, got {transition!r}")
    seg = duration / pts.size
    if transition + sse_window > seg:
        raise EhatrackError(
            f"each point gets {seg:.3g} s: transition ({transition:g} s) plus the "
            f"steady-state window ({sse_window:g} s) do not fit"
        )
    n = round(duration / ts)
    time = np.arange(n) * ts
    r = np.full(n, float(start))
    prev = float(start)
    windows = []
    for i, p in enumerate(pts):
        t0 = i * seg
        mask = time >= t0 - 1e-12
        shape = _quintic((time[mask] - t0) / transition) if transition > 0 else np.ones(mask.sum())
        r[mask] = prev + (p - prev) * shape
        prev = p
        windows.append((t0 + seg - sse_window, t0 + seg))
    return Trajectory(
        time,
        r,
        float(ts),
        tuple(float(p) for p in pts),
        tuple(windows),
        {"start": float(start), "transition": float(transition), "segment": seg, "sse_window": float(sse_window)},
    )


def paper_trajectory(ts: float = 0.005, **kw) -> Trajectory:
    """The paper's experiment: 40, 60, 80, 100, 20, 90, 70, 50, 10 mm over 200 s."""
    return point_to_point(PAPER_POINTS, ts=ts, **kw)


def from_csv(
    path, ts: float, column: str = "r", time_column: str = "t", stroke: tuple[float, float] = (0.0, 300.0)
) -> Trajectory:
    """A reference from a CSV file with a header (columns ``t`` and ``r`` by default).

    The time column must be uniform at ``ts``; positions must lie within the stroke.
    """
    path = Path(path)
    if not path.is_file():
        raise EhatrackError(f"no such reference file: {path}")
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise EhatrackError(f"{path.name}: no data rows")
    for col in (column, time_column):
        if col not in rows[0]:
            raise EhatrackError(f"{path.name}: no column {col!r} (columns: {', '.join(rows[0])})")
    try:
        t = np.array([float(row[time_column]) for row in rows])
        r = np.array([float(row[column]) for row in rows])
    except (TypeError, ValueError):
        raise EhatrackError(f"{path.name}: columns {time_column!r} and {column!r} must hold numbers") from None
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(r))):
        raise EhatrackError(f"{path.name}: NaN or infinite values")
    if t.size > 1 and not np.allclose(np.diff(t), ts, rtol=1e-6, atol=1e-9):
        raise EhatrackError(f"{path.name}: the time column is not uniform at Ts = {ts} s")
    lo, hi = stroke
    if np.any(r < lo) or np.any(r > hi):
        raise EhatrackError(f"{path.name}: the reference leaves the stroke [{lo:g}, {hi:g}] mm")
    return Trajectory(np.arange(r.size) * ts, r, float(ts), (), (), {"source": path.name})
