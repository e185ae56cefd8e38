"""The figures of a real-time run, shared by ``ehatrack run`` (C loop) and ``ehatrack realtime`` (Python loop).

:func:`write_run_figures` draws two PNGs from a run's log columns
(:data:`ehatrack.realtime.report.LOG_COLUMNS`; the Python loop's log is put in
the same form):

* ``<stem>.png``, tracking: reference and measured position, the tracking
  error, and the valve command, with a latched fault marked on every panel and
  the safe state that follows it shaded;
* ``<stem>_timing.png``, timing: wake-up lateness, compute time and I/O time
  per sample over the run (µs, log scale above 1 µs) beside their
  distributions, with the sample period drawn as the overrun limit.

Long runs are drawn as min-max bands per time bin with their mean
(:func:`ehatrack.reporting.figures.plot_band`): a chattering command drawn
sample by sample would print as a solid block.  Files are written atomically
(temporary file, then rename).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ehatrack.realtime.report import loop_rows

__all__ = ["write_run_figures", "TIMING_SERIES"]

#: The log's timing columns, their labels and colours, in drawing order.
TIMING_SERIES = (
    ("lateness_us", "wake-up lateness", "tab:blue"),
    ("io_us", "I/O (read + write)", "tab:green"),
    ("compute_us", "compute (controller step)", "tab:orange"),
)

#: Samples above which signals are drawn as bands (a command chattering from sample to sample
#: prints as a solid block well before there are more samples than pixel columns).
BAND_ABOVE = 500


def _bin_width(t: np.ndarray) -> float:
    """A time bin of about 1/600 of the run and an even number of samples.

    Even, so that a command chattering at the Nyquist rate has the same mean in
    every bin (an odd bin would show the chattering as a slow beat).
    """
    if t.size < 2:
        return 1.0
    dt = float(t[1] - t[0])
    n = max(2, 2 * round((float(t[-1]) - float(t[0])) / 600.0 / dt / 2))
    return n * dt


def _signal(ax, t, x, color, label, lw=0.9, **kw):
    """``x`` as a line when short, as a min-max band with its mean when long."""
    from ehatrack.reporting.figures import plot_band

    if t.size <= BAND_ABOVE:
        ax.plot(t, x, color=color, lw=lw, label=label, **kw)
        return
    plot_band(ax, t, x, _bin_width(t), color, f"{label} (min-max per {_bin_width(t):.2g} s)", f"{label}, mean")


def _save(fig, path: Path) -> Path:
    from ehatrack.reporting.figures import save_figure

    tmp = path.with_name(f".{path.stem}.tmp.png")
    save_figure(fig, tmp)
    os.replace(tmp, path)
    return path


def _row_of(log: dict, sample: int) -> int:
    """The log row of sample ``sample``, or -1."""
    k = log["k"] if "k" in log else np.arange(log["t"].size)
    rows = np.flatnonzero(k == sample)
    return int(rows[0]) if rows.size else -1


def _mark_fault(axes, log: dict, fault: dict | None, label: bool = True) -> None:
    if not fault:
        return
    t_end = float(log["t"][-1]) if log["t"].size else fault["time"]
    for a in axes:
        a.axvline(fault["time"], color="tab:red", lw=1.2, alpha=0.8)
        if t_end > fault["time"]:
            a.axvspan(fault["time"], t_end, color="tab:red", alpha=0.07, lw=0)
    if not label:
        return
    left = fault["time"] < 0.6 * max(t_end, 1e-9)
    axes[0].annotate(
        f"fault: {fault['cause']} at sample {fault['sample']} (t = {fault['time']:.3f} s)",
        (fault["time"], 0.5),
        xycoords=("data", "axes fraction"),
        xytext=(6 if left else -6, 0),
        textcoords="offset points",
        color="tab:red",
        fontsize=9,
        ha="left" if left else "right",
        va="center",
        bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": "tab:red", "lw": 0.6, "alpha": 0.9},
    )


def tracking_figure(path, log: dict, title: str, fault: dict | None = None, n_ref: int | None = None) -> Path:
    """Position, tracking error and command of a run (PNG).

    Parameters
    ----------
    path : Path
        The PNG to write.
    log : dict
        Columns ``t`` (s), ``r``, ``y`` (mm), ``u`` (V), ``fault``.
    title : str
        Figure title.
    fault : dict, optional
        The latched fault (``cause``, ``sample``, ``time``).
    n_ref : int, optional
        Samples of the reference; later rows (the safe-state ramp) get no error.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ehatrack.reporting.figures import UNITS

    path = Path(path)
    t, r, y, u = log["t"], log["r"], log["y"], log["u"]
    ok = np.isfinite(y) & (log["fault"] == 0)
    if n_ref is not None:
        ok &= log["k"] < n_ref if "k" in log else np.arange(t.size) < n_ref
    fig, ax = plt.subplots(3, 1, figsize=(10, 7.8), sharex=True, height_ratios=(1.3, 1.0, 1.0))
    ax[0].plot(t, r, "k--", lw=1.0, label="reference r")
    ax[0].plot(t, np.where(ok, y, np.nan), color="tab:blue", lw=0.9, label="measured y")
    after = np.isfinite(y) & (log["fault"] != 0)
    if fault:
        after &= np.arange(t.size) != _row_of(log, fault["sample"])
    if np.any(after):
        ax[0].plot(t, np.where(after, y, np.nan), color="tab:red", lw=0.9, label="measured y, safe state")
    # the scale is the reference's and the readings' other than the faulted one: a glitch of 1e300 mm
    # (the cause of a range fault) would flatten everything else; it is drawn on the edge instead
    good = np.concatenate([r[np.isfinite(r)], y[ok | after]])
    if good.size:
        lo, hi = float(good.min()), float(good.max())
        pad = 0.06 * (hi - lo) if hi > lo else 1.0
        lo, hi = lo - pad, hi + pad
        ax[0].set_ylim(lo, hi)
        i = _row_of(log, fault["sample"]) if fault else -1
        if i >= 0:
            yf = y[i]
            if np.isfinite(yf) and lo <= yf <= hi:
                ax[0].plot(t[i], yf, "x", color="tab:red", ms=7, mew=1.5, label="faulted reading")
            else:
                edge = lo if np.isfinite(yf) and yf < lo else hi
                ax[0].plot(t[i], edge, "^" if edge == lo else "v", color="tab:red", ms=8, clip_on=False,
                           label=f"faulted reading ({yf:.3g} mm), off the scale")  # fmt: skip
    ax[0].set_ylabel(f"position ({UNITS['mm']})")
    e = np.where(ok, r - y, np.nan)
    _signal(ax[1], t, e, "tab:purple", "error r − y")
    ax[1].axhline(0.0, color="k", lw=0.6)
    ax[1].set_ylabel(f"tracking error ({UNITS['mm']})")
    _signal(ax[2], t, u, "tab:red", "command u", lw=0.7)
    ax[2].set_ylabel(f"valve command ({UNITS['V']})")
    ax[2].set_xlabel(f"time ({UNITS['s']})")
    if t.size:
        ax[2].set_xlim(float(t[0]), float(t[-1]))
    _mark_fault(ax, log, fault)
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(loc="best", fontsize=8, ncols=2, framealpha=0.85)
    fig.suptitle(f"Tracking: {title}")
    return _save(fig, path)


def timing_figure(path, log: dict, title: str, ts: float, fault: dict | None = None) -> Path:
    """Wake-up lateness, compute and I/O time per sample and their distributions (PNG).

    Parameters
    ----------
    path : Path
        The PNG to write.
    log : dict
        Columns ``t`` (s) and the :data:`TIMING_SERIES` columns (µs; a column
        of NaN, as the Python loop's I/O when not measured, is left out).
    title : str
        Figure title.
    ts : float
        Sample time, s: the overrun limit drawn on both panels.
    fault : dict, optional
        The latched fault, marked on the time panel.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ehatrack.reporting.figures import UNITS, envelope

    us = UNITS["us"]
    path = Path(path)
    keep = loop_rows(log)  # the final safe write is not a sample
    log = {c: np.asarray(v)[keep] for c, v in log.items()}
    t = log["t"]
    period_us = ts * 1e6
    series = [(c, lbl, col) for c, lbl, col in TIMING_SERIES if c in log and np.any(np.isfinite(log[c]))]
    top = max([period_us * 1.6] + [float(np.nanmax(log[c])) * 1.3 for c, _, _ in series if log[c].size])
    fig, (a_t, a_h) = plt.subplots(1, 2, figsize=(11, 4.6), width_ratios=(1.6, 1.0))
    for col, label, color in series:
        x = log[col]
        if t.size > BAND_ABOVE:
            tc, lo, hi, _ = envelope(t, x, _bin_width(t))
            a_t.fill_between(tc, lo, hi, color=color, alpha=0.3, lw=0)
            a_t.plot(tc, hi, color=color, lw=0.8, label=f"{label}, max per bin")
        else:
            a_t.plot(t, x, color=color, lw=0.7, label=label)
    a_t.axhline(period_us, color="k", lw=0.9, ls="--", label=f"one period ({period_us:g} {us}): overrun above")
    a_t.set_yscale("symlog", linthresh=1.0, linscale=0.4)
    a_t.set_ylim(0.0, top)
    a_t.set_xlabel(f"time ({UNITS['s']})")
    a_t.set_ylabel(f"time per sample ({us})")
    if t.size:
        a_t.set_xlim(float(t[0]), float(t[-1]))
    _mark_fault([a_t], log, fault, label=False)
    a_t.set_title("per sample (shaded: min-max per time bin)" if t.size > BAND_ABOVE else "per sample", fontsize=10)

    edges = np.concatenate([[0.0, 0.25, 0.5, 0.75], np.geomspace(1.0, top, 70)])
    for col, label, color in series:
        x = log[col][np.isfinite(log[col])]
        if not x.size:
            continue
        a_h.hist(np.clip(x, 0.0, top), bins=edges, histtype="step", color=color, lw=1.2, label=label)
        p99 = float(np.percentile(x, 99))
        a_h.axvline(p99, color=color, lw=0.8, ls=":")
        row = [c for c, _, _ in series].index(col)
        right = p99 > top / 8  # near the right edge: the label goes left of its line
        a_h.annotate(
            f"p99 {p99:.3g}" if p99 < 1000 else f"p99 {p99:.0f}",
            (p99, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(-2 if right else 2, -10 - 10 * row),
            textcoords="offset points",
            fontsize=7,
            color=color,
            ha="right" if right else "left",
        )
    a_h.axvline(period_us, color="k", lw=0.9, ls="--")
    a_h.set_xscale("symlog", linthresh=1.0, linscale=0.4)
    a_h.set_xlim(0.0, top)
    a_h.set_yscale("log")
    a_h.set_xlabel(f"time per sample ({us})")
    a_h.set_ylabel("samples")
    a_h.set_title("distribution (dotted: 99th percentile)", fontsize=10)
    for a in (a_t, a_h):
        a.grid(alpha=0.3, which="major")
    handles, labels = a_t.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncols=len(labels), fontsize=8, frameon=False)
    fig.suptitle(f"Loop timing: {title}")
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return _save(fig, path)


def write_run_figures(
    out, stem: str, log: dict, title: str, ts: float, fault: dict | None = None, n_ref: int | None = None
) -> list[Path]:
    """The tracking and timing figures of a run: ``<stem>.png`` and ``<stem>_timing.png`` in ``out``.

    Parameters
    ----------
    out : Path
        Folder (exists).
    stem : str
        File name stem (``run`` or ``realtime``).
    log : dict
        The run's log columns (see :func:`tracking_figure` and :func:`timing_figure`).
    title : str
        Title of both figures.
    ts : float
        Sample time, s.
    fault : dict, optional
        The latched fault, if any.
    n_ref : int, optional
        Samples of the reference (rows after it are the safe-state ramp).

    Returns
    -------
    list of Path
        The two PNGs.
    """
    out = Path(out)
    return [
        tracking_figure(out / f"{stem}.png", log, title, fault, n_ref),
        timing_figure(out / f"{stem}_timing.png", log, title, ts, fault),
    ]
