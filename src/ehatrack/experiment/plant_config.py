"""Which plant an experiment runs on, as plain settings, and its construction."""

from __future__ import annotations

from dataclasses import dataclass, field

from ehatrack.errors import EhatrackError
from ehatrack.model.discrete import DiscreteModel, paper_model
from ehatrack.runtime.linear_plant import LinearPlant

__all__ = ["PlantConfig", "build_plant", "describe_plant", "PLANT_KINDS", "DEFAULT_PLANT"]

PLANT_KINDS = ("linear", "twin")
#: The plant ``ehatrack reproduce`` runs on unless told otherwise.
DEFAULT_PLANT = "twin"


@dataclass(frozen=True)
class PlantConfig:
    """Plant settings.

    Attributes
    ----------
    kind : {"linear", "twin"}
        ``linear``: a discrete model (eq. 10 by default) with dead band,
        saturation and sensor noise; ``twin``: the nonlinear bench model.
    model : DiscreteModel or None
        Linear plant model (eq. 10 if None).
    deadband : float
        Linear plant valve dead band half-width, V.
    noise_std : float
        Sensor noise, mm (linear plant; the twin's file has its own).
    quant : float
        Sensor quantisation, mm (linear plant).
    seed : int
        Noise seed.
    twin_params : str or None
        Twin parameter file (TOML); the shipped calibrated bench if None.
    overrides : dict
        Twin parameters to change (name -> value, SI units), e.g. for
        robustness studies.
    """

    kind: str = DEFAULT_PLANT
    model: DiscreteModel | None = None
    deadband: float = 0.1
    noise_std: float = 0.05
    quant: float = 0.0
    seed: int = 1
    twin_params: str | None = None
    overrides: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.kind not in PLANT_KINDS:
            raise EhatrackError(f"plant kind must be one of {', '.join(PLANT_KINDS)}, got {self.kind!r}")


def build_plant(cfg: PlantConfig):
    """A runtime plant for ``cfg`` (a fresh instance every call)."""
    if cfg.kind == "linear":
        model = cfg.model or paper_model()
        return LinearPlant(model, deadband=cfg.deadband, noise_std=cfg.noise_std, quant=cfg.quant, seed=cfg.seed)
    from ehatrack import twin  # imported lazily: only twin runs need it

    params = twin.load_params(cfg.twin_params) if cfg.twin_params else twin.default_params()
    if cfg.overrides:
        params = params.replace(**cfg.overrides)
    return twin.TwinPlant(params, seed=cfg.seed)


def describe_plant(cfg: PlantConfig, plant) -> dict:
    """Plain description of the plant for reports and JSON."""
    if hasattr(plant, "describe"):
        d = plant.describe()
    else:
        d = {"kind": cfg.kind}
    d.setdefault("kind", cfg.kind)
    return d
