"""Campaign files (TOML): read and check everything before any run starts.

The format (``examples/campaign.toml`` shows every part)::

    [campaign]           name, seed, draws (random draws per grid point),
                         combine ("factorial" | "one-at-a-time"), batch (runs per task, 0: auto)
    [model] [plant] [design] [limits] [trajectory]
                         as in an experiment config (``ehatrack reproduce --config``), read by
                         :func:`ehatrack.experiment.config.config_from_dict`: the design model,
                         the nominal plant, the base design parameters, the default trajectory
    [trajectories.NAME]  further trajectories, each like [trajectory] (replace the default)
    [controllers]        NAME = "spec.toml"  - or -  [controllers.NAME] spec = "spec.toml"
                         - or -  [controllers.NAME] design = "dsmc" | "lqr" | "pid", any [design]
                         key (overrides the base), grid = { KEY = [values] } (one controller
                         per combination, named NAME[KEY=value])
    [grid.NAME]          a grid factor: values = [...], params = [...] (default [NAME]),
                         relative = false, unit = ""
    [random.NAME]        a random factor: dist = "uniform" | "loguniform" | "normal" |
                         "truncnormal" | "lognormal" | "choice", its arguments, params, relative, unit
    [metrics]            names = ["rmse", ...], rmse_window = [t0, t1] (s)
    [tune]               read by ``ehatrack tune`` (:mod:`ehatrack.campaign.tune`), ignored here

Relative paths are taken from the campaign file's folder.  Without
``[controllers]`` the campaign runs the paper's three designs (DSMC, LQR, PID).
"""

from __future__ import annotations

import itertools
import tomllib
from pathlib import Path

from ehatrack.campaign.definition import Campaign, ControllerEntry, Factor
from ehatrack.campaign.distributions import make_distribution
from ehatrack.campaign.metrics import DEFAULT_METRICS
from ehatrack.errors import EhatrackError

__all__ = ["load_campaign", "campaign_from_dict", "read_toml"]

_EXPERIMENT_TABLES = ("model", "plant", "design", "limits", "trajectory")
_TABLES = {"campaign", *_EXPERIMENT_TABLES, "trajectories", "controllers", "grid", "random", "metrics", "tune"}
_CAMPAIGN_KEYS = {"name", "seed", "draws", "combine", "batch"}
_FACTOR_KEYS = {"params", "relative", "unit"}


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)


def _check_keys(table: dict, allowed: set, where: str) -> None:
    unknown = set(table) - allowed
    if unknown:
        raise EhatrackError(
            f"{where}: unknown key(s) {', '.join(sorted(unknown))}; allowed: {', '.join(sorted(allowed))}"
        )


def _table(d: dict, key: str, where: str) -> dict:
    t = d.get(key, {})
    if not isinstance(t, dict):
        raise EhatrackError(f"{where}: [{key}] must be a table")
    return t


def read_toml(path) -> tuple[dict, Path, str]:
    """Parse a TOML file: ``(document, folder, name)``, with one-line errors."""
    path = Path(path)
    if not path.is_file():
        raise EhatrackError(f"no such campaign file: {path}")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8")), path.parent, path.name
    except tomllib.TOMLDecodeError as exc:
        raise EhatrackError(f"{path.name}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise EhatrackError(f"{path.name}: not a UTF-8 text file") from None


def load_campaign(path) -> Campaign:
    """Read and check a campaign file.

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Raises
    ------
    EhatrackError
        For anything wrong in it (naming the table and key), before any run.
    """
    d, base, name = read_toml(path)
    return campaign_from_dict(d, base, name)


def _experiment(d: dict, base: Path, where: str):
    from ehatrack.experiment.config import config_from_dict

    return config_from_dict(d, base, where)


def _factor(name: str, t: dict, random: bool, where: str) -> Factor:
    if not isinstance(t, dict):
        raise EhatrackError(f"{where}: must be a table (values = [...] or dist = ...)")
    params = t.get("params", [name])
    if not isinstance(params, list) or not params or not all(isinstance(p, str) for p in params):
        raise EhatrackError(f"{where}: params must be a non-empty list of parameter names")
    relative = t.get("relative", False)
    if not isinstance(relative, bool):
        raise EhatrackError(f"{where}: relative must be true or false")
    unit = t.get("unit", "")
    if not isinstance(unit, str):
        raise EhatrackError(f"{where}: unit must be a string")
    if random:
        dist = make_distribution(t, where)
        _check_keys(t, _FACTOR_KEYS | {"dist", *dist.ARGS}, where)
        return Factor(name, tuple(params), dist=dist, relative=relative, unit=unit)
    _check_keys(t, _FACTOR_KEYS | {"values"}, where)
    values = t.get("values")
    if not isinstance(values, list) or not values:
        raise EhatrackError(f"{where}: values must be a non-empty list of numbers")
    try:
        return Factor(name, tuple(params), values=tuple(values), relative=relative, unit=unit)
    except EhatrackError as exc:
        raise EhatrackError(f"{where}: {exc}") from None


def _controllers(d: dict, base: Path, where: str, model_ts: float) -> tuple:
    from ehatrack.spec.files import load_spec

    table = _table(d, "controllers", where)
    base_design = _table(d, "design", where)
    limits = _table(d, "limits", where)
    if not table:
        return tuple(
            ControllerEntry(
                n,
                design=n.lower(),
                params=_experiment({"design": base_design, "limits": limits}, base, where).params,
                settings=dict(base_design),
            )
            for n in ("DSMC", "LQR", "PID")
        )
    out = []
    for name, entry in table.items():
        at = f"{where} [controllers.{name}]"
        if isinstance(entry, str):
            entry = {"spec": entry}
        if not isinstance(entry, dict):
            raise EhatrackError(f"{at}: give a spec file name or a table (spec = ... or design = ...)")
        if "spec" in entry:
            _check_keys(entry, {"spec"}, at)
            if not isinstance(entry["spec"], str):
                raise EhatrackError(f"{at}: spec must be a file name")
            spec = load_spec(base / entry["spec"])
            if abs(spec.ts - model_ts) > 1e-12:
                raise EhatrackError(f"{at}: the spec runs at {spec.ts} s, the campaign's model at {model_ts} s")
            out.append(ControllerEntry(name, spec=spec))
            continue
        if "design" not in entry:
            raise EhatrackError(f'{at}: give spec = "file" or design = "dsmc" | "lqr" | "pid"')
        kind = entry["design"]
        overrides = {k: v for k, v in entry.items() if k not in ("design", "grid")}
        grid = entry.get("grid", {})
        if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
            raise EhatrackError(
                f"{at}: grid must be a table of non-empty lists, e.g. grid = {{ dsmc_rho = [100, 200] }}"
            )
        combos = list(itertools.product(*grid.values())) if grid else [()]
        for combo in combos:
            point = dict(zip(grid, combo, strict=True))
            settings = {**base_design, **overrides, **point}
            label = f"{name}[{', '.join(f'{k}={_fmt(v)}' for k, v in point.items())}]" if point else name
            params = _experiment({"design": settings, "limits": limits}, base, at).params
            try:
                out.append(ControllerEntry(label, design=kind, params=params, settings=settings))
            except EhatrackError as exc:
                raise EhatrackError(f"{where}: {exc}") from None
    return tuple(out)


def campaign_from_dict(d: dict, base: Path = Path("."), source: str = "campaign") -> Campaign:
    """Build a :class:`~ehatrack.campaign.definition.Campaign` from a parsed TOML document.

    Parameters
    ----------
    d : dict
        The document.
    base : Path
        Folder relative paths are taken from.
    source : str
        File name, for messages.
    """
    _check_keys(d, _TABLES, source)
    for t in _TABLES & set(d):
        _table(d, t, source)
    head = _table(d, "campaign", source)
    _check_keys(head, _CAMPAIGN_KEYS, f"{source} [campaign]")
    met = _table(d, "metrics", source)
    _check_keys(met, {"names", "rmse_window"}, f"{source} [metrics]")
    exp_doc = {k: d[k] for k in _EXPERIMENT_TABLES if k in d}
    if "rmse_window" in met:
        exp_doc["metrics"] = {"rmse_window": met["rmse_window"]}
    exp = _experiment(exp_doc, base, source)

    trajectories = {"default": exp.trajectory}
    named = _table(d, "trajectories", source)
    if named:
        trajectories = {}
        for tname, t in named.items():
            if not isinstance(t, dict):
                raise EhatrackError(f"{source} [trajectories.{tname}]: must be a table like [trajectory]")
            doc = {k: d[k] for k in ("model",) if k in d} | {"trajectory": t}
            trajectories[tname] = _experiment(doc, base, f"{source} [trajectories.{tname}]").trajectory

    grid = tuple(_factor(n, t, False, f"{source} [grid.{n}]") for n, t in _table(d, "grid", source).items())
    random = tuple(_factor(n, t, True, f"{source} [random.{n}]") for n, t in _table(d, "random", source).items())
    names = met.get("names", list(DEFAULT_METRICS))
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise EhatrackError(f"{source} [metrics]: names must be a list of metric names")
    draws = head.get("draws", 1)
    if random and "draws" not in head:
        raise EhatrackError(f"{source} [campaign]: random factors need draws = N (draws per grid point)")
    return Campaign(
        name=head.get("name", Path(source).stem),
        controllers=_controllers(d, base, source, exp.model.ts),
        trajectories=trajectories,
        plant=exp.plant,
        grid=grid,
        random=random,
        draws=draws,
        seed=head.get("seed", 1),
        combine=head.get("combine", "factorial"),
        metrics=tuple(names),
        rmse_window=exp.rmse_window,
        model=exp.model,
        batch=head.get("batch", 0),
        source=source,
    )
