"""Campaign files (TOML): read and check everything before any run starts.

The format is declared in :data:`ehatrack.campaign.schema.CAMPAIGN_SCHEMA`
(``ehatrack schema campaign`` prints it; ``examples/campaign.toml`` shows every part)::

    [campaign]           name, seed, draws (random draws per grid point),
                         combine ("factorial" | "one-at-a-time"), sampling ("common" | "independent"),
                         batch (runs per task, 0: auto)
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
    [tune]               read by ``ehatrack tune`` (:mod:`ehatrack.campaign.tune`); checked here too

The schema checks types, ranges and unknown keys first; then what it cannot
express, in the same one-line style (``FILE: TABLE.KEY ...``): the arguments
of each distribution, plant parameters that exist in the campaign's plant,
design sweeps over design keys, the number of runs.  Relative paths are taken
from the campaign file's folder.  Without ``[controllers]`` the campaign runs
the paper's three designs (DSMC, LQR, PID).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

from ehatrack.campaign.definition import Campaign, ControllerEntry, Factor, plant_parameters
from ehatrack.campaign.distributions import make_distribution
from ehatrack.campaign.metrics import DEFAULT_METRICS
from ehatrack.campaign.schema import CAMPAIGN_SCHEMA, CONTROLLER_ENTRY, MAX_CONTROLLERS, MAX_RUNS, MAX_VALUES
from ehatrack.design.names import name_conflict, standard_name
from ehatrack.errors import EhatrackError
from ehatrack.fileformat import note, read_header
from ehatrack.schema import key_text, nearest, show

__all__ = ["load_campaign", "campaign_from_dict", "read_toml", "without_nulls"]

_EXPERIMENT_TABLES = ("model", "plant", "design", "limits", "trajectory")
#: Keys of a designed controller that are not design parameters.
_ENTRY_KEYS = ("spec", "design", "grid")


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)


def read_toml(path) -> tuple[dict, Path, str]:
    """Parse a campaign file: ``(document, folder, name)``, with one-line errors.

    Raises
    ------
    EhatrackError
        For a missing file, a folder, a file that is not UTF-8 TOML, or a file
        of another kind (a spec, a twin parameter file, a model file).
    """
    from ehatrack.fileio import read_document

    path = Path(path)
    if path.suffix.lower() != ".toml":
        raise EhatrackError(f"{path}: campaign files are TOML files (.toml)")
    _, d = read_header(read_document(path, "campaign"), "campaign", path.name, also=("experiment",))
    return d, path.parent, path.name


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


def _params(names: list, factor: str, at: str, given: bool, known: dict, kind: str) -> tuple:
    """The factor's plant parameters, each one the plant has."""
    for i, p in enumerate(names):
        if p in known:
            continue
        near = nearest(p, known)
        hint = f" (did you mean {near}?)" if near else f" ({_known_text(kind, known)})"
        if given:
            raise EhatrackError(f"{at}.params[{i}] = {show(p)} is no parameter of the {kind} plant{hint}")
        raise EhatrackError(
            f"{at}: the {kind} plant has no parameter {key_text(factor)}{hint}; "
            "name the parameters it sets with params = [...]"
        )
    return tuple(names)


def _known_text(kind: str, known: dict) -> str:
    return "`ehatrack schema twin` lists them" if kind == "twin" else f"it has {', '.join(known)}"


def _factor(name: str, t: dict, random: bool, at: str, known: dict, kind: str) -> Factor:
    params = _params(t.get("params", [name]), name, at, "params" in t, known, kind)
    relative, unit = t.get("relative", False), t.get("unit", "")
    if random:
        dist = make_distribution(t, at)
        return Factor(name, params, dist=dist, relative=relative, unit=unit)
    extra = [k for k in t if k not in ("values", "params", "relative", "unit")]
    if extra:
        raise EhatrackError(f"{at}.{extra[0]} has no effect in a grid factor (it takes values; [random.NAME] draws)")
    return Factor(name, params, values=tuple(t["values"]), relative=relative, unit=unit)


def _design_grid(grid: dict, entry: dict, at: str) -> dict:
    """A controller's design sweep, every value checked as the design key it sets."""
    design_fields = {f.name: f for f in CONTROLLER_ENTRY.fields if f.name not in _ENTRY_KEYS}
    out = {}
    for key, values in grid.items():
        where = f"{at}.grid.{key_text(key)}"
        f = design_fields.get(key)
        if f is None:
            near = nearest(str(key), design_fields)
            hint = f" (did you mean {at}.grid.{near}?)" if near else " (the keys of [design] may be swept)"
            raise EhatrackError(f"unknown key {where}{hint}")
        if key in entry:
            raise EhatrackError(f"{where}: {key} is also set as {at}.{key}; give one or the other")
        if not isinstance(values, list) or not values or len(values) > MAX_VALUES:
            raise EhatrackError(
                f"{where} must be a list of 1 to {MAX_VALUES} values of {key}, got {show(values)}"
                + (f" (write grid = {{ {key} = [{show(values)}] }})" if not isinstance(values, (list, dict)) else "")
            )
        out[key] = [f.check(v, f"{where}[{i}]") for i, v in enumerate(values)]
    return out


def _controllers(v: dict, d: dict, base: Path, source: str, model_ts: float) -> tuple:
    from ehatrack.spec.files import load_spec

    table = v.get("controllers", {})
    base_design = d.get("design", {})
    limits = d.get("limits", {})
    if not table:
        return tuple(
            ControllerEntry(
                n,
                design=n.lower(),
                params=_experiment({"design": base_design, "limits": limits}, base, source).params,
                settings=dict(base_design),
            )
            for n in ("DSMC", "LQR", "PID")
        )
    out: list = []
    for name, entry in table.items():
        at = f"controllers.{key_text(name)}"
        if "spec" in entry:
            extra = [k for k in entry if k != "spec"]
            if extra:
                raise EhatrackError(
                    f"{source}: {at}.{extra[0]} has no effect with spec = ... (the spec file holds the controller)"
                )
            try:
                spec = load_spec(base / entry["spec"])
            except EhatrackError as exc:
                raise EhatrackError(f"{source}: {at}.spec: {exc}") from None
            if abs(spec.ts - model_ts) > 1e-12:
                raise EhatrackError(
                    f"{source}: {at}.spec runs at ts = {spec.ts:g} s, the campaign's model at {model_ts:g} s"
                )
            out.append(ControllerEntry(name, spec=spec))
            continue
        if "design" not in entry:
            raise EhatrackError(f'{source}: missing key {at}.design (give design = "dsmc" | "lqr" | "pid", or spec)')
        kind = entry["design"]
        overrides = {k: d["controllers"][name][k] for k in entry if k not in _ENTRY_KEYS}
        try:
            grid = _design_grid(entry.get("grid", {}), entry, at)
        except EhatrackError as exc:
            raise EhatrackError(f"{source}: {exc}") from None
        n = math.prod(len(vals) for vals in grid.values())
        if len(out) + n > MAX_CONTROLLERS:
            raise EhatrackError(
                f"{source}: {at}.grid makes {n:,} controllers; a campaign takes at most {MAX_CONTROLLERS:,} "
                "(each is designed before the first run)"
            )
        for combo in itertools.product(*grid.values()) if grid else [()]:
            point = dict(zip(grid, combo, strict=True))
            settings = {**base_design, **overrides, **point}
            label = f"{name}[{', '.join(f'{k}={_fmt(x)}' for k, x in point.items())}]" if point else name
            params = _experiment({"design": settings, "limits": limits}, base, f"{source}: {at}").params
            given, label = (
                label,
                _standard_label(label, kind, params, f"{source}: {at}", set(table) | {c.name for c in out}),
            )
            out.append(
                ControllerEntry(
                    label, design=kind, params=params, settings=settings, given_name="" if label == given else given
                )
            )
    names = [c.name for c in out]
    twice = next((x for x in names if names.count(x) > 1), None)
    if twice is not None:
        raise EhatrackError(f"{source}: [controllers]: two controllers are called {twice!r}")
    return tuple(out)


def _standard_label(label: str, kind: str, params, where: str, taken: set) -> str:
    """``label``, or the name a controller called by a standard name of another structure is read under.

    Files written before the standard names meant one structure (design/names.py)
    may call, say, a boundary-layer DSMC with a disturbance estimate "DSMC+DOB":
    it is read under a name of its own, and a note says so (the file is not changed).
    """
    clash = name_conflict(label, kind, params)
    if clash is None:
        return label
    fits = standard_name(kind, params)
    new = (
        fits
        if fits and fits not in taken
        else f"{label}-{getattr(params, 'switching', '') if kind == 'dsmc' else kind}"
    )
    note(f"{where}: {clash}; read as {new!r} (the file is not changed)")
    return new


def _run_count(n_controllers: int, n_traj: int, grid: tuple, combine: str, draws: int) -> int:
    if not grid:
        points = 1
    elif combine == "factorial":
        points = math.prod(len(f.values) for f in grid)
    else:
        points = sum(len(f.values) for f in grid)
    return n_controllers * n_traj * points * draws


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

    Raises
    ------
    EhatrackError
        ``"<source>: <table.key> ..."`` for the first problem, before any run.
    """
    v = without_nulls(CAMPAIGN_SCHEMA.read(d, source))  # types, ranges, unknown tables and keys
    head = v.get("campaign", {})
    met = v.get("metrics", {})
    exp_doc = {k: d[k] for k in _EXPERIMENT_TABLES if k in d}
    if "rmse_window" in met:
        exp_doc["metrics"] = {"rmse_window": met["rmse_window"]}
    exp = _experiment(exp_doc, base, source)

    trajectories = {"default": exp.trajectory}
    named = v.get("trajectories", {})
    if named:
        trajectories = {}
        for tname in named:
            # the model sets the sample time, the plant and [limits] the stroke the set-points must stay within
            doc = {k: d[k] for k in ("model", "plant", "limits") if k in d} | {"trajectory": d["trajectories"][tname]}
            trajectories[tname] = _experiment(doc, base, f"{source}: trajectories.{key_text(tname)}").trajectory
        if exp.rmse_window is not None:
            short = min(trajectories, key=lambda n: trajectories[n].duration)
            if exp.rmse_window[1] > trajectories[short].duration + 1e-9:
                raise EhatrackError(
                    f"{source}: metrics.rmse_window = [{exp.rmse_window[0]:g}, {exp.rmse_window[1]:g}] s ends after "
                    f"trajectories.{key_text(short)} ({trajectories[short].duration:g} s)"
                )

    kind = exp.plant.kind
    known = plant_parameters(kind)
    grid = tuple(
        _checked(lambda n=n, t=t: _factor(n, t, False, f"grid.{key_text(n)}", known, kind), source)
        for n, t in v.get("grid", {}).items()
    )
    random = tuple(
        _checked(lambda n=n, t=t: _factor(n, t, True, f"random.{key_text(n)}", known, kind), source)
        for n, t in v.get("random", {}).items()
    )
    seen: dict = {}
    for table, factors in (("grid", grid), ("random", random)):
        for f in factors:
            for p in f.params:
                if p in seen:
                    raise EhatrackError(
                        f"{source}: {table}.{key_text(f.name)}: {p} is also set by {seen[p]}; "
                        "a parameter takes one factor"
                    )
                seen[p] = f"{table}.{key_text(f.name)}"
    both = sorted(set(v.get("grid", {})) & set(v.get("random", {})))
    if both:
        raise EhatrackError(
            f"{source}: grid.{key_text(both[0])} and random.{key_text(both[0])}: two factors of one name"
        )

    names = met.get("names", list(DEFAULT_METRICS))
    twice = next((m for m in names if names.count(m) > 1), None)
    if twice is not None:
        raise EhatrackError(f"{source}: metrics.names lists {twice} twice")
    if random and "draws" not in head:
        raise EhatrackError(
            f"{source}: missing key campaign.draws (an integer: random factors need the draws per grid point)"
        )
    draws = head.get("draws", 1)
    combine = head.get("combine", "factorial")
    controllers = _controllers(v, d, base, source, exp.model.ts)
    n = _run_count(len(controllers), len(trajectories), grid, combine, draws)
    if n > MAX_RUNS:
        raise EhatrackError(
            f"{source}: the campaign has {n:,} runs; one campaign takes at most {MAX_RUNS:,} (its plan is held in "
            "memory): split it, or lower campaign.draws or the grid"
        )
    campaign = Campaign(
        name=head.get("name", Path(source).stem),
        controllers=controllers,
        trajectories=trajectories,
        plant=exp.plant,
        grid=grid,
        random=random,
        draws=draws,
        seed=head.get("seed", 1),
        combine=combine,
        sampling=head.get("sampling", "common"),
        metrics=tuple(names),
        rmse_window=exp.rmse_window,
        model=exp.model,
        batch=head.get("batch", 0),
        source=source,
    )
    if grid or random:
        _within_ranges(campaign, source)
    return campaign


def _ranges(kind: str) -> dict:
    """Plant parameter -> (lowest, highest, unit) a factor may set it to."""
    from ehatrack.experiment.config import CONFIG_SCHEMA

    if kind == "linear":
        plant = CONFIG_SCHEMA.table("plant").by_name
        out = {k: (plant[k].lo, plant[k].hi, plant[k].unit) for k in ("deadband", "noise_std", "quant")}
        return out | {"gain": (1e-3, 1e3, "x nominal")}
    from ehatrack.twin.params import SCHEMA

    return {
        k: (
            v.lo if v.lo is not None else (0.0 if v.kind in ("pos", "nonneg") else -math.inf),
            v.hi if v.hi is not None else math.inf,
            v.unit,
        )
        for k, v in SCHEMA.items()
    }


def _within_ranges(campaign: Campaign, source: str) -> None:
    """Every value a factor can give a plant parameter lies in that parameter's admissible range."""
    from ehatrack.campaign.plan import nominal_plant

    nominal = nominal_plant(campaign)
    ranges = _ranges(campaign.plant.kind)
    for table, factors in (("grid", campaign.grid), ("random", campaign.random)):
        for f in factors:
            span = f.dist.support() if f.dist is not None else (min(f.values), max(f.values))
            if f.dist is None:
                what, verb, reach = f"{table}.{key_text(f.name)}.values", "set", ""
            else:
                what, verb = f"{table}.{key_text(f.name)}: {f.dist.describe()}", "draws"
                reach = " (within 4 standard deviations)" if f.dist.name in ("normal", "lognormal") else ""
            for p in f.params:
                lo, hi, unit = ranges[p]
                scale = nominal[p] if f.relative else 1.0
                for x in sorted({span[0] * scale, span[1] * scale}):
                    if not lo <= x <= hi:
                        raise EhatrackError(
                            f"{source}: {what} {verb} {p} = {x:g} {unit}{reach}, "
                            f"outside its admissible range {lo:g} <= x <= {hi:g} {unit}"
                        )


def without_nulls(v):
    """A checked document without the keys given as null (JSON's way of leaving out an optional key)."""
    if isinstance(v, dict):
        return {k: without_nulls(x) for k, x in v.items() if x is not None}
    return v


def _checked(build, source: str):
    try:
        return build()
    except EhatrackError as exc:
        raise EhatrackError(f"{source}: {exc}") from None
