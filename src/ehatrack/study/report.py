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

from ehatrack.model import paper
from ehatrack.reporting.html import HtmlReport
from ehatrack.reporting.tables import format_table
from ehatrack.study.paper_figures import FigureJob, figure_jobs, render
from ehatrack.study.reproduce import Reproduction

__all__ = [
    "table1",
    "table2",
    "table3",
    "paper_trajectory_used",
    "format_tables",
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
    """Table III: RMSE over the run and over 0-100 s beside the paper's, with max error and run status."""
    rows = []
    exp = rep.experiment
    end = exp.trajectory.duration
    for n, m in exp.metrics.items():
        rows.append(
            [
                n,
                f"{m['rmse']:.4f}",
                f"{m['rmse_first_100s']:.4f}" if m.get("rmse_first_100s") is not None else "-",
                f"{paper.TABLE3[n]:.4f}" if n in paper.TABLE3 and paper_trajectory_used(rep) else "-",
                f"{m['max_error']:.4f}",
                f"{m['control_tv']:.1f}",
                rep.status.get(n, "ok"),
            ]
        )
    header = [
        "Controller",
        f"RMSE 0-{end:g} s (mm)",
        "RMSE 0-100 s (mm)",
        "paper RMSE (mm)",
        "max |e| (mm)",
        "control TV (V)",
        "run",
    ]
    return header, rows


def _plant_line(rep: Reproduction) -> str:
    plant = rep.experiment.plant
    return str(plant.get("kind")) + (f" ({plant['description']})" if plant.get("description") else "")


def format_tables(rep: Reproduction) -> str:
    """Tables I-III as aligned console text."""
    out = [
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
