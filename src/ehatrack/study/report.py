"""Tables, figures and the report (HTML and markdown) of a reproduction.

One set of rows per table (:func:`table1`, :func:`table2`, :func:`table3`)
feeds the console (:func:`format_tables`), ``report.md`` and ``report.html``
(:func:`write_report`).  The "paper" columns hold the paper's printed values
and nothing else; everything ehatrack computes is in its own columns, for the
model and plant actually used.

Figures are drawn by :mod:`ehatrack.study.paper_figures`;
:func:`start_figures` renders them in worker processes while the caller prints
tables and writes the JSON, and :meth:`PendingFigures.wait` collects them.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

from ehatrack.experiment.metrics import window_label
from ehatrack.model import paper
from ehatrack.reporting.html import HtmlReport
from ehatrack.reporting.tables import format_table
from ehatrack.study.paper_figures import FigureJob, figure_jobs, render
from ehatrack.study.reproduce import Reproduction

__all__ = [
    "table1",
    "table2",
    "table3",
    "identification_table",
    "identification_orders",
    "identification_comparison",
    "identification_findings",
    "paper_trajectory_used",
    "format_tables",
    "paper_result",
    "ranking_table",
    "sliding_lines",
    "build_report",
    "write_report",
    "write_figures",
    "start_figures",
    "PendingFigures",
    "FIGURE_SETS",
]

#: ``--figures`` choices: which figures to draw.
FIGURE_SETS = ("all", "paper", "none")


def _fmt_vec(v, p=4) -> str:
    return "[" + ", ".join(f"{x:.{p}f}" for x in v) + "]"


def _fmt_poles(poles, p=4) -> str:
    out = []
    for re, im in poles:
        out.append(f"{re:.{p}f}" if abs(im) < 1e-12 else f"{re:.{p}f}{'+' if im >= 0 else '-'}{abs(im):.{p}f}j")
    return ", ".join(out)


def table1(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    """Table I: the paper's printed parameters beside ehatrack's designs on the model used."""
    t = rep.table1
    d, dt, lq, pid, zp = t["dsmc"], t["dsmc_table"], t["lqr"], t["pid"], t["zpetc"]
    zn = pid["ziegler_nichols"]
    m = rep.model.name
    margins = (
        f"gain {pid['gain_margin_db']:.2f} dB, phase {pid['phase_margin_deg']:.1f}°"
        if pid.get("gain_margin_db") is not None
        else "-"
    )
    rows = [
        ["DSMC", "q (1/s)", f"{paper.DSMC_Q:.4f}", f"{d['q']:.4f}"],
        ["DSMC", "ρ_sw", f"{paper.DSMC_RHO:g}", f"{d['rho']:g}"],
        ["DSMC", "c1, c2, c3", _fmt_vec(paper.DSMC_C), _fmt_vec(d["C"])],
        ["DSMC", "1 - q Ts (Ts = 5 ms)", f"{1 - paper.DSMC_Q * paper.BENCH['ts']:.4f}", f"{d['reaching_pole']:.4f}"],
        ["DSMC", "K_smc (eq. 19)", "-", _fmt_vec(d["K"])],
        ["DSMC", "K_sw (V)", "-", f"{d['K_sw']:.4f}"],
        ["DSMC", "closed-loop poles", "-", _fmt_poles(d["closed_loop_poles"])],
        ["DSMC", "quasi-sliding band |s| ≤ ρTs", "-", f"{d['quasi_sliding_band']:.4f}"],
        ["DSMC", "largest L_d meeting eq. (18)", "-", f"{d['max_disturbance_bound']:.2f}"],
        ["DSMC", f"K_smc of Table I's C, q on {m}", "-", _fmt_vec(dt["K"])],
        ["DSMC", f"poles of Table I's C, q on {m}", "-", _fmt_poles(dt["closed_loop_poles"])],
        ["LQR", "k1, k2, k3", _fmt_vec(paper.LQR_K), f"{_fmt_vec(lq['K'])} (Q = I, R = {lq['R']:g})"],
        ["LQR", "closed-loop poles", "-", _fmt_poles(lq["closed_loop_poles"])],
        [
            "PID",
            "Kp, Ki, Kd",
            f"{paper.PID_KP:g}, {paper.PID_KI:g}, {paper.PID_KD:g}",
            f"{pid['kp']:g}, {pid['ki']:g}, {pid['kd']:g} ({pid['tuning']})",
        ],
        ["PID", f"margins on {m}", "-", margins],
        [
            "PID",
            f"Ziegler-Nichols on {m}",
            "-",
            f"Ku {zn['Ku']:.3f} V/mm, Tu {zn['Tu'] * 1e3:.1f} ms -> {zn['kp']:.3f}, {zn['ki']:.3f}, {zn['kd']:.3f}",
        ],
        ["ZPETC", "unacceptable zero", f"{paper.EQ24_ZEROS[1]:g}", _fmt_poles(zp["unacceptable_zeros"])],
        ["ZPETC", "gain compensation", f"{paper.EQ27_GAIN:g}", f"{zp['gain_compensation']:.6f}"],
        ["ZPETC", "preview d + s (samples)", "-", f"{zp['preview']}"],
        ["Observer", f"{t['observer']['kind']} error poles", "-", _fmt_poles(t["observer"]["poles"])],
    ]
    return ["Controller", "Parameter", "Paper (printed)", f"ehatrack (on {m})"], rows


def paper_trajectory_used(rep: Reproduction) -> bool:
    """Whether the run followed the paper's trajectory, so that its Tables II-III compare point by point."""
    traj = rep.experiment.trajectory
    return tuple(traj.points) == tuple(float(p) for p in paper.TABLE2_POINTS) and abs(traj.duration - 200.0) < 1e-6


def table2(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    """Table II: steady-state error per point, ours beside the paper's for its three controllers."""
    names = list(rep.experiment.metrics)
    same = paper_trajectory_used(rep)
    header = ["Point (mm)"]
    for n in names:
        header += [n, f"{n} paper"] if n in paper.TABLE2 and same else [n if n in paper.TABLE2 else f"{n} (ext.)"]
    rows = []
    for i, p in enumerate(rep.experiment.trajectory.points):
        row = [f"{p:g}"]
        for n in names:
            row.append(f"{rep.experiment.metrics[n]['sse'][i]:+.4f}")
            if n in paper.TABLE2 and same:
                row.append(f"{paper.TABLE2[n][i]:+.4f}")
        rows.append(row)
    return header, rows


def table3(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    """Table III: RMSE over the run's window (and over 0-100 s) beside the paper's, with max errors and quality.

    Every column is over the window the run declared (``rmse_window``, the whole
    run by default), and its heading names it.
    """
    rows = []
    exp = rep.experiment
    first = next(iter(exp.metrics.values()), None)
    win = window_label(first["rmse_window"]) if first else "-"
    extra = first is not None and first.get("rmse_first_100s") is not None and win != window_label((0, 100))
    for n, m in exp.metrics.items():
        row = [n, f"{m['rmse']:.4f}", f"{m['rmse_true']:.4f}"]
        if extra:
            row.append(f"{m['rmse_first_100s']:.4f}")
        row += [
            f"{paper.TABLE3[n]:.4f}" if n in paper.TABLE3 and paper_trajectory_used(rep) else "-",
            f"{m['max_error']:.4f}",
            f"{m['max_error_true']:.4f}",
            f"{m['control_tv']:.1f}",
            rep.status.get(n, "ok"),
        ]
        rows.append(row)
    header = ["Controller", f"RMSE {win} (mm)", f"true RMSE {win} (mm)"]
    if extra:
        header.append("RMSE 0-100 s (mm)")
    header += [
        "paper RMSE (mm)",
        f"max |e| {win} (mm)",
        f"true max |e| {win} (mm)",
        f"control TV {win} (V)",
        "quality",
    ]
    return header, rows


def _pct(v) -> str:
    return "diverges" if v is None else f"{v:.2f} %"


def _fit_cells(f: dict) -> list[str]:
    return [
        _pct(f["estimation_prediction"]),
        _pct(f["validation_prediction"]),
        _pct(f["validation_simulation"]),
        _pct(f["validation_closed_loop"]),
        f"{f['fpe']:.2g}",
        f"{f['velocity_gain_mm_s_v']:.1f}",
        ("passed" if f["white"] else "failed") + " / " + ("passed" if f["independent"] else "failed"),
    ]


_FIT_HEADER = [
    "fit to est. data (1-step)",
    "val. 1-step",
    "val. simulation",
    "val. closed loop",
    "FPE (mm²)",
    "gain (mm/s/V)",
    "resid. white / indep.",
]


def identification_table(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    """The paper's fit and FPE beside the third-order models identified with the same lab experiment."""
    idn = rep.identification
    assert idn is not None
    cmp = idn.twin["comparison"]
    keys = ["estimation_prediction", "validation_prediction", "validation_simulation", "validation_closed_loop"]
    marks = {idn.reading["most_likely"]: "most likely", "estimation_prediction": "or this"}
    paper_fits = [f"{paper.FIT_PERCENT:.2f} % ({marks[k]})" if k in marks else "-" for k in keys]
    gain = f"{cmp['reference_velocity_gain_mm_s_v']:.1f}"
    rows = [["paper: eq. (10), its bench", *paper_fits, f"{paper.FPE:g}", gain, "-"]]
    rows.append(["twin (this run's bench)", *_fit_cells(idn.twin["fits"])])
    rows.append(["eq. (10) as the plant, same noise", *_fit_cells(idn.linear["fits"])])
    for a in idn.ablations:
        rows.append([f"twin, {a['case']}", *_fit_cells(a["fits"])])
    return ["ARMAX(3,3,3,1) identified on", *_FIT_HEADER], rows


def identification_orders(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    """Fits of ARMAX(n,n,n,1) on the twin's record, n = 1..6."""
    idn = rep.identification
    assert idn is not None
    rows = [[f"{o['order']}", f"{o['parameters']}", *_fit_cells(o)] for o in idn.orders]
    return ["order n", "parameters", *_FIT_HEADER], rows


def identification_comparison(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    """The twin's third-order model against eq. (10): poles, zeros, integrator gain, frequency response."""
    idn = rep.identification
    assert idn is not None
    cmp = idn.twin["comparison"]
    fr = idn.twin["frequency_response"]
    lo, hi = cmp["band_hz"]
    rows = [
        ["poles", _fmt_poles(cmp["reference_poles"]), _fmt_poles(cmp["poles"])],
        ["zeros", _fmt_poles(cmp["reference_zeros"]), _fmt_poles(cmp["zeros"])],
        [
            "integrator gain (pole nearest 1 made an integrator), mm/s per V",
            f"{cmp['reference_velocity_gain_mm_s_v']:.2f}",
            f"{cmp['velocity_gain_mm_s_v']:.2f}",
        ],
        [
            f"largest gain difference to eq. (10), {lo:g}-{hi:g} Hz",
            "-",
            f"{cmp['gain_difference_db']:+.2f} dB at {cmp['gain_difference_hz']:.2g} Hz",
        ],
        [
            f"largest phase difference to eq. (10), {lo:g}-{hi:g} Hz",
            "-",
            f"{cmp['phase_difference_deg']:+.1f}° at {cmp['phase_difference_hz']:.2g} Hz",
        ],
        [
            f"largest gain / phase error to the twin's non-parametric estimate, {lo:g}-{hi:g} Hz",
            f"{fr['eq10']['gain_error_db']:.2f} dB / {fr['eq10']['phase_error_deg']:.1f}°",
            f"{fr['identified']['gain_error_db']:.2f} dB / {fr['identified']['phase_error_deg']:.1f}°",
        ],
    ]
    return ["", "eq. (10) (paper)", "identified on the twin"], rows


def identification_findings(rep: Reproduction) -> list[str]:
    """What the identification numbers say, in words with the numbers (which fit, why 95 % is or is not reached)."""
    idn = rep.identification
    assert idn is not None
    f, lin, rd = idn.twin["fits"], idn.linear["fits"], idn.reading
    abl = {a["case"]: a["fits"] for a in idn.ablations}
    best = max(o["validation_simulation"] or -1e9 for o in idn.orders)
    out = [
        f"Which fit the paper's {paper.FIT_PERCENT} % is: the paper does not say. Most likely the 'Best Fits' of "
        "the System Identification Toolbox's GUI (ident), whose model-output window shows by default the simulated "
        "output on the validation data: the paper's words 'percentage of best fit' are that window's, and its "
        "identification is that of its ref. [26] (2010). Today's toolbox prints with every model 'Fit to estimation "
        "data' (prediction focus, the one-step-ahead prediction for ARX/ARMAX) beside the FPE; that reading is "
        "shown too. The numbers do not decide between them (see the FPE below).",
    ]
    sim, sym = f["validation_simulation"], abl.get("symmetric flow", {}).get("validation_simulation")
    if sim is not None:
        line = (
            f"As a simulation G u on held-out data the twin's third-order model reaches {sim:.2f} %"
            + (f", {paper.FIT_PERCENT - sim:.2f} points below the paper's" if sim < paper.FIT_PERCENT else "")
            + f"; the best of orders 1-6 reaches {best:.2f} %: order is not what limits it."
        )
        if sym is not None:
            line += (
                " The flow asymmetry is: the twin extends faster than it retracts, a linear model averages the two "
                f"and the difference integrates into drift; with equal areas the fit is {sym:.2f} %."
            )
        nd = abl.get("no dead band", {}).get("validation_simulation")
        if nd is not None and nd < sim:
            line += (
                f" The simulation fit of an integrating model is mostly drift: without the dead band the slow pole "
                f"moves towards 1 and the fit falls to {nd:.2f} %."
            )
        if lin["validation_simulation"] is not None:
            line += (
                f" Even eq. (10) itself as the plant gives {lin['validation_simulation']:.2f} %: its pole at 1.0018 "
                "amplifies any parameter error over a 30 s record, so a 95 % simulation fit needs short records."
            )
        out.append(line)
    out.append(
        "As 'fit to estimation data' (one-step prediction) the twin's model reaches "
        f"{f['estimation_prediction']:.2f} % "
        f"({f['validation_prediction']:.2f} % on held-out data), eq. (10) as the plant "
        f"{lin['estimation_prediction']:.2f} %: above 95 %. The paper's FPE {paper.FPE} mm² is a one-step error of "
        f"{rd['paper_one_step_error_rms_mm']:.3f} mm rms, the twin's {rd['twin_one_step_error_rms_mm']:.3f} mm "
        f"({f['fpe']:.2g} mm²): the bench was noisier than the twin's sensor model. Were {paper.FIT_PERCENT} % a "
        f"prediction fit, the paper's output would have had a spread of {rd['paper_implied_output_spread_mm']:.2f} mm "
        f"(std; {rd['twin_output_spread_mm']:.2f} mm here), a plausible record as well."
    )
    nd = abl.get("no dead band")
    fr = idn.twin["frequency_response"]["identified"]
    if nd is not None:
        out.append(
            f"Integrator gain: {f['velocity_gain_mm_s_v']:.1f} mm/s per V identified on the twin against eq. (10)'s "
            f"{idn.twin['comparison']['reference_velocity_gain_mm_s_v']:.1f}; without the dead band "
            f"{nd['velocity_gain_mm_s_v']:.1f}. A ±{idn.experiment.amplitude_v:g} V PRBS loses the 0.2 V dead band "
            "on every step, so the twin looks weaker to it than to small-signal calibration, and the integrator "
            f"becomes a stable pole at {f['slow_pole']:.4f} ({nd['slow_pole']:.4f} without the dead band; eq. (10) "
            "1.0018): the identified model differs from eq. (10) "
            f"by up to {idn.twin['comparison']['gain_difference_db']:+.1f} dB and "
            f"{idn.twin['comparison']['phase_difference_deg']:+.0f}° in the control band while it follows the "
            f"twin's own non-parametric estimate within {fr['gain_error_db']:.2f} dB and {fr['phase_error_deg']:.1f}°."
        )
    cmp = idn.twin["comparison"]
    out.append(
        f"Zeros: the twin's model has {_fmt_poles(cmp['zeros'], 3)}, close to -3.732 and -0.268, the sampling zeros "
        "of any plant of relative degree 3 held and sampled (Åström, Hagander and Sternby, 1984); eq. (10)'s are "
        f"{_fmt_poles(cmp['reference_zeros'], 3)}. Both have one zero outside the unit circle, so the 2-DOF design "
        "(ZPETC) is needed with either, but at a different place."
    )
    if not (lin["white"] and lin["independent"]):
        out.append(
            "Residual tests do not separate nonlinearity from the rest here: they fail even for eq. (10) as the "
            "plant. With white sensor noise its true noise model is C = A, with a root at 1.0018 that a stable "
            f"predictor must mirror to 0.998; the ARMAX search stops with C's largest root at "
            f"{lin['noise_model_max_root']:.3f}."
        )
    return out


def _plant_line(rep: Reproduction) -> str:
    plant = rep.experiment.plant
    return str(plant.get("kind")) + (f" ({plant['description']})" if plant.get("description") else "")


def paper_result(rep: Reproduction) -> list[str]:
    """The first screen in words: which ranking each design model gives, why, and which the paper's claim survives."""
    r = rep.ranking
    if r is None:
        return ["The controllers came from spec files: no design model to compare."]
    out = [r.verdict, *r.reasons]
    if r.derivation:
        out.append(f"The integrating model: {r.derivation}.")
    primary = r.case(r.primary)
    if primary is not None:
        out.append(f"Tables I-III and the figures below show the designs on {primary.label}.")
    return out


def ranking_table(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    """Per controller and design model: rank by measured RMSE, RMSE measured / true, max |SSE|."""
    assert rep.ranking is not None
    return rep.ranking.table()


def sliding_lines(rep: Reproduction) -> list[str]:
    """Per DSMC: does the design slide, and how much of the run was in the band."""
    return [f"{n}: design: {d['design']['text']}; run: {d['run']['text']}." for n, d in rep.sliding.items()]


def format_tables(rep: Reproduction) -> str:
    """The paper's result on both design models first, then Tables I-III, as aligned console text."""
    import textwrap

    out = ["The paper's result on this plant", "================================"]
    for line in paper_result(rep):
        out += [*textwrap.wrap(line, 110), ""]
    if rep.ranking is not None:
        out += [format_table(*ranking_table(rep), title=f"Ranking on the {rep.experiment.plant.get('kind')} plant"), ""]
    out += [
        f"Plant: {_plant_line(rep)}",
        f"Design model: {rep.model.name}, Ts = {rep.model.ts * 1e3:g} ms",
        "",
        format_table(*table1(rep), title="Table I - controller parameters"),
        "",
        format_table(*table2(rep), title="Table II - steady-state error per point (mm)"),
        "",
        format_table(*table3(rep), title="Table III - RMSE of the tracking error r - y"),
        "",
        _ranking(rep),
    ]
    if rep.identification is not None:
        out += [
            "",
            format_table(
                *identification_table(rep),
                title="Identification - the paper's third-order model beside ARMAX(3,3,3,1) from the same experiment",
            ),
        ]
    if rep.sliding:
        out += ["", "Does the DSMC slide?"]
        for line in sliding_lines(rep):
            out += textwrap.wrap(line, 110)
    out += [f"warning: {w}" for w in rep.warnings]
    out.append(
        f"The paper contradicts itself in {len(rep.inconsistencies)} places; the report lists them with the numbers."
    )
    return "\n".join(out)


def _ranking(rep: Reproduction) -> str:
    ok = {n: m for n, m in rep.experiment.metrics.items() if rep.status.get(n, "ok") == "ok"}
    order = " < ".join(f"{n} ({m['rmse']:.4f} mm)" for n, m in sorted(ok.items(), key=lambda kv: kv[1]["rmse"]))
    return f"Ranking by RMSE on the {rep.experiment.plant.get('kind')} plant: {order}; the paper's: DSMC < LQR < PID."


def _short(v) -> str:
    if isinstance(v, list) and v and all(isinstance(x, (int, float)) for x in v):
        return _fmt_vec(v, 4)
    if isinstance(v, dict):
        return "; ".join(
            f"{k}: " + ", ".join(f"{kk} {vv:.4f}" for kk, vv in d.items() if vv is not None)
            if isinstance(d, dict)
            else f"{k}: {d}"
            for k, d in v.items()
        )
    return str(v)


def build_report(rep: Reproduction, figures: list[tuple[Path, str]]) -> HtmlReport:
    """The report's content: settings, Tables I-III, figures, contradictions, findings, notes.

    Parameters
    ----------
    rep : Reproduction
        The run.
    figures : list of (Path, str)
        PNG files and their captions, in order.
    """
    from ehatrack import __version__

    exp = rep.experiment
    doc = HtmlReport(
        "ehatrack reproduction of Ghazali et al.: 2-DOF DSMC for a non-minimum-phase EHA",
        f"Plant: {_plant_line(rep)}. Design model: {rep.model.name}, Ts = {rep.model.ts * 1e3:g} ms.",
        footer=f"Written by ehatrack {__version__} (`ehatrack reproduce`). The numbers are in results.json beside it.",
    )
    for w in rep.warnings:
        doc.warning(w)
    doc.section("The paper's result on this plant", id="paper-result")
    lines = paper_result(rep)
    if rep.ranking is not None:
        doc.text(f"**{rep.ranking.headline}**")
        lines[0] = lines[0].removeprefix(rep.ranking.headline).strip()
    doc.text(lines[0])
    if rep.ranking is not None:
        doc.table(*ranking_table(rep), caption="Both design models, same plant, trajectory and noise", id="ranking")
    doc.bullets(lines[1:])
    doc.section("Settings of this run", id="settings-section")
    doc.settings(rep.settings, caption="What this run used")
    sse_window = exp.trajectory.meta.get("sse_window", 1.0)
    doc.text(
        f"Errors are r - y on the measured position, mm; the steady-state error of a point is the mean error over "
        f"the last {sse_window:g} s of its hold. The paper's values come from its physical bench; ours from the "
        f"{exp.plant.get('kind')} plant above."
    )
    doc.section("Table I - controller parameters", id="table-i")
    doc.table(*table1(rep), id="table1")
    if not paper_trajectory_used(rep):
        doc.warning("this run did not follow the paper's trajectory: its Tables II-III are not set beside the paper's")
    doc.section("Table II - steady-state error (mm)", id="table-ii")
    doc.table(*table2(rep), id="table2")
    doc.section("Table III - RMSE", id="table-iii")
    doc.table(*table3(rep), id="table3")
    doc.text(_ranking(rep))
    if rep.identification is not None:
        _identification_section(doc, rep, figures)
        figures = [(p, c) for p, c in figures if Path(p).name != "identification.png"]
    if rep.sliding:
        doc.section("Does the DSMC slide?", id="sliding")
        doc.text(
            "The reaching law with a bounded disturbance D per sample holds |s| <= max(ρTs + D, (D − ρTs)/(1 − qTs)): "
            "the designed band ρTs only without uncertainty, and a sliding mode only while D < ρTs. The uncertainty "
            "is the model's misplaced integrator at the largest set point plus 0.2 V of dead band and friction; the "
            "run measures D on its log."
        )
        doc.bullets(sliding_lines(rep))
    if figures:
        doc.section("Figures")
        for path, caption in figures:
            doc.figure(path, caption)
    doc.section("Where the paper contradicts itself", id="contradictions")
    doc.text("Each item is computed from the paper's stated inputs (eq. (10), Table I), whatever model this run used.")
    for item in rep.inconsistencies:
        doc.section(item["what"], level=3)
        doc.bullets([f"paper: `{_short(item['paper'])}`", f"computed: `{_short(item['computed'])}`", item["note"]])
    if rep.findings:
        doc.section("What the paper does not say", id="findings")
        for item in rep.findings:
            doc.section(item["what"], level=3)
            doc.bullets([f"paper: `{_short(item['paper'])}`", f"computed: `{_short(item['computed'])}`", item["note"]])
    if rep.notes:
        doc.section("Notes")
        for n in rep.notes:
            doc.note(n)
    return doc


def _identification_section(doc: HtmlReport, rep: Reproduction, figures) -> None:
    idn = rep.identification
    assert idn is not None
    doc.section("Identification - the paper's step reproduced on the twin", id="identification")
    doc.text(
        f"The paper identifies a third-order model from its bench (eq. (10)) with a fit of {paper.FIT_PERCENT} % and "
        f"an FPE of {paper.FPE}. The same step here: the experiment below, run on the twin, an ARMAX model of eq. "
        "(10)'s structure (3 poles, 2 zeros, one sample delay; noise order 3) by the direct prediction-error method, "
        "every fit the paper's number could be, and FPE in mm² (y in mm)."
    )
    doc.table(["choice", "value", "why"], [[c["what"], c["value"], c["why"]] for c in idn.experiment.choices()],
              caption="The experiment", id="identification-experiment", align=["left"] * 3)  # fmt: skip
    doc.table(*identification_table(rep), id="identification-table")
    doc.text(
        "Fits are 100 (1 - |y - ŷ| / |y - mean y|), ŷ the one-step prediction (1-step), the simulation G u from the "
        "valve command with the initial state estimated (simulation) or the simulation r → y through the model and "
        "the experiment's Kp (closed loop). The first column is what MATLAB prints as 'fit to estimation data' "
        "(prediction focus); the 'val.' columns use the held-out second half of the record. Gain: the integrator "
        "gain, the model with its pole nearest 1 made an integrator. Residual tests on validation data, 99 %. "
        "'eq. (10) as "
        "the plant' runs the same experiment on the paper's linear model with the twin's sensor noise and "
        "quantisation: what a third-order linear model can reach. The 'twin, ...' rows switch one nonlinearity off."
    )
    doc.bullets(identification_findings(rep))
    doc.section("Model order", level=3)
    doc.table(*identification_orders(rep), id="identification-orders")
    doc.section("The identified model beside eq. (10)", level=3)
    doc.table(*identification_comparison(rep), id="identification-comparison")
    for path, caption in figures:
        if Path(path).name == "identification.png":
            doc.figure(path, caption)


def write_report(rep: Reproduction, out: Path, figures: list[tuple[Path, str]]) -> tuple[Path, Path]:
    """Write ``report.html`` (self-contained) and ``report.md`` into ``out``; return both paths.

    Parameters
    ----------
    rep : Reproduction
        The run.
    out : Path
        Folder (created if needed).
    figures : list of (Path, str)
        Figure files and captions (from :func:`write_figures` or :meth:`PendingFigures.wait`).
    """
    return build_report(rep, figures).write(out, "report")


def _jobs(rep: Reproduction, which: str) -> list[FigureJob]:
    if which not in FIGURE_SETS:
        raise ValueError(f"figures must be one of {FIGURE_SETS}, got {which!r}")
    if which == "none":
        return []
    jobs = figure_jobs(rep)
    return [j for j in jobs if j.kind in ("fig4", "fig5", "fig6")] if which == "paper" else jobs


# The reproduction a forked worker draws from (inherited, never pickled).
_FORKED: Reproduction | None = None


def _render_forked(job: FigureJob, out: str) -> str:
    assert _FORKED is not None
    return str(render(_FORKED, job, Path(out)))


@dataclass
class PendingFigures:
    """Figures being drawn; :meth:`wait` returns ``[(path, caption), ...]`` in the report's order."""

    jobs: list[FigureJob]
    out: Path
    futures: list = field(default_factory=list)
    pool: object = None
    rep: Reproduction | None = None

    def wait(self) -> list[tuple[Path, str]]:
        """Block until every figure is written (drawing here those no worker took)."""
        global _FORKED
        paths = []
        try:
            if self.futures:
                paths = [Path(f.result()) for f in self.futures]
            else:
                assert self.rep is not None or not self.jobs
                paths = [render(self.rep, j, self.out) for j in self.jobs]
        finally:
            if self.pool is not None:
                self.pool.shutdown()  # type: ignore[attr-defined]
                self.pool = None
            _FORKED = None
        return [(p, j.caption) for p, j in zip(paths, self.jobs, strict=True)]


def start_figures(rep: Reproduction, out: Path, which: str = "all", workers: int | None = None) -> PendingFigures:
    """Start drawing the figures of ``rep`` into ``out``; return at once.

    On Linux the figures are drawn by forked worker processes (one per core, at
    most one per figure), which inherit the reproduction instead of receiving a
    copy; elsewhere, or with ``workers=1``, they are drawn by :meth:`PendingFigures.wait`.

    Parameters
    ----------
    rep : Reproduction
        The run.
    out : Path
        Folder for the PNG files (created if needed).
    which : {"all", "paper", "none"}
        All figures, Figs. 4-6 only, or none.
    workers : int, optional
        Worker processes; default: the number of cores, at most the number of figures.
    """
    global _FORKED
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = _jobs(rep, which)
    n = min(len(jobs), workers if workers is not None else (os.cpu_count() or 1))
    if n <= 1 or not sys.platform.startswith("linux"):
        return PendingFigures(jobs, out, rep=rep)
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot

    _FORKED = rep
    pool = ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("fork"))
    # the slowest figures first, so that the last one to start is a short one
    futures = [pool.submit(_render_forked, j, str(out)) for j in jobs]
    return PendingFigures(jobs, out, futures, pool)


def write_figures(
    rep: Reproduction, out: Path, which: str = "all", workers: int | None = None
) -> list[tuple[Path, str]]:
    """Draw the figures of ``rep`` into ``out`` and return ``[(path, caption), ...]``.

    Parameters
    ----------
    rep : Reproduction
        The run.
    out : Path
        Folder (created if needed).
    which : {"all", "paper", "none"}
        All figures, Figs. 4-6 only, or none.
    workers : int, optional
        Worker processes (see :func:`start_figures`).
    """
    return start_figures(rep, out, which, workers).wait()
