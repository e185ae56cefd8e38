"""The point-to-point experiment: several controllers, one plant, one trajectory."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

from ehatrack.experiment.metrics import tracking_metrics
from ehatrack.experiment.plant_config import PlantConfig, build_plant, describe_plant
from ehatrack.experiment.trajectory import Trajectory
from ehatrack.reporting.progress import Progress
from ehatrack.runtime.simulate import SimulationResult, simulate
from ehatrack.spec.controller_spec import ControllerSpec

__all__ = ["ExperimentResult", "run_experiment"]


@dataclass
class ExperimentResult:
    """Runs and metrics of every controller.

    Attributes
    ----------
    runs : dict
        Controller name -> :class:`~ehatrack.runtime.simulate.SimulationResult`.
    metrics : dict
        Controller name -> metrics dict (:func:`~ehatrack.experiment.metrics.tracking_metrics`).
    plant : dict
        Description of the plant.
    trajectory : Trajectory
        The reference.
    """

    runs: dict[str, SimulationResult]
    metrics: dict[str, dict]
    plant: dict
    trajectory: Trajectory
    extra_windows: dict = field(default_factory=dict)


def run_experiment(
    specs: dict[str, ControllerSpec],
    plant_cfg: PlantConfig,
    traj: Trajectory,
    y0: float | None = None,
    rmse_window: tuple[float, float] | None = None,
    extra_windows: dict[str, tuple[float, float]] | None = None,
    progress: bool = True,
    workers: int | None = None,
) -> ExperimentResult:
    """Run each controller on a fresh plant built from ``plant_cfg``.

    Parameters
    ----------
    specs : dict
        Controller name -> spec.
    plant_cfg : PlantConfig
        Plant settings (each controller gets its own instance, same seed).
    traj : Trajectory
        Reference.
    y0 : float, optional
        Initial position, mm (the trajectory's start by default).
    rmse_window : tuple, optional
        RMSE window (s); the whole run by default.
    extra_windows : dict, optional
        Further named RMSE windows, e.g. ``{"first_100s": (0, 100)}``.
    progress : bool
        Show progress on stderr.
    workers : int, optional
        Runs at once, in threads (the C runner releases the GIL, and each run has
        its own controller and plant instances); default: the number of cores.
        Results do not depend on it.
    """
    bar = Progress(len(specs), "simulating", progress, unit="run")
    plants = {name: build_plant(plant_cfg) for name in specs}
    plant_desc = describe_plant(plant_cfg, next(iter(plants.values()))) if plants else {}

    def one(name: str) -> tuple[SimulationResult, dict]:
        res = simulate(specs[name], plants[name], traj.r, y0=traj.r[0] if y0 is None else y0)
        m = tracking_metrics(res, traj, rmse_window)
        for label, win in (extra_windows or {}).items():
            m[f"rmse_{label}"] = tracking_metrics(res, traj, win)["rmse"]
        return res, m

    n = max(1, min(len(specs), workers if workers is not None else (os.cpu_count() or 1)))
    done: dict[str, tuple[SimulationResult, dict]] = {}
    with ThreadPoolExecutor(n) as pool:
        futures = {name: pool.submit(one, name) for name in specs}
        for name, fut in futures.items():
            done[name] = fut.result()
            bar.step(name)
    bar.close()
    runs = {name: done[name][0] for name in specs}
    metrics = {name: done[name][1] for name in specs}
    return ExperimentResult(runs, metrics, plant_desc, traj, dict(extra_windows or {}))
