"""Identification report: model file, JSON, an HTML page with its markdown, figures.

:func:`write_report` fills a directory with

* ``model.toml`` (or ``.json``) – the model, readable by :func:`~ehatrack.ident.modelio.load_model`
  and ``ehatrack reproduce --model``;
* ``identification.json`` – every number (the ``--json`` document);
* ``report.html`` – one self-contained page (:class:`~ehatrack.reporting.html.HtmlReport`):
  the verdict in words, the data and experiment settings, the model (polynomials,
  parameters with standard deviations, poles and zeros with their frequency
  and damping), the labelled fits, loss, FPE and AIC, the residual tests,
  the frequency response against the data's, and, where they were used, the
  subspace singular values, the closed-loop methods compared and the order
  selection; ``report.md`` holds the same text with the figures linked;
* ``frequency_response.png`` – the non-parametric estimate from the data with
  its confidence band, the model(s) drawn over it and the control band
  shaded (when an estimate is given), the figure that judges a model for
  control design;
* ``compare.png`` – measured output against simulation, one-step prediction
  and closed-loop simulation over the first seconds of the judged record,
  and the errors over the whole of it;
* ``residuals.png`` – residual auto-correlation and input–residual
  cross-correlation with 99 % bounds (lags outside them marked);
* ``bode.png`` – magnitude and phase of the model (and a reference model);
* ``singular_values.png`` – the subspace step's singular values (N4SID).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ehatrack.fileformat import header
from ehatrack.fileio import write_document
from ehatrack.ident.modelio import save_model
from ehatrack.ident.quality import format_fit
from ehatrack.jsonutil import to_plain

__all__ = [
    "write_report",
    "build_report",
    "report_steps",
    "result_document",
    "plot_frequency_response",
    "residual_figure",
    "root_table",
]

#: Seconds of the record drawn sample by sample in the time-domain comparison.
COMPARE_SECONDS = 2.0
#: Relative standard deviation below which the data's phase sets the phase axis of the frequency-response
#: figure (less precise points would stretch it).
PHASE_AXIS_RELATIVE_STD = 0.2


def result_document(res, val_quality=None, extra: dict | None = None, frf=None, assessment=None) -> dict:
    """The JSON document of a result: model (b, a, nk, ts), fits, FPE, tests (non-finite -> null).

    Parameters
    ----------
    res : IdentResult
        The estimate.
    val_quality : optional
        Quality measures on validation data, merged into the document.
    extra : dict, optional
        Further top-level entries (e.g. the experiment settings).
    frf : FrequencyResponse, optional
        The non-parametric estimate (``frequency_response``).
    assessment : Assessment, optional
        The verdict (``assessment``).
    """
    doc = {**header("model"), **res.to_dict()}
    if val_quality is not None:
        doc.update(val_quality.to_dict())
    if frf is not None:
        doc["frequency_response"] = frf.to_dict()
    if assessment is not None:
        doc["assessment"] = assessment.to_dict()
    if extra:
        doc.update(extra)
    return to_plain(doc)


def _freq(model, w):
    z = np.exp(1j * w * model.ts)
    return np.polyval(model.num, z) / np.polyval(model.den, z)


# -- figures ---------------------------------------------------------------------------------------------------------


def _stems(ax, lags, values, bound, label, tested=None):
    """Correlations as stems, those of the ``tested`` lags outside ``±bound`` in red, the band shaded."""
    out = np.abs(values) > bound
    if tested is not None:
        out &= tested
    ax.axhspan(-bound, bound, color="C0", alpha=0.12, lw=0, label=label)
    ax.vlines(lags, 0, values, color="0.35", lw=1.2)
    ax.plot(lags[~out], values[~out], "o", color="0.35", ms=4)
    if out.any():
        ax.plot(lags[out], values[out], "o", color="C3", ms=5, label="tested lag outside the bound")
    ax.axhline(0, color="0.5", lw=0.6)
    top = max(float(np.max(np.abs(values))) if values.size else 0.0, bound) * 1.6  # room for the legend
    ax.set_ylim(-top, top)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)


def residual_figure(q, title: str):
    """Residual auto-correlation (lags 1..M) and input-residual cross-correlation with their bounds.

    Parameters
    ----------
    q : Quality
        The quality measures whose residual tests are drawn.
    title : str
        What the data are ("validation data").

    Returns
    -------
    matplotlib Figure
    """
    import matplotlib.pyplot as plt

    r = q.resid
    pct = f"{100 * r.confidence:g} %"
    fig, ax = plt.subplots(2, 1, figsize=(8, 6))
    # lag 0 is 1 by definition: leaving it out lets the axis show the lags that are tested
    _stems(ax[0], r.lags[1:], r.auto[1:], r.auto_bound, f"{pct} bound (white residuals)")
    ax[0].set(
        title=f"{title}: residual auto-correlation, lags 1-{int(r.lags[-1])}: "
        f"{'white' if r.white else 'NOT white'} (Ljung-Box p = {r.p_white:.3g})",
        xlabel="lag (samples)",
        ylabel="ρ_ε(τ)",
    )
    # the test covers past inputs from lag tau0 on; the other lags are drawn, not judged
    tested = r.cross_lags >= r.tau0
    _stems(ax[1], r.cross_lags, r.cross, r.cross_bound, f"{pct} bound (independent)", tested)
    ax[1].axvline(r.tau0 - 0.5, color="0.4", ls=":", lw=1)
    ax[1].text(
        r.tau0 - 1,
        0.92,
        "not tested (u after ε" + (", or u(k) tied to ε(k) by feedback)" if r.tau0 else ")"),
        transform=ax[1].get_xaxis_transform(),
        ha="right",
        va="top",
        fontsize=8,
        color="0.35",
    )
    ax[1].set(
        title=f"input-residual cross-correlation: {'independent' if r.independent else 'NOT independent'} "
        f"of u from lag {r.tau0} (p = {r.p_indep:.3g})",
        xlabel="lag τ (samples; ε(k) against u(k-τ), τ > 0: past inputs)",
        ylabel="ρ_εu(τ)",
    )
    return fig


def _plot_residuals(q, path: Path, title: str) -> Path:
    from ehatrack.reporting.figures import save_figure

    return save_figure(residual_figure(q, title), path)


def _plot_bode(model, path: Path, reference=None) -> Path:
    import matplotlib.pyplot as plt

    from ehatrack.reporting.figures import save_figure

    f = np.logspace(-2, np.log10(0.5 / model.ts), 400)
    w = 2 * np.pi * f
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for m, style in ((model, "-"), (reference, "--")):
        if m is None:
            continue
        g = _freq(m, w)
        ax[0].semilogx(f, 20 * np.log10(np.abs(g)), style, label=m.name)
        ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(g))), style, label=m.name)
    title = "Bode diagram of the identified model" + (f" and {reference.name}" if reference is not None else "")
    ax[0].set(ylabel="gain (dB)", title=title)
    ax[1].set(ylabel="phase (°)", xlabel="frequency (Hz)")
    ax[0].legend()
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    return save_figure(fig, path)


def _plot_compare(q, path: Path, output_name: str = "y") -> Path:
    import matplotlib.pyplot as plt

    from ehatrack.reporting.figures import plot_band, save_figure

    ts = float(q.time[1] - q.time[0]) if q.time.size > 1 else 1.0
    n = min(q.y.size, max(20, round(COMPARE_SECONDS / ts)))
    t = q.time[:n]
    fig, ax = plt.subplots(2, 1, figsize=(9, 6.4), gridspec_kw={"height_ratios": [3, 2]})
    ax[0].plot(t, q.y[:n], "k-", lw=1.6, label="measured")
    curves = []
    if not q.sim_diverged:
        curves.append((q.y_sim, f"simulation u -> y: fit {q.fit_simulation:.2f} %", "C0", "-"))
    curves.append((q.y_pred, f"one-step prediction: fit {q.fit_prediction:.2f} %", "C1", "--"))
    if q.y_cl is not None and not q.cl_diverged:
        curves.append((q.y_cl, f"closed-loop simulation r -> y: fit {q.fit_closed_loop:.2f} %", "C2", ":"))
    for y, label, color, ls in curves:
        ax[0].plot(t, y[:n], color=color, ls=ls, lw=1.2, label=label)
    ax[0].set(xlabel="time (s)", ylabel=f"{output_name} (operating point removed)")
    ax[0].grid(True, alpha=0.3)
    ax[0].legend(fontsize=8, loc="lower left", bbox_to_anchor=(0, 1.0), ncol=2, frameon=False)
    title = f"{q.label} data: measured and model outputs, first {t[-1] - t[0]:.3g} s of {q.time[-1] - q.time[0]:.4g} s"
    if q.sim_diverged:
        title += " (the open-loop simulation diverges: not drawn)"
    fig.suptitle(title, fontsize=11)
    # the whole record: each model's error as its min-max band per bin and the bin mean
    width = max((q.time[-1] - q.time[0]) / 300, ts)
    for y, label, color, _ in curves:
        plot_band(ax[1], q.time, q.y - y, width, color, None, label.split(":")[0] + " error")
    ax[1].axhline(0, color="0.5", lw=0.6)
    ax[1].axvspan(t[0], t[-1], color="0.85", alpha=0.5, lw=0, label="drawn above")
    ax[1].set(xlabel="time (s)", ylabel="error (measured - model)")
    ax[1].grid(True, alpha=0.3)
    ax[1].legend(fontsize=8, loc="lower left", bbox_to_anchor=(0, 1.0), ncol=4, frameon=False)
    return save_figure(fig, path)


def plot_frequency_response(frf, models, path: Path, band_hz=None, title: str | None = None) -> Path:
    """Non-parametric estimate with its band, models over it, control band shaded, coherence below.

    Parameters
    ----------
    frf : FrequencyResponse
        The estimate from data.
    models : sequence of (label, model)
        Models to draw over it (anything :func:`~ehatrack.ident.freqresp.model_response` takes).
    path : Path
        PNG file.
    band_hz : tuple of float, optional
        Control band to shade.
    title : str, optional
        Figure title.
    """
    import matplotlib.pyplot as plt

    from ehatrack.ident.freqresp import model_response
    from ehatrack.reporting.figures import save_figure

    f = frf.freq_hz
    fig, ax = plt.subplots(3, 1, figsize=(8, 8.5), sharex=True, gridspec_kw={"height_ratios": [3, 2, 1.2]})
    lo, hi = frf.magnitude_band()
    # where the estimate's standard deviation exceeds its magnitude the data say nothing: not drawn
    shown = frf.relative_std <= 1.0
    lo, hi = (np.where(shown, v, np.nan) for v in (lo, hi))
    mag_db = np.where(shown, 20 * np.log10(frf.magnitude), np.nan)
    pct = f"{100 * frf.confidence:g} %"
    ax[0].fill_between(f, 20 * np.log10(lo), 20 * np.log10(hi), color="0.8", label=f"{pct} confidence band")
    ax[0].semilogx(f, mag_db, "k-", lw=1, label=f"data ({frf.method})")
    ph = np.degrees(np.unwrap(np.angle(frf.response)))
    styles = ["--", "-.", ":", (0, (5, 1))]
    curves = []
    for label, m in models:
        g = model_response(m, f)
        pm = np.degrees(np.unwrap(np.angle(g)))
        pm += 360.0 * np.round((ph[0] - pm[0]) / 360.0)  # same branch as the data at the lowest frequency
        curves.append((label, 20 * np.log10(np.abs(g)), pm))
    if curves:
        # noise makes the unwrapped phase of the data slip by whole turns: each point on the turn nearest the model
        ph = ph + 360.0 * np.round((curves[0][2] - ph) / 360.0)
    ph_drawn = np.where(shown, ph, np.nan)
    half = frf.phase_band_deg()
    ax[1].fill_between(f, ph_drawn - half, ph_drawn + half, color="0.8")
    ax[1].semilogx(f, ph_drawn, "k-", lw=1)
    gains, phases = [mag_db[np.isfinite(mag_db)]], []
    precise = frf.reliable(PHASE_AXIS_RELATIVE_STD)
    if precise.any():
        phases.append(ph[precise])
    for i, (label, gm, pm) in enumerate(curves):
        ax[0].semilogx(f, gm, ls=styles[i % len(styles)], color=f"C{i}", lw=1.4, label=label)
        ax[1].semilogx(f, pm, ls=styles[i % len(styles)], color=f"C{i}", lw=1.4)
        gains.append(gm[np.isfinite(gm)])
        phases.append(pm[np.isfinite(pm)])
    ax[2].semilogx(f, frf.coherence, "k-", lw=0.8)
    if band_hz is not None:
        for a in ax:
            a.axvspan(band_hz[0], band_hz[1], color="C2", alpha=0.07, lw=0)
        ax[0].plot([], [], color="C2", alpha=0.3, lw=6, label=f"control band {band_hz[0]:g}-{band_hz[1]:g} Hz")
    # axes from the data and the models (not from the noise above the coherent range)
    for a, vals, pad in ((ax[0], gains, 0.08), (ax[1], phases, 0.1)):
        v = np.concatenate([x for x in vals if x.size] or [np.zeros(1)])
        span = max(float(v.max() - v.min()), 1.0)
        a.set_ylim(v.min() - pad * span, v.max() + pad * span)
    ax[0].set(ylabel="gain (dB)", title=title or "Frequency response: data and models")
    ax[0].legend(fontsize=8, loc="lower left", framealpha=0.9)
    ax[1].set(ylabel="phase (°)")
    ax[2].set(ylabel="coherence", xlabel="frequency (Hz)", ylim=(0, 1.05))
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    return save_figure(fig, path)


def _plot_singular_values(sub, path: Path) -> Path:
    import matplotlib.pyplot as plt

    from ehatrack.reporting.figures import save_figure

    s = sub.singular_values
    k = np.arange(1, s.size + 1)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.semilogy(k, s, "ko-", ms=4, lw=0.8)
    how = "chosen" if sub.order_chosen else "given"
    ax.semilogy([sub.order], [s[sub.order - 1]], "o", ms=10, mfc="none", mec="C3", label=f"order {sub.order} ({how})")
    ax.set(
        xlabel="index",
        ylabel="singular value",
        title=f"{sub.weighting.upper()}-weighted projection, future/past horizons {sub.horizon[0]}/{sub.horizon[1]}",
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return save_figure(fig, path)


# -- the page --------------------------------------------------------------------------------------------------------


#: How each estimate was obtained, in words.
METHOD_WORDS = {
    "arx": "ARX by least squares",
    "armax": "ARMAX by prediction error",
    "oe": "OE by prediction error",
    "bj": "Box–Jenkins by prediction error",
    "n4sid": "N4SID subspace identification",
    "direct": "the direct closed-loop method (ARMAX by prediction error from u to y)",
    "two-stage": "the two-stage closed-loop method (u_r = S r, then a prediction-error fit from u_r to y)",
    "indirect": "the indirect closed-loop method (output-error fit of r -> y through the known controller)",
}


def _structure(res) -> str:
    return {
        "arx": "ARX `A(q⁻¹) y(k) = q^-nk B(q⁻¹) u(k) + e(k)`",
        "direct": "ARMAX `A(q⁻¹) y(k) = q^-nk B(q⁻¹) u(k) + C(q⁻¹) e(k)` estimated from the closed loop's u and y",
        "two-stage": "`y(k) = q^-nk B(q⁻¹)/A(q⁻¹) u_r(k) + v(k)` with u_r = Ŝ r the part of u the reference caused",
        "indirect": "`y(k) = T(q) r(k) + v(k)`, T = K G / (1 + K G) with K the known controller and "
        "G = q^-nk B(q⁻¹)/A(q⁻¹)",
        "armax": "ARMAX `A(q⁻¹) y(k) = q^-nk B(q⁻¹) u(k) + C(q⁻¹) e(k)`",
        "oe": "OE `y(k) = q^-nk B(q⁻¹)/F(q⁻¹) u(k) + e(k)`",
        "bj": "Box–Jenkins `y(k) = q^-nk B(q⁻¹)/F(q⁻¹) u(k) + C(q⁻¹)/D(q⁻¹) e(k)`",
        "n4sid": "subspace (N4SID) state-space model `x(k+1) = A x + B u + K e, y = C x + e`, as its "
        "transfer functions `A(q⁻¹) y(k) = q^-nk B(q⁻¹) u(k) + C(q⁻¹) e(k)` (A = det(zI - A), "
        "C = det(zI - A + KC))",
    }.get(res.method, "`y(k) = q^-nk B(q⁻¹)/A(q⁻¹) u(k)`")


def _p(p: float) -> str:
    """A p-value; below double precision's resolution as a bound."""
    return "< 1e-16" if p < 1e-16 else f"{p:.3g}"


def _coefs(v) -> str:
    return "  ".join(f"{float(x):+.6g}" for x in v)


def _complex(z: complex) -> str:
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.5g}"
    return f"{z.real:.5g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.5g}j"


def root_table(roots, ts: float, kind: str) -> list[list[str]]:
    """Rows describing the discrete poles or zeros ``roots``: value, ``|z|``, equivalent frequency and damping.

    Parameters
    ----------
    roots : array_like of complex
        Roots in the z-plane.
    ts : float
        Sample time, s.
    kind : {"pole", "zero"}
        What they are (sets the notes: unstable, integrator, non-minimum phase).

    Returns
    -------
    list of list of str
        ``[value, |z|, frequency (Hz), damping, note]`` per root, the
        continuous equivalent ``s = ln(z)/ts``.
    """
    rows = []
    for z in np.atleast_1d(np.asarray(roots, dtype=complex)):
        r = abs(z)
        note = ""
        if r == 0:
            fn, zeta = "", ""
            note = "at the origin (a pure delay)"
        else:
            s = np.log(z) / ts
            wn = abs(s)
            fn = f"{wn / (2 * np.pi):.4g}"
            zeta = f"{-s.real / wn:.3f}" if wn > 0 else ""
            if z.real < 0 and abs(z.imag) < 1e-12:
                note = "on the negative real axis (no continuous equivalent: alternates every sample)"
                fn, zeta = f"{0.5 / ts:.4g}", ""
        if kind == "pole":
            if abs(r - 1) < 0.01 and abs(np.angle(z)) < 0.01:
                note = "≈ integrator (z ≈ 1)" + ("; just outside the unit circle" if r > 1 else "")
            elif r > 1:
                note = "outside the unit circle: unstable"
        elif r > 1:
            note = "outside the unit circle: non-minimum phase" + (f"; {note}" if note else "")
        rows.append([_complex(complex(z)), f"{r:.4f}", fn, zeta, note])
    return rows


def _settings(res, q, extra: dict, frf, assessment) -> dict:
    """What the run used, for the settings table."""
    out: dict = {}
    data = extra.get("data") or {}
    exp = extra.get("experiment") or {}
    if exp:
        exc = exp.get("excitation") or {}
        plant = exp.get("plant") or {}
        out["source"] = f"closed-loop experiment on the {plant.get('kind', 'plant')}"
        out["controller"] = f"u = {exp['kp']:g} (r - y), P control, kp in V/mm"
        if exc:
            out["reference"] = (
                f"{exc.get('r0_mm', 0):g} mm + {exc.get('kind', '')} of ±{exc.get('amplitude_mm', 0):g} mm, "
                f"held {exc.get('hold', 1)} samples, band {'-'.join(f'{v:g}' for v in exc.get('band_hz', []))} Hz"
            )
            out["samples"] = f"{exc.get('n')} ({exc.get('n', 0) * res.ts:g} s)"
            out["seed"] = exc.get("seed")
        if plant.get("description"):
            out["plant"] = plant["description"]
    if data:
        if "file" in data:
            out["data file"] = data["file"]
        out["source"] = out.get("source") or ("closed-loop record" if data.get("closed_loop") else "open-loop record")
        out["samples"] = out.get("samples") or f"{data.get('samples')} ({data.get('samples', 0) * res.ts:g} s)"
        out["signals"] = f"input {data.get('input')} -> output {data.get('output')}"
        out["detrend"] = data.get("detrend")
    out["sample time"] = f"{res.ts:g} s"
    out["operating point"] = f"{res.input_name} = {res.u_offset:.6g}, {res.output_name} = {res.y_offset:.6g}"
    s = extra.get("settings") or {}
    val = s.get("validation_fraction", data.get("validation_fraction"))
    if val:
        out["held out for validation"] = f"last {100 * val:g} % of the record ({q.y.size} samples judged)"
    else:
        out["held out for validation"] = "none (judged on the estimation data)"
    out["method"] = METHOD_WORDS.get(res.method, res.method)
    rename = {"na": "nf"} if res.method in ("oe", "bj") else {}
    out["orders"] = ", ".join(f"{rename.get(k, k)} = {v}" for k, v in res.orders.items() if v or k == "nk")
    cl = s.get("closed_loop_method") or data.get("closed_loop_method")
    if cl:
        out["closed-loop route"] = cl
    for key, label in (("start", "search start"), ("weighting", "N4SID weighting"), ("horizon", "N4SID horizon")):
        if s.get(key) is not None:
            out[label] = s[key]
    if "order_selection" in extra:
        out["orders chosen by"] = extra["order_selection"]["criterion"].upper()
    out["search"] = (
        f"{res.iterations} iterations, {'converged' if res.converged else 'NOT converged'}"
        if res.method not in ("arx", "n4sid")
        else "closed form (no iterations)"
    )
    out["frequency response"] = frf.description if frf is not None else "none"
    if assessment is not None:
        out["control band judged"] = f"{assessment.band_hz[0]:g}-{assessment.band_hz[1]:g} Hz"
    return out


def build_report(res, val_quality=None, extra=None, lines=(), frf=None, assessment=None, figures=None):
    """The identification report as an :class:`~ehatrack.reporting.html.HtmlReport`.

    Parameters
    ----------
    res : IdentResult
        The estimate, its estimation-data quality evaluated.
    val_quality : Quality, optional
        Quality on held-out data.
    extra : dict, optional
        The run's context (``data``, ``experiment``, ``settings``,
        ``closed_loop_methods``, ``order_selection``), as in the JSON document.
    lines : sequence of str, optional
        Sentences describing the data or the experiment.
    frf : FrequencyResponse, optional
        The non-parametric estimate.
    assessment : Assessment, optional
        The verdict.
    figures : dict, optional
        PNG paths by role (``frequency_response``, ``compare``, ``residuals``,
        ``bode``, ``singular_values``).

    Returns
    -------
    HtmlReport
    """
    from ehatrack import __version__
    from ehatrack.reporting.html import HtmlReport

    extra = extra or {}
    figures = figures or {}
    m = res.model
    q = val_quality or res.quality
    source = "the twin experiment" if "experiment" in extra else (extra.get("data") or {}).get("file", "a record")
    rep = HtmlReport(
        f"Identification of {m.name}",
        f"{METHOD_WORDS.get(res.method, res.method)} from {source}, judged on the {q.label} data for control design",
        footer=f"Written by ehatrack {__version__} (`ehatrack identify`). Every number is in identification.json "
        "beside it; the model is model.toml (or .json), for `ehatrack design --model` and `reproduce --model`.",
    )

    rep.section("Verdict", id="verdict")
    if assessment is not None:
        rep.text(f"**{assessment.verdict[:1].upper()}{assessment.verdict[1:]}.**")
        if not assessment.adequate:
            rep.warning(
                f"The model is not adequate for control design over the whole {assessment.band_hz[0]:g}-"
                f"{assessment.band_hz[1]:g} Hz band: the reasons below say where it fails and what that means."
            )
        rep.bullets(assessment.reasons)
    else:
        rep.text("No verdict: the model was not judged against a frequency response of the data.")

    rep.section("Data and experiment", id="data")
    rep.settings(_settings(res, q, extra, frf, assessment), caption="Data, experiment and estimation settings")
    for line in lines:
        if str(line).strip() and not str(line).lstrip().startswith(("#", "|")):
            rep.text(str(line))

    rep.section("Model", id="model")
    rep.text(_structure(res) + f", sample time {res.ts:g} s, input delay nk = {res.nk} samples.")
    polys = [["B(z⁻¹)", _coefs(res.b), f"coefficients of u(k-{res.nk}) …"]]
    polys.append(["F(z⁻¹)" if res.method in ("oe", "bj") else "A(z⁻¹)", _coefs(res.a), "plant denominator"])
    if res.method in ("armax", "bj", "n4sid") or res.c.size > 1:
        polys.append(["C(z⁻¹)", _coefs(res.c), "noise numerator"])
    if res.method == "bj":
        polys.append(["D(z⁻¹)", _coefs(res.d), "noise denominator"])
    rep.table(["polynomial", "coefficients (z⁰, z⁻¹, …)", "role"], polys, caption="Polynomials", id="polynomials")
    rows = []
    for n, v, s in zip(res.param_names, res.params, res.param_std, strict=True):
        rel = f"{100 * s / abs(v):.2g} %" if v != 0 and np.isfinite(s) else ""
        rows.append([n, f"{v:.6g}", f"{s:.3g}", rel])
    rep.table(
        ["parameter", "estimate", "std. dev.", "relative"],
        rows,
        caption="Parameters",
        id="parameters",
        align=["left", "right", "right", "right"],
    )
    rep.text(
        "Standard deviations from the parameter covariance λ (ψᵀψ)⁻¹ at the estimate (λ the residual variance, "
        "ψ the gradient of the predictor): what the noise in these data leaves uncertain."
    )
    header = ["value", "|z|", "frequency (Hz)", "damping", "note"]
    align = ["left", "right", "right", "right", "left"]
    rep.table(header, root_table(m.poles(), res.ts, "pole"), caption="Poles", id="poles", align=align)
    zeros = m.zeros()
    if len(zeros):
        rep.table(header, root_table(zeros, res.ts, "zero"), caption="Zeros", id="zeros", align=align)
    else:
        rep.text("The model has no finite zeros.")
    rep.text("Frequency and damping of the continuous equivalent s = ln(z)/Ts of each root.")
    sub = res.info.get("subspace")
    if sub is not None:
        rep.section("Subspace step", id="subspace", level=3)
        sv = [[i + 1, f"{v:.4g}"] for i, v in enumerate(sub.singular_values[:12])]
        rep.table(["index", "singular value"], sv, caption="Singular values (largest 12)", id="singular-values")
        rep.text(
            f"{sub.weighting.upper()} weighting, future and past horizons {sub.horizon[0]} and {sub.horizon[1]} "
            f"samples. Order {sub.order} "
            + ("chosen where the canonical correlations drop most." if sub.order_chosen else "as given.")
            + " Standard deviations are those of the equivalent ARMAX parameters at this estimate."
        )
        if "singular_values" in figures:
            rep.figure(figures["singular_values"], "Singular values of the weighted projection; the order used circled")

    rep.section("Fit", id="fit")
    fit_rows = []
    for qq in (res.quality, val_quality):
        if qq is None:
            continue
        has_cl = qq.fit_closed_loop is not None or qq.cl_diverged
        fit_rows.append(
            [
                qq.label,
                qq.y.size,
                format_fit(qq.fit_simulation, qq.sim_diverged),
                f"{qq.fit_prediction:.2f} %",
                format_fit(qq.fit_closed_loop, qq.cl_diverged) if has_cl else "–",
            ]
        )
    rep.table(
        ["data", "samples", "simulation u -> y", "one-step prediction", "closed-loop simulation r -> y"],
        fit_rows,
        caption="Fit % = 100 (1 - |y - ŷ| / |y - mean y|)",
        id="fits",
    )
    rep.text(
        "**Simulation**: ŷ = G u from the measured input, initial state estimated; **one-step prediction**: the "
        "predictor that knows the past outputs (always high for slow plants, judge the simulation); "
        "**closed-loop simulation**: the model in the experiment's loop driven by the reference, the fit that "
        "judges a plant identified in closed loop."
    )
    if any(qq is not None and qq.sim_diverged for qq in (res.quality, val_quality)):
        rep.note(
            "**diverges**: the open-loop simulation's error exceeds ten times the output's spread (an integrating "
            "or unstable model driven by the logged input); it is no fit."
        )
    crit = [
        ["loss function V (mean squared one-step error)", f"{res.loss:.6g}"],
        ["FPE = V (1 + d/N) / (1 - d/N)", f"{res.fpe:.6g}"],
        ["AIC = ln V + 2 d/N (normalised)", f"{res.aic:.6g}"],
        ["parameters d", res.n_params],
        ["residuals N", res.n_used],
    ]
    rep.table(["criterion (estimation data)", "value"], crit, caption="Loss, FPE and AIC", id="criteria")
    if "compare" in figures:
        rep.figure(
            figures["compare"],
            f"{q.label.capitalize()} data: measured output and the model's outputs over the first seconds, and "
            "each model's error over the whole record (min-max band per bin and its mean).",
        )

    rep.section("Residual tests", id="residuals")
    test_rows = []
    for qq in (res.quality, val_quality):
        if qq is None:
            continue
        r = qq.resid
        test_rows.append(
            [
                qq.label,
                "passed" if r.white else "**failed**",
                _p(r.p_white),
                "passed" if r.independent else "**failed**",
                _p(r.p_indep),
                r.tau0,
                int(r.lags[-1]),
                f"{r.auto_bound:.3g}",
            ]
        )
    rep.table(
        [
            "data",
            "whiteness",
            "Ljung-Box p",
            "independence of u",
            "p",
            "from lag",
            "lags",
            f"{100 * q.resid.confidence:g} % bound",
        ],
        test_rows,
        caption="Residual tests at the 1 % level",
        id="residual-tests",
    )
    rep.text(
        "Whiteness: nothing left to predict in the errors (the noise model is right). Independence: the errors "
        "do not correlate with past inputs (the plant model is right); for closed-loop data it is judged from "
        "lag 1, since the controller ties u(k) to the noise of y(k)."
    )
    if "residuals" in figures:
        rep.figure(figures["residuals"], f"Residual correlations on the {q.label} data with their bounds")

    rep.section("Frequency response", id="frequency-response")
    if frf is not None:
        rep.text(f"Non-parametric estimate: {frf.description}.")
        fr = assessment.frequency if assessment is not None else None
        if fr and fr.get("max_relative_error") is not None:
            rep.table(
                ["judged band (Hz)", "frequencies judged", "largest relative error", "at (Hz)", "gain", "phase"],
                [
                    [
                        f"{fr['band_hz'][0]:g}-{fr['band_hz'][1]:g}",
                        fr["judged"],
                        f"{100 * fr['max_relative_error']:.3g} %",
                        f"{fr['worst_hz']:.3g}",
                        f"{fr['gain_error_db']:.2f} dB",
                        f"{fr['phase_error_deg']:.1f}°",
                    ]
                ],
                caption="Model against the data's frequency response",
                id="frequency-error",
            )
        if "frequency_response" in figures:
            rep.figure(
                figures["frequency_response"],
                "Gain, phase and coherence: the data's estimate with its confidence band, the models drawn over "
                "it and the control band shaded. The figure that judges a model for control design.",
            )
    else:
        rep.text("No non-parametric estimate was made (`--frf none`).")
    if "bode" in figures:
        rep.figure(figures["bode"], "Bode diagram of the model over the whole frequency range")

    rows_cl = extra.get("closed_loop_methods")
    if rows_cl:
        from ehatrack.ident.closed_loop_methods import GUIDANCE

        rep.section("Closed-loop methods compared", id="closed-loop-methods")
        table = []
        for r in rows_cl:
            fit = r.get("fit_closed_loop")
            fit_text = "diverges" if r.get("diverged") or fit is None else f"{fit:.2f} %"
            poles = ", ".join(_complex(complex(p[0], p[1])) for p in r["poles"])
            zeros = ", ".join(_complex(complex(z[0], z[1])) for z in r["zeros"]) or "none"
            tests = (
                ("white" if r.get("residuals_white") else "not white")
                + ", "
                + ("independent of u" if r.get("residuals_independent") else "not independent of u")
            )
            table.append([r["method"], fit_text, r["data"], tests, poles, zeros])
        rep.table(
            ["method", "closed-loop fit r -> y", "judged on", "residuals", "poles", "zeros"],
            table,
            caption="Direct, two-stage and indirect estimates of the same record",
            id="closed-loop-methods-table",
        )
        rep.text("Which to trust when:")
        rep.bullets(list(extra.get("closed_loop_guidance") or GUIDANCE))

    sel = extra.get("order_selection")
    if sel:
        rep.section("Order selection", id="order-selection")
        key = sel["criterion"]
        cand = sorted(sel["candidates"], key=lambda c: c[key])
        names = [k for k in ("na", "nb", "nc", "nk") if k in cand[0] and (k == "nk" or any(c[k] for c in cand))]
        rep.table(
            [*names, "parameters", "loss V", "FPE", "AIC"],
            [[*(c[k] for k in names), c["d"], f"{c['loss']:.5g}", f"{c['fpe']:.5g}", f"{c['aic']:.5g}"] for c in cand],
            caption=f"Candidates by {key.upper()}, best first (same residual window for all)",
            id="candidates",
        )

    if res.warnings:
        rep.section("Warnings", id="warnings")
        for w in res.warnings:
            rep.warning(w)
    return rep


def write_report(
    res,
    out_dir,
    val_quality=None,
    fmt: str = "toml",
    reference=None,
    extra: dict | None = None,
    extra_lines=(),
    frf=None,
    assessment=None,
    models=(),
    progress=None,
) -> dict:
    """Write model file, JSON, HTML and markdown report and figures into ``out_dir``.

    Parameters
    ----------
    res : IdentResult
        The result, with ``quality`` evaluated.
    out_dir : str or Path
        Directory (created).
    val_quality : Quality, optional
        Quality on validation data; its signals are plotted if given.
    fmt : {"toml", "json"}, optional
        Model file format.
    reference : DiscreteModel, optional
        A second model drawn in the Bode diagram (e.g. eq. (10)).
    extra : dict, optional
        Further entries of ``identification.json`` (and the report's context, see :func:`build_report`).
    extra_lines : sequence of str, optional
        Sentences describing the data or the experiment.
    frf : FrequencyResponse, optional
        Non-parametric estimate from the (validation) data.
    assessment : Assessment, optional
        The verdict on the model (:func:`~ehatrack.ident.validation.assess`).
    models : sequence of (label, model), optional
        Further models drawn over the frequency response.
    progress : Progress, optional
        Advanced by one step per file written (:class:`~ehatrack.reporting.progress.Progress`).

    Returns
    -------
    dict
        Paths written, by role (``model``, ``json``, ``html``, ``markdown`` and one per figure).
    """
    import matplotlib

    matplotlib.use("Agg")

    def step(what):
        if progress is not None:
            progress.step(what)

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"model": save_model(res, out / f"model.{fmt}")}
    doc = result_document(res, val_quality, extra, frf, assessment)
    paths["json"] = out / "identification.json"
    write_document(paths["json"], doc, "report")
    step("model and JSON")
    q = val_quality or res.quality
    figures = {}
    if frf is not None:
        drawn = [(res.model.name, res), *models]
        if reference is not None:
            drawn.append((reference.name, reference))
        band = assessment.band_hz if assessment is not None else None
        figures["frequency_response"] = plot_frequency_response(
            frf, drawn, out / "frequency_response.png", band, f"{q.label} data: frequency response, data and models"
        )
        step("frequency_response.png")
    figures["compare"] = _plot_compare(q, out / "compare.png", res.output_name)
    step("compare.png")
    figures["residuals"] = _plot_residuals(q, out / "residuals.png", f"{q.label} data")
    step("residuals.png")
    figures["bode"] = _plot_bode(res.model, out / "bode.png", reference)
    step("bode.png")
    if "subspace" in res.info:
        figures["singular_values"] = _plot_singular_values(res.info["subspace"], out / "singular_values.png")
        step("singular_values.png")
    paths.update(figures)
    rep = build_report(res, val_quality, extra, list(extra_lines), frf, assessment, figures)
    paths["html"], paths["markdown"] = rep.write(out, "report")
    step("report.html")
    return paths


def report_steps(res, frf) -> int:
    """Files :func:`write_report` writes, as progress steps."""
    return 5 + (frf is not None) + ("subspace" in res.info)
