"""Figures 4-6 of the paper, recomputed, and the figures of what goes beyond it.

Figs. 4-6 hold the paper's three controllers only (DSMC-2DOF, LQR-2DOF, PID),
as the paper sets them side by side, each with zoomed panels where the story
is: the largest move of the trajectory, the hold with the largest offsets, and
a few samples of the switching.  Panels compared with each other share their
scales.  The disturbance-estimating extensions get a figure of their own, and
so does the DSMC sliding variable.

:func:`figure_jobs` lists the figures a reproduction calls for;
:func:`render` draws one of them.  Each job is independent, so the caller may
render them in parallel.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ehatrack.model import paper
from ehatrack.reporting.figures import COLORS, mark_zoom, moving_mean, plot_band, save_figure, steps_window

__all__ = ["FigureJob", "figure_jobs", "render", "zoom_windows", "paper_controllers", "extension_controllers"]

#: Bin of the min-max bands of switching signals, s (20 samples at 5 ms).
BAND_WIDTH = 0.1
#: Moving mean drawn over noisy tracking errors, samples.
ERROR_MEAN_SAMPLES = 40
#: Length of the switching zoom, s.
SWITCH_WINDOW = 0.15


@dataclass(frozen=True)
class FigureJob:
    """One figure to draw: its file name, caption and the drawing function's name."""

    name: str
    caption: str
    kind: str


def paper_controllers(rep) -> list[str]:
    """The runs that belong in Figs. 4-6: the paper's three if present, else every non-extension run."""
    runs = rep.experiment.runs
    names = [n for n in paper.TABLE3 if n in runs]
    return names or [n for n in runs if not rep.specs.get(n) or not rep.specs[n].info.get("extension")]


def extension_controllers(rep) -> list[str]:
    """Runs of ehatrack's extensions (not in the paper)."""
    return [n for n in rep.experiment.runs if n in rep.specs and rep.specs[n].info.get("extension")]


def zoom_windows(t: np.ndarray, r: np.ndarray, errors: list[np.ndarray]) -> dict[str, tuple[float, float]]:
    """Where to zoom: the largest move, the hold with the largest mean |error|, and a switching window.

    Parameters
    ----------
    t, r : ndarray
        Time (s) and reference (mm).
    errors : list of ndarray
        Tracking errors of the controllers shown.

    Returns
    -------
    dict
        ``move`` (the largest move with some time around it), ``arrive`` (its
        end and the settling after it), ``hold`` (the last 5 s of the hold with
        the largest offsets) and ``switch`` (0.15 s of that hold): (start, end) in s.
    """
    ts = float(t[1] - t[0])
    moving = np.abs(np.diff(r, prepend=r[0])) > 1e-9
    edges = np.flatnonzero(np.diff(moving.astype(int)))
    starts = [0] if moving[0] else []
    starts += [int(i) + 1 for i in edges if not moving[i]]
    ends = [int(i) + 1 for i in edges if moving[i]] + ([t.size] if moving[-1] else [])
    out: dict[str, tuple[float, float]] = {}
    if starts and ends:
        moves = list(zip(starts, ends[: len(starts)], strict=False))
        a, b = max(moves, key=lambda ab: abs(r[min(ab[1], r.size - 1)] - r[max(ab[0] - 1, 0)]))
        dur = (b - a) * ts
        end = float(t[min(b, t.size - 1)])
        out["move"] = (max(float(t[0]), float(t[a]) - 0.25 * dur - 0.2), min(float(t[-1]), end + max(1.0, dur)))
        out["arrive"] = (max(float(t[0]), end - 0.12 * dur - 0.1), min(float(t[-1]), end + 1.5))
    else:
        out["move"] = (float(t[0]), float(min(t[-1], t[0] + 5.0)))
        out["arrive"] = out["move"]
    # holds: maximal stretches where the reference is constant, at least 1 s long
    still = ~moving
    holds, i = [], 0
    while i < still.size:
        if still[i]:
            j = i
            while j < still.size and still[j]:
                j += 1
            if (j - i) * ts >= 1.0:
                holds.append((i, j))
            i = j
        else:
            i += 1
    if holds:

        def offset(h):
            a, b = h
            a = max(a, b - round(3.0 / ts))
            return max(abs(float(np.mean(e[a:b]))) for e in errors) if errors else 0.0

        a, b = max(holds, key=offset)
        length = min(5.0, (b - a) * ts)
        out["hold"] = (float(t[b - 1] - length), float(t[b - 1]))
    else:
        out["hold"] = (float(t[-1] - 5.0), float(t[-1]))
    h0, h1 = out["hold"]
    out["switch"] = (max(h0, h1 - 1.0 - SWITCH_WINDOW), max(h0, h1 - 1.0 - SWITCH_WINDOW) + SWITCH_WINDOW)
    return out


def figure_jobs(rep) -> list[FigureJob]:
    """The figures of a reproduction, in the report's order."""
    jobs = [
        FigureJob("fig4_trajectory.png", "Fig. 4 - point-to-point trajectory: (a) the arrival after the largest "
                  "move, (b) the end of the hold with the largest offsets.", "fig4"),
        FigureJob("fig5_error.png", "Fig. 5 - trajectory tracking error r - y, same scale in every panel; "
                  "right: the largest move.", "fig5"),
        FigureJob("fig6_control.png", "Fig. 6 - control signal, same scale in every panel; a switching "
                  "signal is drawn as its 0.1 s min-max band and mean; right: 0.15 s of a hold, sample by sample.",
                  "fig6"),
    ]  # fmt: skip
    if "DSMC" in rep.experiment.runs:
        slide = getattr(rep, "sliding", {}).get("DSMC")
        jobs.append(
            FigureJob(
                "dsmc_sliding_variable.png",
                "DSMC sliding variable s(k): over the run (0.1 s band and mean) and 0.15 s of a hold, "
                "with the designed quasi-sliding band ρTs and the band the design can hold against its model's "
                "uncertainty." + (f" In this run: {slide['run']['text']}." if slide else ""),
                "sliding",
            )
        )
    if extension_controllers(rep):
        jobs.append(
            FigureJob(
                "ext_disturbance_observer.png",
                "Beyond the paper: DSMC+DOB and LQR+DOB (disturbance-estimating observer) beside the paper's "
                "DSMC and LQR; right: steady-state error per point of all five.",
                "ext",
            )
        )
    if getattr(rep, "identification", None) is not None:
        jobs.append(
            FigureJob(
                "identification.png",
                "The paper's identification step on the twin: (a) 3 s of the held-out validation record, measured "
                "and as the third-order model predicts one step ahead and simulates it; (b) the errors over the whole "
                "validation record; (c, d) frequency responses of eq. (10), the identified model and the "
                "non-parametric (Welch) estimate with its 99 % band; the shaded band is 0.5-20 Hz.",
                "ident",
            )
        )
    return jobs


def render(rep, job: FigureJob, out: Path) -> Path:
    """Draw one figure of ``rep`` into ``out / job.name`` (PNG) and return its path."""
    import matplotlib

    matplotlib.use("Agg")
    draw = {"fig4": _fig4, "fig5": _fig5, "fig6": _fig6, "sliding": _sliding, "ext": _extensions,
            "ident": _identification}[job.kind]  # fmt: skip
    return save_figure(draw(rep), Path(out) / job.name, tight=False)


# -- drawing -------------------------------------------------------------------------------------------------------


def _label(name: str) -> str:
    return f"{name}-2DOF" if name in ("DSMC", "LQR") else name


def _windows(rep, names):
    first = rep.experiment.runs[names[0]]
    return zoom_windows(first.time, first.r, [rep.experiment.runs[n].error for n in names])


def _sel(t, win):
    return (t >= win[0]) & (t <= win[1])


def _padded(lo: float, hi: float, frac: float = 0.08, floor: float = 1e-3) -> tuple[float, float]:
    span = max(hi - lo, floor)
    return lo - frac * span, hi + frac * span


def _fig4(rep):
    import matplotlib.pyplot as plt

    names = paper_controllers(rep)
    runs = rep.experiment.runs
    first = runs[names[0]]
    t, r = first.time, first.r
    win = _windows(rep, names)
    fig = plt.figure(figsize=(10, 7.2))
    gs = fig.add_gridspec(2, 2, height_ratios=[1.35, 1], left=0.07, right=0.985, top=0.9, bottom=0.07, hspace=0.32)
    ax = fig.add_subplot(gs[0, :])
    ax.plot(t, r, color="k", ls="--", lw=1.1, label="reference", zorder=4)
    for n in names:
        ax.plot(t, runs[n].y, lw=0.9, color=COLORS.get(n), label=_label(n))
    ax.set(xlabel="time (s)", ylabel="position (mm)", xlim=(t[0], t[-1]))
    ax.grid(alpha=0.3)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=len(names) + 1, frameon=False)
    ax.set_title("Fig. 4 - point-to-point trajectory", pad=26)
    for key, letter, col in (("arrive", "a", 0), ("hold", "b", 1)):
        sel = _sel(t, win[key])
        target = float(r[sel][-1])
        if key == "arrive":  # the settling, around the target: the move itself runs off the panel
            after = sel & (t >= win[key][1] - 1.5)
            dev = max(float(np.max(np.abs(runs[n].y[after] - target))) for n in names)
            lo, hi = target - max(0.3, 1.3 * dev), target + max(0.3, 1.3 * dev)
        else:
            ys = [r[sel]] + [runs[n].y[sel] for n in names]
            lo, hi = _padded(min(float(np.min(y)) for y in ys), max(float(np.max(y)) for y in ys))
        mark_zoom(ax, win[key][0], win[key][1], lo, hi, letter)
        z = fig.add_subplot(gs[1, col])
        z.plot(t[sel], r[sel], color="k", ls="--", lw=1.1, zorder=4)
        for n in names:
            z.plot(t[sel], runs[n].y[sel], lw=0.9, color=COLORS.get(n))
        z.set(xlim=win[key], ylim=(lo, hi), xlabel="time (s)", ylabel="position (mm)")
        what = (
            f"arrival at {target:g} mm after the largest move"
            if key == "arrive"
            else f"end of the hold at {target:g} mm"
        )
        z.set_title(f"({letter}) {what}", fontsize=10)
        z.grid(alpha=0.3)
    return fig


def _fig5(rep):
    import matplotlib.pyplot as plt

    names = paper_controllers(rep)
    runs = rep.experiment.runs
    t = runs[names[0]].time
    win = _windows(rep, names)["move"]
    sel = _sel(t, win)
    fig, axes = plt.subplots(
        len(names), 2, figsize=(10, 2.3 * len(names) + 0.9), sharey=True, width_ratios=[3, 1], squeeze=False,
        gridspec_kw={"left": 0.09, "right": 0.985, "top": 0.9, "bottom": 0.075, "hspace": 0.3, "wspace": 0.04},
    )  # fmt: skip
    for i, n in enumerate(names):
        e = runs[n].error
        m = rep.experiment.metrics[n]
        ax, z = axes[i]
        ax.plot(t, e, lw=0.4, color=COLORS.get(n), alpha=0.45, label="r - y")
        ax.plot(t, moving_mean(e, ERROR_MEAN_SAMPLES), lw=1.0, color=COLORS.get(n), label="0.2 s mean")
        ax.axhline(0, color="k", lw=0.6)
        ax.set(ylabel=f"{_label(n)}\nerror (mm)", xlim=(t[0], t[-1]))
        ax.set_title(f"{_label(n)}: RMSE {m['rmse']:.4f} mm, max |e| {m['max_error']:.3f} mm", fontsize=9.5, loc="left")
        ax.grid(alpha=0.3)
        z.plot(t[sel], e[sel], lw=0.6, color=COLORS.get(n))
        z.axhline(0, color="k", lw=0.6)
        z.set_xlim(win)
        z.grid(alpha=0.3)
        if i == 0:
            z.set_title("the largest move (shaded)", fontsize=9.5)
            ax.legend(loc="upper right", fontsize=8, ncol=2)
        if i < len(names) - 1:
            ax.tick_params(labelbottom=False)
            z.tick_params(labelbottom=False)
    axes[-1][0].set_xlabel("time (s)")
    axes[-1][1].set_xlabel("time (s)")
    for ax, _ in axes:
        ax.axvspan(win[0], win[1], color="0.5", alpha=0.15, lw=0)
    fig.suptitle("Fig. 5 - trajectory tracking error r - y")
    return fig


def _is_switching(rep, name: str) -> bool:
    spec = rep.specs.get(name)
    return bool(spec is not None and getattr(spec, "k_sw", 0.0) and spec.switching != "none")


def _fig6(rep):
    import matplotlib.pyplot as plt

    names = paper_controllers(rep)
    runs = rep.experiment.runs
    t = runs[names[0]].time
    sw = _windows(rep, names)["switch"]
    fig, axes = plt.subplots(
        len(names), 2, figsize=(10, 2.3 * len(names) + 0.9), sharey=True, width_ratios=[3, 1], squeeze=False,
        gridspec_kw={"left": 0.09, "right": 0.985, "top": 0.9, "bottom": 0.075, "hspace": 0.18, "wspace": 0.04},
    )  # fmt: skip
    for i, n in enumerate(names):
        u = runs[n].u
        ax, z = axes[i]
        if _is_switching(rep, n):
            plot_band(ax, t, u, BAND_WIDTH, COLORS.get(n), "u(k): 0.1 s min-max", "0.1 s mean")
            ax.legend(loc="upper right", fontsize=8, ncol=2)
        else:
            ax.plot(t, u, lw=0.5, color=COLORS.get(n))
        ax.set(ylabel=f"{_label(n)}\nu (V)", xlim=(t[0], t[-1]))
        ax.grid(alpha=0.3)
        steps_window(z, t, u, sw[0], sw[1], COLORS.get(n))
        z.set_xlim(sw)
        z.grid(alpha=0.3)
        if i == 0:
            z.set_title(f"0.15 s of a hold, per {rep.model.ts * 1e3:g} ms sample", fontsize=9.5)
        if i < len(names) - 1:
            ax.tick_params(labelbottom=False)
            z.tick_params(labelbottom=False)
    axes[-1][0].set_xlabel("time (s)")
    axes[-1][1].set_xlabel("time (s)")
    fig.suptitle("Fig. 6 - control signal")
    return fig


def _sliding(rep):
    import matplotlib.pyplot as plt

    res = rep.experiment.runs["DSMC"]
    d = rep.table1["dsmc"]
    band = d["quasi_sliding_band"]
    t, s = res.time, res.s
    names = paper_controllers(rep)
    sw = _windows(rep, names)["switch"]
    fig, (ax, z) = plt.subplots(
        1, 2, figsize=(10, 3.8), sharey=True, width_ratios=[3, 1],
        gridspec_kw={"left": 0.07, "right": 0.985, "top": 0.9, "bottom": 0.25, "wspace": 0.04},
    )  # fmt: skip
    plot_band(ax, t, s, BAND_WIDTH, COLORS["DSMC"], "s(k): 0.1 s min-max", "0.1 s mean")
    slide = getattr(rep, "sliding", {}).get("DSMC")
    held = slide["design"]["reachable_band"] if slide else float("nan")
    for a in (ax, z):
        a.axhline(band, color="k", ls=":", lw=1.0, label=f"designed band |s| ≤ ρTs = {band:g}")
        a.axhline(-band, color="k", ls=":", lw=1.0)
        if np.isfinite(held) and held < 50 * band:
            a.axhline(held, color="tab:orange", ls="--", lw=1.0, label=f"band it can hold, |s| ≤ {held:.3g}")
            a.axhline(-held, color="tab:orange", ls="--", lw=1.0)
        a.axhline(0, color="k", lw=0.6)
        a.grid(alpha=0.3)
    ax.set(xlabel="time (s)", ylabel="s(k)", xlim=(t[0], t[-1]))
    ax.set_title("DSMC sliding variable s(k) = C (x̂ - x_d)", fontsize=10, loc="left")
    steps_window(z, t, s, sw[0], sw[1], COLORS["DSMC"])
    z.set(xlim=sw, xlabel="time (s)")
    z.set_title("0.15 s of a hold, per sample", fontsize=9.5)
    fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=3, fontsize=8.5, frameon=False)
    return fig


def _extensions(rep):
    import matplotlib.pyplot as plt

    runs, metrics = rep.experiment.runs, rep.experiment.metrics
    ext = extension_controllers(rep)
    pairs = [(e.split("+")[0], e) for e in ext if e.split("+")[0] in runs]
    fig = plt.figure(figsize=(10, 2.4 * max(len(pairs), 1) + 1.2))
    gs = fig.add_gridspec(
        max(len(pairs), 1),
        2,
        width_ratios=[2.4, 1],
        left=0.08,
        right=0.985,
        top=0.88,
        bottom=0.1,
        wspace=0.2,
        hspace=0.1,
    )
    t = next(iter(runs.values())).time
    first = None
    for i, (base, e) in enumerate(pairs):
        ax = fig.add_subplot(gs[i, 0], sharex=first, sharey=first)
        first = first or ax
        for n in (base, e):
            err = runs[n].error
            ax.plot(t, moving_mean(err, ERROR_MEAN_SAMPLES), lw=0.9, color=COLORS.get(n),
                    label=f"{_label(n) if n == base else n}: RMSE {metrics[n]['rmse']:.4f} mm")  # fmt: skip
        ax.axhline(0, color="k", lw=0.6)
        ax.set(ylabel="error, 0.2 s mean (mm)", xlim=(t[0], t[-1]))
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
        if i == len(pairs) - 1:
            ax.set_xlabel("time (s)")
        else:
            ax.tick_params(labelbottom=False)
    z = fig.add_subplot(gs[:, 1])
    points = list(rep.experiment.trajectory.points)
    shown = [n for n in paper_controllers(rep) + ext if n in metrics]
    for j, n in enumerate(shown):
        sse = np.asarray(metrics[n]["sse"], dtype=float)
        off = (j - (len(shown) - 1) / 2) * 0.12
        z.plot(sse, np.arange(sse.size) + off, "o", ms=4, color=COLORS.get(n), label=n)
    z.axvline(0, color="k", lw=0.6)
    z.set_yticks(np.arange(len(points)), [f"{p:g} mm" for p in points])
    z.invert_yaxis()
    z.set(xlabel="steady-state error (mm)", title="per point")
    z.legend(fontsize=8, loc="lower right")
    z.grid(alpha=0.3, axis="x")
    fig.suptitle("Beyond the paper: offset-free DSMC and LQR with a disturbance-estimating observer")
    return fig


def _identification(rep):
    import matplotlib.pyplot as plt

    from ehatrack.study.paper_identification import CONTROL_BAND_HZ

    ident = rep.identification
    sig = ident.signals
    fits = ident.twin["fits"]
    t = sig["time"] - sig["time"][0]
    fig, axes = plt.subplots(
        2, 2, figsize=(11, 6.8),
        gridspec_kw={"left": 0.07, "right": 0.985, "top": 0.87, "bottom": 0.08, "wspace": 0.2, "hspace": 0.32},
    )  # fmt: skip
    (a, c), (b, d) = axes
    win = t <= min(3.0, t[-1])
    series = [
        ("y_pred", f"one-step prediction (fit {fits['validation_prediction']:.2f} %)", "tab:orange", "-"),
        ("y_sim", f"simulation G u (fit {fits['validation_simulation']:.2f} %)", "tab:blue", "--"),
        ("y_cl", f"closed-loop simulation r → y (fit {fits['validation_closed_loop']:.2f} %)", "tab:green", ":"),
    ]
    a.plot(t[win], sig["y"][win], color="k", lw=1.6, label="measured y")
    for key, label, color, ls in series:
        if sig.get(key) is not None:
            a.plot(t[win], sig[key][win], color=color, ls=ls, lw=1.1, label=label)
    y_lo, y_hi = float(np.min(sig["y"][win])), float(np.max(sig["y"][win]))
    a.set(xlim=(0, t[win][-1]), ylim=(y_lo - 0.05 * (y_hi - y_lo), y_hi + 0.4 * (y_hi - y_lo)),
          xlabel="time in the validation record (s)", ylabel="y - mean (mm)")  # fmt: skip
    a.set_title("(a) validation data, first 3 s", fontsize=10, loc="left")
    a.legend(fontsize=7.5, loc="upper left", ncol=2, frameon=True, framealpha=0.85)
    for key, label, color, _ in series:
        if sig.get(key) is not None:
            b.plot(t, sig["y"] - sig[key], color=color, lw=0.7, label="y - " + label.split(" (")[0])
    e_max = max(float(np.max(np.abs(sig["y"] - sig[key]))) for key, *_ in series if sig.get(key) is not None)
    b.set(xlim=(0, t[-1]), ylim=(-1.1 * e_max, 1.6 * e_max), xlabel="time in the validation record (s)",
          ylabel="error (mm)")  # fmt: skip
    b.set_title("(b) errors over the whole validation record", fontsize=10, loc="left")
    b.legend(fontsize=7.5, loc="upper left", ncol=2, frameon=True, framealpha=0.85)
    frf = sig["frf"]
    f, g_id, g_eq = sig["freq_hz"], sig["g_identified"], sig["g_eq10"]
    # the estimate where it says something: inside the plotted range and at most 30 % relative deviation
    sel = (frf.freq_hz >= f[0]) & (frf.freq_hz <= f[-1]) & frf.reliable(0.3)
    fd = frf.freq_hz[sel]
    lo, hi = frf.magnitude_band()
    ph = np.degrees(np.unwrap(np.angle(frf.response[sel])))
    ph_id = np.degrees(np.unwrap(np.angle(g_id)))
    ph_eq = np.degrees(np.unwrap(np.angle(g_eq)))
    # one branch for all three: the data's phase near the first model frequency sets it
    k = int(np.argmin(np.abs(f - fd[0])))
    ph_id += 360.0 * np.round((ph[0] - ph_id[k]) / 360.0)
    ph_eq += 360.0 * np.round((ph_id[0] - ph_eq[0]) / 360.0)
    half = frf.phase_band_deg()[sel]
    c.fill_between(fd, 20 * np.log10(lo[sel]), 20 * np.log10(hi[sel]), color="0.8", lw=0,
                   label="Welch estimate (r as instrument), 99 % band")  # fmt: skip
    c.semilogx(fd, 20 * np.log10(frf.magnitude[sel]), color="0.2", lw=0.9, zorder=3, label="Welch estimate")
    d.fill_between(fd, ph - half, ph + half, color="0.8", lw=0)
    d.semilogx(fd, ph, color="0.2", lw=0.9, zorder=3)
    for ax, yid, yeq in ((c, 20 * np.log10(np.abs(g_id)), 20 * np.log10(np.abs(g_eq))), (d, ph_id, ph_eq)):
        ax.semilogx(f, yeq, color="tab:red", lw=1.4, label="eq. (10), the paper's model")
        ax.semilogx(f, yid, color="tab:blue", ls="--", lw=1.4, label="identified on the twin, ARMAX(3,3,3,1)")
        ax.axvspan(*CONTROL_BAND_HZ, color="tab:olive", alpha=0.08, lw=0)
        ax.set_xlim(f[0], f[-1])
        ax.grid(alpha=0.3, which="both")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    gains = np.concatenate([20 * np.log10(np.abs(g_id)), 20 * np.log10(np.abs(g_eq))])
    c.set(ylabel="gain (dB, mm/V)", ylim=(gains.min() - 8, gains.max() + 5))
    phases = np.concatenate([ph_id, ph_eq])
    d.set(ylim=(phases.min() - 30, phases.max() + 30))
    c.set_title("(c) frequency response: gain", fontsize=10, loc="left")
    c.legend(fontsize=7.5, loc="lower left", frameon=True, framealpha=0.85)
    d.set(xlabel="frequency (Hz)", ylabel="phase (°)")
    d.set_title("(d) phase", fontsize=10, loc="left")
    fig.suptitle(
        f"Identification: the paper's third-order model (best fit {paper.FIT_PERCENT} %, FPE {paper.FPE} mm²)\n"
        f"and ARMAX(3,3,3,1) from the twin (validation simulation {fits['validation_simulation']:.2f} %, fit to "
        f"estimation data {fits['estimation_prediction']:.2f} %, FPE {fits['fpe']:.2g} mm²)",
        fontsize=10.5,
    )
    return fig
