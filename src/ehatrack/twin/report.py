"""Bode comparison figure of the twin against its reference model."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ehatrack.reporting.figures import save_figure
from ehatrack.twin.calibrate import CalibrationResult

__all__ = ["bode_figure"]

#: Calibration targets: gain within 1 dB, phase within 5 degrees.
GAIN_TOL_DB, PHASE_TOL_DEG = 1.0, 5.0


def bode_figure(result: CalibrationResult, path) -> Path:
    """Write the gain and phase of twin and reference, and their errors against the targets, to ``path`` (PNG).

    Parameters
    ----------
    result : CalibrationResult
        A comparison or a calibration (:mod:`ehatrack.twin.calibrate`).
    path : str or Path
        PNG file to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    f = result.freq_hz
    fig, ax = plt.subplots(
        4, 1, figsize=(7.5, 9.2), sharex=True, height_ratios=[1.3, 1.3, 1, 1],
        gridspec_kw={"left": 0.12, "right": 0.97, "top": 0.94, "bottom": 0.06, "hspace": 0.12},
    )  # fmt: skip
    ax[0].semilogx(f, 20 * np.log10(np.abs(result.reference)), "k-", label="eq. (10)")
    ax[0].semilogx(f, 20 * np.log10(np.abs(result.twin)), "C1--", label="twin, small signal at mid-stroke")
    ax[0].set_ylabel("gain (dB re 1 mm/V)")
    ax[0].legend(loc="lower left", fontsize=8.5)
    ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(result.reference))), "k-")
    ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(result.twin))), "C1--")
    ax[1].set_ylabel("phase (°)")
    for a, err, tol, unit in (
        (ax[2], result.gain_error_db, GAIN_TOL_DB, "dB"),
        (ax[3], result.phase_error_deg, PHASE_TOL_DEG, "°"),
    ):
        a.axhspan(-tol, tol, color="0.9", zorder=0, label=f"target ±{tol:g}{'' if unit == '°' else ' '}{unit}")
        a.semilogx(f, err, "C0-" if unit == "dB" else "C3-")
        a.axhline(0, color="k", lw=0.6)
        a.set_ylabel(f"{'gain' if unit == 'dB' else 'phase'} error ({unit})")
        a.legend(loc="upper right", fontsize=8)
        lim = max(1.6 * tol, 1.1 * float(np.max(np.abs(err))))
        a.set_ylim(-lim, lim)
    start = result.within_from_hz(GAIN_TOL_DB, PHASE_TOL_DEG)
    if start is not None and start > f[0]:
        for a in ax:
            a.axvspan(f[0], start, color="tab:orange", alpha=0.08, lw=0)
        ax[3].text(
            f[0] * 1.05, ax[3].get_ylim()[0], " eq. (10)'s pole at z = 1.0018\n (no physical cylinder has it)",
            fontsize=7.5, va="bottom", color="tab:orange",
        )  # fmt: skip
    ax[3].set_xlabel("frequency (Hz)")
    ax[0].set_title(
        f"twin vs eq. (10): max {result.max_gain_error_db:.2f} dB, {result.max_phase_error_deg:.2f}°"
        + (f"; within target from {start:.2f} Hz" if start is not None else ""),
        fontsize=10,
    )
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    ticks = [t for t in (0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100) if f[0] <= t <= f[-1]]
    ax[3].xaxis.set_major_locator(FixedLocator(ticks))
    ax[3].xaxis.set_major_formatter(ScalarFormatter())
    ax[3].xaxis.set_minor_formatter(NullFormatter())
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    return save_figure(fig, path, tight=False)
