"""Calibrate the twin's valve dynamics, delay and flow gain against eq. (10).

The twin's small-signal response at mid-stroke, sampled at Ts
(:func:`~ehatrack.twin.linearize.linearize`), is fitted to a reference
discrete model (eq. (10) by default) over a band (0.5-20 Hz) by least squares
on the gain error (dB) and the phase error (degrees, 5 deg counted like
1 dB).  A second pass raises the residuals to the 4th power (an L8 norm)
to approach the min-max fit the acceptance bound (1 dB, 5 deg) asks for.

Fitted: spool natural frequency and damping, DAQ delay, rated flow.  Every
other parameter is the bench's and stays as given.  The search is the twin
fit's (:func:`ehatrack.twin.fit.fit_parameters`) with the reference model's
frequency response as its target: this calibration is the case of
``ehatrack twin fit`` where the "data" are eq. (10).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.model.discrete import DiscreteModel, as_model, paper_model
from ehatrack.twin.fit import fit_parameters
from ehatrack.twin.linearize import linearize
from ehatrack.twin.params import TwinParams

__all__ = ["CalibrationResult", "calibrate", "compare", "response_residual", "FITTED", "BAND_HZ", "FIT_BAND_HZ"]

#: The fitted parameters (search ranges: :data:`ehatrack.twin.fit.FREE_PARAMETERS`).
FITTED = ("natural_frequency_rad_s", "damping", "delay_s", "rated_flow_l_min")
#: Acceptance band of the calibration, Hz.
BAND_HZ = (0.5, 20.0)
#: Band the fit sees, Hz.  It reaches past the acceptance band: fitted on
#: 0.5-20 Hz alone, the spool comes out lightly damped (zeta ~ 0.26 at 29 Hz),
#: 2 dB above eq. (10) at 25-28 Hz, right where the Table I PID crosses -180 deg
#: with a 1.9 dB gain margin -- the PID then limit-cycles on the twin although
#: it is stable on eq. (10).  Fitting to 30 Hz keeps the acceptance numbers and
#: stays within 0.3 dB of eq. (10) up to 50 Hz.
FIT_BAND_HZ = (0.5, 30.0)
#: Phase error (deg) weighted like 1 dB of gain error.
PHASE_PER_DB = 5.0


@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of :func:`calibrate` (or :func:`compare` with ``fitted`` empty)."""

    params: TwinParams
    freq_hz: np.ndarray
    twin: np.ndarray  #: complex response of the twin, mm/V
    reference: np.ndarray  #: complex response of the reference, mm/V
    fitted: dict = field(default_factory=dict)
    initial: dict = field(default_factory=dict)

    @property
    def gain_error_db(self) -> np.ndarray:
        """20 log10 |twin/reference| per frequency, dB."""
        return 20 * np.log10(np.abs(self.twin / self.reference))

    @property
    def phase_error_deg(self) -> np.ndarray:
        """angle(twin/reference) per frequency, degrees."""
        return np.degrees(np.angle(self.twin / self.reference))

    @property
    def max_gain_error_db(self) -> float:
        """Largest |gain error| over the band, dB."""
        return float(np.max(np.abs(self.gain_error_db)))

    @property
    def max_phase_error_deg(self) -> float:
        """Largest |phase error| over the band, degrees."""
        return float(np.max(np.abs(self.phase_error_deg)))

    def within(self, gain_db: float = 1.0, phase_deg: float = 5.0) -> bool:
        """Whether the whole band is within the bounds."""
        return self.max_gain_error_db <= gain_db and self.max_phase_error_deg <= phase_deg

    def within_from_hz(self, gain_db: float = 1.0, phase_deg: float = 5.0) -> float | None:
        """Lowest band frequency from which on every error is within the bounds (None: never)."""
        ok = (np.abs(self.gain_error_db) <= gain_db) & (np.abs(self.phase_error_deg) <= phase_deg)
        bad = np.flatnonzero(~ok)
        if bad.size == 0:
            return float(self.freq_hz[0])
        if bad[-1] == ok.size - 1:
            return None
        return float(self.freq_hz[bad[-1] + 1])

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        worst_p = int(np.argmax(np.abs(self.phase_error_deg)))
        worst_g = int(np.argmax(np.abs(self.gain_error_db)))
        return {
            "band_hz": [float(self.freq_hz[0]), float(self.freq_hz[-1])],
            "max_gain_error_db": self.max_gain_error_db,
            "max_phase_error_deg": self.max_phase_error_deg,
            "worst_gain_at_hz": float(self.freq_hz[worst_g]),
            "worst_phase_at_hz": float(self.freq_hz[worst_p]),
            "within_1db_5deg": self.within(),
            "within_from_hz": self.within_from_hz(),
            "fitted": dict(self.fitted),
            "initial": dict(self.initial),
        }


def _band(n_freq: int, band=BAND_HZ) -> np.ndarray:
    lo, hi = band
    if not (0 < lo < hi):
        raise EhatrackError(f"calibration band must satisfy 0 < low < high, got {band}")
    return np.logspace(np.log10(lo), np.log10(hi), int(n_freq))


def _reference_response(model: DiscreteModel, freq_hz: np.ndarray) -> np.ndarray:
    z = np.exp(1j * 2 * np.pi * freq_hz * model.ts)
    return np.polyval(model.num, z) / np.polyval(model.den, z)


def compare(params: TwinParams, reference=None, n_freq: int = 60, band=BAND_HZ) -> CalibrationResult:
    """The twin's small-signal response against ``reference`` (eq. (10) if None), no fitting."""
    model = paper_model() if reference is None else as_model(reference)
    if abs(model.ts - params.sample_time_s) > 1e-12:
        raise EhatrackError(
            f"the reference model's sample time {model.ts} s differs from the twin's {params.sample_time_s} s"
        )
    freq = _band(n_freq, band)
    return CalibrationResult(params, freq, linearize(params).freqresp(freq), _reference_response(model, freq))


def response_residual(params: TwinParams, freq_hz: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Gain error (dB) then phase error (deg / :data:`PHASE_PER_DB`) of the twin against a response.

    Parameters
    ----------
    params : TwinParams
        The twin.
    freq_hz : ndarray
        Frequencies, Hz.
    reference : ndarray
        The reference's complex response at ``freq_hz``, mm/V.
    """
    e = linearize(params).freqresp(freq_hz) / reference
    return np.concatenate([20 * np.log10(np.abs(e)), np.degrees(np.angle(e)) / PHASE_PER_DB])


def calibrate(
    params: TwinParams, reference=None, n_freq: int = 60, band=BAND_HZ, fit_band=FIT_BAND_HZ
) -> CalibrationResult:
    """Fit :data:`FITTED` so the twin's sampled small-signal response matches ``reference``.

    Parameters
    ----------
    params : TwinParams
        Starting parameters (also the fixed bench values).
    reference : DiscreteModel or python-control TransferFunction, optional
        Discrete model with the twin's sample time; eq. (10) if None.
    n_freq : int
        Log-spaced frequencies in the band.
    band : tuple of float
        Acceptance band, Hz: the result's errors are reported over it.
    fit_band : tuple of float
        Band the least-squares fit matches, Hz (see :data:`FIT_BAND_HZ`).

    Returns
    -------
    CalibrationResult
        With the calibrated parameters, both responses and the fitted values.
    """
    model = paper_model() if reference is None else as_model(reference)
    start = compare(params, model, n_freq, band)
    fit = compare(params, model, n_freq, fit_band)
    freq, ref = fit.freq_hz, fit.reference

    def residual(p: TwinParams) -> np.ndarray:
        return response_residual(p, freq, ref)

    # one case of the twin fit: the target is the reference's frequency response, not records
    result = fit_parameters(params, list(FITTED), residual, powers=(1.0, 4.0), diff_step=1e-4, robust_covariance=False)
    best = result.params
    final = compare(best, model, n_freq, band)
    fitted = {n: float(v) for n, v in zip(result.names, result.values, strict=True)}
    initial = {n: float(getattr(params, n)) for n in FITTED}
    initial["max_gain_error_db"] = start.max_gain_error_db
    initial["max_phase_error_deg"] = start.max_phase_error_deg
    return CalibrationResult(best, final.freq_hz, final.twin, final.reference, fitted, initial)
