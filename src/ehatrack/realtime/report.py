"""The data of a real-time run's report: the streamed log read back, metrics, atomic JSON.

Results are written atomically (a temporary file in the same folder, then a
rename), so a reader never sees half a file; the log itself is streamed by the
C writer thread and is complete up to its last flush.  The figures are in
:mod:`ehatrack.realtime.figures`, the HTML page in
:mod:`ehatrack.realtime.html_report`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ehatrack.experiment.metrics import rmse, steady_state_errors
from ehatrack.fileio import write_atomic
from ehatrack.jsonutil import dumps

__all__ = ["LOG_COLUMNS", "read_log", "run_metrics", "write_json", "loop_rows"]

#: Columns of the streamed log (csrc/include/eha/rt/log.h).
LOG_COLUMNS = ("k", "t", "r", "y", "u", "u_raw", "fault", "io", "lateness_us", "compute_us", "io_us")
#: The ``io`` codes of the log's last row, the final safe write (log.h: 10 + the driver's
#: ``safe()`` status, which is -1..4): every io code from 9 up.
SAFE_WRITE_IO_MIN = 9


def loop_rows(log) -> np.ndarray:
    """Which rows of a log are the loop's samples (True) rather than its final safe write."""
    io = log.get("io")
    n = np.asarray(log["t"]).size
    return np.ones(n, dtype=bool) if io is None else np.asarray(io) < SAFE_WRITE_IO_MIN


def read_log(path) -> dict:
    """The streamed CSV log as one array per column (empty arrays if it holds no sample)."""
    path = Path(path)
    with open(path) as f:
        header = f.readline().strip().split(",")
    if tuple(header) != LOG_COLUMNS:
        raise ValueError(f"{path}: not a real-time log (columns {header})")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if data.size == 0:
        data = np.zeros((0, len(LOG_COLUMNS)))
    return {name: data[:, i] for i, name in enumerate(LOG_COLUMNS)}


def run_metrics(log: dict, n_ref: int, hold_windows=()) -> dict:
    """Tracking metrics over the reference's samples that got a reading.

    Parameters
    ----------
    log : dict
        Columns from :func:`read_log`.
    n_ref : int
        Samples of the reference (later rows are the safe-state ramp).
    hold_windows : sequence of (t0, t1)
        The trajectory's steady-state windows, s (the last second of each hold).

    Returns
    -------
    dict
        ``rmse`` and ``max_error`` (mm, on the measured position), ``sse``
        (mm, the mean error in each hold window; NaN for a window the run did
        not reach), ``samples`` used and the ``window`` (s) they cover.
    """
    sel = (log["k"] < n_ref) & np.isfinite(log["y"]) & (log["fault"] == 0)
    e = log["r"][sel] - log["y"][sel]
    t = log["t"][sel]
    return {
        "rmse": rmse(e),
        "max_error": float(np.max(np.abs(e))) if e.size else float("nan"),
        "sse": steady_state_errors(e, t, hold_windows),
        "samples": int(e.size),
        "window": [float(t[0]), float(t[-1])] if t.size else [],
    }


def write_json(path, doc: dict) -> Path:
    """The run's JSON document, atomically."""
    return write_atomic(path, dumps(doc) + "\n")
