"""The campaign report: distributions per controller, worst cases, sensitivities.

Written as ``report.md`` and ``report.html`` beside ``runs.parquet``, with
``distributions.png`` (each metric's spread per controller) and
``sensitivity.png`` (Spearman rank correlation of every factor with every
metric, per controller).  All numbers come from the stored rows.

Sensitivity: for each controller, metric and factor, Spearman's rank
correlation ``rho`` over the runs where the factor was set, and its *swing*:
the spread (max - min) of the metric's median across the factor's values
(grid) or quintiles (random), in the metric's unit.  ``rho`` says which way
and how monotonically a parameter moves a metric; the swing says how much.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ehatrack.campaign.metrics import QUALITY_COLUMN, UNITS

__all__ = [
    "summary_tables",
    "sensitivities",
    "worst_cases",
    "write_report",
    "quality_failures",
    "quality_table",
    "confounding",
]

#: Metrics the distribution figure shows first (the issue's three), then the others.
_HEADLINE = ("rmse", "worst_sse", "control_tv")
_WORST = 3


def _ok(frame):
    return frame[frame["error"].isna()] if "error" in frame else frame


def quality_failures(frame):
    """Boolean Series: runs that ran (no error) but whose quality status is not ``"ok"``."""
    import pandas as pd

    if QUALITY_COLUMN not in frame or len(frame) == 0:
        return pd.Series(False, index=frame.index)
    ran = frame["error"].isna() if "error" in frame else pd.Series(True, index=frame.index)
    q = frame[QUALITY_COLUMN]
    return ran & q.notna() & (q != "ok")


def quality_table(frame) -> list[dict]:
    """Per controller: runs that ran, and how many of them are ok / oscillating / saturated / diverged."""
    from ehatrack.experiment.metrics import QUALITY_STATUSES

    ok = _ok(frame)
    if QUALITY_COLUMN not in ok:
        return []
    rows = []
    for ctl, g in ok.groupby("controller", sort=False):
        counts = g[QUALITY_COLUMN].value_counts()
        rows.append({"controller": ctl, "ran": len(g), **{s: int(counts.get(s, 0)) for s in QUALITY_STATUSES}})
    return rows


def summary_tables(frame, metrics) -> dict:
    """Metric -> rows of ``controller, [trajectory,] runs, median, p05, p95, max`` (failed runs excluded).

    Parameters
    ----------
    frame : pandas.DataFrame
        The campaign's rows.
    metrics : sequence of str
        Metric columns.
    """
    ok = _ok(frame)
    by = ["controller", "trajectory"] if ok["trajectory"].nunique() > 1 else ["controller"]
    out = {}
    for m in metrics:
        rows = []
        for key, g in ok.groupby(by, sort=False):
            v = g[m].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            if v.size == 0:
                continue
            rows.append(
                {
                    **dict(zip(by, key, strict=True)),
                    "runs": int(v.size),
                    "median": float(np.median(v)),
                    "p05": float(np.percentile(v, 5)),
                    "p95": float(np.percentile(v, 95)),
                    "max": float(np.max(v)),
                }
            )
        out[m] = rows
    return out


def worst_cases(frame, metric: str, factor_cols, n: int = _WORST) -> list[dict]:
    """Per controller the ``n`` runs with the largest ``metric``, with their factor values."""
    ok = _ok(frame)
    out = []
    for ctl, g in ok.groupby("controller", sort=False):
        for _, r in g.nlargest(n, metric).iterrows():
            out.append(
                {
                    "controller": ctl,
                    metric: float(r[metric]),
                    "run_id": r["run_id"],
                    "trajectory": r["trajectory"],
                    "draw": int(r["draw"]),
                    **({"quality": r[QUALITY_COLUMN]} if QUALITY_COLUMN in r else {}),
                    **{c.removeprefix("factor."): r[c] for c in factor_cols},
                }
            )
    return out


def _swing(x: np.ndarray, y: np.ndarray) -> float:
    values = np.unique(x)
    if values.size <= 6:
        groups = [y[x == v] for v in values]
    else:
        edges = np.quantile(x, np.linspace(0, 1, 6))
        idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, 4)
        groups = [y[idx == i] for i in range(5)]
    meds = [np.median(g) for g in groups if g.size]
    return float(max(meds) - min(meds)) if len(meds) > 1 else float("nan")


def sensitivities(frame, metrics, factor_cols) -> list[dict]:
    """Rows ``controller, metric, factor, rho, swing, runs`` (see the module docstring)."""
    from scipy.stats import spearmanr

    ok = _ok(frame)
    out = []
    for ctl, g in ok.groupby("controller", sort=False):
        for m in metrics:
            for c in factor_cols:
                sel = g[[c, m]].dropna()
                x, y = sel[c].to_numpy(float), sel[m].to_numpy(float)
                fin = np.isfinite(y)
                x, y = x[fin], y[fin]
                if x.size < 3 or np.unique(x).size < 2 or np.unique(y).size < 2:
                    rho = float("nan")
                else:
                    rho = float(spearmanr(x, y).statistic)
                out.append(
                    {
                        "controller": ctl,
                        "metric": m,
                        "factor": c.removeprefix("factor."),
                        "rho": rho,
                        "swing": _swing(x, y) if x.size else float("nan"),
                        "runs": int(x.size),
                    }
                )
    return out


def _figures(frame, metrics, sens, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    from ehatrack.reporting.figures import save_figure

    ok = _ok(frame)
    # one row per controller, or per controller and trajectory when there are several
    label = ok["controller"] + (" / " + ok["trajectory"] if ok["trajectory"].nunique() > 1 else "")
    files = []
    shown = [m for m in _HEADLINE if m in metrics] + [m for m in metrics if m not in _HEADLINE]
    shown = shown[:4]
    ctls = list(dict.fromkeys(ok["controller"]))
    if shown and ctls:
        rows = list(dict.fromkeys(label))
        ncol = min(2, len(shown))  # two panels across at most: about 1000 px wide, readable on a phone
        nrow = -(-len(shown) // ncol)
        fig, grid = plt.subplots(nrow, ncol, figsize=(4.4 * ncol, (0.42 * len(rows) + 1.6) * nrow + 0.6), squeeze=False)
        for extra in grid.flat[len(shown) :]:
            extra.set_visible(False)
        axes = grid.reshape(1, -1)[:, : len(shown)]
        rng = np.random.default_rng(0)
        new = tuple(int(x) for x in matplotlib.__version__.split(".")[:2]) >= (3, 10)
        horizontal = {"orientation": "horizontal"} if new else {"vert": False}
        for ax, m in zip(axes[0], shown, strict=False):
            data = [ok.loc[label == c, m].to_numpy(float) for c in rows]
            data = [d[np.isfinite(d)] for d in data]
            ax.boxplot([d if d.size else [np.nan] for d in data], showfliers=False, widths=0.6, **horizontal)
            for i, d in enumerate(data):
                ax.plot(d, i + 1 + rng.uniform(-0.18, 0.18, d.size), ".", color="tab:red", alpha=0.35, ms=3)
            ax.set_yticks(range(1, len(rows) + 1), rows if list(axes[0]).index(ax) % ncol == 0 else [""] * len(rows))
            ax.invert_yaxis()
            ax.set_xlabel(f"{m} ({UNITS.get(m, '').split(',')[0]})")
            pos = np.concatenate([d[d > 0] for d in data]) if data else np.array([])
            if pos.size and pos.max() / max(pos.min(), 1e-300) > 30:
                ax.set_xscale("log")
                ax.xaxis.set_minor_formatter(NullFormatter())
            ax.grid(alpha=0.3, axis="x", which="both")
        fig.suptitle("Distribution per controller over the campaign's plants (box: quartiles, whiskers 1.5 IQR)")
        files.append(save_figure(fig, out / "distributions.png"))
    factors = list(dict.fromkeys(r["factor"] for r in sens))
    if factors and ctls:
        files.append(_sensitivity_figure(plt, sens, shown, factors, ctls, out))
    return files


def _sensitivity_figure(plt, sens, shown, factors, ctls, out: Path) -> Path:
    """One heat map per metric, stacked: factors down the side, controllers across (about 900 px wide)."""
    from ehatrack.reporting.figures import save_figure

    width = min(8.0, 2.6 + 0.95 * len(ctls))
    heights = [0.34 * len(factors) + 0.9 for _ in shown]
    fig, axes = plt.subplots(
        len(shown),
        1,
        figsize=(width, sum(heights) + 0.8),
        squeeze=False,
        gridspec_kw={"height_ratios": heights},
        layout="constrained",
    )
    im = None
    for ax, m in zip(axes[:, 0], shown, strict=False):
        mat = np.full((len(factors), len(ctls)), np.nan)
        for r in sens:
            if r["metric"] == m and r["controller"] in ctls:
                mat[factors.index(r["factor"]), ctls.index(r["controller"])] = r["rho"]
        im = ax.imshow(mat, cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
        ax.set_yticks(range(len(factors)), factors, fontsize=8.5)
        last = ax is axes[-1, 0]
        ax.set_xticks(range(len(ctls)), ctls if last else [""] * len(ctls), rotation=30, ha="right", fontsize=8.5)
        ax.set_title(f"{m} ({UNITS.get(m, '').split(',')[0]})", fontsize=9.5, loc="left")
        for (i, j), v in np.ndenumerate(mat):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=7.5, color="w" if abs(v) > 0.6 else "k")
    if im is not None:
        fig.colorbar(im, ax=axes[:, 0].tolist(), shrink=0.6, label="Spearman rho")
    fig.suptitle("Rank correlation of each factor with each metric", fontsize=10)
    return save_figure(fig, out / "sensitivity.png", tight=False)


def confounding(frame, factor_cols, campaign, limit: float = 0.9) -> list[str]:
    """Warnings when factors cannot be told apart: draws reused across grid points, factors correlated over ``limit``.

    Parameters
    ----------
    frame : pandas.DataFrame
        The campaign's rows.
    factor_cols : list of str
        ``factor.*`` columns.
    campaign : Campaign
        Its grid, random factors, draws and sampling.
    limit : float
        Largest |Spearman rho| between two factors over the runs before they count as confounded.
    """
    from scipy.stats import spearmanr

    out: list[str] = []
    ok = _ok(frame)
    if len(ok) == 0 or not factor_cols:
        return out
    # one row per plant: the first controller and trajectory
    one = ok[(ok["controller"] == ok["controller"].iloc[0]) & (ok["trajectory"] == ok["trajectory"].iloc[0])]
    points = int(one["point"].nunique()) if "point" in one else 1
    sampling = getattr(campaign, "sampling", "common")
    if campaign.random and points > 1 and sampling == "common":
        out.append(
            f"the same {campaign.draws} random draws are reused at each of the {points} grid points (common random "
            f"numbers, right for comparing controllers): each random factor takes only {campaign.draws} distinct "
            "values, so its sensitivity rests on those few, and factors drawn together move together; set "
            '[campaign] sampling = "independent" to draw anew at every grid point'
        )
    cols = [c for c in factor_cols if c in one and one[c].nunique() > 1]
    for i, a in enumerate(cols):
        for b in cols[i + 1 :]:
            sel = one[[a, b]].dropna()
            if len(sel) < 3:
                continue
            rho = float(spearmanr(sel[a], sel[b]).statistic)
            if np.isfinite(rho) and abs(rho) > limit:
                out.append(
                    f"factors {a.removeprefix('factor.')} and {b.removeprefix('factor.')} are confounded: rank "
                    f"correlation {rho:+.2f} over the campaign's plants, so their sensitivities cannot be told apart"
                )
    return out


def write_report(result, out: Path) -> list[Path]:
    """``report.md``, ``report.html`` and their figures for a :class:`~ehatrack.campaign.engine.CampaignResult`."""
    c = result.campaign
    frame = result.frame
    out.mkdir(parents=True, exist_ok=True)
    factor_cols = [f"factor.{f.name}" for f in (*c.grid, *c.random)]
    metrics = list(c.metrics)
    tables = summary_tables(frame, metrics)
    sens = sensitivities(frame, metrics, factor_cols) if factor_cols else []
    files = _figures(frame, metrics, sens, out)
    key = "rmse" if "rmse" in metrics else metrics[0]
    worst = worst_cases(frame, key, factor_cols)
    top = []
    for ctl in dict.fromkeys(r["controller"] for r in sens):
        for m in metrics:
            rows = [r for r in sens if r["controller"] == ctl and r["metric"] == m and r["swing"] > 0]
            if rows:
                best = max(rows, key=lambda r: r["swing"])
                top.append(
                    {
                        "controller": ctl,
                        "metric": m,
                        "moved most by": best["factor"],
                        "rho": best["rho"],
                        "swing": best["swing"],
                    }
                )
    errors = frame[frame["error"].notna()] if "error" in frame else frame.iloc[:0]
    err_rows = (
        [{"error": e, "runs": int(n)} for e, n in errors["error"].value_counts().head(10).items()]
        if len(errors)
        else []
    )
    factors_desc = [
        {
            "factor": f.name,
            "kind": "random" if f.is_random else "grid",
            "sets": ", ".join(f.params),
            "values": f.dist.describe() if f.dist else ", ".join(f"{v:g}" for v in f.values),
            "unit": f.unit,
        }
        for f in (*c.grid, *c.random)
    ]
    head = {
        "campaign": c.name,
        "runs": result.runs,
        "failed with an error": result.failed,
        "failed quality (ran, did not track)": result.failed_quality,
        "run now": result.done,
        "skipped (stored)": result.skipped,
        "executor": result.executor,
        "wall time (s)": f"{result.wall_s:.2f}",
        "runs/s": f"{result.runs_per_s:.2f}" if math.isfinite(result.runs_per_s) else "—",
        "plant": c.plant.kind,
        "draws per grid point": c.draws,
        "seed": c.seed,
        "grid": c.combine,
    }
    from ehatrack.reporting.html import HtmlReport

    rep = HtmlReport(
        f"Campaign {c.name}",
        f"{result.runs} runs of {len(c.controllers)} controllers on the {c.plant.kind} plant: "
        f"{result.failed} failed with an error, {result.failed_quality} failed quality",
    )
    rep.settings(head, "Campaign")
    _table(rep, factors_desc, "Factors", "factors")
    rep.section("Quality")
    qrows = quality_table(frame)
    if result.failed_quality:
        rep.warning(
            f"{result.failed_quality} runs ran but did not track (oscillating, saturated or diverged); their metrics "
            "are in the distributions below and describe a failed run, not tracking"
        )
    rep.text(
        "Each run's quality status (`ehatrack.experiment.metrics.run_quality`): *oscillating* when the true position "
        "ripples over the oscillation limit in the last second of a hold, *saturated* when over half the samples sit "
        "at the command limit, *diverged* when the error reaches half the trajectory's span or a signal is not finite."
    )
    _table(rep, qrows, "Quality status per controller (runs that ran)", "quality")
    rep.section("Distributions per controller")
    for m in metrics:
        _table(rep, tables[m], f"{m} ({UNITS.get(m, '')}), failed runs excluded", f"dist-{m}")
    if files:
        rep.figure(files[0], "Each metric's spread per controller (and trajectory) over the campaign's plants")
    rep.section("Worst cases")
    _table(rep, worst, f"The {_WORST} runs of each controller with the largest {key}, with their parameters", "worst")
    rep.section("Sensitivities")
    for w in confounding(frame, factor_cols, c):
        rep.warning(w)
    rep.text(
        "Spearman's rank correlation `rho` of each factor with each metric over the runs where the factor was set, "
        "and the **swing**: the spread of the metric's median across the factor's values (or quintiles), in the "
        "metric's unit."
    )
    _table(rep, top, "Which parameter moves which metric most (largest swing)", "top")
    _table(rep, sens, "Every factor and metric", "sensitivities")
    if len(files) > 1:
        rep.figure(files[1], "Rank correlation of each factor with each metric, per controller")
    rep.section("Failed runs")
    if err_rows:
        rep.warning(f"{result.failed} runs failed with an error; they are stored with it and excluded above")
        _table(rep, err_rows, "Errors", "errors")
    else:
        rep.text("None.")
    html_path, md_path = rep.write(out, "report")
    return [md_path, html_path, *files]


def _table(rep, rows: list[dict], caption: str, id: str) -> None:
    if not rows:
        rep.text(f"{caption}: none.")
        return
    header = list(rows[0])
    rep.table(header, [[r.get(h) for h in header] for r in rows], caption=caption, id=id)
