"""What a campaign is: controllers x trajectories x plant variations x metrics.

A campaign is built in Python (:class:`Campaign`, as ``robustness`` and
``variants`` do) or read from a TOML file (:mod:`ehatrack.campaign.files`).
It says nothing about where runs execute; :mod:`ehatrack.campaign.plan`
expands it into independent runs.

Plant variations are *factors*: a grid factor takes each of its values in
turn, a random factor draws from a named distribution
(:mod:`ehatrack.campaign.distributions`).  A factor sets one or several plant
parameters (friction: Coulomb, static and viscous alike), absolutely or as a
factor of their nominal values (``relative``).  Grid factors combine
factorially or one at a time; every grid point gets ``draws`` random draws,
each with its own values of the random factors and its own sensor-noise seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ehatrack.campaign.distributions import Distribution
from ehatrack.campaign.metrics import DEFAULT_METRICS, METRICS
from ehatrack.design.api import CONTROLLERS, DesignParams
from ehatrack.errors import EhatrackError
from ehatrack.experiment.plant_config import PlantConfig
from ehatrack.experiment.trajectory import Trajectory
from ehatrack.model.discrete import DiscreteModel, paper_model
from ehatrack.spec.controller_spec import ControllerSpec

__all__ = ["Factor", "ControllerEntry", "Campaign", "LINEAR_PARAMS", "COMBINE", "plant_parameters"]

#: Parameters of the linear plant a factor may vary: its non-idealities and a gain error.
LINEAR_PARAMS = {
    "deadband": "V, valve dead band half-width",
    "noise_std": "mm, sensor noise (rms)",
    "quant": "mm, sensor quantisation step",
    "gain": "x nominal, gain of the plant's numerator (model error)",
}
#: How grid factors combine.
COMBINE = ("factorial", "one-at-a-time")
#: How random draws relate across grid points: the same draws at every point
#: (common random numbers: paired comparisons) or new draws at each point.
SAMPLING = ("common", "independent")


def plant_parameters(kind: str) -> dict[str, str]:
    """Parameter name -> unit and meaning, for the plant ``kind`` (``"twin"`` or ``"linear"``).

    The twin's are the keys of its parameter file (:data:`ehatrack.twin.params.SCHEMA`)
    but ``seed``, which the campaign sets per draw.
    """
    if kind == "linear":
        return dict(LINEAR_PARAMS)
    from ehatrack.twin.params import SCHEMA

    return {k: f"{v.unit}, {v.doc}" for k, v in SCHEMA.items() if k != "seed"}


@dataclass(frozen=True)
class Factor:
    """One varied quantity of the plant.

    Attributes
    ----------
    name : str
        Label and column name (``factor.<name>``).
    params : tuple of str
        Plant parameters it sets (all to the same value, or all scaled alike).
    values : tuple of float
        Grid values (empty for a random factor).
    dist : Distribution or None
        Distribution of a random factor.
    relative : bool
        Values are factors of the nominal parameter values.
    unit : str
        Unit of the values, for reports.
    """

    name: str
    params: tuple
    values: tuple = ()
    dist: Distribution | None = None
    relative: bool = False
    unit: str = ""

    def __post_init__(self):
        if (self.dist is None) == (not self.values):
            raise EhatrackError(f"factor {self.name!r}: give either grid values or a distribution")
        if not self.params:
            raise EhatrackError(f"factor {self.name!r}: names no plant parameter")
        for v in self.values:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise EhatrackError(f"factor {self.name!r}: values must be finite numbers, got {v!r}")
        object.__setattr__(self, "values", tuple(float(v) for v in self.values))
        object.__setattr__(self, "params", tuple(self.params))
        if not self.unit:
            object.__setattr__(self, "unit", "x nominal" if self.relative else "")

    @property
    def is_random(self) -> bool:
        """True for a factor drawn from a distribution."""
        return self.dist is not None

    def settings(self, value: float, nominal: dict) -> dict[str, float]:
        """Plant parameter values for one value of the factor."""
        return {p: (nominal[p] * value if self.relative else value) for p in self.params}


@dataclass(frozen=True)
class ControllerEntry:
    """A controller of the campaign: a spec as given, or design parameters.

    Attributes
    ----------
    name : str
        Label (the ``controller`` column).
    spec : ControllerSpec or None
        The controller as given (a spec file).
    design : {"dsmc", "lqr", "pid"} or None
        What :func:`ehatrack.design.api.design` designs from ``params``.
    params : DesignParams or None
        Design parameters.
    settings : dict
        The design parameters the campaign set for it (columns ``design.<key>``).
    given_name : str
        The name the campaign file gave, when it was read under another one (a
        standard name for another structure, :mod:`ehatrack.design.names`); "" otherwise.
    """

    name: str
    spec: ControllerSpec | None = None
    design: str | None = None
    params: DesignParams | None = None
    settings: dict = field(default_factory=dict)
    given_name: str = ""

    def __post_init__(self):
        if (self.spec is None) == (self.design is None):
            raise EhatrackError(f"controller {self.name!r}: give a spec or a design, not both")
        if self.design is not None and self.design not in CONTROLLERS:
            raise EhatrackError(
                f"controller {self.name!r}: design must be one of {', '.join(CONTROLLERS)}, got {self.design!r}"
            )


@dataclass(frozen=True)
class Campaign:
    """Everything a campaign runs.

    Attributes
    ----------
    name : str
        Label of the campaign.
    controllers : tuple of ControllerEntry
        Each runs on every plant of every trajectory.
    trajectories : dict
        Name -> :class:`~ehatrack.experiment.trajectory.Trajectory`.
    plant : PlantConfig
        The nominal plant (``kind``, parameter file, overrides; its seed is
        replaced per draw).
    grid, random : tuple of Factor
        Grid and random factors.
    draws : int
        Random draws (and sensor-noise seeds) per grid point.
    seed : int
        Seeds every draw and every sensor-noise sequence.
    combine : {"factorial", "one-at-a-time"}
        How grid factors combine.
    sampling : {"common", "independent"}
        The same random draws (and noise seeds) at every grid point, or new ones at each.
    metrics : tuple of str
        Metric names (:data:`ehatrack.campaign.metrics.METRICS`).
    rmse_window : tuple of float or None
        RMSE window, s (the whole run if None).
    model : DiscreteModel
        Design model of the designed controllers.
    batch : int
        Runs per task (0: chosen by the engine).
    source : str
        Where it came from (file name), for messages.
    """

    name: str
    controllers: tuple
    trajectories: dict
    plant: PlantConfig = field(default_factory=PlantConfig)
    grid: tuple = ()
    random: tuple = ()
    draws: int = 1
    seed: int = 1
    combine: str = "factorial"
    sampling: str = "common"
    metrics: tuple = DEFAULT_METRICS
    rmse_window: tuple | None = None
    model: DiscreteModel = field(default_factory=paper_model)
    batch: int = 0
    source: str = "campaign"

    def __post_init__(self):
        where = self.source
        if not isinstance(self.name, str) or not self.name:
            raise EhatrackError(f"{where}: the campaign name must be a non-empty string, got {self.name!r}")
        if not self.controllers:
            raise EhatrackError(f"{where}: the campaign has no controllers")
        names = [c.name for c in self.controllers]
        if len(set(names)) != len(names):
            raise EhatrackError(f"{where}: controller names must be unique")
        if not self.trajectories or not all(isinstance(t, Trajectory) for t in self.trajectories.values()):
            raise EhatrackError(f"{where}: the campaign needs at least one trajectory")
        if self.combine not in COMBINE:
            raise EhatrackError(f"{where}: combine must be one of {', '.join(COMBINE)}, got {self.combine!r}")
        if self.sampling not in SAMPLING:
            raise EhatrackError(f"{where}: sampling must be one of {', '.join(SAMPLING)}, got {self.sampling!r}")
        for name, value, lo in (("draws", self.draws, 1), ("seed", self.seed, 0), ("batch", self.batch, 0)):
            if isinstance(value, bool) or not isinstance(value, int) or value < lo:
                raise EhatrackError(f"{where}: {name} must be an integer >= {lo}, got {value!r}")
        unknown = [m for m in self.metrics if m not in METRICS]
        if unknown or not self.metrics:
            raise EhatrackError(
                f"{where}: unknown metric(s) {', '.join(map(repr, unknown)) or '(none given)'}; "
                f"known: {', '.join(METRICS)}"
            )
        object.__setattr__(self, "metrics", tuple(self.metrics))
        known = plant_parameters(self.plant.kind)
        seen: dict[str, str] = {}
        factor_names = set()
        for f in (*self.grid, *self.random):
            if f.name in factor_names:
                raise EhatrackError(f"{where}: two factors are called {f.name!r}")
            factor_names.add(f.name)
            for p in f.params:
                if p not in known:
                    raise EhatrackError(
                        f"{where}: factor {f.name!r} sets {p!r}, which is no parameter of the {self.plant.kind} "
                        f"plant; known: {', '.join(known)}"
                    )
                if p in seen:
                    raise EhatrackError(f"{where}: {p!r} is set by two factors ({seen[p]!r} and {f.name!r})")
                seen[p] = f.name
        if any(not f.is_random for f in self.random) or any(f.is_random for f in self.grid):
            raise EhatrackError(f"{where}: grid factors need values, random factors a distribution")

    @property
    def varied(self) -> tuple[str, ...]:
        """Plant parameters some factor sets, in factor order."""
        return tuple(p for f in (*self.grid, *self.random) for p in f.params)
