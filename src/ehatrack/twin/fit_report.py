"""The report of a twin fit: parameter table with uncertainty, fits before and after, a figure, files.

:func:`write_fit_report` fills a directory with ``twin_fitted.toml`` (the
fitted parameters, usable as ``--params`` / ``--twin-params`` everywhere),
``twin_fit.json``, ``report.html`` and ``report.md`` (one self-contained page
and its markdown) and ``twin_fit.png`` (measured position against the twin
before and after the fit, on an estimation and a held-out record).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ehatrack.fileio import write_document
from ehatrack.jsonutil import to_plain
from ehatrack.twin.fit import TwinFit, simulate_records
from ehatrack.twin.params import save_params

__all__ = ["write_fit_report", "fit_figure"]

#: Seconds of each record drawn.
WINDOW_S = 10.0


def fit_figure(result: TwinFit, start_params, controller, path: Path) -> Path:
    """Measured position against the twin with the start and the fitted parameters.

    Parameters
    ----------
    result : TwinFit
        The fit (its first estimation and held-out records are drawn).
    start_params : TwinParams
        The start values, for the "before" curves.
    controller : ControllerSpec or None
        The loop of closed-loop records.
    path : Path
        PNG file.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ehatrack.reporting.figures import save_figure

    shown = [("estimation record 1", result.records[0], 0)]
    if result.validation:
        shown.append(("held-out record 1", result.validation[0], len(result.records)))
    before = simulate_records(start_params, [s[1] for s in shown], controller)
    fig, axes = plt.subplots(len(shown), 1, figsize=(9, 3.2 * len(shown)), squeeze=False)
    for ax, (label, rec, idx), sim0 in zip(axes[:, 0], shown, before, strict=True):
        n = min(rec.n, int(WINDOW_S / rec.ts))
        t = rec.time[:n] - rec.time[0]
        after = result.simulations[idx]["y"][:n]
        ax.plot(t, rec.y[:n], "k-", lw=1.0, label="measured")
        ax.plot(t, sim0["y"][:n], "C1--", lw=1.0, label="twin, start parameters")
        ax.plot(t, after, "C0-", lw=1.0, label="twin, fitted parameters")
        ax.set(xlabel="time (s)", ylabel="position (mm)", title=f"{label}: first {t[-1]:.0f} s")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    return save_figure(fig, path)


def _fmt(v) -> str:
    return f"{v:.4g}" if v is not None and np.isfinite(v) else "diverges"


def write_fit_report(result: TwinFit, out_dir, start_params, controller=None, settings: dict | None = None) -> dict:
    """Write the fitted parameter file, JSON, HTML/markdown report and figure.

    Parameters
    ----------
    result : TwinFit
        The fit.
    out_dir : str or Path
        Directory (created).
    start_params : TwinParams
        The start values (for the "before" curves).
    controller : ControllerSpec, optional
        The loop of closed-loop records.
    settings : dict, optional
        What the run used (files, free parameters), shown in the report.

    Returns
    -------
    dict
        Paths by role.
    """
    from ehatrack.reporting.html import HtmlReport

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    f = result.fit
    paths = {
        "params": save_params(
            f.params,
            out / "twin_fitted.toml",
            comment="fitted by `ehatrack twin fit`: " + ", ".join(f.names) + " from measured records",
        )
    }
    doc = to_plain({**result.to_dict(), "settings": settings or {}})
    paths["json"] = out / "twin_fit.json"
    write_document(paths["json"], doc, "report")
    paths["figure"] = fit_figure(result, start_params, controller, out / "twin_fit.png")

    rep = HtmlReport(
        "Twin fitted to measured records",
        f"{len(result.records)} estimation and {len(result.validation)} held-out record(s); "
        f"{f.evaluations} twin simulations",
    )
    rep.settings({**(settings or {}), "free parameters": ", ".join(f.names)})
    rep.section("Parameters")
    rows = [
        [r["name"], r["unit"], r["initial"], r["value"], r["std"], "at a search bound" if r["at_bound"] else ""]
        for r in f.table()
    ]
    rep.table(["parameter", "unit", "start", "estimate", "std. dev.", "note"], rows, caption="Estimates", id="params")
    rep.text(
        "Standard deviations: the Newey-West (autocorrelation-consistent) covariance of the least-squares "
        "estimate, from the Jacobian of the residuals at the estimate. They describe the noise in these records; "
        "a parameter at a search bound or strongly correlated with another (below) is not determined by them."
    )
    big = [
        (f.names[i], f.names[j], f.correlation[i, j])
        for i in range(len(f.names))
        for j in range(i + 1, len(f.names))
        if abs(f.correlation[i, j]) > 0.9
    ]
    if big:
        rep.warning(
            "Strongly correlated estimates: "
            + "; ".join(f"{a} and {b} ({c:+.2f})" for a, b, c in big)
            + ". The records do not separate them: fix one, or add an experiment that excites them differently."
        )
    if f.at_bound:
        rep.warning("At a search bound: " + ", ".join(f.at_bound) + ". Its value is not an estimate.")
    if not f.converged:
        rep.warning(f"The search did not converge: {f.message}")
    rep.section("Fit of the position")
    fit_rows = [
        [f"estimation {i + 1}", r.n, m, _fmt(b), _fmt(a)]
        for i, (r, m, b, a) in enumerate(
            zip(result.records, result.modes, result.fits_before, result.fits_after, strict=True)
        )
    ]
    fit_rows += [
        [f"held-out {i + 1}", r.n, "", _fmt(b), _fmt(a)]
        for i, (r, b, a) in enumerate(
            zip(result.validation, result.validation_fits_before, result.validation_fits_after, strict=True)
        )
    ]
    rep.table(["record", "samples", "drive", "fit % before", "fit % after"], fit_rows, caption="Fits", id="fits")
    rep.text("fit % = 100 (1 - |y - y_twin| / |y - mean y|), the twin driven like the record.")
    rep.figure(paths["figure"], "Measured position and the twin before and after the fit")
    rep.section("Cost")
    rep.text(f"Sum of squared scaled residuals: {f.initial_cost:.6g} at the start, {f.cost:.6g} fitted ({f.message}).")
    paths["html"], paths["markdown"] = rep.write(out, "report")
    return paths
