"""The campaign file format, declared once (``ehatrack schema campaign`` prints it).

:data:`CAMPAIGN_SCHEMA` lists every table and key of a campaign file with its
type, unit, admissible range and default; :func:`ehatrack.campaign.files.campaign_from_dict`
checks a file against it before anything else, so an unknown key, a wrong
type or a value out of range is one line naming the file, the table and the
key.  What a schema cannot say is checked after it, in the same style: the
arguments of a distribution that belong together (``low < high``), plant
parameters that exist in the twin or the linear plant, design sweeps over
real design keys, the runs a campaign may hold.

The experiment tables (``[model]``, ``[plant]``, ``[design]``, ``[limits]``,
``[trajectory]``) are those of :data:`ehatrack.experiment.config.CONFIG_SCHEMA`;
``[tune]`` is read by ``ehatrack tune`` (:mod:`ehatrack.campaign.tune`) and
checked here too, so a typo in it is found by ``ehatrack campaign`` as well.
"""

from __future__ import annotations

import dataclasses

from ehatrack.campaign.definition import COMBINE, SAMPLING
from ehatrack.campaign.distributions import DISTRIBUTIONS
from ehatrack.campaign.metrics import DEFAULT_METRICS, METRICS
from ehatrack.design.api import CONTROLLERS
from ehatrack.experiment.config import CONFIG_SCHEMA
from ehatrack.schema import REQUIRED, Field, Schema, Table
from ehatrack.spec.schema import MAX_NAME

__all__ = [
    "CAMPAIGN_SCHEMA",
    "TUNE_TABLE",
    "COST_NAMES",
    "MAX_RUNS",
    "MAX_CONTROLLERS",
    "MAX_DRAWS",
    "MAX_VALUES",
    "DIST_ARGS",
]

#: Most runs of one campaign: its plan (one small record per run) is held in memory.
MAX_RUNS = 5_000_000
#: Most controllers of one campaign (each is designed before the first run).
MAX_CONTROLLERS = 1_000
#: Most random draws per grid point.
MAX_DRAWS = 1_000_000
#: Most values of one grid factor, design sweep or choice distribution.
MAX_VALUES = 10_000
#: How a tuning trial's runs aggregate into its cost (:data:`ehatrack.campaign.tune.COSTS`).
COST_NAMES = ("max", "p95", "mean")

#: Argument -> what it means; which distribution takes which is :data:`DISTRIBUTIONS`' ``ARGS``.
_ARG_DOCS = {
    "low": "lower end",
    "high": "upper end",
    "mean": "mean",
    "std": "standard deviation",
    "median": "median",
    "sigma": "standard deviation of the log",
    "values": "the values, equally likely",
}
#: Argument -> the distributions that take it.
DIST_ARGS = {a: tuple(n for n, c in DISTRIBUTIONS.items() if a in c.ARGS) for a in _ARG_DOCS}


def _arg_field(arg: str) -> Field:
    users = ", ".join(DIST_ARGS[arg])
    doc = f"{users}: {_ARG_DOCS[arg]} (parameter units, or x nominal with relative = true)"
    if arg == "values":
        return Field(arg, "floats", "-", doc, None, min_len=1, max_len=MAX_VALUES)
    positive = arg in ("std", "sigma", "median")
    return Field(arg, "float", "-", doc, None, 0.0 if positive else None, lo_open=positive)


_FACTOR_COMMON = (
    Field(
        "params",
        "strs",
        "",
        "plant parameters it sets, all alike (twin: `ehatrack schema twin`; linear: deadband, noise_std, quant, gain)",
        None,
        min_len=1,
        max_len=64,
        default_doc="[NAME]",
    ),
    Field("relative", "bool", "", "values are factors of the nominal parameter values", False),
    Field(
        "unit", "str", "", "unit of the values, for reports", "", max_len=32, default_doc='"" (x nominal if relative)'
    ),
)

GRID_ENTRY = Table(
    "grid.NAME",
    (
        Field(
            "values",
            "floats",
            "-",
            "the factor's values, each taken in turn (parameter units, or x nominal with relative = true)",
            REQUIRED,
            min_len=1,
            max_len=MAX_VALUES,
        ),
        *_FACTOR_COMMON,
    ),
)

RANDOM_ENTRY = Table(
    "random.NAME",
    (
        Field(
            "dist",
            "choice",
            "",
            "the distribution; its arguments are the keys below",
            REQUIRED,
            choices=tuple(DISTRIBUTIONS),
        ),
        *(_arg_field(a) for a in _ARG_DOCS),
        *_FACTOR_COMMON,
    ),
)

_DESIGN_FIELDS = tuple(dataclasses.replace(f, default_doc="[design]'s") for f in CONFIG_SCHEMA.table("design").fields)

CONTROLLER_ENTRY = Table(
    "controllers.NAME",
    (
        Field("spec", "str", "", "a saved spec file (instead of design)", None, min_len=1),
        Field(
            "design",
            "choice",
            "",
            "what ehatrack.design.api.design() designs from [design] and the keys below",
            None,
            choices=CONTROLLERS,
        ),
        Field(
            "grid",
            "table",
            "",
            "a design sweep: { KEY = [values] } of design keys, one controller per combination, named NAME[KEY=value]",
            None,
        ),
        *_DESIGN_FIELDS,
    ),
)

_TUNE_PARAM = Table(
    "tune.params.NAME",
    (
        Field("low", "float", "-", "lower end of a numeric design parameter's range (its design unit)", None),
        Field("high", "float", "-", "upper end of the range", None),
        Field("log", "bool", "", "sample on a log scale (needs low > 0)", False),
        Field(
            "choices",
            "strs",
            "",
            "the values of a choice parameter (switching, observer, ...)",
            None,
            min_len=1,
            max_len=100,
        ),
    ),
)

#: The ``[tune]`` table (``ehatrack tune``).
TUNE_TABLE = Table(
    "tune",
    (
        Field(
            "controller",
            "str",
            "",
            "the designed controller of [controllers] whose design parameters are tuned",
            None,
            min_len=1,
            max_len=MAX_NAME,
            default_doc="the only designed one",
        ),
        Field(
            "trials", "int", "-", "evaluations; each runs every plant and trajectory of the campaign", 50, 1, 100_000
        ),
        Field(
            "seed", "int", "-", "the optimiser's seed", 0, 0, 2**32 - 1, reason="Optuna's sampler takes 32-bit seeds"
        ),
        Field(
            "metric",
            "choice",
            "",
            "the metric the cost aggregates (one of [metrics] names)",
            "rmse",
            choices=tuple(METRICS),
        ),
        Field(
            "metrics",
            "strs",
            "",
            "several metrics the cost adds up, each aggregated (instead of metric)",
            None,
            min_len=1,
            max_len=len(METRICS),
            choices=tuple(METRICS),
            default_doc="[metric]",
        ),
        Field(
            "weights",
            "floats",
            "-",
            "weight of each of metrics in the cost",
            None,
            min_len=1,
            max_len=len(METRICS),
            default_doc="1 each",
        ),
        Field(
            "cost",
            "choice",
            "",
            "aggregate over a trial's runs: worst case, 95th percentile or mean",
            "max",
            choices=COST_NAMES,
        ),
        Field("tv_weight", "float", "metric/V", "cost += tv_weight x mean control total variation", 0.0, 0.0, 1e6),
        Field("parallel", "int", "-", "trials evaluated at once (0: enough to keep every worker busy)", 0, 0, 10_000),
        Field(
            "params",
            "table",
            "",
            "the tuned design parameters: NAME = { low, high, log } or { choices }",
            REQUIRED,
            sub=Table("tune.params", entries=_TUNE_PARAM),
        ),
    ),
    "read by `ehatrack tune`: what is tuned and against which cost",
)

_EXPERIMENT = tuple(CONFIG_SCHEMA.table(n) for n in ("model", "plant", "design", "limits", "trajectory"))

#: The campaign file format.
CAMPAIGN_SCHEMA = Schema(
    "campaign file",
    (
        Table(
            "campaign",
            (
                Field(
                    "name",
                    "str",
                    "",
                    "label of the campaign",
                    None,
                    min_len=1,
                    max_len=MAX_NAME,
                    default_doc="the file's name",
                ),
                Field("seed", "int", "-", "seeds every random draw and every sensor-noise sequence", 1, 0, 2**64 - 1),
                Field(
                    "draws",
                    "int",
                    "-",
                    "random draws per grid point, each with its own sensor-noise seed (required with [random])",
                    1,
                    1,
                    MAX_DRAWS,
                ),
                Field("combine", "choice", "", "how grid factors combine", "factorial", choices=COMBINE),
                Field(
                    "sampling",
                    "choice",
                    "",
                    "random draws shared by every grid point (common: paired comparisons) or drawn anew at each "
                    "(independent: sensitivities not confounded by reused draws)",
                    "common",
                    choices=SAMPLING,
                ),
                Field("batch", "int", "-", "runs per task (0: the engine chooses about 2 s of work)", 0, 0, 100_000),
            ),
            "what the campaign is called and how it draws",
        ),
        *_EXPERIMENT,
        Table(
            "trajectories",
            doc="further trajectories, each like [trajectory] (they replace the default one)",
            entries=CONFIG_SCHEMA.table("trajectory"),
        ),
        Table(
            "controllers",
            doc="the controllers (the paper's DSMC, LQR and PID if left out)",
            entries=CONTROLLER_ENTRY,
            shorthand="spec",
        ),
        Table("grid", doc="a grid factor of the plant", entries=GRID_ENTRY),
        Table("random", doc="a random factor of the plant, drawn anew for every draw", entries=RANDOM_ENTRY),
        Table(
            "metrics",
            (
                Field(
                    "names",
                    "strs",
                    "",
                    "metrics of every run (columns of runs.parquet)",
                    list(DEFAULT_METRICS),
                    choices=tuple(METRICS),
                    min_len=1,
                    max_len=len(METRICS),
                ),
                CONFIG_SCHEMA.table("metrics").by_name["rmse_window"],
            ),
            "what is measured",
        ),
        TUNE_TABLE,
    ),
    doc="A campaign for `ehatrack campaign` and `ehatrack tune` (see examples/campaign.toml): every controller "
    "runs on every plant variation and trajectory. The experiment tables are those of an experiment config; "
    "relative paths are taken from the file's folder.",
)
