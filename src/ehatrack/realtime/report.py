"""The report of a real-time run: the streamed log read back, metrics, a figure and a JSON file.

Results are written atomically (a temporary file in the same folder, then a
rename), so a reader never sees half a file; the log itself is streamed by the
C writer thread and is complete up to its last flush.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ehatrack.experiment.metrics import rmse
from ehatrack.jsonutil import dumps

__all__ = ["LOG_COLUMNS", "read_log", "run_metrics", "write_atomic", "write_json", "write_figure"]

#: Columns of the streamed log (csrc/include/eha/rt/log.h).
LOG_COLUMNS = ("k", "t", "r", "y", "u", "u_raw", "fault", "io", "lateness_us", "compute_us", "io_us")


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


def run_metrics(log: dict, n_ref: int) -> dict:
    """Tracking metrics over the reference's samples that got a reading.

    Parameters
    ----------
    log : dict
        Columns from :func:`read_log`.
    n_ref : int
        Samples of the reference (later rows are the safe-state ramp).

    Returns
    -------
    dict
        ``rmse`` and ``max_error`` (mm, on the measured position), ``samples``
        used and the ``window`` (s) they cover.
    """
    sel = (log["k"] < n_ref) & np.isfinite(log["y"]) & (log["fault"] == 0)
    e = log["r"][sel] - log["y"][sel]
    t = log["t"][sel]
    return {
        "rmse": rmse(e),
        "max_error": float(np.max(np.abs(e))) if e.size else float("nan"),
        "samples": int(e.size),
        "window": [float(t[0]), float(t[-1])] if t.size else [],
    }


def write_atomic(path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def write_json(path, doc: dict) -> Path:
    """The run's JSON document, atomically."""
    return write_atomic(path, dumps(doc) + "\n")


def write_figure(path, log: dict, title: str, fault: dict | None, ts: float) -> Path:
    """Position, command and timing of a run (PNG, atomically).

    Parameters
    ----------
    path : Path
        The PNG to write.
    log : dict
        Columns from :func:`read_log`.
    title : str
        Figure title.
    fault : dict or None
        The latched fault (``cause``, ``sample``, ``time``), marked on every panel.
    ts : float
        Sample time, s (one period is drawn on the timing panel).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ehatrack.reporting.figures import save_figure

    path = Path(path)
    fig, ax = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    t = log["t"]
    ax[0].plot(t, log["r"], "k--", lw=1, label="reference")
    ax[0].plot(t, log["y"], lw=0.8, label="measured")
    ax[0].set_ylabel("position (mm)")
    ax[1].plot(t, log["u"], lw=0.5, color="tab:red", label="command")
    ax[1].set_ylabel("u (V)")
    ax[2].plot(t, log["lateness_us"], lw=0.5, label="wake-up lateness")
    ax[2].plot(t, log["compute_us"], lw=0.5, label="compute")
    ax[2].plot(t, log["io_us"], lw=0.5, label="I/O")
    ax[2].axhline(ts * 1e6, color="k", lw=0.6, ls=":", label="one period")
    ax[2].set_ylabel("us")
    ax[2].set_yscale("symlog", linthresh=10.0)
    ax[2].set_xlabel("time (s)")
    if fault:
        for a in ax:
            a.axvline(fault["time"], color="tab:red", lw=1.2, alpha=0.7)
        ax[0].annotate(
            f"fault: {fault['cause']} at sample {fault['sample']}",
            (fault["time"], np.nanmax(log["r"]) if log["r"].size else 0.0),
            color="tab:red",
            xytext=(5, -12),
            textcoords="offset points",
        )
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    tmp = path.with_name(f".{path.stem}.tmp.png")
    save_figure(fig, tmp)
    os.replace(tmp, path)
    return path
