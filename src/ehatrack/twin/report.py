"""Bode comparison figure of the twin against its reference model."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ehatrack.twin.calibrate import CalibrationResult

__all__ = ["bode_figure"]


def bode_figure(result: CalibrationResult, path) -> Path:
    """Write a gain/phase comparison (and the errors) of ``result`` to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    f = result.freq_hz
    fig, ax = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    ax[0].semilogx(f, 20 * np.log10(np.abs(result.reference)), "k-", label="eq. (10)")
    ax[0].semilogx(f, 20 * np.log10(np.abs(result.twin)), "C1--", label="twin, small signal at mid-stroke")
    ax[0].set_ylabel("gain, dB (mm/V)")
    ax[0].legend()
    ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(result.reference))), "k-")
    ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(result.twin))), "C1--")
    ax[1].set_ylabel("phase, deg")
    ax[2].semilogx(f, result.gain_error_db, "C0-", label="gain error, dB")
    ax[2].semilogx(f, result.phase_error_deg / 5.0, "C3-", label="phase error / 5 deg")
    ax[2].axhspan(-1, 1, color="0.9", zorder=0, label="target band")
    ax[2].set_ylabel("error")
    ax[2].set_xlabel("frequency, Hz")
    ax[2].legend(loc="best", fontsize=8)
    ax[0].set_title(f"twin vs eq. (10): max {result.max_gain_error_db:.2f} dB, {result.max_phase_error_deg:.2f} deg")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
