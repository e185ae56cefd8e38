"""Beyond the paper: DSMC variants side by side on the same plant and trajectory.

Feedforward (ZPETC, ZMETC, NPZ-ignore) x switching (sign, boundary layer,
power-rate reaching law) x observer (plain, disturbance-estimating).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ehatrack.design.api import DesignParams, design
from ehatrack.experiment.metrics import tracking_metrics
from ehatrack.experiment.plant_config import PlantConfig, build_plant
from ehatrack.experiment.trajectory import Trajectory
from ehatrack.reporting.progress import Progress
from ehatrack.runtime.simulate import simulate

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
        for r in sorted(self.rows, key=lambda r: r["rmse"]):
            lines.append(
                f"{r['feedforward']:<11} {r['switching']:<9} {r['observer']:<9} {r['rmse']:>9.4f} "
                f"{r['max_error']:>10.4f} {r['worst_sse']:>11.4f} {r['control_tv']:>13.1f}"
            )
        return "\n".join(lines)


def compare_variants(
    traj: Trajectory,
    plant_cfg: PlantConfig,
    model=None,
    base: DesignParams | None = None,
    grid: dict = VARIANT_GRID,
    progress: bool = True,
) -> VariantsResult:
    """Design and run every DSMC variant of ``grid`` on fresh plants."""
    base = base or DesignParams()
    combos = list(itertools.product(grid["feedforward"], grid["switching"], grid["disturbance_noise"]))
    bar = Progress(len(combos), "variants", progress)
    rows = []
    for ff, (sw, par), dn in combos:
        params = replace(
            base,
            feedforward=ff,
            switching=sw,
            boundary=par if sw == "boundary" else base.boundary,
            exponent=par if sw == "power" else base.exponent,
            disturbance_noise=dn,
        )
        spec = design(model, "dsmc", params, "DSMC")
        res = simulate(spec, build_plant(plant_cfg), traj.r, y0=traj.r[0])
        m = tracking_metrics(res, traj)
        sse = np.abs(np.asarray(m["sse"]))
        rows.append(
            {
                "feedforward": ff,
                "switching": sw,
                "switching_param": par,
                "observer": "DOB" if dn > 0 else "plain",
                "disturbance_noise": dn,
                "rmse": m["rmse"],
                "max_error": m["max_error"],
                "worst_sse": float(sse.max()) if sse.size else float("nan"),
                "control_tv": m["control_tv"],
            }
        )
        bar.step(f"{ff}/{sw}/{'DOB' if dn > 0 else 'plain'}")
    return VariantsResult(rows)


def write_variants(result: VariantsResult, out: Path) -> list[Path]:
    """``variants.png`` (RMSE and control activity per variant) and ``variants.md``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ehatrack.reporting.figures import save_figure

    out.mkdir(parents=True, exist_ok=True)
    rows = sorted(result.rows, key=lambda r: r["rmse"])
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
