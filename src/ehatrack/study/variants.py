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

    def table(self) -> str:
        """Plain-text table sorted by RMSE."""
        head = (
            f"{'feedforward':<11} {'switching':<9} {'observer':<9} {'RMSE mm':>9} {'max|e| mm':>10} "
            f"{'|SSE|max mm':>11} {'control TV V':>13}"
        )
        lines = [head, "-" * len(head)]
        for r in sorted(self.rows, key=_by_rmse):
            lines.append(
                f"{r['feedforward']:<11} {r['switching']:<9} {r['observer']:<9} {r['rmse']:>9.4f} "
                f"{r['max_error']:>10.4f} {r['worst_sse']:>11.4f} {r['control_tv']:>13.1f}"
            )
        return "\n".join(lines)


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
    for _, r in frame.iterrows():
        row = {**settings[r["controller"]], **{m: float(r[m]) for m in campaign.metrics}}
        if isinstance(r["error"], str):
            row["error"] = r["error"]
        rows.append(row)
    return VariantsResult(rows)


def write_variants(result: VariantsResult, out: Path) -> list[Path]:
    """``variants.png`` (RMSE and control activity per variant) and ``variants.md``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ehatrack.reporting.figures import save_figure

    out.mkdir(parents=True, exist_ok=True)
    rows = sorted(result.rows, key=_by_rmse)
    labels = [f"{r['feedforward']}/{r['switching']}/{r['observer']}" for r in rows]
    fig, ax = plt.subplots(1, 2, figsize=(12, 0.35 * len(rows) + 1.5), sharey=True)
    y = np.arange(len(rows))
    ax[0].barh(
        y, [r["rmse"] for r in rows], color=["tab:purple" if r["observer"] == "DOB" else "tab:red" for r in rows]
    )
    ax[0].set_xscale("log")
    ax[0].set_xlabel("RMSE (mm)")
    ax[0].set_yticks(y, labels)
    ax[1].barh(y, [r["control_tv"] for r in rows], color="tab:gray")
    ax[1].set_xscale("log")
    ax[1].set_xlabel("control total variation (V)")
    for a in ax:
        a.grid(alpha=0.3, axis="x", which="both")
    fig.suptitle("DSMC variants: feedforward / switching / observer")
    png = save_figure(fig, out / "variants.png")
    md = out / "variants.md"
    md.write_text("# DSMC variants\n\n```\n" + result.table() + "\n```\n\n![variants](variants.png)\n")
    return [png, md]
