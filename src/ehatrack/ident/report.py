"""Identification report: model file, JSON and Markdown summaries, figures.

:func:`write_report` fills a directory with

* ``model.toml`` (or ``.json``) – the model, readable by :func:`~ehatrack.ident.modelio.load_model`
  and ``ehatrack reproduce --model``;
* ``identification.json`` – every number (the ``--json`` document);
* ``report.md`` – coefficients with standard deviations, poles and zeros,
  labelled fits, loss, FPE, AIC, residual tests, warnings;
* ``residuals.png`` – residual auto-correlation and input–residual
  cross-correlation with 99 % bounds;
* ``bode.png`` – magnitude and phase of the model (and a reference model);
* ``compare.png`` – measured output against simulation and one-step prediction.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ehatrack.ident.modelio import save_model
from ehatrack.jsonutil import to_plain

__all__ = ["write_report", "result_document"]

#: Samples shown in the time-domain comparison.
COMPARE_SAMPLES = 2000


def result_document(res, val_quality=None, extra: dict | None = None) -> dict:
    """The JSON document of a result: model (b, a, nk, ts), fits, FPE, tests (non-finite -> null).

    Parameters
    ----------
    res : IdentResult
        The estimate.
    val_quality : optional
        Quality measures on validation data, merged into the document.
    extra : dict, optional
        Further top-level entries (e.g. the experiment settings).
    """
    doc = res.to_dict()
    doc["format"] = "ehatrack.model.discrete"
    doc["version"] = 1
    if val_quality is not None:
        doc.update(val_quality.to_dict())
    if extra:
        doc.update(extra)
    return to_plain(doc)


def _freq(model, w):
    z = np.exp(1j * w * model.ts)
    return np.polyval(model.num, z) / np.polyval(model.den, z)


def _plot_residuals(q, path: Path, title: str) -> None:
    import matplotlib.pyplot as plt

    r = q.resid
    fig, ax = plt.subplots(2, 1, figsize=(8, 6))
    ax[0].stem(r.lags, r.auto, basefmt=" ")
    ax[0].axhspan(-r.auto_bound, r.auto_bound, color="C1", alpha=0.2, label="99 % bound")
    ax[0].set(
        title=f"{title}: residual auto-correlation ({'white' if r.white else 'NOT white'}, p = {r.p_white:.3g})",
        xlabel="lag (samples)",
        ylabel="ρ_ε",
    )
    ax[0].legend(loc="upper right")
    ax[1].stem(r.cross_lags, r.cross, basefmt=" ")
    ax[1].axhspan(-r.cross_bound, r.cross_bound, color="C1", alpha=0.2, label="99 % bound")
    ax[1].set(
        title=f"input-residual cross-correlation ({'independent' if r.independent else 'NOT independent'}"
        f" from lag {r.tau0}, p = {r.p_indep:.3g})",
        xlabel="lag τ (samples; ε(k) vs u(k-τ))",
        ylabel="ρ_εu",
    )
    ax[1].legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_bode(model, path: Path, reference=None) -> None:
    import matplotlib.pyplot as plt

    f = np.logspace(-2, np.log10(0.5 / model.ts), 400)
    w = 2 * np.pi * f
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for m, style in ((model, "-"), (reference, "--")):
        if m is None:
            continue
        g = _freq(m, w)
        ax[0].semilogx(f, 20 * np.log10(np.abs(g)), style, label=m.name)
        ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(g))), style, label=m.name)
    ax[0].set(ylabel="magnitude (dB, mm/V)", title="Bode diagram of the identified model")
    ax[1].set(ylabel="phase (deg)", xlabel="frequency (Hz)")
    ax[0].legend()
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_compare(q, path: Path) -> None:
    import matplotlib.pyplot as plt

    n = min(COMPARE_SAMPLES, q.y.size)
    t = q.time[:n]
    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax[0].plot(t, q.y[:n], "k", lw=1, label="measured")
    ax[0].plot(t, q.y_sim[:n], lw=1, label=f"simulation, fit {q.fit_simulation:.2f} %")
    ax[0].plot(t, q.y_pred[:n], lw=1, ls="--", label=f"one-step prediction, fit {q.fit_prediction:.2f} %")
    if q.y_cl is not None:
        ax[0].plot(t, q.y_cl[:n], lw=1, ls=":", label=f"closed-loop simulation, fit {q.fit_closed_loop:.2f} %")
    lim = np.ptp(q.y[:n]) or 1.0
    ax[0].set_ylim(q.y[:n].min() - 0.5 * lim, q.y[:n].max() + 0.5 * lim)
    ax[0].set(
        ylabel="output (detrended)",
        title=f"{q.label} data: measured and model outputs (first {n} samples of the window)",
    )
    ax[0].legend(fontsize=8, loc="upper right")
    ax[1].plot(t, q.e[:n], lw=0.8)
    ax[1].set(xlabel="time (s)", ylabel="one-step error ε")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _md(res, val_quality, extra_lines) -> str:
    m = res.model
    lines = [
        f"# Identification report: {m.name}",
        "",
        f"Method **{res.method.upper()}**, orders {res.orders}, sample time {res.ts:g} s, "
        f"{res.n_used} residuals in the criterion, {res.iterations} iterations"
        f"{'' if res.converged else ' (not converged)'}.",
        "",
    ]
    lines += extra_lines
    lines += [
        "## Model",
        "",
        "`y(k) = q^-nk B(q^-1)/A(q^-1) u(k)` with",
        "",
        "| parameter | value | std. dev. |",
        "|---|---|---|",
    ]
    rows = zip(res.param_names, res.params, res.param_std, strict=True)
    lines += [f"| {n} | {v:.6g} | {s:.3g} |" for n, v, s in rows]
    lines += [
        "",
        f"- B(z⁻¹) = {[round(float(v), 6) for v in res.b]}, nk = {res.nk}",
        f"- A(z⁻¹) = {[round(float(v), 6) for v in res.a]}",
    ]
    if res.method == "armax":
        lines.append(f"- C(z⁻¹) = {[round(float(v), 6) for v in res.c]}")
    lines += [
        f"- poles: {', '.join(f'{p:.4f}' for p in m.poles())}",
        f"- zeros: {', '.join(f'{z:.4f}' for z in m.zeros()) or 'none'}",
        f"- operating point removed: {res.input_name} = {res.u_offset:.6g}, {res.output_name} = {res.y_offset:.6g}",
        "",
        "## Quality",
        "",
        "fit % = 100 (1 - ‖y - ŷ‖ / ‖y - mean y‖); *simulation*: ŷ = G u with the initial "
        "state estimated; *prediction*: one-step-ahead predictor.",
        "",
        "| data | fit, simulation | fit, one-step prediction | fit, closed-loop simulation |",
        "|---|---|---|---|",
    ]
    for q in (res.quality, val_quality):
        if q is None:
            continue
        cl = f"{q.fit_closed_loop:.2f} %" if q.fit_closed_loop is not None else "–"
        lines.append(f"| {q.label} | {q.fit_simulation:.2f} % | {q.fit_prediction:.2f} % | {cl} |")
    lines += [
        "",
        f"- loss function V = {res.loss:.6g}",
        f"- FPE = {res.fpe:.6g}",
        f"- AIC (normalised) = {res.aic:.6g}",
        "",
    ]
    for q in (res.quality, val_quality):
        if q is None:
            continue
        r = q.resid
        lines.append(
            f"- residuals, {q.label} data: whiteness {'passed' if r.white else '**failed**'} "
            f"(Ljung–Box p = {r.p_white:.3g}); independence from past inputs "
            f"{'passed' if r.independent else '**failed**'} (p = {r.p_indep:.3g}); "
            f"99 % bounds, {int(r.lags[-1])} lags"
        )
    if res.warnings:
        lines += ["", "## Warnings", ""] + [f"- {w}" for w in res.warnings]
    lines += [
        "",
        "## Figures",
        "",
        "![residuals](residuals.png)",
        "",
        "![Bode](bode.png)",
        "",
        "![comparison](compare.png)",
        "",
    ]
    return "\n".join(lines)


def write_report(
    res, out_dir, val_quality=None, fmt: str = "toml", reference=None, extra: dict | None = None, extra_lines=()
) -> dict:
    """Write model file, summaries and figures into ``out_dir``.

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
        Further entries of ``identification.json``.
    extra_lines : sequence of str, optional
        Further Markdown lines (e.g. the experiment description).

    Returns
    -------
    dict
        Paths written, by role.
    """
    import matplotlib

    matplotlib.use("Agg")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"model": save_model(res, out / f"model.{fmt}")}
    doc = result_document(res, val_quality, extra)
    paths["json"] = out / "identification.json"
    paths["json"].write_text(json.dumps(doc, indent=2) + "\n")
    q = val_quality or res.quality
    _plot_residuals(q, out / "residuals.png", f"{q.label} data")
    _plot_bode(res.model, out / "bode.png", reference)
    _plot_compare(q, out / "compare.png")
    paths.update(residuals=out / "residuals.png", bode=out / "bode.png", compare=out / "compare.png")
    paths["markdown"] = out / "report.md"
    paths["markdown"].write_text(_md(res, val_quality, list(extra_lines)))
    return paths
