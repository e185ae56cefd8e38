"""Beyond the paper: DSMC variants side by side on the same plant and trajectory.

Feedforward (ZPETC, ZMETC, NPZ-ignore) x switching (sign, boundary layer,
power-rate reaching law) x observer (plain, disturbance-estimating): one
campaign (:mod:`ehatrack.campaign`) whose controllers are the variants.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ehatrack.campaign.definition import Campaign, ControllerEntry
from ehatrack.campaign.engine import run_campaign
from ehatrack.design.api import DesignParams
from ehatrack.experiment.plant_config import PlantConfig
from ehatrack.experiment.trajectory import Trajectory
from ehatrack.model.discrete import paper_model

__all__ = ["VARIANT_GRID", "compare_variants", "VariantsResult"]

#: Default grid: (feedforward, switching, switching parameter, disturbance noise).
VARIANT_GRID = {
    "feedforward": ("zpetc", "zmetc", "npz-ignore"),
    "switching": (("sign", 0.0), ("boundary", 2.0), ("power", 0.5)),
    "disturbance_noise": (0.0, 0.01),
}


@dataclass
class VariantsResult:
    """One row per variant: its settings and metrics."""

    rows: list[dict]

    def table_rows(self) -> tuple[list[str], list[list]]:
        """Header and rows sorted by RMSE (failed variants last, with their error)."""
        header = ["feedforward", "switching", "observer", "RMSE (mm)", "max |e| (mm)", "worst |SSE| (mm)",
                  "control TV (V)"]  # fmt: skip
        rows = []
        for r in sorted(self.rows, key=_by_rmse):
            if math.isnan(r["rmse"]):
                rows.append([r["feedforward"], r["switching"], r["observer"], "failed", "-", "-", r.get("error", "-")])
            else:
                rows.append(
                    [
                        r["feedforward"],
                        r["switching"],
                        r["observer"],
                        f"{r['rmse']:.4f}",
                        f"{r['max_error']:.4f}",
                        f"{r['worst_sse']:.4f}",
                        f"{r['control_tv']:.1f}",
                    ]
                )
        return header, rows

    def warnings(self) -> list[str]:
        """One line per variant whose design failed or whose run diverged."""
        out = []
        for r in sorted(self.rows, key=_by_rmse):
            what = r.get("error") or r.get("status")
            if what:
                out.append(f"{r['feedforward']} / {r['switching']} / {r['observer']}: {what}")
        return out

    def table(self) -> str:
        """Aligned console table sorted by RMSE."""
        from ehatrack.reporting.tables import format_table

        return format_table(*self.table_rows())


def _by_rmse(row: dict) -> tuple:
    """Sort key: by RMSE, failed variants (NaN) last."""
    return (math.isnan(row["rmse"]), row["rmse"])


def _label(ff: str, sw: str, par: float, dn: float) -> str:
    return f"{ff}/{sw}:{par:g}/{'DOB' if dn > 0 else 'plain'}"


def compare_variants(
    traj: Trajectory,
    plant_cfg: PlantConfig,
    model=None,
    base: DesignParams | None = None,
    grid: dict = VARIANT_GRID,
    progress: bool = True,
    executor=None,
) -> VariantsResult:
    """Design and run every DSMC variant of ``grid`` on fresh plants.

    The variants are the controllers of one campaign (:mod:`ehatrack.campaign`),
    each designed through :func:`ehatrack.design.api.design`, so they run on
    any executor; a variant whose design fails is kept with its ``error``.

    Parameters
    ----------
    traj : Trajectory
        Reference.
    plant_cfg : PlantConfig
        The plant every variant runs on.
    model : DiscreteModel, optional
        Design model (eq. (10) if None).
    base : DesignParams, optional
        Design parameters the variants start from.
    grid : dict
        ``feedforward``, ``switching`` (with its parameter) and ``disturbance_noise`` values.
    progress : bool
        Progress on stderr.
    executor : ehatrack.campaign.executors.Executor, optional
        Where the runs execute (this process if None).
    """
    base = base or DesignParams()
    combos = list(itertools.product(grid["feedforward"], grid["switching"], grid["disturbance_noise"]))
    entries, settings = [], {}
    for ff, (sw, par), dn in combos:
        params = replace(
            base,
            feedforward=ff,
            switching=sw,
            boundary=par if sw == "boundary" else base.boundary,
            exponent=par if sw == "power" else base.exponent,
            disturbance_noise=dn,
        )
        name = _label(ff, sw, par, dn)
        settings[name] = {
            "feedforward": ff,
            "switching": sw,
            "switching_param": par,
            "observer": "DOB" if dn > 0 else "plain",
            "disturbance_noise": dn,
        }
        entries.append(ControllerEntry(name, design="dsmc", params=params, settings=dict(settings[name])))
    campaign = Campaign(
        name="variants",
        controllers=tuple(entries),
        trajectories={"study": traj},
        plant=plant_cfg,
        seed=plant_cfg.seed,
        metrics=("rmse", "max_error", "worst_sse", "control_tv"),
        model=model if model is not None else paper_model(),
        source="variants",
    )
    frame = run_campaign(campaign, executor, progress=progress).frame
    rows = []
    span = max(float(np.ptp(traj.r)), 1.0)
    for _, r in frame.iterrows():
        row = {**settings[r["controller"]], **{m: float(r[m]) for m in campaign.metrics}}
        if isinstance(r["error"], str):
            row["error"] = r["error"]
        elif row["max_error"] > 0.5 * span:  # a run that lost the plant is no tracking result
            row["status"] = f"diverged: error reached {row['max_error']:.3g} mm, over half the {span:g} mm span"
        rows.append(row)
    return VariantsResult(rows)


def _figure(rows: list[dict]):
    """RMSE and control activity per variant as dots on linear axes (sorted as given); values beyond the
    axis are drawn as arrows at its edge with their number, failed designs are named."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.ticker import MaxNLocator

    ok = [r for r in rows if not math.isnan(r["rmse"])]
    shown = ok + [r for r in rows if math.isnan(r["rmse"])]
    labels = [f"{r['feedforward']} · {r['switching']} · {r['observer']}" for r in shown]
    height = 0.3 * len(shown) + 1.7
    fig, axes = plt.subplots(
        1, 2, figsize=(10, height), sharey=True,
        gridspec_kw={"left": 0.24, "right": 0.97, "top": 1 - 0.55 / height, "bottom": 0.95 / height, "wspace": 0.08},
    )  # fmt: skip
    colour = {"DOB": "tab:purple"}
    for ax, key, scale, xlabel in (
        (axes[0], "rmse", 1.0, "RMSE (mm)"),
        (axes[1], "control_tv", 1e-3, "control total variation Σ|Δu| (10³ V)"),
    ):
        vals = np.array([r[key] * scale for r in ok], dtype=float)
        # a linear axis a little beyond the typical values; outliers become arrows at its edge
        cap = max(1.6 * float(np.quantile(vals, 0.8)), 1.05 * float(np.min(vals))) if vals.size else 1.0
        for i, r in enumerate(ok):
            v, c = r[key] * scale, colour.get(r["observer"], "tab:red")
            ax.plot([0, min(v, cap)], [i, i], color="0.85", lw=1, zorder=1)
            if v <= cap:
                ax.plot(v, i, "o", color=c, ms=6, zorder=3)
            else:
                ax.annotate("", (cap, i), xytext=(0.9 * cap, i), arrowprops={"arrowstyle": "->", "color": c})
                ax.text(0.89 * cap, i, f"{v:.3g} ", ha="right", va="center", fontsize=8, color=c)
        for i in range(len(ok), len(shown)):
            ax.text(0.02 * cap, i, "design failed", va="center", fontsize=8, color="0.3")
        ax.set_xlim(0, 1.02 * cap)
        ax.xaxis.set_major_locator(MaxNLocator(5))
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3, axis="x")
    axes[0].set_yticks(np.arange(len(shown)), labels, fontsize=8.5)
    axes[0].set_ylim(len(shown) - 0.5, -0.5)
    handles = [
        Line2D([], [], ls="", marker="o", color="tab:red", label="plain observer"),
        Line2D([], [], ls="", marker="o", color="tab:purple", label="disturbance-estimating observer (DOB)"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8.5, frameon=False)
    fig.suptitle("DSMC variants (feedforward · switching · observer), best RMSE first", fontsize=11)
    return fig


def write_variants(result: VariantsResult, out: Path) -> list[Path]:
    """``variants.png`` (RMSE and control activity per variant), ``variants.html`` and ``variants.md``."""
    import matplotlib

    matplotlib.use("Agg")

    from ehatrack.reporting.figures import save_figure
    from ehatrack.reporting.html import HtmlReport

    out.mkdir(parents=True, exist_ok=True)
    png = save_figure(_figure(sorted(result.rows, key=_by_rmse)), out / "variants.png", tight=False)
    rep = HtmlReport(
        "DSMC variants",
        "Feedforward (ZPETC, ZMETC, NPZ-ignore) x switching (sign, boundary layer, power rate) x observer "
        "(plain, disturbance-estimating), each designed through ehatrack.design.api.design and run on the same "
        "plant and trajectory.",
    )
    rep.table(*result.table_rows(), caption="Variants, best RMSE first", id="variants")
    rep.figure(png, "RMSE and control total variation per variant (linear axes; values beyond an axis are "
               "arrows with their number).")  # fmt: skip
    for w in result.warnings():
        rep.warning(w)
    html, md = rep.write(out, "variants")
    return [png, md, html]
