"""Experiment configuration files (TOML) for ``ehatrack reproduce --config`` and friends.

Every table is optional; what is left out takes the paper's value.  The
format is declared once in :data:`CONFIG_SCHEMA` (``ehatrack schema config``
prints it)::

    [model]        design model: num, den, ts  - or  file = "identified.toml"
    [plant]        kind = "linear" | "twin", deadband (V), noise_std (mm), quant (mm),
                   seed, twin_params = "bench.toml", [plant.overrides] (twin parameters)
    [design]       the DesignParams (lqr_r, dsmc_surface, switching, zero_radius, observer, ...)
                   and pid_kp, pid_ki, pid_kd, pid_alpha for given PID gains
    [limits]       u_min, u_max, du_max, y_min, y_max, u_fault (as in a spec)
    [trajectory]   points (mm), start, duration, transition, sse_window (s) - or  csv = "ref.csv"
    [controllers]  NAME = "spec.toml": run these spec files instead of designing
    [metrics]      rmse_window = [t0, t1] (s), within the run

Everything is checked before any design or run: unknown keys name the nearest
valid one, a key that has no effect with the rest of the file is an error,
the set-points must lie within the plant's own stroke (the twin's
``stroke_mm``, or the stroke guard of ``[limits]``), and sizes are bounded.
Relative paths are taken from the config file's folder.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from ehatrack.design.api import DESIGN_TABLE, DesignParams
from ehatrack.design.pid import PIDGains
from ehatrack.errors import EhatrackError
from ehatrack.experiment.plant_config import PLANT_KINDS, PlantConfig
from ehatrack.experiment.trajectory import PAPER_POINTS, Trajectory, from_csv, point_to_point
from ehatrack.fileformat import read_header
from ehatrack.fileio import read_document
from ehatrack.model.discrete import DiscreteModel, paper_model
from ehatrack.schema import MAX_DURATION_S, MAX_POINTS, Field, Schema, Table, key_text
from ehatrack.spec.controller_spec import ControllerSpec, Limits
from ehatrack.spec.files import load_spec
from ehatrack.spec.schema import LIMITS_TABLE, MAX_NAME, SPEC_SCHEMA, TS_RANGE
from ehatrack.spec.vocabulary import MAX_ORDER

__all__ = ["ExperimentConfig", "load_config", "config_from_dict", "CONFIG_SCHEMA"]

#: Stroke assumed for a linear plant without a stroke guard: the paper's bench (mm).
BENCH_STROKE_MM = (0.0, 300.0)

_PID_KEYS = {"pid_kp": "kp", "pid_ki": "ki", "pid_kd": "kd", "pid_alpha": "alpha"}
_PID_FIELDS = tuple(
    dataclasses.replace(SPEC_SCHEMA.table("pid").by_name[key], name=name, default=0.0, doc=f"given PID gain: {key}")
    for name, key in _PID_KEYS.items()
)

#: The experiment config file format.
CONFIG_SCHEMA = Schema(
    "experiment config",
    (
        Table(
            "model",
            (
                Field(
                    "num",
                    "floats",
                    "mm/V",
                    "numerator, descending powers of z",
                    None,
                    min_len=1,
                    max_len=MAX_ORDER + 1,
                ),
                Field(
                    "den",
                    "floats",
                    "-",
                    "denominator, descending powers of z",
                    None,
                    min_len=2,
                    max_len=MAX_ORDER + 1,
                    reason=f"model order 1 to {MAX_ORDER}, the runtime's limit",
                ),
                Field("ts", "float", "s", "sample time", None, *TS_RANGE),
                Field(
                    "file", "str", "", "model file from `ehatrack identify` (instead of num, den, ts)", None, min_len=1
                ),
                Field("name", "str", "", "label in reports", "config model", min_len=1, max_len=MAX_NAME),
            ),
            "design model (eq. 10 if left out)",
        ),
        Table(
            "plant",
            (
                Field("kind", "choice", "", "plant to run on", "twin", choices=PLANT_KINDS),
                Field(
                    "deadband",
                    "float",
                    "V",
                    "linear plant: valve dead band half-width",
                    0.1,
                    0.0,
                    5.0,
                    reason="half the valve command range",
                ),
                Field("noise_std", "float", "mm", "linear plant: sensor noise (rms)", 0.05, 0.0, 100.0),
                Field("quant", "float", "mm", "linear plant: sensor quantisation step (0: none)", 0.0, 0.0, 100.0),
                Field("seed", "int", "-", "noise seed", 1, 0, 2**64 - 1),
                Field(
                    "twin_params", "str", "", "twin: parameter file (the shipped bench if left out)", None, min_len=1
                ),
                Field("overrides", "table", "", "twin: parameters to change (name = value, file units)", None),
            ),
            "the plant the experiment runs on",
        ),
        Table(
            "design",
            (*DESIGN_TABLE.fields, *_PID_FIELDS),
            "design choices (the paper's when left out)",
        ),
        LIMITS_TABLE,
        Table(
            "trajectory",
            (
                Field(
                    "points",
                    "floats",
                    "mm",
                    "set-points, visited in order",
                    list(PAPER_POINTS),
                    min_len=1,
                    max_len=MAX_POINTS,
                ),
                Field("start", "float", "mm", "position at t = 0", 0.0, -1e4, 1e4),
                Field("duration", "float", "s", "total length", 200.0, 0.0, MAX_DURATION_S, lo_open=True),
                Field("transition", "float", "s", "quintic transition at the start of each segment", 2.0, 0.0, 3600.0),
                Field(
                    "sse_window",
                    "float",
                    "s",
                    "steady-state window at the end of each hold",
                    1.0,
                    0.0,
                    3600.0,
                    lo_open=True,
                ),
                Field(
                    "csv", "str", "", "reference from a CSV file (columns t and r) instead of points", None, min_len=1
                ),
                Field("column", "str", "", "reference column of the CSV file", "r", min_len=1, max_len=MAX_NAME),
            ),
            "the reference",
        ),
        Table("controllers", (), 'NAME = "spec.toml": run these spec files instead of designing', open=True),
        Table(
            "metrics",
            (
                Field(
                    "rmse_window",
                    "floats",
                    "s",
                    "RMSE window [t0, t1] within the run (the whole run if left out)",
                    None,
                    lo=0.0,
                    min_len=2,
                    max_len=2,
                ),
            ),
            "what is measured",
        ),
    ),
    doc="An experiment for `ehatrack reproduce --config` (also `robustness`, `variants`, `realtime`, and the "
    "campaign files' shared tables). Every table is optional; paths are relative to the file.",
)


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
    if path.suffix.lower() != ".toml":
        raise EhatrackError(f"{path}: experiment configs are TOML files (.toml)")
    _, d = read_header(read_document(path, "config"), "experiment", path.name, also=("campaign",))
    return config_from_dict(d, path.parent, path.name, plant_kind)


def _no_effect(source: str, given: dict, keys, why: str) -> None:
    extra = [k for k in keys if k in given]
    if extra:
        raise EhatrackError(f"{source}: {', '.join(extra)} {'has' if len(extra) == 1 else 'have'} no effect {why}")


def config_from_dict(
    d: dict, base: Path = Path("."), source: str = "config", plant_kind: str | None = None
) -> ExperimentConfig:
    """Build an :class:`ExperimentConfig` from a parsed TOML document.

    Parameters
    ----------
    d : dict
        The parsed document.
    base : Path
        Folder that relative paths are taken from.
    source : str
        Name for messages.
    plant_kind : str, optional
        Overrides ``[plant] kind``.

    Raises
    ------
    EhatrackError
        For the first problem, naming the table and key.
    """
    v = CONFIG_SCHEMA.read(d, source)
    model = _model(v.get("model", {}), base, source)
    limits = _limits(v.get("limits", {}), source)
    params = _design(v.get("design", {}), limits, source)
    _fits_model(params, model, v.get("design", {}), source)
    plant, stroke, where = _plant(v.get("plant", {}), base, source, plant_kind, limits)
    traj = _trajectory(v.get("trajectory", {}), base, source, model.ts, stroke, where)
    specs = _controllers(v.get("controllers", {}), base, source, model.ts)
    window = None
    if "metrics" in v and "rmse_window" in v["metrics"]:
        t0, t1 = v["metrics"]["rmse_window"]
        if not t0 < t1:
            raise EhatrackError(f"{source}: metrics.rmse_window must have t0 < t1, got [{t0:g}, {t1:g}] s")
        if t1 > traj.duration + 1e-9:
            raise EhatrackError(
                f"{source}: metrics.rmse_window = [{t0:g}, {t1:g}] s ends after the run ({traj.duration:g} s)"
            )
        window = (t0, t1)
    return ExperimentConfig(model, params, plant, traj, specs, window, source)


def _model(m: dict, base: Path, source: str) -> DiscreteModel:
    if "file" in m:
        _no_effect(f"{source} [model]", m, ("num", "den", "ts", "name"), "with file = ... (the file holds the model)")
        from ehatrack.ident.modelio import load_model  # lazy: ehatrack.ident loads every estimator

        try:
            return load_model(base / m["file"], MAX_ORDER)
        except EhatrackError as exc:
            raise EhatrackError(f"{source}: model.file: {exc}") from None
    if not m:
        return paper_model()
    for k in ("num", "den", "ts"):
        if k not in m:
            raise EhatrackError(f"{source}: missing key model.{k} (give num, den and ts, or file = ...)")
    try:
        return DiscreteModel(m["num"], m["den"], m["ts"], m.get("name", "config model"))
    except EhatrackError as exc:
        raise EhatrackError(f"{source} [model]: {exc}") from None


def _limits(lim: dict, source: str) -> Limits:
    try:
        return Limits(**lim)
    except EhatrackError as exc:
        raise EhatrackError(f"{source}: {exc}") from None


def _design(des: dict, limits: Limits, source: str) -> DesignParams:
    des = dict(des)
    gains = None
    if "pid_alpha" in des and not any(k in des for k in ("pid_kp", "pid_ki", "pid_kd")):
        raise EhatrackError(f"{source} [design]: pid_alpha needs the gains pid_kp, pid_ki, pid_kd")
    if any(k in des for k in _PID_KEYS):
        if des.get("pid", "given") != "given":
            raise EhatrackError(
                f"{source} [design]: pid = {des['pid']!r} chooses the gains itself; drop it or the pid_k* gains"
            )
        gains = PIDGains(*(des.pop(k, 0.0) for k in _PID_KEYS))
        des["pid"] = "given"
    switching = des.get("switching", DESIGN_TABLE.by_name["switching"].default)
    surface = des.get("dsmc_surface", "lqr")
    _no_effect(
        f"{source} [design]", des, ("boundary",) if switching != "boundary" else (), f"with switching = {switching!r}"
    )
    _no_effect(
        f"{source} [design]", des, ("exponent",) if switching != "power" else (), f"with switching = {switching!r}"
    )
    _no_effect(
        f"{source} [design]",
        des,
        ("dsmc_c",) if surface != "table" else (),
        f"with dsmc_surface = {surface!r} (C comes from {'the LQR' if surface == 'lqr' else 'the sliding poles'})",
    )
    _no_effect(
        f"{source} [design]",
        des,
        ("dsmc_sliding_poles",) if surface != "poles" else (),
        f"with dsmc_surface = {surface!r}",
    )
    _no_effect(
        f"{source} [design]",
        des,
        ("dsmc_q",) if surface == "lqr" else (),
        "with dsmc_surface = 'lqr' (q comes from the LQR)",
    )
    if des.get("observer") == "deadbeat":
        _no_effect(f"{source} [design]", des, ("input_noise", "sensor_noise"), "with observer = 'deadbeat'")
    try:
        return DesignParams(**des, pid_gains=gains, limits=limits)
    except EhatrackError as exc:
        raise EhatrackError(f"{source}: {exc}") from None


def _fits_model(params: DesignParams, model: DiscreteModel, given: dict, source: str) -> None:
    """Sizes in [design] that must match the model's order, checked before anything is designed."""
    n = model.order
    if "dsmc_c" in given and len(params.dsmc_c) != n:
        raise EhatrackError(
            f"{source}: design.dsmc_c has {len(params.dsmc_c)} coefficients; the order-{n} model needs {n}"
        )
    if "dsmc_sliding_poles" in given and len(params.dsmc_sliding_poles) != n - 1:
        raise EhatrackError(
            f"{source}: design.dsmc_sliding_poles has {len(params.dsmc_sliding_poles)} poles; "
            f"the order-{n} model needs {n - 1}"
        )
    if params.lqr_q is not None and len(params.lqr_q) != n:
        raise EhatrackError(
            f"{source}: design.lqr_q has {len(params.lqr_q)} rows or entries; the order-{n} model needs {n}"
        )


def _plant(pl: dict, base: Path, source: str, plant_kind: str | None, limits: Limits):
    """The plant settings, and the stroke (mm) the reference must stay within, with a phrase that says whose."""
    pl = dict(pl)
    file_kind = pl.get("kind", "twin")
    kind = plant_kind or file_kind
    if plant_kind is None:  # the file's own choice: settings for the other plant are mistakes
        if kind == "twin":
            _no_effect(
                f"{source} [plant]",
                pl,
                ("deadband", "noise_std", "quant"),
                "on the twin (its valve and sensor are in its parameter file)",
            )
        else:
            _no_effect(f"{source} [plant]", pl, ("twin_params", "overrides"), "on a linear plant")
    pl["kind"] = kind
    if "twin_params" in pl:
        pl["twin_params"] = str(base / pl["twin_params"])
    overrides = pl.get("overrides") or {}
    lo, hi = limits.y_min, limits.y_max
    if kind == "twin":
        from ehatrack.twin.params import default_params, load_params

        try:
            params = load_params(pl["twin_params"]) if pl.get("twin_params") else default_params()
        except EhatrackError as exc:
            raise EhatrackError(f"{source}: plant.twin_params: {exc}") from None
        if overrides:
            try:
                params = params.replace(**overrides)
            except EhatrackError as exc:
                raise EhatrackError(f"{source} [plant.overrides]: {exc}") from None
        stroke, where = (0.0, params.stroke_mm), "the twin's stroke_mm"
    elif lo is not None and hi is not None:
        stroke, where = (lo, hi), "the stroke guard y_min, y_max of [limits]"
    else:
        stroke = BENCH_STROKE_MM
        where = "the paper's bench; set [limits] y_min and y_max for another rig"
    if kind == "twin" and (lo is not None or hi is not None):
        stroke = (max(stroke[0], -math.inf if lo is None else lo), min(stroke[1], math.inf if hi is None else hi))
        where = "the twin's stroke_mm within the stroke guard of [limits]"
    try:
        return PlantConfig(**pl), stroke, where
    except (EhatrackError, TypeError) as exc:
        raise EhatrackError(f"{source} [plant]: {exc}") from None


def _trajectory(tr: dict, base: Path, source: str, ts: float, stroke, where: str) -> Trajectory:
    if "csv" in tr:
        _no_effect(
            f"{source} [trajectory]",
            tr,
            ("points", "start", "duration", "transition", "sse_window"),
            "with csv = ... (the file holds the reference)",
        )
    else:
        _no_effect(f"{source} [trajectory]", tr, ("column",), "without csv = ...")
    try:
        if "csv" in tr:
            return from_csv(base / tr["csv"], ts, column=tr.get("column", "r"), stroke=stroke, where=where)
        kw = {k: tr[k] for k in ("start", "duration", "transition", "sse_window") if k in tr}
        return point_to_point(tr.get("points", PAPER_POINTS), ts=ts, stroke=stroke, where=where, **kw)
    except EhatrackError as exc:
        raise EhatrackError(f"{source} [trajectory]: {exc}") from None


def _controllers(ctl: dict, base: Path, source: str, ts: float) -> dict[str, ControllerSpec] | None:
    if not ctl:
        return None
    specs = {}
    name_field = SPEC_SCHEMA.table("controller").by_name["name"]
    for name, file in ctl.items():
        name_field.check(name, f"{source}: controllers: the name")
        if not isinstance(file, str) or not file:
            raise EhatrackError(f"{source}: controllers.{name} must be a spec file name, got {file!r}")
        try:
            spec = load_spec(base / file)
        except EhatrackError as exc:
            raise EhatrackError(f"{source}: controllers.{key_text(name)}: {exc}") from None
        if abs(spec.ts - ts) > 1e-12:
            raise EhatrackError(f"{source}: controller {name} runs at {spec.ts} s, the model at {ts} s")
        specs[name] = spec
    return specs
