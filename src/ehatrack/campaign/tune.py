"""Tuning design parameters against a robust cost over a campaign's plants.

``ehatrack tune FILE`` reads a campaign file with a ``[tune]`` table::

    [tune]
    controller = "DSMC"      # a designed controller of [controllers] (design = ...)
    trials = 50              # evaluations; each runs every plant and trajectory of the campaign
    seed = 0                 # the optimiser's seed (with the campaign's seed: a reproducible tuning)
    metric = "rmse"          # the metric the cost aggregates
    cost = "max"             # over the runs of a trial: "max" (worst case), "p95" or "mean"
    # metrics = ["rmse_true", "max_error_true"]   # instead of metric: a weighted sum of
    # weights = [1.0, 0.1]                       # aggregates (each over the trial's runs)
    tv_weight = 0.0          # cost += tv_weight * mean control total variation (metric unit per V)
    parallel = 0             # trials evaluated at once (0: enough to keep every worker busy)

    [tune.params]            # design parameters (DesignParams fields) and their ranges
    dsmc_rho = { low = 20.0, high = 400.0, log = true }
    switching = { choices = ["sign", "boundary"] }

The optimiser is Optuna's TPE sampler (tree-structured Parzen estimator,
multivariate, seeded): it is a well-kept library (monthly releases, wide use
for expensive black-box tuning), its ask/tell interface lets a round of trials
be asked at once and evaluated as one batch of campaign runs on the campaign's
executor (``constant_liar`` keeps trials of a round apart), it works with the
few tens of evaluations an expensive robust cost allows, and it takes float,
log-scale and categorical parameters.  The first trial is the campaign's own
design, so the best is never worse than where the tuning started.  A trial whose
design the design rules refuse (an unstable loop, a boundary layer thinner than
``rho Ts / (2 - q Ts)``, ...) is not run and does not count against ``trials``:
the sampler is told it failed, so it learns to avoid the region, and another
trial is asked (at most ``10 x trials`` refusals in all).  The cost is
non-smooth (a maximum over plants), which rules out gradient methods; CMA-ES
needs more evaluations than 50 for this.

Every trial's runs are stored in ``runs.parquet`` like a campaign's (with
``design.*`` columns holding the trial's parameters); since run ids hash the
controller's numbers, ``--resume`` re-asks the same trials from the seeded
sampler and finds their runs stored.  The result: ``best_spec.toml``, the
report (``tune.md``/``tune.html``) with the best design beside the baselines
(the paper's design and the default extensions) on the same plants, and the
convergence figure ``tune_history.png``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NoReturn

import numpy as np

from ehatrack.campaign.definition import Campaign, ControllerEntry
from ehatrack.campaign.engine import run_plan
from ehatrack.campaign.executors import Executor, SerialExecutor
from ehatrack.campaign.plan import make_plan
from ehatrack.campaign.store import RunStore
from ehatrack.design.api import DesignParams, design
from ehatrack.errors import EhatrackError
from ehatrack.reporting.progress import Progress
from ehatrack.schema import nearest
from ehatrack.spec.controller_spec import ControllerSpec

__all__ = ["TuneSettings", "Param", "TuneResult", "tune_settings", "load_tune", "tune", "write_tune", "COSTS"]

#: How a trial's runs aggregate into its cost.
COSTS = {
    "max": lambda v: float(np.max(v)),
    "p95": lambda v: float(np.percentile(v, 95)),
    "mean": lambda v: float(np.mean(v)),
}
#: Numeric design parameters that may be tuned (the float fields of DesignParams).
_FLOAT_PARAMS = {f.name for f in dataclasses.fields(DesignParams) if f.type in ("float", float)}
_CHOICE_PARAMS = {"switching", "feedforward", "observer", "dsmc_surface", "pid"}


@dataclass(frozen=True)
class Param:
    """One tuned design parameter.

    Attributes
    ----------
    name : str
        A :class:`~ehatrack.design.api.DesignParams` field.
    low, high : float
        Range of a numeric parameter.
    log : bool
        Sample on a log scale (``0 < low``).
    choices : tuple
        Values of a categorical parameter (then ``low``/``high`` are unused).
    """

    name: str
    low: float = math.nan
    high: float = math.nan
    log: bool = False
    choices: tuple = ()

    def distribution(self):
        """The Optuna distribution."""
        from optuna.distributions import CategoricalDistribution, FloatDistribution

        if self.choices:
            return CategoricalDistribution(list(self.choices))
        return FloatDistribution(self.low, self.high, log=self.log)


@dataclass(frozen=True)
class TuneSettings:
    """The ``[tune]`` table, checked.

    Attributes
    ----------
    controller : str
        Name of the designed controller whose parameters are tuned.
    params : tuple of Param
        What is tuned.
    trials : int
        Evaluations.
    seed : int
        Sampler seed.
    metric : str
        Metric the cost aggregates (the first of ``metrics``).
    metrics : tuple of str
        Metrics the cost adds up, each aggregated and weighted by ``weights``.
    weights : tuple of float
        Their weights.
    cost : {"max", "p95", "mean"}
        Aggregate over the trial's runs.
    tv_weight : float
        Weight of the mean control total variation added to the cost.
    parallel : int
        Trials per round (0: automatic).
    """

    controller: str
    params: tuple
    trials: int = 50
    seed: int = 0
    metric: str = "rmse"
    cost: str = "max"
    tv_weight: float = 0.0
    parallel: int = 0
    metrics: tuple = ()
    weights: tuple = ()

    def __post_init__(self):
        if not self.metrics:
            object.__setattr__(self, "metrics", (self.metric,))
        if not self.weights:
            object.__setattr__(self, "weights", (1.0,) * len(self.metrics))
        object.__setattr__(self, "metric", self.metrics[0])

    def describe(self) -> str:
        """``"max rmse + 0.001 x mean control_tv"``."""
        tv = f" + {self.tv_weight:g} x mean control_tv" if self.tv_weight else ""
        terms = [
            f"{'' if w == 1 else f'{w:g} x '}{self.cost} {m}" for m, w in zip(self.metrics, self.weights, strict=True)
        ]
        return " + ".join(terms) + tv


def tune_settings(table: dict, campaign: Campaign, source: str = "campaign") -> TuneSettings:
    """Check a ``[tune]`` table against its campaign.

    The table is checked against :data:`ehatrack.campaign.schema.TUNE_TABLE`
    (types, ranges, unknown keys), then against the campaign: the controller
    is one of its designed ones, each parameter a tunable design parameter
    with a range or choices it can take, the metric one the campaign measures.

    Parameters
    ----------
    table : dict
        The parsed table.
    campaign : Campaign
        The campaign it tunes over.
    source : str
        File name, for messages.

    Raises
    ------
    EhatrackError
        ``"<source>: tune.<key> ..."``, before any run.
    """
    from ehatrack.campaign.files import without_nulls
    from ehatrack.campaign.schema import TUNE_TABLE
    from ehatrack.design.api import DESIGN_TABLE

    if not isinstance(table, dict) or not table:
        raise EhatrackError(f"{source}: ehatrack tune needs a [tune] table (controller, trials, [tune.params])")
    try:
        t = without_nulls(TUNE_TABLE.read(table))
    except EhatrackError as exc:
        raise EhatrackError(f"{source}: {exc}") from None

    def fail(message: str) -> NoReturn:
        raise EhatrackError(f"{source}: {message}")

    designed = [c.name for c in campaign.controllers if c.design is not None]
    name = t.get("controller", designed[0] if len(designed) == 1 else None)
    renamed = {c.given_name: c.name for c in campaign.controllers if c.given_name}
    name = renamed.get(name, name)  # the controller as its campaign file named it
    if name not in designed:
        given = f"tune.controller = {name!r} is not" if "controller" in t else "tune.controller must name"
        fail(f"{given} a designed controller of [controllers] ({', '.join(designed) or 'none'})")
    if not t["params"]:
        fail("tune.params must give at least one design parameter with its range, e.g. dsmc_rho = { low, high }")
    params = []
    for p, spec in t["params"].items():
        at = f"tune.params.{p}"
        if p in _CHOICE_PARAMS:
            extra = [k for k in spec if k != "choices"]
            if extra or "choices" not in spec:
                fail(f"{at} is a choice: give {at}.choices = [...] ({', '.join(DESIGN_TABLE.by_name[p].choices)})")
            field = DESIGN_TABLE.by_name[p]
            try:
                choices = tuple(field.check(c, f"{at}.choices[{i}]") for i, c in enumerate(spec["choices"]))
            except EhatrackError as exc:
                fail(str(exc))
            params.append(Param(p, choices=choices))
            continue
        if p not in _FLOAT_PARAMS:
            near = nearest(p, sorted(_FLOAT_PARAMS | _CHOICE_PARAMS))
            hint = f" (did you mean tune.params.{near}?)" if near else ""
            fail(
                f"{at}: {p} is not a tunable design parameter{hint}; numbers: {', '.join(sorted(_FLOAT_PARAMS))}; "
                f"choices: {', '.join(sorted(_CHOICE_PARAMS))}"
            )
        if "choices" in spec:
            fail(f"{at}.choices: {p} is a number; give low and high")
        for k in ("low", "high"):
            if k not in spec:
                fail(f"missing key {at}.{k} (a numeric parameter takes low, high and optionally log = true)")
        low, high, log = spec["low"], spec["high"], spec.get("log", False)
        if not low < high:
            fail(f"{at}: needs low < high, got low = {low:g}, high = {high:g}")
        if log and low <= 0:
            fail(f"{at}.low = {low:g}: a log scale needs low > 0")
        try:  # the range lies within what the design takes
            for k, x in (("low", low), ("high", high)):
                DESIGN_TABLE.by_name[p].check(x, f"{at}.{k}")
        except EhatrackError as exc:
            fail(str(exc))
        params.append(Param(p, low, high, log))
    if "metrics" in t and "metric" in t:
        fail("give tune.metric or tune.metrics, not both")
    metrics = tuple(t.get("metrics", [t.get("metric", "rmse")]))
    for metric in metrics:
        if metric not in campaign.metrics:
            at = f"tune.metrics: {metric!r}" if "metrics" in t else f"tune.metric = {metric!r}"
            fail(f"{at} is not among the campaign's metrics.names ({', '.join(campaign.metrics)})")
    if len(set(metrics)) != len(metrics):
        fail("tune.metrics names a metric twice")
    weights = tuple(t.get("weights", [1.0] * len(metrics)))
    if len(weights) != len(metrics):
        fail(f"tune.weights has {len(weights)} entries; tune.metrics has {len(metrics)}")
    if any(not (math.isfinite(w) and w >= 0) for w in weights) or not any(weights):
        fail("tune.weights must be non-negative numbers, at least one of them > 0")
    tv = t.get("tv_weight", 0.0)
    if tv and "control_tv" not in campaign.metrics:
        fail("tune.tv_weight needs control_tv among the campaign's metrics.names")
    return TuneSettings(
        str(name),
        tuple(params),
        t.get("trials", 50),
        t.get("seed", 0),
        metrics[0],
        t.get("cost", "max"),
        tv,
        t.get("parallel", 0),
        metrics,
        tuple(float(w) for w in weights),
    )


def load_tune(path) -> tuple[Campaign, TuneSettings]:
    """A campaign file with its ``[tune]`` table, both checked before any run.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    """
    from ehatrack.campaign.files import campaign_from_dict, read_toml

    d, base, name = read_toml(path)
    campaign = campaign_from_dict(d, base, name)
    return campaign, tune_settings(d.get("tune", {}), campaign, name)


@dataclass
class TuneResult:
    """A finished tuning.

    Attributes
    ----------
    settings : TuneSettings
        What was tuned, how.
    trials : list of dict
        Per trial: ``number``, the parameters, ``cost`` (NaN for a failed one),
        ``error``, the aggregates.
    best : dict
        The best trial.
    best_spec : ControllerSpec
        Its design.
    comparison : list of dict
        The best beside the baselines on the same plants: ``controller``, ``cost``,
        the metric's max / p95 / mean, mean control TV.
    wall_s : float
        Time, s.
    runs : int
        Runs of every trial and baseline.
    skipped : int
        Of those, found stored (``resume``) and not rerun.
    executor : str
        Where they ran.
    files : list of Path
        Written files.
    refused : list of dict
        Proposed designs the design rules refused, never run: the parameters and ``error``.
    """

    settings: TuneSettings
    trials: list
    best: dict
    best_spec: ControllerSpec
    comparison: list
    wall_s: float
    runs: int
    skipped: int
    executor: str
    files: list = field(default_factory=list)
    refused: list = field(default_factory=list)

    def summary(self) -> dict:
        """Plain summary (``ehatrack tune --json``)."""
        return {
            "controller": self.settings.controller,
            "cost": self.settings.describe(),
            "trials": len(self.trials),
            "failed_trials": sum(1 for t in self.trials if not math.isfinite(t["cost"])),
            "refused_designs": len(self.refused),
            "best": self.best,
            "comparison": self.comparison,
            "runs": self.runs,
            "skipped": self.skipped,
            "wall_s": self.wall_s,
            "executor": self.executor,
            "files": [str(f) for f in self.files],
        }


def _aggregate(frame, names, s: TuneSettings) -> dict[str, dict]:
    out = {}
    for name in names:
        g = frame[frame["controller"] == name]
        ok = g[g["error"].isna()]
        finite = np.all(np.isfinite(ok[list(s.metrics)].to_numpy(float)), axis=1) if len(ok) else np.zeros(0, bool)
        ok = ok[finite]
        if len(ok) == 0:
            out[name] = {"cost": math.nan, "failed_runs": len(g), "error": _first_error(g)}
            continue
        tv = float(ok["control_tv"].mean()) if "control_tv" in ok else math.nan
        row: dict = {"cost": s.tv_weight * tv if s.tv_weight else 0.0}
        for metric, w in zip(s.metrics, s.weights, strict=True):
            v = ok[metric].to_numpy(float)
            row["cost"] += w * COSTS[s.cost](v)
            row.update(
                {
                    f"max {metric}": float(v.max()),
                    f"p95 {metric}": float(np.percentile(v, 95)),
                    f"mean {metric}": float(v.mean()),
                }
            )
        row.update({"mean control_tv": tv, "failed_runs": int(len(g) - len(ok))})
        out[name] = row
    return out


def _first_error(g) -> str:
    e = g["error"].dropna()
    return str(e.iloc[0]) if len(e) else "no finite metric"


def _evaluate(
    campaign: Campaign, specs: dict, settings: dict, executor, store, label: str, progress: str | None = None
):
    """Run the campaign's plants and trajectories for ``specs`` (name -> spec): the rows, runs done, runs skipped.

    ``label`` names the runs (it enters their ids); ``progress``, if given, titles a progress bar.
    """
    entries = tuple(ControllerEntry(n, spec=s, settings=settings.get(n, {})) for n, s in specs.items())
    c = replace(campaign, name=label, controllers=entries)
    plan = make_plan(c, specs)
    frame, done, skipped, _ = run_plan(plan, executor, store, progress=progress is not None, label=progress or label)
    return frame, done, skipped


def tune(
    campaign: Campaign,
    settings: TuneSettings,
    executor: Executor | None = None,
    out=None,
    resume: bool = False,
    progress: bool = True,
    baselines: dict[str, ControllerSpec] | None = None,
) -> TuneResult:
    """Tune a designed controller's parameters against the campaign's plants.

    Parameters
    ----------
    campaign : Campaign
        Plants, trajectories, metrics, the controller to tune (its design is the start).
    settings : TuneSettings
        From :func:`tune_settings`.
    executor : Executor, optional
        Where the runs execute (this process if None).
    out : str or Path, optional
        Folder for ``runs.parquet``, ``best_spec.toml`` and the report.
    resume : bool
        Continue a tuning stored in ``out``.
    progress : bool
        Progress (trials) on stderr.
    baselines : dict, optional
        Name -> spec run on the same plants for the comparison (the paper's
        design of the tuned controller if None).
    """
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    t0 = time.perf_counter()
    executor = executor or SerialExecutor()
    store = RunStore(out, resume) if out is not None else None
    entry = next(c for c in campaign.controllers if c.name == settings.controller)
    assert entry.params is not None and entry.design is not None
    start = entry.params
    dists = {p.name: p.distribution() for p in settings.params}
    sampler = optuna.samplers.TPESampler(
        seed=settings.seed,
        multivariate=True,
        constant_liar=True,
        n_startup_trials=max(3, min(10, settings.trials // 4)),
    )
    study = optuna.create_study(direction="minimize", sampler=sampler)
    first = {p.name: getattr(start, p.name) for p in settings.params}
    if all(
        (p.choices and first[p.name] in p.choices) or (not p.choices and p.low <= first[p.name] <= p.high)
        for p in settings.params
    ):
        study.enqueue_trial(first)
    per_trial = len(make_plan(replace(campaign, controllers=(entry,))).runs)
    parallel = settings.parallel or max(1, math.ceil(4 * executor.slots * 8 / per_trial))
    bar = Progress(settings.trials, f"tune {settings.controller}", progress, unit="trial", interval=10.0)
    trials: list[dict] = []
    total_runs = skipped = 0
    best_cost = math.inf
    refused: list[dict] = []
    while len(trials) < settings.trials:
        batch: list = []
        specs: dict = {}
        values: dict = {}
        want = min(parallel, settings.trials - len(trials))
        while len(batch) < want:
            if len(refused) >= 10 * settings.trials:
                raise EhatrackError(
                    f"the design rules refused {len(refused)} proposed designs (e.g. {refused[0]['error']}); "
                    "narrow tune.params to designs that can run"
                )
            tr = study.ask(dists)
            try:
                spec = design(campaign.model, entry.design, replace(start, **tr.params), settings.controller)
            except EhatrackError as exc:
                # refused before any run: the sampler learns the region is infeasible, the budget is kept
                study.tell(tr, state=optuna.trial.TrialState.FAIL)
                refused.append({"number": tr.number, **tr.params, "error": str(exc)})
                continue
            name = f"{settings.controller}#{tr.number:03d}"
            batch.append(tr)
            values[name] = dict(tr.params)
            specs[name] = spec
        ok_specs = specs
        agg: dict = {}
        if ok_specs:
            frame, n, k = _evaluate(campaign, ok_specs, values, executor, store, f"{campaign.name}-tune")
            total_runs, skipped = total_runs + n + k, skipped + k
            agg = _aggregate(frame, list(ok_specs), settings)
        for tr in batch:
            name = f"{settings.controller}#{tr.number:03d}"
            a = agg.get(name) or {"cost": math.nan, "error": "no run finished"}
            if math.isfinite(a["cost"]):
                study.tell(tr, a["cost"])
                best_cost = min(best_cost, a["cost"])
            else:
                study.tell(tr, state=optuna.trial.TrialState.FAIL)
            trials.append({"number": tr.number, **values[name], **a})
        bar.update(len(trials), f"best {best_cost:.4g}")
    bar.close()
    done = [t for t in trials if math.isfinite(t["cost"])]
    if not done:
        raise EhatrackError(f"every trial failed; first error: {trials[0].get('error')}")
    best = min(done, key=lambda t: t["cost"])
    best_params = replace(start, **{p.name: best[p.name] for p in settings.params})
    best_spec = design(campaign.model, entry.design, best_params, f"{settings.controller} (tuned)")
    base = (
        dict(baselines)
        if baselines
        else {f"{settings.controller} (start)": design(campaign.model, entry.design, start, settings.controller)}
    )
    base[best_spec.name] = best_spec
    # the comparison is as many runs as several trials: it shows its own progress
    title = f"{campaign.name}: baselines" if progress else None
    frame, n, k = _evaluate(campaign, base, {}, executor, store, f"{campaign.name}-compare", title)
    if store is not None:
        store.close()  # the last runs are stored: another writer may have the folder
    total_runs, skipped = total_runs + n + k, skipped + k
    cmp = _aggregate(frame, list(base), settings)
    comparison = [{"controller": k, **v} for k, v in cmp.items()]
    result = TuneResult(
        settings,
        trials,
        best,
        best_spec,
        comparison,
        time.perf_counter() - t0,
        total_runs,
        skipped,
        executor.description,
        refused=refused,
    )
    if out is not None:
        result.files = write_tune(result, campaign, Path(out))
    return result


def write_tune(result: TuneResult, campaign: Campaign, out: Path) -> list[Path]:
    """``best_spec.toml``, ``tune.md``/``tune.html`` and ``tune_history.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ehatrack.reporting.figures import COLORS, save_figure
    from ehatrack.reporting.html import HtmlReport
    from ehatrack.spec.files import save_spec

    s = result.settings
    out.mkdir(parents=True, exist_ok=True)
    spec_path = save_spec(result.best_spec, out / "best_spec.toml")
    costs = np.array([t["cost"] for t in result.trials], dtype=float)
    fig, ax = plt.subplots(figsize=(9, 3.8))
    n = np.arange(len(costs))
    ax.plot(n, costs, "o", color="tab:gray", ms=4, label="trial")
    ax.plot(
        n, np.fmin.accumulate(np.where(np.isfinite(costs), costs, np.inf)), "-", color="tab:red", label="best so far"
    )
    styles = ("--", ":", "-.")
    for i, row in enumerate(r for r in result.comparison if "(tuned)" not in r["controller"]):
        if math.isfinite(row["cost"]):
            color = COLORS.get(row["controller"], f"C{(i + 2) % 10}")
            ax.axhline(row["cost"], ls=styles[i % 3], lw=1.2, color=color, label=row["controller"])
    ax.set_xlabel("trial")
    ax.set_ylabel(f"cost: {s.describe()}")
    if np.nanmax(costs) / max(np.nanmin(costs), 1e-300) > 20:
        ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"Tuning {s.controller} (Optuna TPE, seed {s.seed})")
    png = save_figure(fig, out / "tune_history.png")

    rep = HtmlReport(f"Tuning {s.controller}", f"cost {s.describe()} over {campaign.name}'s plants and trajectories")
    rep.settings(
        {
            "controller": s.controller,
            "parameters": ", ".join(
                f"{p.name} in {list(p.choices)}"
                if p.choices
                else f"{p.name} in [{p.low:g}, {p.high:g}]{' (log)' if p.log else ''}"
                for p in s.params
            ),
            "trials": len(result.trials),
            "designs refused by the design rules (not run)": len(result.refused),
            "optimiser": f"Optuna TPE (multivariate, constant liar), seed {s.seed}",
            "runs": result.runs,
            "executor": result.executor,
            "wall time (s)": f"{result.wall_s:.1f}",
            "best spec": spec_path.name,
        },
        "Tuning",
    )
    rep.section("Best design beside the baselines, on the same plants")
    if result.comparison:
        header = list(dict.fromkeys(k for r in result.comparison for k in r if k != "error"))
        rep.table(
            header,
            [[r.get(h, math.nan) for h in header] for r in result.comparison],
            caption="Comparison",
            id="comparison",
        )
    rep.table(
        ["parameter", "best"], [[p.name, result.best[p.name]] for p in s.params], caption="Best parameters", id="best"
    )
    rep.figure(png, "Cost per trial, the best so far, and the baselines")
    rep.section("Trials")
    header = ["number", *(p.name for p in s.params), "cost"]
    rep.table(header, [[t.get(h, math.nan) for h in header] for t in result.trials], caption="Every trial", id="trials")
    html_path, md_path = rep.write(out, "tune")
    return [spec_path, md_path, html_path, png]
