"""Tables, figures and the markdown report of a reproduction."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ehatrack.model import paper
from ehatrack.reporting.figures import COLORS, save_figure
from ehatrack.study.reproduce import Reproduction

__all__ = ["format_tables", "write_figures", "write_report"]


def _fmt_vec(v, p=4) -> str:
    return "[" + ", ".join(f"{x:.{p}f}" for x in v) + "]"


def _fmt_poles(poles, p=4) -> str:
    out = []
    for re, im in poles:
        out.append(f"{re:.{p}f}" if abs(im) < 1e-12 else f"{re:.{p}f}{'+' if im >= 0 else '-'}{abs(im):.{p}f}j")
    return ", ".join(out)


def _rows_table1(rep: Reproduction) -> list[tuple[str, str, str, str]]:
    t = rep.table1
    d, dt, lq, pid, zp = t["dsmc"], t["dsmc_table"], t["lqr"], t["pid"], t["zpetc"]
    ts = rep.model.ts
    zn = pid["ziegler_nichols"]
    return [
        ("DSMC", "q (1/s)", f"{paper.DSMC_Q:.4f}", f"{d['q']:.4f}"),
        ("DSMC", "rho_sw", f"{paper.DSMC_RHO:g}", f"{d['rho']:g}"),
        ("DSMC", "c1, c2, c3", _fmt_vec(paper.DSMC_C), _fmt_vec(d["C"])),
        ("DSMC", "1 - q Ts", f"{1 - paper.DSMC_Q * ts:.4f}", f"{d['reaching_pole']:.4f}"),
        ("DSMC", "K_smc (eq. 19)", f"{_fmt_vec(dt['K'])} (from Table I C, q)", _fmt_vec(d["K"])),
        ("DSMC", "K_sw (V)", f"{dt['K_sw']:.4f} (from Table I)", f"{d['K_sw']:.4f}"),
        ("DSMC", "closed-loop poles", _fmt_poles(dt["closed_loop_poles"]), _fmt_poles(d["closed_loop_poles"])),
        ("DSMC", "quasi-sliding band |s| <=", "-", f"{d['quasi_sliding_band']:.4f}"),
        ("DSMC", "largest L_d meeting eq. (18)", "-", f"{d['max_disturbance_bound']:.2f}"),
        ("LQR", "k1, k2, k3", _fmt_vec(paper.LQR_K), f"{_fmt_vec(lq['K'])} (Q = I, R = {lq['R']:g})"),
        ("LQR", "closed-loop poles", "-", _fmt_poles(lq["closed_loop_poles"])),
        (
            "PID",
            "Kp, Ki, Kd",
            f"{paper.PID_KP:g}, {paper.PID_KI:g}, {paper.PID_KD:g}",
            f"{pid['kp']:g}, {pid['ki']:g}, {pid['kd']:g} ({pid['tuning']})",
        ),
        (
            "PID",
            "margins on the model",
            "-",
            f"gain {pid['gain_margin_db']:.2f} dB, phase {pid['phase_margin_deg']:.1f} deg"
            if pid.get("gain_margin_db") is not None
            else "-",
        ),
        (
            "PID",
            "Ziegler-Nichols on the model",
            "-",
            f"Ku {zn['Ku']:.3f} V/mm, Tu {zn['Tu'] * 1e3:.1f} ms -> {zn['kp']:.3f}, {zn['ki']:.3f}, {zn['kd']:.3f}",
        ),
        ("ZPETC", "unacceptable zero", "11.654", _fmt_poles(zp["unacceptable_zeros"])),
        ("ZPETC", "gain compensation", f"{paper.EQ27_GAIN:.5f}", f"{zp['gain_compensation']:.6f}"),
        ("ZPETC", "preview d + s (samples)", "2", f"{zp['preview']}"),
        ("Observer", f"{t['observer']['kind']} error poles", "-", _fmt_poles(t["observer"]["poles"])),
    ]


def _markdown_table(header, rows) -> str:
    lines = ["| " + " | ".join(h.replace("|", "\\|") for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _table2_rows(rep: Reproduction):
    names = list(rep.experiment.metrics)
    rows = []
    for i, p in enumerate(rep.experiment.trajectory.points):
        row = [f"{p:g} mm"]
        for name in names:
            ours = rep.experiment.metrics[name]["sse"][i]
            ref = paper.TABLE2.get(name)
            pv = f"{ref[i]:+.4f}" if ref is not None and i < len(ref) else "-"
            row.append(f"{ours:+.4f} ({pv})" if ref is not None else f"{ours:+.4f}")
        rows.append(row)
    return ["Point"] + [f"{n} ours (paper)" if n in paper.TABLE2 else f"{n} (ext.)" for n in names], rows


def _table3_rows(rep: Reproduction):
    rows = []
    for name, m in rep.experiment.metrics.items():
        rows.append(
            [
                name,
                f"{m['rmse']:.4f}",
                f"{m.get('rmse_first_100s', float('nan')):.4f}",
                f"{paper.TABLE3[name]:.4f}" if name in paper.TABLE3 else "-",
                f"{m['max_error']:.4f}",
                f"{m['control_tv']:.1f}",
            ]
        )
    return ["Controller", "RMSE 0-end (mm)", "RMSE 0-100 s (mm)", "paper (mm)", "max |e| (mm)", "control TV (V)"], rows


def format_tables(rep: Reproduction) -> str:
    """Tables I-III as plain text (what the console shows)."""
    out = [
        f"Plant: {rep.experiment.plant.get('kind')}   design model: {rep.model.name}   Ts = {rep.model.ts * 1e3:g} ms",
        "",
        "Table I - controller parameters (paper | ehatrack)",
    ]
    w = max(len(r[1]) for r in _rows_table1(rep))
    for ctl, par, pv, ov in _rows_table1(rep):
        out.append(f"  {ctl:<8} {par:<{w}}  {pv:<38} {ov}")
    out += ["", "Table II - steady-state error per point, mm: ours (paper)"]
    header, rows = _table2_rows(rep)
    out.append("  " + "".join(f"{h:<24}" for h in header))
    out += ["  " + "".join(f"{c:<24}" for c in row) for row in rows]
    out += ["", "Table III - RMSE of the tracking error"]
    header, rows = _table3_rows(rep)
    out.append("  " + "".join(f"{h:<19}" for h in header))
    out += ["  " + "".join(f"{c:<19}" for c in row) for row in rows]
    out += ["", f"Where the paper contradicts itself: {len(rep.inconsistencies)} items, see the report."]
    return "\n".join(out)


def write_figures(rep: Reproduction, out: Path) -> list[Path]:
    """Figures 4-6 (trajectory, tracking error, control signal) and the sliding variable, as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    runs = rep.experiment.runs
    first = next(iter(runs.values()))
    t = first.time
    files = []

    fig, ax = plt.subplots(figsize=(10, 4.5))
    ax.plot(t, first.r, "k--", lw=1.2, label="reference")
    for name, res in runs.items():
        ax.plot(t, res.y, lw=0.9, color=COLORS.get(name), label=name)
    ax.set(xlabel="time (s)", ylabel="position (mm)", title="Fig. 4 - point-to-point trajectory")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    files.append(save_figure(fig, out / "fig4_trajectory.png"))

    fig, axes = plt.subplots(len(runs), 1, figsize=(10, 1.9 * len(runs) + 0.8), sharex=True)
    for ax, (name, res) in zip(np.atleast_1d(axes), runs.items(), strict=True):
        ax.plot(t, res.error, lw=0.6, color=COLORS.get(name))
        m = rep.experiment.metrics[name]
        ax.set_ylabel(f"{name} error (mm)")
        ax.set_title(f"{name}: RMSE {m['rmse']:.4f} mm, max {m['max_error']:.3f} mm", fontsize=9)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("time (s)")
    fig.suptitle("Fig. 5 - trajectory tracking error r - y")
    files.append(save_figure(fig, out / "fig5_error.png"))

    fig, axes = plt.subplots(len(runs), 1, figsize=(10, 1.9 * len(runs) + 0.8), sharex=True)
    for ax, (name, res) in zip(np.atleast_1d(axes), runs.items(), strict=True):
        ax.plot(t, res.u, lw=0.5, color=COLORS.get(name))
        ax.set_ylabel(f"{name} u (V)")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("time (s)")
    fig.suptitle("Fig. 6 - control signal")
    files.append(save_figure(fig, out / "fig6_control.png"))

    if "DSMC" in runs:
        res = runs["DSMC"]
        band = rep.table1["dsmc"]["quasi_sliding_band"]
        fig, ax = plt.subplots(figsize=(10, 3))
        sel = (t >= 20.0) & (t < 26.0) if t[-1] > 26 else slice(None)
        ax.plot(t[sel], res.s[sel], lw=0.7, color=COLORS["DSMC"], label="s(k)")
        ax.axhline(band, color="k", ls=":", lw=0.8, label=f"+-rho Ts = {band:g}")
        ax.axhline(-band, color="k", ls=":", lw=0.8)
        ax.set(xlabel="time (s)", ylabel="s", title="DSMC sliding variable (zoom)")
        ax.legend(loc="upper right")
        ax.grid(alpha=0.3)
        files.append(save_figure(fig, out / "dsmc_sliding_variable.png"))
    return files


def write_report(rep: Reproduction, out: Path, figures: list[Path]) -> Path:
    """``report.md``: tables beside the paper, figures, and the paper's contradictions."""
    out.mkdir(parents=True, exist_ok=True)
    exp = rep.experiment
    plant = exp.plant
    lines = [
        "# ehatrack reproduction of Ghazali et al., 2-DOF DSMC for a non-minimum-phase EHA",
        "",
        f"- Plant that produced these numbers: **{plant.get('kind')}**"
        + (f" ({plant.get('description')})" if plant.get("description") else ""),
        f"- Design model: {rep.model.name}, `num = {_fmt_vec(rep.model.num, 5)}`, "
        f"`den = {_fmt_vec(rep.model.den, 5)}`, Ts = {rep.model.ts * 1e3:g} ms.",
        f"- Trajectory: {', '.join(f'{p:g}' for p in exp.trajectory.points)} mm over "
        f"{exp.trajectory.duration:g} s; steady-state error = mean of r - y over the last "
        f"{exp.trajectory.meta.get('sse_window', 1.0):g} s of each hold.",
        "",
    ]
    lines += [
        "## Table I - controller parameters",
        "",
        _markdown_table(["Controller", "Parameter", "Paper", "ehatrack"], _rows_table1(rep)),
        "",
    ]
    h, rows = _table2_rows(rep)
    lines += ["## Table II - steady-state error (mm)", "", _markdown_table(h, rows), ""]
    h, rows = _table3_rows(rep)
    lines += [
        "## Table III - RMSE",
        "",
        _markdown_table(h, rows),
        "",
        "Ranking by RMSE on this plant: "
        + " < ".join(
            f"{n} ({m['rmse']:.4f})" for n, m in sorted(rep.experiment.metrics.items(), key=lambda kv: kv[1]["rmse"])
        )
        + "; the paper's: DSMC < LQR < PID.",
        "",
        "The paper's numbers come from its physical bench; ours from the plant named above.",
        "",
    ]
    lines += ["## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figures] + [""]
    lines += ["## Where the paper contradicts itself", ""]
    for item in rep.inconsistencies:
        lines += [
            f"### {item['what']}",
            "",
            f"- paper: `{_short(item['paper'])}`",
            f"- computed: `{_short(item['computed'])}`",
            f"- {item['note']}",
            "",
        ]
    if rep.notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in rep.notes] + [""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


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
