"""Non-parametric frequency response from data, with confidence bands.

Two estimators of ``G(e^{jωTs})`` from one record, both as MATLAB's and
Ljung's (*System Identification*, 2nd ed., §6.3–6.4) and Bendat & Piersol's
(*Random Data*, §9.2) define them:

* :func:`spa` – **Blackman–Tukey**: sample covariances ``R_zu(τ)`` up to lag
  ``M``, a Hann lag window ``w(τ) = (1 + cos(πτ/M))/2``, Fourier transform;
  ``Ĝ = Φ̂_yz / Φ̂_uz``.  Variance ``Var Ĝ ≈ (C_w/N) Φ_v Φ_z / |Φ_uz|²`` with
  ``C_w = Σ w(τ)² ≈ 0.75 M`` (for open-loop data ``z = u``: ``(C_w/N) Φ_v/Φ_u``).
* :func:`welch` – **Welch-averaged ETFE**: Hann-windowed segments, 50 %
  overlap, averaged (cross-)periodograms (:func:`scipy.signal.csd`),
  ``Ĝ = P_zy / P_zu``; variance as above with ``C_w/N`` replaced by
  ``1/n_eff``, the effective number of independent averages of the
  overlapped segments (Welch 1967).

``z`` is the input itself for open-loop data.  **In closed loop** the input
is correlated with the noise and ``Φ_yu/Φ_u`` is biased towards ``-1/K``;
giving the reference (``reference=`` the name of a column, usually ``r``)
makes ``z = r``, the joint input–output estimate ``Φ_yr/Φ_ur``, which is
consistent because r is independent of the noise.

Bands are pointwise, ``±z_{(1+c)/2}`` standard deviations of the magnitude
(``σ/√2``) and phase (``σ/(√2 |Ĝ|)``), ``σ² = Var Ĝ`` of the circular complex
error.  They only cover the *variance*: leakage and, for nonlinear plants,
the nonlinear distortion are not in them (the coherence shows the latter).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import norm

from ehatrack.errors import EhatrackError

__all__ = ["FrequencyResponse", "spa", "welch", "model_response", "compare_response"]


@dataclass
class FrequencyResponse:
    """A non-parametric frequency-response estimate with its uncertainty.

    Attributes
    ----------
    freq_hz : ndarray
        Frequencies, Hz.
    response : ndarray
        Complex ``Ĝ`` (units of y per unit of u, e.g. mm/V).
    std : ndarray
        Standard deviation ``σ`` of the complex estimate (``√Var Ĝ``).
    coherence : ndarray
        Squared coherence between the instrument z and y, 0..1 (how much of y
        is linear in z at that frequency).
    noise_spectrum : ndarray
        Estimated disturbance spectrum ``Φ_v`` in the estimator's scaling
        (per rad/sample for spa, per Hz for Welch).
    method : str
        ``"spa"`` or ``"welch"``.
    description : str
        Settings in words (window, length, averages, instrument).
    confidence : float
        Level of the bands.
    """

    freq_hz: np.ndarray
    response: np.ndarray
    std: np.ndarray
    coherence: np.ndarray
    noise_spectrum: np.ndarray
    method: str
    description: str
    confidence: float = 0.99
    info: dict = field(default_factory=dict)

    def to_frd(self, ts: float | None = None):
        """The estimate as python-control frequency-response data (``control.FRD``).

        Parameters
        ----------
        ts : float, optional
            Sample time of the data, s, kept as the FRD's ``dt`` (None: a continuous-time FRD).

        Returns
        -------
        control.FrequencyResponseData
            ``response`` at ``omega = 2 pi freq_hz`` (rad/s).
        """
        import control

        return control.frd(self.response, 2 * np.pi * self.freq_hz, dt=0 if ts is None else ts, name=self.method)

    @property
    def z(self) -> float:
        """Normal quantile of the two-sided bands."""
        return float(norm.ppf(0.5 + self.confidence / 2))

    def region_radius(self) -> np.ndarray:
        """Radius of the confidence disc about ``Ĝ`` in the complex plane.

        The error is circular complex Gaussian with ``E|δ|² = σ²``, so
        ``P(|δ| <= ρ) = 1 - exp(-ρ²/σ²)`` and ``ρ = σ √(-ln(1 - c))``.
        """
        return self.std * np.sqrt(-np.log(1.0 - self.confidence))

    @property
    def magnitude(self) -> np.ndarray:
        """``|Ĝ|``."""
        return np.abs(self.response)

    def magnitude_band(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper band of ``|Ĝ|`` (the lower one clipped above zero)."""
        half = self.z * self.std / np.sqrt(2)
        mag = self.magnitude
        return np.maximum(mag - half, mag * 1e-3), mag + half

    def phase_band_deg(self) -> np.ndarray:
        """Half-width of the phase band, degrees (at most 180)."""
        mag = np.maximum(self.magnitude, 1e-300)
        return np.minimum(np.degrees(self.z * self.std / (np.sqrt(2) * mag)), 180.0)

    @property
    def relative_std(self) -> np.ndarray:
        """``σ / |Ĝ|``: the relative uncertainty."""
        return self.std / np.maximum(self.magnitude, 1e-300)

    def reliable(self, max_relative_std: float = 0.2) -> np.ndarray:
        """Frequencies where the estimate is precise enough to judge a model (``σ/|Ĝ| <= max``)."""
        return self.relative_std <= max_relative_std

    def to_dict(self) -> dict:
        """Plain numbers."""
        return {
            "method": self.method,
            "description": self.description,
            "confidence": self.confidence,
            "freq_hz": self.freq_hz,
            "magnitude": self.magnitude,
            "phase_deg": np.degrees(np.unwrap(np.angle(self.response))),
            "std": self.std,
            "coherence": self.coherence,
            **self.info,
        }


def _signals(data, reference: str | None):
    u = np.asarray(data.u, dtype=float)
    y = np.asarray(data.y, dtype=float)
    if reference is None:
        return u, y, u, "the input u (open-loop estimate)"
    if reference not in data.extra:
        have = ", ".join(data.extra) or "none"
        raise EhatrackError(f"no reference signal '{reference}' in the data (extra signals: {have})")
    z = np.asarray(data.extra[reference], dtype=float)
    if np.ptp(z) == 0:
        raise EhatrackError(f"the reference '{reference}' is constant: it cannot serve as instrument")
    return u, y, z - z.mean(), f"the reference {reference} (joint input-output estimate, consistent in closed loop)"


def _check(data, need: int):
    if data.n < need:
        raise EhatrackError(f"a frequency-response estimate needs at least {need} samples, got {data.n}")
    if np.ptp(data.u) == 0:
        raise EhatrackError("the input is constant: no frequency response can be estimated")


def _finish(freq, g, var, phi_zy, phi_zz, phi_yy, phi_v, method, desc, confidence, info):
    with np.errstate(divide="ignore", invalid="ignore"):
        coh = np.clip(np.abs(phi_zy) ** 2 / (phi_zz * phi_yy), 0.0, 1.0)
    return FrequencyResponse(
        freq, g, np.sqrt(np.maximum(var, 0.0)), coh, np.maximum(phi_v, 0.0), method, desc, confidence, info
    )


def _ratio_and_variance(phi_zy, phi_zu, phi_zz, phi_uu, phi_yy, phi_uy, factor):
    """``Ĝ = Φ_zy/Φ_zu`` (Φ_ab = E[conj(A) B]), the disturbance spectrum and Var Ĝ."""
    g = phi_zy / phi_zu
    # Φ_v of v = y - G u: Φ_y - 2 Re(G conj(Φ_uy)) ... written with Φ_uy = E[conj(U) Y].
    phi_v = np.real(phi_yy - 2 * np.real(np.conj(g) * phi_uy) + np.abs(g) ** 2 * phi_uu)
    var = factor * np.maximum(phi_v, 0.0) * np.real(phi_zz) / np.abs(phi_zu) ** 2
    return g, phi_v, var


def _log_grid(f_lo: float, f_hi: float, n: int) -> np.ndarray:
    return np.logspace(np.log10(f_lo), np.log10(f_hi), int(n))


def spa(
    data,
    lags: int | None = None,
    freq_hz=None,
    reference: str | None = None,
    confidence: float = 0.99,
) -> FrequencyResponse:
    """Blackman–Tukey spectral analysis estimate of the frequency response (MATLAB ``spa``).

    Parameters
    ----------
    data : IOData
        The record (detrend it first); not modified.
    lags : int, optional
        Lag window width M, samples: resolution about ``1/(M Ts)`` Hz,
        variance ``∝ M/N``.  Default ``min(N/20, 512)``.
    freq_hz : array_like, optional
        Frequencies, Hz; default 300 log-spaced from ``1/(M Ts)`` to
        0.98 × Nyquist.
    reference : str, optional
        Name of an extra signal (e.g. ``"r"``) used as instrument: required
        for a consistent estimate from closed-loop data.
    confidence : float, optional
        Level of the bands.

    Returns
    -------
    FrequencyResponse
    """
    n = data.n
    _check(data, 64)
    m = int(lags) if lags is not None else int(min(n // 20, 512))
    if not 4 <= m <= n // 2:
        raise EhatrackError(f"the lag window must hold 4 to N/2 = {n // 2} lags, got {m}")
    u, y, z, zdesc = _signals(data, reference)
    u = u - u.mean()
    y = y - y.mean()
    ts = data.ts
    f_nyq = 0.5 / ts
    freq = (
        _log_grid(1.0 / (m * ts), 0.98 * f_nyq, 300)
        if freq_hz is None
        else np.atleast_1d(np.asarray(freq_hz, dtype=float))
    )
    if np.any(freq <= 0) or np.any(freq >= f_nyq):
        raise EhatrackError(f"frequencies must lie in (0, {f_nyq:g}) Hz")
    tau = np.arange(-m, m + 1)
    w = 0.5 * (1 + np.cos(np.pi * tau / m))
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    spectra = {k: np.fft.rfft(v, nfft) for k, v in (("u", u), ("y", y), ("z", z))}

    def cov(a, b):
        """R_ab(τ) = (1/N) Σ_k a(k-τ)... as E[a(k) b(k+τ)] for τ = -M..M."""
        c = np.fft.irfft(np.conj(spectra[a]) * spectra[b], nfft) / n
        return np.concatenate([c[-m:], c[: m + 1]])

    e = np.exp(-1j * np.outer(2 * np.pi * freq * ts, tau))

    def spec(a, b):
        return e @ (w * cov(a, b))

    phi_zy, phi_zu, phi_zz = spec("z", "y"), spec("z", "u"), np.real(spec("z", "z"))
    phi_uu, phi_yy, phi_uy = np.real(spec("u", "u")), np.real(spec("y", "y")), spec("u", "y")
    c_w = float(np.sum(w**2))
    g, phi_v, var = _ratio_and_variance(phi_zy, phi_zu, phi_zz, phi_uu, phi_yy, phi_uy, c_w / n)
    desc = f"Blackman-Tukey (spa), Hann lag window M = {m} lags ({1 / (m * ts):.3g} Hz resolution), instrument {zdesc}"
    info = {"lags": m, "resolution_hz": 1.0 / (m * ts), "instrument": reference or "u", "samples": n}
    return _finish(freq, g, var, phi_zy, phi_zz, phi_yy, phi_v, "spa", desc, confidence, info)


def _n_effective(window: np.ndarray, step: int, segments: int) -> float:
    """Welch's effective number of averages of overlapped segments."""
    w2 = float(np.sum(window**2))
    rho = 0.0
    for j in range(1, segments):
        shift = j * step
        if shift >= window.size:
            break
        r = float(np.sum(window[:-shift] * window[shift:])) / w2
        rho += 2 * (1 - j / segments) * r**2
    return segments / (1 + rho)


def welch(
    data,
    segment: int | None = None,
    overlap: float = 0.5,
    reference: str | None = None,
    confidence: float = 0.99,
    freq_hz=None,
) -> FrequencyResponse:
    """Welch-averaged empirical transfer function estimate (H1 / joint input-output).

    Parameters
    ----------
    data : IOData
        The record; not modified.
    segment : int, optional
        Segment length, samples (resolution ``1/(segment Ts)`` Hz).  Default
        the power of two nearest ``N/8``, at most 8192.
    overlap : float, optional
        Fraction of segment overlap, ``0 <= overlap < 1``.
    reference : str, optional
        Instrument for closed-loop data (see :func:`spa`).
    confidence : float, optional
        Level of the bands.
    freq_hz : array_like, optional
        If given, the estimate is interpolated (linearly in magnitude and
        unwrapped phase) onto these frequencies.

    Returns
    -------
    FrequencyResponse
    """
    from scipy.signal import csd, get_window

    n = data.n
    _check(data, 64)
    if segment is None:
        segment = int(min(8192, 2 ** round(np.log2(max(n / 8, 16)))))
    segment = int(segment)
    if not 16 <= segment <= n:
        raise EhatrackError(f"the Welch segment must hold 16 to N = {n} samples, got {segment}")
    if not 0 <= overlap < 1:
        raise EhatrackError(f"the overlap must lie in [0, 1), got {overlap}")
    u, y, z, zdesc = _signals(data, reference)
    fs = 1.0 / data.ts
    nover = round(overlap * segment)
    kw = dict(fs=fs, window="hann", nperseg=segment, noverlap=nover, detrend="constant")
    f, p_zy = csd(z, y, **kw)
    _, p_zu = csd(z, u, **kw)
    _, p_zz = csd(z, z, **kw)
    _, p_uu = csd(u, u, **kw)
    _, p_yy = csd(y, y, **kw)
    _, p_uy = csd(u, y, **kw)
    keep = (f > 0) & (f < 0.5 * fs)
    f = f[keep]
    p_zy, p_zu, p_zz, p_uu, p_yy, p_uy = (p[keep] for p in (p_zy, p_zu, p_zz, p_uu, p_yy, p_uy))
    step = segment - nover
    segments = 1 + (n - segment) // step
    n_eff = _n_effective(get_window("hann", segment), step, segments)
    g, phi_v, var = _ratio_and_variance(p_zy, p_zu, np.real(p_zz), np.real(p_uu), np.real(p_yy), p_uy, 1.0 / n_eff)
    coh_num = p_zy
    zz, yy = np.real(p_zz), np.real(p_yy)
    if freq_hz is not None:
        fq = np.atleast_1d(np.asarray(freq_hz, dtype=float))
        mag = np.interp(fq, f, np.abs(g))
        ph = np.interp(fq, f, np.unwrap(np.angle(g)))
        g = mag * np.exp(1j * ph)
        var = np.interp(fq, f, var)
        phi_v = np.interp(fq, f, phi_v)
        coh_num = np.interp(fq, f, np.abs(p_zy))
        zz, yy = np.interp(fq, f, zz), np.interp(fq, f, yy)
        f = fq
    desc = (
        f"Welch-averaged ETFE, Hann segments of {segment} samples ({fs / segment:.3g} Hz resolution), "
        f"{100 * overlap:.0f} % overlap, {segments} segments ({n_eff:.1f} effective averages), instrument {zdesc}"
    )
    info = {
        "segment": segment,
        "overlap": overlap,
        "segments": segments,
        "effective_averages": n_eff,
        "resolution_hz": fs / segment,
        "instrument": reference or "u",
        "samples": n,
    }
    return _finish(f, g, var, coh_num, zz, yy, phi_v, "welch", desc, confidence, info)


def model_response(model, freq_hz) -> np.ndarray:
    """Complex response of a discrete model at ``freq_hz`` (Hz).

    Parameters
    ----------
    model : IdentResult, DiscreteModel or python-control TransferFunction
        Discrete SISO model.
    freq_hz : array_like
        Frequencies, Hz.
    """
    from ehatrack.model.discrete import as_model

    m = as_model(model.model if hasattr(model, "params") and hasattr(model, "model") else model)
    z = np.exp(1j * 2 * np.pi * np.asarray(freq_hz, dtype=float) * m.ts)
    return np.polyval(m.num, z) / np.polyval(m.den, z)


def compare_response(model, frf: FrequencyResponse, band_hz, max_relative_std: float = 0.2) -> dict:
    """How far a model's response lies from the data's in a band.

    Parameters
    ----------
    model : IdentResult, DiscreteModel or TransferFunction
        The model.
    frf : FrequencyResponse
        The non-parametric estimate.
    band_hz : tuple of float
        ``(low, high)``, Hz.
    max_relative_std : float, optional
        Only frequencies where the estimate's ``σ/|Ĝ|`` is below this count.

    Returns
    -------
    dict
        ``relative_error`` (``|G_model - Ĝ|/|Ĝ|`` per judged frequency),
        ``max_relative_error``, ``worst_hz``, ``gain_error_db`` and
        ``phase_error_deg`` (largest magnitudes), ``inside_band_fraction``
        (share of judged frequencies where the model lies within the
        confidence disc, :meth:`FrequencyResponse.region_radius`), ``judged``
        (number of frequencies), ``freq_hz`` and ``data`` (the estimate there).
    """
    lo, hi = band_hz
    sel = (frf.freq_hz >= lo) & (frf.freq_hz <= hi) & frf.reliable(max_relative_std)
    out = {"band_hz": [float(lo), float(hi)], "judged": int(sel.sum()), "max_relative_std": max_relative_std}
    if not sel.any():
        out.update(max_relative_error=None, worst_hz=None, gain_error_db=None, phase_error_deg=None)
        return out
    f = frf.freq_hz[sel]
    gm = model_response(model, f)
    gd = frf.response[sel]
    rel = np.abs(gm - gd) / np.abs(gd)
    ratio = gm / gd
    worst = int(np.argmax(rel))
    inside = np.abs(gm - gd) <= frf.region_radius()[sel]
    out.update(
        freq_hz=f,
        data=gd,
        relative_error=rel,
        max_relative_error=float(rel[worst]),
        worst_hz=float(f[worst]),
        gain_error_db=float(np.max(np.abs(20 * np.log10(np.abs(ratio))))),
        phase_error_deg=float(np.max(np.abs(np.degrees(np.angle(ratio))))),
        inside_band_fraction=float(np.mean(inside)),
    )
    return out
