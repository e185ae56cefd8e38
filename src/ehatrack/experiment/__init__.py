"""One experiment: controllers, a plant, a reference, and the metrics of the runs.

Job: define and run the point-to-point experiment — the reference
(:mod:`.trajectory`), the choice of plant (:mod:`.plant_config`: the linear
model or the twin), the experiment file (:mod:`.config`), the runs
(:mod:`.run`) and their metrics (:mod:`.metrics`: RMSE, steady-state error
per point).  Inputs: specs or design parameters, plant settings, a
trajectory; outputs: :class:`ExperimentResult` (logs and metrics).

May import: :mod:`ehatrack.model`, :mod:`ehatrack.ident` (model files),
:mod:`ehatrack.spec`, :mod:`ehatrack.design`, :mod:`ehatrack.runtime`,
:mod:`ehatrack.twin`, :mod:`ehatrack.reporting`.
"""

from ehatrack.experiment.config import ExperimentConfig, load_config
from ehatrack.experiment.metrics import rmse, steady_state_errors, tracking_metrics
from ehatrack.experiment.plant_config import PlantConfig, build_plant
from ehatrack.experiment.run import ExperimentResult, run_experiment
from ehatrack.experiment.trajectory import Trajectory, from_csv, paper_trajectory, point_to_point

__all__ = [
    "ExperimentConfig",
    "load_config",
    "PlantConfig",
    "build_plant",
    "ExperimentResult",
    "run_experiment",
    "Trajectory",
    "paper_trajectory",
    "point_to_point",
    "from_csv",
    "rmse",
    "steady_state_errors",
    "tracking_metrics",
]
