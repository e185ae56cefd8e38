"""Experiment configuration files (TOML) for ``ehatrack reproduce --config``.

Every table is optional; what is left out takes the paper's value::

    [model]        design model: num, den, ts  - or  file = "identified.toml"
    [plant]        kind = "linear" | "twin", deadband (V), noise_std (mm), quant (mm),
                   seed, twin_params = "bench.toml", [plant.overrides] (twin, SI)
    [design]       lqr_r, lqr_q, dsmc_surface ("lqr" | "table"), dsmc_c, dsmc_q,
                   dsmc_rho, switching, boundary, zero_radius, observer,
                   input_noise (V), sensor_noise (mm), pid ("paper" | ZN rule)
    [limits]       u_min, u_max, du_max, y_min, y_max, u_fault
    [trajectory]   points (mm), start, duration, transition, sse_window (s) - or  csv = "ref.csv"
    [controllers]  NAME = "spec.toml": run these spec files instead of designing
    [metrics]      rmse_window = [t0, t1] (s)

Relative paths are taken from the config file's folder.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from ehatrack.design.api import DesignParams
from ehatrack.design.pid import PIDGains
from ehatrack.errors import EhatrackError
from ehatrack.experiment.plant_config import PlantConfig
from ehatrack.experiment.trajectory import PAPER_POINTS, Trajectory, from_csv, point_to_point
from ehatrack.model.discrete import DiscreteModel, paper_model
from ehatrack.spec.controller_spec import ControllerSpec, Limits
from ehatrack.spec.files import load_spec

__all__ = ["ExperimentConfig", "load_config", "load_model_file"]

_TABLES = {"model", "plant", "design", "limits", "trajectory", "controllers", "metrics"}


@dataclass
class ExperimentConfig:
    """A parsed experiment configuration."""

    model: DiscreteModel
    params: DesignParams
    plant: PlantConfig
    trajectory: Trajectory
    specs: dict[str, ControllerSpec] | None
    rmse_window: tuple[float, float] | None
    source: str = "defaults"


def load_model_file(path) -> DiscreteModel:
    """A design model from an identification result file (TOML/JSON)."""
    try:
        from ehatrack.ident.modelio import load_model
    except ImportError:  # pragma: no cover - ident ships with the package
        raise EhatrackError("model files need the identification module (ehatrack.ident)") from None
    return load_model(path)


def _check_keys(table: dict, allowed: set, where: str) -> None:
    unknown = set(table) - allowed
    if unknown:
        raise EhatrackError(
            f"{where}: unknown key(s) {', '.join(sorted(unknown))}; allowed: {', '.join(sorted(allowed))}"
        )


def _num(v, where):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise EhatrackError(f"{where} must be a number, got {v!r}")
    return float(v)


def load_config(path, plant_kind: str | None = None) -> ExperimentConfig:
    """Parse and validate an experiment TOML file.

    Parameters
    ----------
    path : str or Path
        The file.
    plant_kind : str, optional
        Overrides ``[plant] kind`` (the CLI's ``--plant``).
    """
    path = Path(path)
    if not path.is_file():
        raise EhatrackError(f"no such config file: {path}")
    try:
        d = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise EhatrackError(f"{path.name}: not valid TOML: {exc}") from None
    return config_from_dict(d, path.parent, path.name, plant_kind)


def config_from_dict(
    d: dict, base: Path = Path("."), source: str = "config", plant_kind: str | None = None
) -> ExperimentConfig:
    """Build an :class:`ExperimentConfig` from a parsed TOML document."""
    _check_keys(d, _TABLES, source)
    for t in _TABLES & set(d):
        if not isinstance(d[t], dict):
            raise EhatrackError(f"{source}: [{t}] must be a table")

    m = d.get("model", {})
    _check_keys(m, {"num", "den", "ts", "file", "name"}, f"{source} [model]")
    if "file" in m:
        model = load_model_file(base / m["file"])
    elif m:
        for k in ("num", "den", "ts"):
            if k not in m:
                raise EhatrackError(f"{source} [model]: missing key {k!r} (or give file = ...)")
        model = DiscreteModel(m["num"], m["den"], _num(m["ts"], f"{source} model.ts"), m.get("name", "config model"))
    else:
        model = paper_model()

    lim = d.get("limits", {})
    _check_keys(lim, {f.name for f in fields(Limits)}, f"{source} [limits]")
    try:
        limits = Limits(**{k: _num(v, f"limits.{k}") for k, v in lim.items()})
    except EhatrackError as exc:
        raise EhatrackError(f"{source}: {exc}") from None

    des = dict(d.get("design", {}))
    allowed = {f.name for f in fields(DesignParams)} - {"limits", "pid_gains"} | {
        "pid_kp",
        "pid_ki",
        "pid_kd",
        "pid_alpha",
    }
    _check_keys(des, allowed, f"{source} [design]")
    gains = None
    if "pid_alpha" in des and not any(k.startswith("pid_k") for k in des):
        raise EhatrackError(f"{source} [design]: pid_alpha needs the gains pid_kp, pid_ki, pid_kd")
    if any(k.startswith("pid_k") for k in des):
        gains = PIDGains(
            _num(des.pop("pid_kp", 0.0), "design.pid_kp"),
            _num(des.pop("pid_ki", 0.0), "design.pid_ki"),
            _num(des.pop("pid_kd", 0.0), "design.pid_kd"),
            _num(des.pop("pid_alpha", 0.0), "design.pid_alpha"),
        )
    if "dsmc_c" in des:
        des["dsmc_c"] = tuple(float(x) for x in des["dsmc_c"])
    try:
        params = DesignParams(**des, pid_gains=gains, limits=limits)
    except TypeError as exc:
        raise EhatrackError(f"{source} [design]: {exc}") from None

    pl = dict(d.get("plant", {}))
    _check_keys(pl, {"kind", "deadband", "noise_std", "quant", "seed", "twin_params", "overrides"}, f"{source} [plant]")
    if plant_kind:
        pl["kind"] = plant_kind
    if "twin_params" in pl:
        pl["twin_params"] = str(base / pl["twin_params"])
    for k in ("deadband", "noise_std", "quant"):
        if k in pl:
            pl[k] = _num(pl[k], f"plant.{k}")
    if "seed" in pl and (isinstance(pl["seed"], bool) or not isinstance(pl["seed"], int) or pl["seed"] < 0):
        raise EhatrackError(f"{source}: plant.seed must be a non-negative integer")
    plant = PlantConfig(**pl)

    tr = d.get("trajectory", {})
    _check_keys(
        tr, {"points", "start", "duration", "transition", "sse_window", "csv", "column"}, f"{source} [trajectory]"
    )
    if "csv" in tr:
        traj = from_csv(base / tr["csv"], model.ts, column=tr.get("column", "r"))
    else:
        kw = {k: _num(tr[k], f"trajectory.{k}") for k in ("start", "duration", "transition", "sse_window") if k in tr}
        pts = tr.get("points", PAPER_POINTS)
        if not isinstance(pts, list | tuple) or not pts:
            raise EhatrackError(f"{source}: trajectory.points must be a non-empty list of positions (mm)")
        traj = point_to_point([_num(p, "trajectory.points") for p in pts], ts=model.ts, **kw)

    specs = None
    if d.get("controllers"):
        specs = {}
        for name, file in d["controllers"].items():
            if not isinstance(file, str):
                raise EhatrackError(f"{source}: controllers.{name} must be a spec file name")
            spec = load_spec(base / file)
            if abs(spec.ts - model.ts) > 1e-12:
                raise EhatrackError(f"{source}: controller {name} runs at {spec.ts} s, the model at {model.ts} s")
            specs[name] = spec

    window = None
    met = d.get("metrics", {})
    _check_keys(met, {"rmse_window"}, f"{source} [metrics]")
    if "rmse_window" in met:
        w = met["rmse_window"]
        if not (isinstance(w, list) and len(w) == 2):
            raise EhatrackError(f"{source}: metrics.rmse_window must be [t0, t1] in s")
        window = (_num(w[0], "rmse_window"), _num(w[1], "rmse_window"))
        if not window[0] < window[1]:
            raise EhatrackError(f"{source}: metrics.rmse_window must have t0 < t1")
    return ExperimentConfig(model, params, plant, traj, specs, window, source)
