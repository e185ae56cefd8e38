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
from ehatrack.readfile import MAX_DATA_BYTES, open_text
from ehatrack.schema import MAX_POINTS, MAX_SAMPLES

__all__ = ["Trajectory", "point_to_point", "paper_trajectory", "from_csv", "check_samples", "PAPER_POINTS"]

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
    where: str | None = None,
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
        Allowed positions, mm (the plant's stroke); every point and ``start``
        must lie within.
    where : str, optional
        Whose stroke that is, for messages ("the twin's stroke_mm").

    Raises
    ------
    EhatrackError
        For points outside the stroke, a transition that leaves no hold, a
        run longer than :data:`~ehatrack.schema.MAX_SAMPLES` samples, etc.
    """
    try:
        pts = np.array(points, dtype=float).ravel()
        start, duration, transition, ts, sse_window = (float(x) for x in (start, duration, transition, ts, sse_window))
    except (TypeError, ValueError, OverflowError):
        raise EhatrackError("set-points, start and times must be numbers") from None
    if pts.size == 0:
        raise EhatrackError("give at least one set-point")
    if pts.size > MAX_POINTS:
        raise EhatrackError(f"{pts.size} set-points: at most {MAX_POINTS}")
    if not np.all(np.isfinite(pts)) or not np.isfinite(start):
        raise EhatrackError("set-points must be finite numbers (mm)")
    lo, hi = stroke
    bad = [p for p in [start, *pts] if not lo <= p <= hi]
    if bad:
        shown = ", ".join(f"{b:g}" for b in bad[:5]) + (f" and {len(bad) - 5} more" if len(bad) > 5 else "")
        whose = f" ({where})" if where else ""
        raise EhatrackError(f"set-point(s) {shown} mm lie outside the stroke [{lo:g}, {hi:g}] mm{whose}")
    for name, val in (("duration", duration), ("ts", ts), ("sse_window", sse_window)):
        if not (np.isfinite(val) and val > 0):
            raise EhatrackError(f"{name} must be positive, got {val!r}")
    if not (np.isfinite(transition) and transition >= 0):
        raise EhatrackError(f"transition must be >= 0 s, got {transition!r}")
    check_samples(duration, ts)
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


def check_samples(duration: float, ts: float) -> int:
    """Samples of a run of ``duration`` s at ``ts`` s, refused beyond :data:`~ehatrack.schema.MAX_SAMPLES`.

    Raises
    ------
    EhatrackError
        Before anything is allocated, with the limit in the message.
    """
    n = duration / ts
    if not n <= MAX_SAMPLES:
        raise EhatrackError(
            f"a run of {duration:g} s at Ts = {ts:g} s is {n:.3g} samples; at most {MAX_SAMPLES:.0e} "
            f"({MAX_SAMPLES * ts / 3600:.3g} h at this sample time)"
        )
    return round(n)


def from_csv(
    path,
    ts: float,
    column: str = "r",
    time_column: str = "t",
    stroke: tuple[float, float] = (0.0, 300.0),
    where: str | None = None,
) -> Trajectory:
    """A reference from a CSV file with a header (columns ``t`` and ``r`` by default).

    Parameters
    ----------
    path : str or Path
        UTF-8 text (a byte-order mark is allowed), comma separated, a header row.
    ts : float
        Sample time, s: the time column must be uniform at it.
    column, time_column : str
        Reference (mm) and time (s) columns.
    stroke : tuple of float
        Allowed positions, mm.
    where : str, optional
        Whose stroke that is, for messages.

    Raises
    ------
    EhatrackError
        For a file that is not a CSV reference, a missing column, a cell that
        is not a number, a non-uniform time column, more than
        :data:`~ehatrack.schema.MAX_SAMPLES` rows or positions outside the stroke.
    """
    path = Path(path)
    try:
        with open_text(path, "reference", MAX_DATA_BYTES) as fh:
            reader = csv.reader(fh)
            header = [h.strip() for h in next(reader, [])]
            if not header or not all(header) or any(_is_number(h) for h in header):
                raise EhatrackError(
                    f"{path.name}: not a CSV reference: the first row must name the columns "
                    f"(e.g. {time_column},{column})"
                )
            rows: list[list[str]] = []
            for row in reader:
                if len(rows) >= MAX_SAMPLES:
                    raise EhatrackError(f"{path.name}: more than {MAX_SAMPLES:.0e} rows; at most {MAX_SAMPLES:.0e}")
                if row:
                    rows.append(row)
    except UnicodeDecodeError:
        raise EhatrackError(f"{path.name}: not a CSV reference (not UTF-8 text)") from None
    except csv.Error as exc:
        raise EhatrackError(f"{path.name}: not a CSV reference ({exc})") from None
    if not rows:
        raise EhatrackError(f"{path.name}: no data rows")
    missing = [c for c in (time_column, column) if c not in header]
    if len(missing) == 2:
        raise EhatrackError(
            f"{path.name}: not a CSV reference with columns {time_column!r} and {column!r}: its first row "
            f"({len(header)} field{'s' * (len(header) != 1)}) names neither"
        )
    if missing:
        raise EhatrackError(f"{path.name}: no column {missing[0]!r} (columns: {', '.join(header)[:200]})")
    it, ir = header.index(time_column), header.index(column)
    try:
        t = np.array([float(row[it]) for row in rows])
        r = np.array([float(row[ir]) for row in rows])
    except (IndexError, ValueError):
        raise EhatrackError(f"{path.name}: columns {time_column!r} and {column!r} must hold numbers") from None
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(r))):
        raise EhatrackError(f"{path.name}: NaN or infinite values")
    if t.size > 1 and not np.allclose(np.diff(t), ts, rtol=1e-6, atol=1e-9):
        raise EhatrackError(f"{path.name}: the time column is not uniform at Ts = {ts} s")
    lo, hi = stroke
    if np.any(r < lo) or np.any(r > hi):
        raise EhatrackError(
            f"{path.name}: the reference ({float(np.min(r)):g} to {float(np.max(r)):g} mm) leaves the stroke "
            f"[{lo:g}, {hi:g}] mm" + (f" ({where})" if where else "")
        )
    return Trajectory(np.arange(r.size) * ts, r, float(ts), (), (), {"source": path.name})


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
