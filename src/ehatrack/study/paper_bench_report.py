"""The report of the paper-bench reconstruction: every table entry, paper against twin, and why.

:func:`write_report` fills a directory with ``paper_bench.toml`` (the
reconstructed twin, usable as ``[plant] twin_params`` or ``--twin-params``),
``paper_bench.json`` (every number), ``paper_bench.png`` (the paper and the
reconstruction per entry) and ``report.html`` / ``report.md``.
:func:`findings` turns the numbers into the statements the report makes about
the entries no bench explains; each is computed, none is written by hand.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ehatrack.jsonutil import to_plain
from ehatrack.model import paper
from ehatrack.study.paper_bench import CONTROLLERS, GOAL, PLAUSIBLE, PaperBench
from ehatrack.twin.params import SCHEMA, save_params

__all__ = ["write_report", "figure", "findings", "GOAL", "summary_rows", "SUMMARY_HEADER"]


def _entries(doc: dict, table: str) -> list[dict]:
    return [e for e in doc["fit"]["entries"] if e["table"] == table]


#: Header of :func:`summary_rows`.
SUMMARY_HEADER = ["table", "entry", "paper (mm)", "twin (mm)", "error (mm)", "relative", "error / unit"]


def summary_rows(doc: dict) -> list[list]:
    """Rows of every entry (:data:`SUMMARY_HEADER`): values in mm, the relative error of an RMSE, and every
    error in its residual unit (Table II: the column's RMS; a relative error of a value near zero says nothing)."""
    rows = []
    for e in doc["fit"]["entries"]:
        rel = e["relative_error"]
        shown = f"{100 * rel:+.1f} %" if e["table"] == "Table III" and np.isfinite(rel) else ""
        rows.append([e["table"], e["label"], e["published"], e["twin"], e["error"], shown, f"{e['scaled_error']:+.2f}"])
    return rows


def _column(doc: dict, c: str, key: str = "twin") -> np.ndarray:
    return np.array([e[key] for e in _entries(doc, "Table II") if e["key"].startswith(f"II/{c}/")], dtype=float)


def _slope(table: dict, c: str) -> float:
    """Least-squares slope of a controller's steady-state errors against the set-point, mm per 100 mm."""
    sse = np.array([table[f"II/{c}/{i + 1}"] for i in range(len(paper.TABLE2_POINTS))], dtype=float)
    if not np.all(np.isfinite(sse)):
        return float("nan")
    return float(100.0 * np.polyfit(np.array(paper.TABLE2_POINTS, dtype=float), sse, 1)[0])


def findings(doc: dict, params) -> list[str]:
    """Statements about the fit, each computed from its numbers (and the paper's).

    Parameters
    ----------
    doc : dict
        :meth:`PaperBench.to_dict`.
    params : TwinParams
        The reconstructed bench.
    """
    out = []
    t3 = _entries(doc, "Table III")
    within = [e for e in t3 if abs(e["relative_error"]) <= GOAL]
    out.append(
        f"Table III: {len(within)} of {len(t3)} RMSEs within {100 * GOAL:g} % of the paper's ("
        + ", ".join(f"{e['key'].split('/')[1]} {100 * e['relative_error']:+.1f} %" for e in t3)
        + ")."
    )
    # the sign pattern the paper's LQR and PID columns share
    lqr, pid, dsmc = (np.sign(paper.TABLE2[c]) for c in ("LQR", "PID", "DSMC"))
    same = int(np.sum(lqr == pid))
    twin_l, twin_p = np.sign(_column(doc, "LQR")), np.sign(_column(doc, "PID"))
    out.append(
        f"Table II: the paper's LQR and PID errors have the same sign at {same} of 9 points (the DSMC's agree "
        f"with the LQR's at {int(np.sum(dsmc == lqr))}), although PID has integral action and LQR has none: "
        "a cause tied to each set-point visit, common to two runs and absent from the third. On the "
        f"reconstructed bench they agree at {int(np.sum(twin_l == twin_p))} of 9: on the twin a controller's "
        "error at a point comes from its own approach to it (the LQR's overlap offset, the PID's integral)."
    )
    for c in CONTROLLERS:
        p_col, t_col = np.array(paper.TABLE2[c]), _column(doc, c)
        agree = int(np.sum(np.sign(p_col) == np.sign(t_col)))
        rms_p, rms_t = float(np.sqrt(np.mean(p_col**2))), float(np.sqrt(np.mean(t_col**2)))
        mean_p, mean_t = float(np.mean(p_col)), float(np.mean(t_col))
        near = sum(
            1 for e in _entries(doc, "Table II") if e["key"].startswith(f"II/{c}/") and abs(e["scaled_error"]) <= 1
        )
        out.append(
            f"{c} steady-state errors: RMS {rms_t:.3f} mm on the twin against the paper's {rms_p:.3f} mm, mean "
            f"{mean_t:+.3f} against {mean_p:+.3f} mm, sign right at {agree} of 9 points, {near} of 9 within the "
            "column's RMS of the paper's value."
        )
    # PID: an error the integral cannot keep
    ki_per_s = paper.PID_KI / params.sample_time_s
    e_mean = float(np.mean(np.abs(paper.TABLE2["PID"])))
    band_v = 2 * 10.0 * params.overlap
    out.append(
        f"PID: Table I's Ki = {paper.PID_KI:g} V/(mm sample) is {ki_per_s:g} V/(mm s) at 5 ms; at the paper's mean "
        f"|steady-state error| of {e_mean:.3f} mm it adds {ki_per_s * e_mean:.2f} V per second, so it crosses the "
        f"reconstructed valve's whole overlap band ({band_v:.2f} V) in {band_v / (ki_per_s * e_mean):.2f} s. "
        "An error of that size held for the last second of a 20 s hold needs a PID that hunts (a limit cycle of "
        "period above 2 s) or an integral far weaker than the printed one; a settled PID on an integrating "
        "actuator holds none."
    )
    gm, gm10 = doc["eq10_consistency"]["pid_gain_margin_db"], doc["eq10_consistency"]["pid_gain_margin_db_eq10"]
    pid = doc.get("runs", {}).get("PID", {})
    ku = paper.PID_KP / 0.6
    out.append(
        f"PID: Table I's PID has a small-signal gain margin of {gm10:.2f} dB on eq. (10) and {gm:.2f} dB on the "
        "reconstructed bench at mid-stroke (overlap and friction off)"
        + (
            f"; on the bench its RMSE is {pid['rmse']:.3f} mm measured, {pid['rmse_true']:.3f} mm of the true "
            f"position, with {params.noise_mm:.3g} mm of sensor noise"
            if pid
            else ""
        )
        + f". Had its Ziegler-Nichols tuning (classic, Kp = 0.6 Ku) been done on the paper's bench, that bench's "
        f"ultimate gain was {ku:.2f} V/mm and Kp = {paper.PID_KP:g} V/mm sat {20 * np.log10(ku / paper.PID_KP):.1f} dB "
        "below it; Table I's Ki and Kd are not one Ziegler-Nichols set (Ti = Kp Ts / Ki and Td = Kd Ts / Kp imply "
        f"ultimate periods of {2 * paper.PID_KP * params.sample_time_s / paper.PID_KI:.2f} s and "
        f"{8 * paper.PID_KD * params.sample_time_s / paper.PID_KP * 1e3:.1f} ms)."
    )
    # DSMC: the noise floor of a one-second mean
    n_win = round(1.0 / params.sample_time_s)
    out.append(
        f"DSMC: a steady-state error is the mean of {n_win} measurements; sensor noise of {params.noise_mm:.3g} mm "
        f"alone spreads it by {params.noise_mm / np.sqrt(n_win):.4f} mm (white noise), against the paper's DSMC "
        f"column RMS of {float(np.sqrt(np.mean(np.square(paper.TABLE2['DSMC'])))):.4f} mm."
    )
    for other in doc.get("other_designs", {}).values():
        t = other["table"]
        out.append(
            f"Designed on {other['model']} instead, the same bench gives RMSE "
            + ", ".join(f"{c} {t[f'III/{c}']:.3f}" for c in CONTROLLERS)
            + " mm; DSMC's steady-state error then changes by "
            f"{_slope(t, 'DSMC'):+.3f} mm per 100 mm of set-point (the paper's DSMC column: "
            f"{_slope({f'II/DSMC/{i + 1}': v for i, v in enumerate(paper.TABLE2['DSMC'])}, 'DSMC'):+.3f})."
        )
    cons = doc["eq10_consistency"]
    out.append(
        f"Eq. (10): the reconstructed bench's small-signal response is within {cons['max_gain_error_db']:.2f} dB "
        f"and {cons['max_phase_error_deg']:.1f} deg of eq. (10) over {cons['band_hz'][0]:g}-{cons['band_hz'][1]:g} Hz"
        + (
            " (the calibration's acceptance: 1 dB, 5 deg)."
            if cons["within_1db_5deg"]
            else ", beyond the calibration's 1 dB / 5 deg acceptance: it is not quite the bench eq. (10) describes."
        )
    )
    at = doc["fit"]["at_bound"]
    if at:
        out.append(
            "At the edge of its plausible range: " + ", ".join(at) + ". The tables ask for more than a plausible "
            "bench gives there."
        )
    return out


def figure(doc: dict, path: Path) -> Path:
    """Paper against reconstruction per entry: Table III bars with the 15 % band, Table II per point."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ehatrack.reporting.figures import COLORS, save_figure

    fig = plt.figure(figsize=(10, 7.2))
    grid = fig.add_gridspec(2, 3, height_ratios=[1, 1.15])
    ax = fig.add_subplot(grid[0, :])
    t3 = _entries(doc, "Table III")
    x = np.arange(len(t3))
    pub = np.array([e["published"] for e in t3])
    twin = np.array([e["twin"] for e in t3])
    ax.bar(x - 0.2, pub, 0.38, color="0.65", label="paper (Table III)")
    ax.errorbar(x - 0.2, pub, yerr=GOAL * pub, fmt="none", ecolor="k", capsize=6, lw=1, label=f"±{100 * GOAL:g} % goal")
    names = [e["key"].split("/")[1] for e in t3]
    ax.bar(x + 0.2, twin, 0.38, color=[COLORS.get(n, "C0") for n in names], label="reconstructed bench")
    for xi, e in zip(x, t3, strict=True):
        ax.annotate(
            f"{100 * e['relative_error']:+.1f} %",
            (xi + 0.2, e["twin"]),
            ha="center",
            va="bottom",
            fontsize=9,
            xytext=(0, 2),
            textcoords="offset points",
        )
    ax.set_xticks(x, [f"{n} RMSE" for n in names])
    ax.set_ylabel("RMSE (mm)")
    ax.set_title("Table III: RMSE over the 200 s run, paper against the reconstructed bench")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    pts = [f"{p:g}" for p in paper.TABLE2_POINTS]
    for j, c in enumerate(CONTROLLERS):
        a = fig.add_subplot(grid[1, j])
        xs = np.arange(len(pts))
        a.axhline(0.0, color="0.7", lw=0.8)
        a.plot(xs, paper.TABLE2[c], "ko-", ms=4, lw=0.8, label="paper")
        a.plot(xs, _column(doc, c), "s--", color=COLORS.get(c, "C0"), ms=4, lw=0.8, label="reconstructed")
        a.set_xticks(xs, pts, fontsize=8)
        a.set_xlabel("set-point, in visiting order (mm)")
        a.set_title(f"Table II: {c}", fontsize=10)
        a.grid(True, alpha=0.3)
        if j == 0:
            a.set_ylabel("steady-state error r - y (mm)")
            a.legend(fontsize=8)
    return save_figure(fig, path)


def _fmt_range(name: str, lo: float, hi: float) -> str:
    return f"{lo:.4g} - {hi:.4g} {SCHEMA[name].unit}"


def write_report(result: PaperBench, out_dir, settings: dict | None = None) -> dict:
    """Write the reconstructed twin file, JSON, figure and HTML/markdown report.

    Parameters
    ----------
    result : PaperBench
        The reconstruction.
    out_dir : str or Path
        Directory (created).
    settings : dict, optional
        Further settings to show (where the inputs came from).

    Returns
    -------
    dict
        Paths by role: ``params``, ``json``, ``figure``, ``html``, ``markdown``.
    """
    from ehatrack.reporting.html import HtmlReport

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = to_plain({**result.to_dict(), "settings": {**result.settings, **(settings or {})}})
    fit = result.table.fit
    paths = {
        "params": save_params(
            result.params,
            out / "paper_bench.toml",
            comment="the paper's bench reconstructed by `ehatrack twin paper-bench`: "
            + ", ".join(fit.names)
            + f" fitted to Tables II and III (controllers designed on {result.design_model.name})",
        ),
        "json": out / "paper_bench.json",
    }
    paths["json"].write_text(json.dumps(doc, indent=2) + "\n")
    paths["figure"] = figure(doc, out / "paper_bench.png")

    t3 = _entries(doc, "Table III")
    ok = all(abs(e["relative_error"]) <= GOAL for e in t3)
    rep = HtmlReport(
        "The paper's bench, reconstructed",
        f"Twin parameters fitted so that Table I's controllers (designed on {result.design_model.name}) give the "
        f"paper's Tables II and III; {fit.evaluations} evaluations of the three 200 s runs",
    )
    rep.section("Verdict")
    rep.text(
        ("Every Table III RMSE is" if ok else "Not every Table III RMSE is")
        + f" within {100 * GOAL:g} % of the paper's on the reconstructed bench. What the numbers say:"
    )
    rep.bullets(findings(doc, result.params))
    rep.figure(paths["figure"], "Paper and reconstructed bench, entry by entry (Table III above, Table II below)")
    rep.section("Every entry")
    rep.table(
        SUMMARY_HEADER,
        summary_rows(doc),
        caption="Tables II and III: paper against the reconstructed bench",
        id="entries",
    )
    rep.text(
        "Steady-state error: mean of r - y (measured) over the last second of each hold; RMSE: measured "
        "position over the whole 200 s run (DESIGN.md's definitions, those of `ehatrack reproduce`)."
    )
    rep.section("The reconstructed bench")
    rows = []
    for r in fit.table():
        lo, hi = doc["fit"]["bounds"][r["name"]]
        why = PLAUSIBLE[r["name"]].why if r["name"] in PLAUSIBLE else ""
        rows.append(
            [
                r["name"],
                r["unit"],
                r["initial"],
                r["value"],
                _fmt_range(r["name"], lo, hi),
                "at a bound" if r["at_bound"] else "",
                why,
            ]
        )
    rep.table(
        ["parameter", "unit", "shipped twin", "reconstructed", "allowed range", "note", "why this range"],
        rows,
        caption="Fitted parameters and their plausible ranges",
        id="params",
        digits=5,
    )
    rep.text(
        "Every other parameter is the shipped twin's (`ehatrack twin params`). The file: "
        f"`{paths['params'].name}` (use it as an experiment's `[plant] twin_params`)."
    )
    if doc.get("runs"):
        rep.table(
            [
                "controller",
                "RMSE measured (mm)",
                "RMSE true position (mm)",
                "max |error| measured (mm)",
                "max |error| true (mm)",
                "control TV (V)",
            ],
            [
                [c, m["rmse"], m["rmse_true"], m["max_error"], m.get("max_error_true", float("nan")), m["control_tv"]]
                for c, m in doc["runs"].items()
            ],
            caption="The three runs on the reconstructed bench",
            id="runs",
        )
    cons = doc["eq10_consistency"]
    rep.table(
        ["band", "max gain error", "max phase error", "within 1 dB, 5 deg"],
        [
            [
                f"{cons['band_hz'][0]:g}-{cons['band_hz'][1]:g} Hz",
                f"{cons['max_gain_error_db']:.3f} dB",
                f"{cons['max_phase_error_deg']:.2f} deg",
                "yes" if cons["within_1db_5deg"] else "no",
            ]
        ],
        caption="The reconstructed bench against eq. (10): small-signal response at mid-stroke",
        id="eq10",
    )
    rep.text(
        f"Table I's PID, small-signal gain margin: {cons['pid_gain_margin_db_eq10']:.2f} dB on eq. (10), "
        f"{cons['pid_gain_margin_db']:.2f} dB on this bench."
    )
    if doc.get("other_designs"):
        rep.section("The same bench, the other design")
        rep.text(
            "The reconstructed bench run with the controllers designed on the other model: what the design "
            "model alone does to the tables. Slope: least-squares slope of the steady-state errors against "
            "the set-point."
        )
        rows = []
        this = {e["key"]: e["twin"] for e in doc["fit"]["entries"]}
        for other in doc["other_designs"].values():
            for c in CONTROLLERS:
                rows.append(
                    [
                        other["model"],
                        c,
                        paper.TABLE3[c],
                        this[f"III/{c}"],
                        other["table"][f"III/{c}"],
                        _slope(this, c),
                        _slope(other["table"], c),
                    ]
                )
        rep.table(
            [
                "other design",
                "controller",
                "paper RMSE",
                "RMSE, this design",
                "RMSE, other design",
                "slope here (mm/100 mm)",
                "slope there (mm/100 mm)",
            ],
            rows,
            caption="RMSE (mm) and set-point slope of the steady-state errors, both designs on this bench",
            id="other-designs",
        )
    rep.section("The search")
    refined = sum(1 for s in doc["fit"]["starts"] if s["from"] == "screen")
    rep.text(
        f"Least squares (the twin fit's engine) from the start parameters and from the best {refined} of "
        f"{doc['fit']['screened_points']} Latin-hypercube points of the plausible box; cost (sum of squared "
        f"scaled residuals) {fit.initial_cost:.4g} at the start parameters, {fit.cost:.4g} fitted, of which "
        f"{result.table.extra_cost:.4g} is the distance to eq. (10) ({fit.message})."
    )
    rep.table(
        ["start", "cost at start", "cost fitted"],
        [[s["from"], s["cost"], s["fitted_cost"]] for s in doc["fit"]["starts"]],
        caption="Starts of the search",
        id="starts",
    )
    rep.settings(doc["settings"])
    paths["html"], paths["markdown"] = rep.write(out, "report")
    return paths
