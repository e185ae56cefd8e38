"""Figure style and helpers shared by every report (reproduce, studies, twin, real time).

Helpers for long sampled signals that would otherwise print as solid blocks:
:func:`envelope` (min / max / mean per time bin) and :func:`plot_band` (the
envelope as a light band with its mean as a line), :func:`steps_window` for a
few samples drawn as what they are (held values), :func:`mark_zoom` to outline
a zoomed region on the overview and letter it.  Unit symbols follow SI: µs, mm,
V, s (``UNITS``).

Example
-------
>>> import numpy as np
>>> import matplotlib
>>> matplotlib.use("Agg")
>>> import matplotlib.pyplot as plt
>>> from ehatrack.reporting.figures import COLORS, envelope, plot_band, save_figure
>>> t = np.arange(0, 10, 0.005)
>>> u = np.sin(t) + np.where(np.arange(t.size) % 2, 1.0, -1.0)  # switching at the Nyquist rate
>>> tc, lo, hi, mean = envelope(t, u, 0.1)
>>> bool(np.allclose(hi - lo, 2.0, atol=0.11)) and bool(np.allclose(mean, np.sin(tc), atol=0.01))
True
>>> fig, ax = plt.subplots()
>>> _ = plot_band(ax, t, u, 0.1, COLORS["DSMC"], "u(k), 0.1 s min-max", "0.1 s mean")
>>> plt.close(fig)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["COLORS", "UNITS", "save_figure", "envelope", "plot_band", "steps_window", "mark_zoom", "moving_mean"]

#: One colour per controller, the same in every figure.
COLORS = {"DSMC": "tab:red", "LQR": "tab:blue", "PID": "tab:green", "DSMC+DOB": "tab:purple", "LQR+DOB": "tab:cyan"}

#: Unit symbols used in labels.
UNITS = {"us": "µs", "ms": "ms", "mm": "mm", "V": "V", "s": "s", "deg": "°", "Hz": "Hz"}


def save_figure(fig, path: Path, dpi: int = 110, tight: bool = True) -> Path:
    """Lay out, write as PNG and close a matplotlib figure.

    Parameters
    ----------
    fig : matplotlib Figure
        The figure.
    path : Path
        Where to write the PNG.
    dpi : int
        Resolution (110: about 1100 px across a 10 inch figure).
    tight : bool
        Lay out with ``tight_layout`` first (unless the figure has a layout
        engine).  Figures with fixed margins (``subplots_adjust``) pass False:
        measuring every label costs about as much as drawing the figure.
    """
    if tight and fig.get_layout_engine() is None:
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return Path(path)


def envelope(t, x, width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Min, max and mean of ``x`` over consecutive bins of ``width`` (units of ``t``).

    Parameters
    ----------
    t : array_like
        Uniform sample instants.
    x : array_like
        Signal, same length.
    width : float
        Bin width; at least one sample per bin.

    Returns
    -------
    tc, lo, hi, mean : ndarray
        Bin centres and the signal's minimum, maximum and mean in each bin.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    n = max(1, round(width / dt))
    m = x.size // n
    if m == 0:
        return t[:1], x[:1], x[:1], x[:1]
    xb = x[: m * n].reshape(m, n)
    tc = t[: m * n].reshape(m, n).mean(axis=1)
    return tc, xb.min(axis=1), xb.max(axis=1), xb.mean(axis=1)


def moving_mean(x, n: int) -> np.ndarray:
    """Centred moving mean of ``x`` over ``n`` samples (same length; shorter windows at the ends)."""
    x = np.asarray(x, dtype=float)
    n = max(1, int(n))
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(x.size)
    lo = np.clip(i - n // 2, 0, x.size)
    hi = np.clip(i - n // 2 + n, 0, x.size)
    return (c[hi] - c[lo]) / (hi - lo)


def plot_band(ax, t, x, width: float, color, label: str | None = None, mean_label: str | None = None):
    """Draw ``x`` as its min-max band per ``width`` bin (light) with the bin mean as a line.

    Parameters
    ----------
    ax : matplotlib Axes
        Where to draw.
    t, x : array_like
        Samples.
    width : float
        Bin width (units of ``t``).
    color : color
        Colour of both band and line.
    label, mean_label : str, optional
        Legend entries of the band and of the mean.

    Returns
    -------
    band, line
        The matplotlib artists.
    """
    tc, lo, hi, mean = envelope(t, x, width)
    band = ax.fill_between(tc, lo, hi, color=color, alpha=0.25, lw=0, label=label)
    (line,) = ax.plot(tc, mean, color=color, lw=1.0, label=mean_label)
    return band, line


def steps_window(ax, t, x, t0: float, t1: float, color, label: str | None = None, **kw):
    """Samples of ``x`` with ``t0 <= t < t1`` as held values (zero-order hold) with a dot per sample."""
    t = np.asarray(t)
    sel = (t >= t0) & (t < t1)
    (line,) = ax.plot(t[sel], np.asarray(x)[sel], drawstyle="steps-post", color=color, lw=1.0, label=label, **kw)
    ax.plot(t[sel], np.asarray(x)[sel], ".", color=color, ms=3)
    return line


def mark_zoom(ax, x0: float, x1: float, y0: float, y1: float, letter: str) -> None:
    """Outline the region ``[x0, x1] x [y0, y1]`` on an overview and put ``letter`` beside it."""
    from matplotlib.patches import Rectangle

    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="0.25", lw=0.9, ls="-", zorder=5))
    ax.annotate(
        letter,
        (x1, y1),
        xytext=(3, 3),
        textcoords="offset points",
        fontsize=9,
        fontweight="bold",
        color="0.15",
        zorder=6,
    )
