"""A campaign expanded into independent runs, each with a stable ``run_id``.

The run id is a hash of everything that decides the run's result — the
controller's numbers and name, the trajectory's samples, the plant's
parameters and noise seed, the metrics asked for — and of its place in the
design (the factor values), so the same run has the same id whatever the
executor, the order or the other runs of the file: ``--resume`` skips ids
already stored, and a file that grows (more draws, one more controller) only
runs what is new.

Seeds: draw ``d`` of a campaign seeded ``s`` gets its random factor values
from ``numpy.random.default_rng([s, d, crc32(factor name)])`` and its
sensor-noise seed from ``SeedSequence([s, d])``; every grid point and every
controller sees the same draws (common random numbers), so differences
between controllers are not noise.  With ``sampling = "independent"`` grid
point ``p`` draws from ``default_rng([s, p, d, crc32(name)])`` and its noise
seed from ``SeedSequence([s, p, d])``: new draws at every grid point, so a
random factor's values are not reused across the grid.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import zlib
from dataclasses import asdict, dataclass, field

import numpy as np

from ehatrack.campaign.definition import Campaign
from ehatrack.errors import EhatrackError
from ehatrack.jsonutil import to_plain
from ehatrack.spec.controller_spec import ControllerSpec

__all__ = ["Run", "Plan", "make_plan", "digest", "nominal_plant", "spec_hash", "trajectory_hash", "noise_seed"]


@dataclass(frozen=True)
class Run:
    """One run: a controller on one plant over one trajectory.

    Attributes
    ----------
    run_id : str
        Stable id (16 hex digits).
    controller : str
        Controller name.
    trajectory : str
        Trajectory name.
    point : int
        Grid point index.
    draw : int
        Draw index.
    seed : int
        Sensor-noise seed of the plant.
    factors : dict
        Factor name -> value.
    plant : dict
        Varied plant parameter -> value (file units).
    """

    run_id: str
    controller: str
    trajectory: str
    point: int
    draw: int
    seed: int
    factors: dict = field(default_factory=dict)
    plant: dict = field(default_factory=dict)


@dataclass
class Plan:
    """The runs of a campaign and what the workers need to run them.

    Attributes
    ----------
    campaign : Campaign
        The campaign.
    runs : list of Run
        Every run, controllers innermost.
    nominal : dict
        The nominal plant's parameters (file units).
    specs : dict
        Controller name -> ControllerSpec, or the design error (str).
    spec_hashes : dict
        Controller name -> spec hash ("" for a failed design).
    """

    campaign: Campaign
    runs: list
    nominal: dict
    specs: dict
    spec_hashes: dict

    @property
    def design_columns(self) -> dict[str, type]:
        """``design.<key>`` columns: every design parameter some controller set, with its type."""
        cols: dict[str, type] = {}
        for entry in self.campaign.controllers:
            for k, v in entry.settings.items():
                t = float if isinstance(v, (int, float)) and not isinstance(v, bool) else str
                cols[k] = t if cols.get(k, t) is t else str
        return cols

    def design_values(self, controller: str) -> dict:
        """``design.<key>`` values of one controller (None where it set nothing)."""
        entry = next(c for c in self.campaign.controllers if c.name == controller)
        out = {}
        for k, t in self.design_columns.items():
            v = entry.settings.get(k)
            out[f"design.{k}"] = None if v is None else (float(v) if t is float else _text(v))
        return out


def _text(v) -> str:
    return v if isinstance(v, str) else json.dumps(to_plain(v))


def digest(obj) -> str:
    """SHA-256 of the canonical JSON of ``obj`` (numpy values allowed), as hex digits."""
    return hashlib.sha256(json.dumps(to_plain(obj, "keep"), sort_keys=True).encode()).hexdigest()


def _model_digest(m) -> str:
    return digest({"num": m.num, "den": m.den, "ts": m.ts})


def spec_hash(spec: ControllerSpec) -> str:
    """Hash of a spec's numbers (its name and free-text ``info`` excluded), 16 hex digits."""
    d = spec.to_dict()
    d.pop("info", None)
    d["controller"] = {k: v for k, v in d["controller"].items() if k != "name"}
    return digest(d)[:16]


def trajectory_hash(traj) -> str:
    """Hash of a trajectory's samples and hold windows, 16 hex digits."""
    h = hashlib.sha256(np.ascontiguousarray(traj.r, dtype=float).tobytes())
    h.update(json.dumps([traj.ts, [list(w) for w in traj.hold_windows]]).encode())
    return h.hexdigest()[:16]


def noise_seed(seed: int, draw: int, point: int | None = None) -> int:
    """Sensor-noise seed of draw ``draw`` (of grid point ``point`` when drawn independently; 63 bits)."""
    key = [seed, draw] if point is None else [seed, point, draw]
    a, b = np.random.SeedSequence(key).generate_state(2, np.uint32)
    return (int(a) << 32 | int(b)) & (2**63 - 1)


def linear_model(cfg):
    """The model a linear plant runs (eq. (10) unless the plant config names one)."""
    from ehatrack.model.discrete import paper_model

    return cfg.model or paper_model()


def nominal_plant(campaign: Campaign) -> dict:
    """The nominal plant's parameters in file units (twin) or its non-idealities (linear)."""
    cfg = campaign.plant
    if cfg.kind == "linear":
        return {"deadband": cfg.deadband, "noise_std": cfg.noise_std, "quant": cfg.quant, "gain": 1.0}
    from ehatrack import twin

    params = twin.load_params(cfg.twin_params) if cfg.twin_params else twin.default_params()
    if cfg.overrides:
        params = params.replace(**cfg.overrides)
    return asdict(params)


def design_controllers(campaign: Campaign) -> dict:
    """Controller name -> spec, designed through :func:`ehatrack.design.api.design`, or the design error."""
    from ehatrack.design.api import design

    out: dict = {}
    for entry in campaign.controllers:
        if entry.spec is not None:
            out[entry.name] = entry.spec
            continue
        try:
            out[entry.name] = design(campaign.model, entry.design, entry.params, entry.name)
        except EhatrackError as exc:
            out[entry.name] = f"design failed: {exc}"
    return out


def _grid_points(campaign: Campaign) -> list[dict]:
    grid = campaign.grid
    if not grid:
        return [{}]
    if campaign.combine == "factorial":
        return [
            dict(zip((f.name for f in grid), combo, strict=True))
            for combo in itertools.product(*(f.values for f in grid))
        ]
    return [{f.name: v} for f in grid for v in f.values]


def _draw(campaign: Campaign, draw: int, point: int | None = None) -> dict:
    out = {}
    for f in campaign.random:
        key = [campaign.seed, draw] if point is None else [campaign.seed, point, draw]
        rng = np.random.default_rng([*key, zlib.crc32(f.name.encode())])
        out[f.name] = f.dist.draw(rng)
    return out


def make_plan(campaign: Campaign, specs: dict | None = None) -> Plan:
    """Design the controllers and expand the campaign into runs.

    Parameters
    ----------
    campaign : Campaign
        What to run.
    specs : dict, optional
        Controller name -> spec (or design error) already designed; designed here if None.

    Returns
    -------
    Plan
        Runs ordered grid point, draw, trajectory, controller.
    """
    nominal = nominal_plant(campaign)
    specs = design_controllers(campaign) if specs is None else specs
    hashes = {n: (spec_hash(s) if isinstance(s, ControllerSpec) else "") for n, s in specs.items()}
    factors = {f.name: f for f in (*campaign.grid, *campaign.random)}
    common = {
        "kind": campaign.plant.kind,
        "nominal": digest(nominal)[:16],
        "model": None if campaign.plant.kind == "twin" else _model_digest(linear_model(campaign.plant)),
        "metrics": list(campaign.metrics),
        "window": campaign.rmse_window,
    }
    traj_hashes = {name: trajectory_hash(t) for name, t in campaign.trajectories.items()}
    runs = []
    common_draws = [(d, _draw(campaign, d), noise_seed(campaign.seed, d)) for d in range(campaign.draws)]
    for point, grid_values in enumerate(_grid_points(campaign)):
        draws = common_draws
        if campaign.sampling == "independent":
            draws = [(d, _draw(campaign, d, point), noise_seed(campaign.seed, d, point)) for d in range(campaign.draws)]
        for d, random_values, seed in draws:
            values = {**grid_values, **random_values}
            plant: dict = {}
            for name, v in values.items():
                plant.update(factors[name].settings(v, nominal))
            for tname in campaign.trajectories:
                for entry in campaign.controllers:
                    key = {
                        **common,
                        "controller": entry.name,
                        "spec": hashes[entry.name] or specs[entry.name],
                        "trajectory": [tname, traj_hashes[tname]],
                        "factors": values,
                        "plant": plant,
                        "seed": seed,
                    }
                    runs.append(Run(digest(key)[:16], entry.name, tname, point, d, seed, values, plant))
    return Plan(campaign, runs, nominal, specs, hashes)
