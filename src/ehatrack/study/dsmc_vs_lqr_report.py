"""The DSMC-against-LQR study's report: ``report.html``/``.md``, its figures and ``dsmc_vs_lqr.json``.

Figures: ``dsmc_vs_lqr.png``, one panel per pair, the per-draw ratio DSMC / LQR of every
metric on a log axis (left of 1: DSMC better) with the median and its bootstrap interval;
``dsmc_vs_lqr_move.png``, the tuned pair on the draw of the median paired difference, around
the move where the DSMC gains most: the true error and the command of both.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ehatrack.study.dsmc_vs_lqr import METRIC_WORDS, METRICS, DsmcVsLqr, verdict

__all__ = ["write_report", "ratio_figure", "trace_figure"]

_COLOR = {"DSMC": "tab:red", "LQR": "tab:blue"}


def _ratios(frame, dsmc: str, lqr: str, metric: str) -> np.ndarray:
    ok = frame["error"].isna() & (frame["quality"].fillna("") == "ok")
    a = frame[ok & (frame["controller"] == dsmc)].set_index("draw")[metric]
    b = frame[ok & (frame["controller"] == lqr)].set_index("draw")[metric]
    r = (a / b).dropna().to_numpy(float)
    return r[np.isfinite(r) & (r > 0)]


def ratio_figure(result: DsmcVsLqr, path: Path) -> Path:
    """Per pair, the per-draw ratio DSMC / LQR of each metric (log axis), median and interval.

    Parameters
    ----------
    result : DsmcVsLqr
        The study.
    path : Path
        The PNG to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ehatrack.reporting.figures import save_figure

    metrics = list(METRICS)
    fig, axes = plt.subplots(len(result.pairs), 1, figsize=(8.5, 3.3 * len(result.pairs)), sharex=True, squeeze=False)
    rng = np.random.default_rng(0)
    for ax, pair in zip(axes[:, 0], result.pairs.values(), strict=True):
        for j, m in enumerate(metrics):
            r = _ratios(result.frame, pair["dsmc"], pair["lqr"], m)
            y = len(metrics) - 1 - j
            if r.size:
                ax.plot(r, y + rng.uniform(-0.22, 0.22, r.size), ".", ms=3, color="0.55", alpha=0.6)
            s = pair["metrics"][m]
            # the interval of the median ratio: the median difference's interval, relative to LQR's median
            med = np.median(r) if r.size else math.nan
            who = verdict(s)
            color = {"DSMC": _COLOR["DSMC"], "LQR": _COLOR["LQR"], "tie": "black"}[who]
            ax.plot([med], [y], "D", color=color, ms=7, zorder=3)
        ax.axvline(1.0, color="black", lw=1)
        ax.set_xscale("log")
        ax.set_yticks(range(len(metrics)))
        ax.set_yticklabels([METRIC_WORDS[m] for m in reversed(metrics)], fontsize=8)
        ax.set_title(f"{pair['dsmc']} / {pair['lqr']}: {pair['title']} ({pair['draws']} draws)", fontsize=9)
        ax.grid(alpha=0.3, axis="x", which="both")
    ax = axes[-1, 0]
    ax.set_xlabel("DSMC / LQR per draw (left of 1: DSMC better); diamond: median (red: DSMC, blue: LQR, black: tie)")
    return save_figure(fig, path)


def trace_figure(result: DsmcVsLqr, path: Path) -> Path | None:
    """Each traced pair's true error and command around one move of one draw (None without a trace).

    Parameters
    ----------
    result : DsmcVsLqr
        The study.
    path : Path
        The PNG to write.
    """
    traces = {k: tr for k, tr in result.trace.items() if tr}
    if not traces:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ehatrack.reporting.figures import plot_band, save_figure

    fig, axes = plt.subplots(
        3 * len(traces), 1, figsize=(8.5, 6.2 * len(traces)), height_ratios=[1, 2, 2] * len(traces), squeeze=False
    )
    for i, (key, tr) in enumerate(traces.items()):
        ax1, ax2, ax3 = axes[3 * i : 3 * i + 3, 0]
        t = tr["time"]
        ax1.plot(t, tr["r"], color="black", lw=1.2)
        ax1.set_ylabel("r (mm)")
        for name, sig in tr["controllers"].items():
            c = _COLOR["DSMC"] if name.startswith("DSMC") else _COLOR["LQR"]
            ax2.plot(t, sig["error"], color=c, lw=1.0, label=name)
            # a command switching at the Nyquist rate prints as a solid block: its 20 ms min-max band and mean
            plot_band(ax3, t, sig["u"], 0.02, c, f"{name}: 20 ms min-max", f"{name}: 20 ms mean")
        ax2.axhline(0, color="black", lw=0.6)
        ax2.set_ylabel("true error r - y (mm)")
        ax2.legend(fontsize=8)
        ax3.set_ylabel("command u (V)")
        ax3.legend(fontsize=7, ncol=2)
        ax3.set_xlabel("time (s)")
        for ax in (ax1, ax2, ax3):
            ax.grid(alpha=0.3)
            ax.set_xlim(t[0], t[-1])
        pair = result.pairs[key]
        ax1.set_title(
            f"{pair['dsmc']} / {pair['lqr']}, held-out draw {tr['draw']}: the move where the DSMC gains most",
            fontsize=9,
        )
    return save_figure(fig, path)


def _ci(ci, fmt="{:+.4f}") -> str:
    return f"[{fmt.format(ci[0])}, {fmt.format(ci[1])}]"


def write_report(result: DsmcVsLqr, out, doc: dict | None = None) -> dict[str, Path]:
    """``report.html``, ``report.md``, the figures and ``dsmc_vs_lqr.json`` in ``out``.

    Parameters
    ----------
    result : DsmcVsLqr
        The study.
    out : str or Path
        Folder.
    doc : dict, optional
        The JSON document (``result.to_json()`` if None).
    """
    from ehatrack.jsonutil import dumps
    from ehatrack.reporting.html import HtmlReport

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc = doc if doc is not None else result.to_json()
    paths: dict[str, Path] = {}
    paths["json"] = out / "dsmc_vs_lqr.json"
    paths["json"].write_text(dumps(doc) + "\n")
    paths["figure"] = ratio_figure(result, out / "dsmc_vs_lqr.png")
    move = trace_figure(result, out / "dsmc_vs_lqr_move.png")
    if move is not None:
        paths["move_figure"] = move
    s = result.settings
    rep = HtmlReport(
        "DSMC against LQR: the paper's thesis on plausible benches",
        f"{s['draws']} held-out draws of {s['campaign']}; each family tuned with {s['trials']} trials on "
        f"{s['tune_draws']} other draws",
    )
    rep.section("The answer")
    rep.text(f"**{result.headline}**")
    for pair in result.pairs.values():
        rep.section(f"{pair['dsmc']} against {pair['lqr']}: {pair['title']}", level=3)
        rep.bullets(pair["findings"])
        bad = {k: v for k, v in pair["failed"].items() if v}
        if bad:
            rep.warning(
                "runs that failed or did not track (left out of the pairs): "
                + ", ".join(f"{k} {v}" for k, v in bad.items())
            )
    rep.figure(
        paths["figure"],
        "Per held-out draw, DSMC / LQR of each metric: left of 1 the DSMC is better. Diamond: the median ratio "
        "(red: DSMC better, blue: LQR better, black: no difference resolved by the 95 % interval of the "
        "median paired difference).",
    )
    if move is not None:
        rep.figure(
            move,
            "The pairs with a disturbance estimate, each on the held-out draw of its median paired difference of "
            "the moves' max error, around the move where the DSMC gains most: the reference, the true error, and "
            "the command as its 20 ms band and mean.",
        )
    rep.section("The numbers")
    rep.text(
        "Per pair and metric: median, 95th percentile and worst over the draws; the paired difference "
        "DSMC - LQR (median of the per-draw differences, difference of the 95th percentiles, difference of "
        "the worst) with percentile-bootstrap 95 % intervals over draws (resampled in pairs); the share of "
        "draws in which the DSMC is lower with its Wilson interval; the Wilcoxon signed-rank p-value. "
        "The worst case has no interval: a bootstrap never resamples beyond the largest value."
    )
    for key, pair in result.pairs.items():
        rows = []
        for m, st in pair["metrics"].items():
            a, b, d = st["a"], st["b"], st["diff"]
            rows.append(
                [
                    METRIC_WORDS[m],
                    a["median"],
                    b["median"],
                    f"{d['median']:+.4g} {_ci(d['median_ci'], '{:+.4g}')}",
                    a["p95"],
                    b["p95"],
                    f"{d['p95']:+.4g} {_ci(d['p95_ci'], '{:+.4g}')}",
                    a["worst"],
                    b["worst"],
                    f"{100 * st['a_better']:.0f} % {_ci([100 * x for x in st['a_better_ci']], '{:.0f}')}",
                    st["wilcoxon_p"],
                ]
            )
        rep.table(
            [
                "metric",
                "DSMC median",
                "LQR median",
                "median diff [95 % CI]",
                "DSMC p95",
                "LQR p95",
                "p95 diff [95 % CI]",
                "DSMC worst",
                "LQR worst",
                "DSMC lower [95 % CI]",
                "Wilcoxon p",
            ],
            rows,
            caption=f"{pair['dsmc']} against {pair['lqr']} ({pair['draws']} paired draws; mm, TV in V)",
            id=f"pair-{key}",
        )
    rep.section("The tuned designs")
    rows = []
    for name, t in doc["tuned"].items():
        for p, v in t["best"].items():
            rows.append([name, p, v])
        rows.append([name, "cost (tuning draws)", t["cost"]])
    rep.table(["family", "parameter", "tuned"], rows, caption="Best trial of each family", id="tuned")
    rep.text(
        "Cost of both tunings: worst true RMSE + 0.1 x worst true max error + 1e-6 mm/V x mean control TV "
        "over the tuning draws; the same trials, sampler seed and draws for both. The paper pair is Table I's "
        f"DSMC and LQR designed on {s['paper_design_model']}, as reproduce designs them."
    )
    rep.settings({k: v for k, v in s.items() if k not in ("variants", "cost")})
    paths["html"], paths["markdown"] = rep.write(out, "report")
    return paths
