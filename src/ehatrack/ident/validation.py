"""Model validation that guides: is the model adequate for control design in the control band?

Three pieces of evidence, read together (Ljung, *System Identification*,
2nd ed., ch. 16; Gevers, "Identification for control", 2005):

1. **Fit on held-out data** by simulation (:attr:`Quality.fit_validated`):
   the open-loop simulation ``G u`` for open-loop data, the closed-loop
   simulation ``r -> y`` for closed-loop data (an integrating plant's
   open-loop simulation drifts and proves nothing).  One-step prediction
   fits are not used: for a slow or integrating plant they are high for any
   model.
2. **Frequency response against the non-parametric estimate**
   (:func:`~ehatrack.ident.freqresp.compare_response`) over the control
   band, where the data resolve it: the relative error
   ``|G_model - Ĝ| / |Ĝ|``.  A feedback loop with complementary sensitivity
   ``T`` stays stable under a relative plant error ``Δ`` as long as
   ``|Δ| |T| < 1``; with the ``|T|`` peaks of well-damped designs (up to about
   2, 6 dB) a relative error below :data:`MAX_RELATIVE_ERROR` (0.3, about
   ±2.3 dB and ±17°) leaves margin.
3. **Residual tests** (:class:`~ehatrack.ident.quality.ResidualTest`), in
   words: failed whiteness is about the noise model (prediction, observer
   tuning), failed independence about the plant model (unmodelled dynamics or
   nonlinearity) – and whether that matters in the control band is what
   item 2 answers.

The verdict: **adequate** when the frequency response is within the bound
over the judged band and the simulation fit is at least :data:`FIT_FAIR`;
without a frequency-response estimate, when the fit is at least
:data:`FIT_GOOD`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ehatrack.ident.freqresp import FrequencyResponse, compare_response, model_response
from ehatrack.ident.quality import Quality, format_fit

__all__ = ["Assessment", "assess", "CONTROL_BAND_HZ", "MAX_RELATIVE_ERROR", "FIT_GOOD", "FIT_FAIR"]

#: Default control band, Hz.  On eq. (10) the paper's LQR/DSMC loops cross
#: over at about 21 Hz and its PID at about 25 Hz (with -180° near 28 Hz), so
#: the model must hold from the slow set-point moves up to past crossover.
CONTROL_BAND_HZ = (0.5, 30.0)
#: Largest relative model error |G - Ĝ|/|Ĝ| accepted in the band.
MAX_RELATIVE_ERROR = 0.3
#: Simulation fit (%) taken as good without other evidence, and the least accepted with it.
FIT_GOOD = 80.0
FIT_FAIR = 50.0


@dataclass
class Assessment:
    """The plain-words verdict on a model and the numbers behind it.

    Attributes
    ----------
    adequate : bool
        Adequate for control design in ``band_hz``.
    verdict : str
        One sentence.
    reasons : list of str
        The evidence, one sentence each.
    band_hz : tuple of float
        The control band judged.
    data_label : str
        Which data judged it (``validation`` or ``estimation``).
    fit : float or None
        The simulation fit used, % (None if that simulation diverges).
    fit_kind : str
        Which simulation.
    frequency : dict or None
        :func:`~ehatrack.ident.freqresp.compare_response` summary (no arrays).
    residuals : dict
        Whiteness and independence, largest correlations and their bounds.
    adequate_from_hz : float or None
        When the frequency response fails only at the low end of the band:
        the frequency from which on it holds (the model is then adequate
        around crossover, where stability is decided).
    """

    adequate: bool
    verdict: str
    reasons: list
    band_hz: tuple
    data_label: str
    fit: float | None
    fit_kind: str
    frequency: dict | None
    residuals: dict = field(default_factory=dict)
    adequate_from_hz: float | None = None

    def to_dict(self) -> dict:
        """Plain numbers and sentences."""
        return {
            "adequate_for_control_design": self.adequate,
            "adequate_from_hz": self.adequate_from_hz,
            "verdict": self.verdict,
            "reasons": list(self.reasons),
            "band_hz": list(self.band_hz),
            "data": self.data_label,
            "fit": self.fit,
            "fit_kind": self.fit_kind,
            "frequency_response": self.frequency,
            "residuals": self.residuals,
            "criteria": {
                "max_relative_error": MAX_RELATIVE_ERROR,
                "fit_fair_percent": FIT_FAIR,
                "fit_good_percent": FIT_GOOD,
            },
        }

    def summary(self) -> str:
        """The verdict and its reasons, for the terminal."""
        return "\n".join([f"  verdict: {self.verdict}"] + [f"    - {r}" for r in self.reasons])


def _residual_words(q: Quality, freq_ok: bool | None, rel_err: str, closed_loop: bool) -> tuple[list, dict]:
    r = q.resid
    auto_max = float(np.max(np.abs(r.auto[1:]))) if r.auto.size > 1 else 0.0
    cross_max = float(np.max(np.abs(r.cross))) if r.cross.size else 0.0
    info = {
        "white": r.white,
        "independent": r.independent,
        "max_auto_correlation": auto_max,
        "auto_bound": r.auto_bound,
        "max_cross_correlation": cross_max,
        "cross_bound": r.cross_bound,
        "samples": int(q.e.size),
    }
    words = []
    if r.white and r.independent:
        words.append("The residual tests pass: nothing systematic is left in the prediction errors.")
        return words, info
    if not r.white:
        words.append(
            f"The residuals are not white (largest auto-correlation {auto_max:.3f} against a 99 % bound of "
            f"{r.auto_bound:.3f}): the noise model misses part of the disturbance's colour. That limits "
            "one-step prediction and an observer tuned on this noise model, not the plant model itself."
        )
    if not r.independent:
        s = (
            f"The residuals still correlate with past inputs (largest {cross_max:.3f} against {r.cross_bound:.3f}"
            + (", judged from lag 1 because feedback ties u(k) to the noise" if closed_loop else "")
            + "): part of the input's effect is not in the model, from unmodelled dynamics or a nonlinearity "
            "(dead band, friction, flow asymmetry)."
        )
        if freq_ok is True:
            s += (
                f" In the control band the frequency response nevertheless agrees with the data's within {rel_err}, "
                "so the missing part lies outside the band or is amplitude dependent: acceptable for control design "
                "there, with robustness margins that cover that error."
            )
        elif freq_ok is False:
            s += " It shows in the control band too (see the frequency response)."
        words.append(s)
    if q.e.size > 5000 and max(auto_max, cross_max) < 0.1:
        words.append(
            f"With {q.e.size} samples the tests detect correlations as small as {r.auto_bound:.3f}; the ones "
            f"found (at most {max(auto_max, cross_max):.3f}) are significant but small."
        )
    return words, info


def assess(
    res,
    quality: Quality,
    frf: FrequencyResponse | None = None,
    band_hz=CONTROL_BAND_HZ,
    closed_loop: bool = False,
) -> Assessment:
    """Judge a model for control design in a band, in words.

    Parameters
    ----------
    res : IdentResult or model
        The model (anything :func:`~ehatrack.ident.freqresp.model_response` takes).
    quality : Quality
        Its quality on held-out data (validation), or on the estimation data
        if there are none (the verdict says which).
    frf : FrequencyResponse, optional
        Non-parametric estimate from the same data (for closed-loop data,
        one with the reference as instrument).
    band_hz : tuple of float, optional
        Control band, Hz.
    closed_loop : bool, optional
        The data come from a closed loop.

    Returns
    -------
    Assessment
    """
    lo, hi = float(band_hz[0]), float(band_hz[1])
    fit, kind = quality.fit_validated
    reasons = []
    fit_text = format_fit(fit, fit is None)
    where = "held-out validation data" if quality.label == "validation" else "the estimation data (no held-out data)"
    if fit is None:
        reasons.append(
            f"The {kind} diverges on {where}: the model is integrating or unstable and the logged input drives it "
            "away, so the time-domain fit cannot judge it"
            + ("; run the experiment in closed loop and judge by the r -> y simulation." if not closed_loop else ".")
        )
    else:
        grade = "good" if fit >= FIT_GOOD else ("fair" if fit >= FIT_FAIR else "poor")
        reasons.append(f"The {kind} fit on {where} is {fit_text} ({grade}).")
    freq = None
    freq_ok: bool | None = None
    ok_from: float | None = None
    rel_text = ""
    if frf is not None:
        cmp = compare_response(res, frf, (lo, hi))
        freq = {k: v for k, v in cmp.items() if not isinstance(v, np.ndarray)}
        if cmp["judged"] == 0:
            reasons.append(
                f"The data do not resolve the frequency response in {lo:g}-{hi:g} Hz (the estimate's uncertainty "
                "is above 20 % everywhere there): excite that band more, or longer."
            )
        else:
            rel = cmp["max_relative_error"]
            freq_ok = rel <= MAX_RELATIVE_ERROR
            rel_text = f"{100 * rel:.0f} %"
            f_judged = cmp["freq_hz"]
            span = f"{f_judged[0]:.2g}-{f_judged[-1]:.2g} Hz"
            s = (
                f"Against the non-parametric frequency response ({frf.method}) over {span}, the model is within "
                f"{rel_text} (gain {cmp['gain_error_db']:.1f} dB, phase {cmp['phase_error_deg']:.0f}° at worst; "
                f"worst at {cmp['worst_hz']:.3g} Hz); the bound for design is {100 * MAX_RELATIVE_ERROR:.0f} %."
            )
            if not freq_ok:
                over = cmp["relative_error"] > MAX_RELATIVE_ERROR
                bad = f_judged[over]
                s += f" It exceeds it at {bad[0]:.3g}-{bad[-1]:.3g} Hz."
                last_bad = int(np.flatnonzero(over)[-1])
                if last_bad + 1 < f_judged.size and f_judged[last_bad + 1] <= hi / 3:
                    ok_from = float(f_judged[last_bad + 1])
                    low = f_judged <= bad[-1]
                    ratio_db = 20 * np.log10(np.abs(model_response(res, f_judged[low]) / cmp["data"][low]))
                    s += (
                        f" From {ok_from:.3g} Hz up, where crossover and stability margins are decided, it holds; "
                        f"below, the model's gain is {np.max(np.abs(ratio_db)):.1f} dB off the data's at worst: "
                        "high loop gain there tolerates it, but a design that relies on the low-frequency gain "
                        "(integral action, feedforward) will see the difference."
                    )
            reasons.append(s)
            in_band = int(np.sum((frf.freq_hz >= lo) & (frf.freq_hz <= hi)))
            if cmp["judged"] < 0.8 * in_band:
                reasons.append(
                    f"{in_band - cmp['judged']} of the {in_band} frequencies in {lo:g}-{hi:g} Hz are too uncertain "
                    "in the data to judge; excite them more if the design relies on them."
                )
    words, resid_info = _residual_words(quality, freq_ok, rel_text, closed_loop)
    reasons += words
    if freq_ok is None:
        adequate = fit is not None and fit >= FIT_GOOD
        basis = "by the simulation fit alone (no frequency-response check)"
    else:
        adequate = freq_ok and (fit is None or fit >= FIT_FAIR)
        basis = "by the frequency response and the simulation fit"
    band = f"{lo:g}-{hi:g} Hz"
    if adequate:
        verdict = f"adequate for control design in {band} ({basis})"
    elif ok_from is not None and (fit is None or fit >= FIT_FAIR):
        verdict = (
            f"adequate for control design from {ok_from:.3g} to {hi:g} Hz, around crossover; NOT below "
            f"{ok_from:.3g} Hz (frequency response off by {rel_text} there)"
        )
    else:
        why = []
        if freq_ok is False:
            why.append(f"frequency response off by {rel_text}")
        if fit is not None and fit < (FIT_FAIR if freq_ok is not None else FIT_GOOD):
            why.append(f"{kind} fit {fit_text}")
        if fit is None and freq_ok is None:
            why.append(f"{kind} diverges and no frequency-response check")
        verdict = f"NOT adequate for control design in {band} ({', '.join(why) or basis})"
    if ok_from is not None and freq is not None:
        freq["adequate_from_hz"] = ok_from
    return Assessment(adequate, verdict, reasons, (lo, hi), quality.label, fit, kind, freq, resid_info, ok_from)
