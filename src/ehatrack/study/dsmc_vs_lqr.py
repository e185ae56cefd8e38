"""The paper's thesis, DSMC over LQR, answered with paired evidence over a campaign's benches.

``ehatrack study dsmc-vs-lqr FILE`` takes the plants of a campaign file (its random
bench variations, trajectories, design defaults and limits; its controllers and
``[tune]`` table are not used) and compares DSMC with LQR three times, each pair run
on the same held-out draws (the same benches and the same sensor-noise sequences):

* **as the paper designs them**: Table I's DSMC-2DOF and LQR-2DOF (``design_all``);
* **with a disturbance estimate**: ``reproduce``'s DSMC+DOB and LQR+DOB extensions;
* **each at its best**: the DSMC family (sign switching on the LQR's sliding surface,
  disturbance estimate, dead-band compensation; :data:`VARIANTS`) and the LQR family
  (the same without the switching) are each tuned by ``ehatrack tune``'s engine with
  the same budget (trials), the same cost (:data:`COST`), the same sampler seed and
  the same tuning draws.  The DSMC family keeps ``dsmc_rho >= 20``: a switching term of
  at least a tenth of the paper's, so that it stays a sliding mode (with
  ``dsmc_rho = 0`` it would be the LQR).

The tuning draws are the campaign's first ``tune_draws``; the comparison draws come from
the campaign's seed plus :data:`EVAL_SEED_OFFSET`, so no pair is judged on the benches it
was tuned on.  Per pair and metric (:data:`METRICS`; the moves and holds apart,
:func:`ehatrack.experiment.metrics.move_mask`): median, 95th percentile and worst of each
controller, the median of the per-draw differences and the difference of the 95th
percentiles with percentile-bootstrap 95 % intervals over draws (resampled in pairs), the
share of draws in which DSMC is better with its Wilson interval, and the Wilcoxon
signed-rank p-value.  The worst case has no interval: a bootstrap cannot see beyond the
largest value it resamples.  The verdicts and the plain-words findings are computed from
these numbers (:func:`findings`), not written by hand.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ehatrack.campaign.definition import Campaign, ControllerEntry
from ehatrack.errors import EhatrackError

__all__ = [
    "Variant",
    "VARIANTS",
    "COST",
    "METRICS",
    "EVAL_SEED_OFFSET",
    "PAIRS",
    "TRACED",
    "METRIC_WORDS",
    "verdict",
    "study_campaign",
    "paired_stats",
    "compare_pair",
    "findings",
    "tuned_cost",
    "switching_facts",
    "DsmcVsLqr",
    "dsmc_vs_lqr",
]

#: The comparison draws come from the campaign's seed plus this (held out from the tuning).
EVAL_SEED_OFFSET = 1000

#: Metrics of every run: whole run, moves and holds (true position), and the control's cost.
METRICS = (
    "rmse_true",
    "max_error_true",
    "move_rmse_true",
    "move_max_error_true",
    "hold_rmse_true",
    "hold_max_error_true",
    "control_tv",
    "move_control_tv",
    "hold_control_tv",
)

#: The tuned cost, the same for both families: worst true RMSE + 0.1 worst true max error
#: + 1e-6 mm/V x mean control TV (1,000 V of TV weighs as 0.001 mm of worst RMSE).
COST: dict = {"cost": "max", "metrics": ["rmse_true", "max_error_true"], "weights": [1.0, 0.1], "tv_weight": 1e-6}


@dataclass(frozen=True)
class Variant:
    """A controller family tuned by the study.

    Attributes
    ----------
    name : str
        Its name in the runs and reports.
    design : {"dsmc", "lqr"}
        The law.
    start : dict
        Design parameters of the tuning's first trial (over the campaign's ``[design]``).
    params : dict
        The ``[tune.params]`` table: parameter -> ``{low, high, log}``.
    """

    name: str
    design: str
    start: dict
    params: dict


_SHARED = {
    "lqr_r": {"low": 3.0, "high": 300.0, "log": True},
    "input_noise": {"low": 0.005, "high": 0.5, "log": True},
    "disturbance_noise": {"low": 0.0005, "high": 0.05, "log": True},
    "deadband_comp": {"low": 0.0, "high": 0.3},
    "deadband_width": {"low": 0.02, "high": 1.0, "log": True},
}
_START = {"disturbance_noise": 0.01, "deadband_comp": 0.15, "deadband_width": 0.3}

#: The two tuned families: the same estimator, disturbance estimate and dead-band
#: compensation; the DSMC adds sign switching of amplitude ``dsmc_rho`` (1/s; the
#: paper's 200 switches 1 V) on the sliding surface of the LQR gain.
VARIANTS = (
    Variant(
        "DSMC+DOB+comp",
        "dsmc",
        {**_START, "switching": "sign"},
        {**_SHARED, "dsmc_rho": {"low": 20.0, "high": 400.0, "log": True}},
    ),
    Variant("LQR+DOB+comp", "lqr", dict(_START), dict(_SHARED)),
)

#: The pairs compared: key -> (title, DSMC name, LQR name).
PAIRS = {
    "paper": ("as the paper designs them (Table I)", "DSMC", "LQR"),
    "dob": ("with a disturbance estimate (reproduce's extensions)", "DSMC+DOB", "LQR+DOB"),
    "tuned": ("each tuned with the same budget", "DSMC+DOB+comp (tuned)", "LQR+DOB+comp (tuned)"),
}


#: The pairs whose runs the report draws on one draw (the switching ones with a disturbance estimate).
TRACED = ("dob", "tuned")


def study_campaign(path) -> Campaign:
    """The campaign of ``path`` with the study's two families as its controllers and :data:`METRICS`.

    Parameters
    ----------
    path : str or Path
        A campaign file (its ``[controllers]`` and ``[tune]`` are replaced).

    Raises
    ------
    EhatrackError
        For a file that is no valid campaign, or one without random plant draws.
    """
    from ehatrack.campaign.files import campaign_from_dict, read_toml

    d, base, name = read_toml(path)
    d = {k: v for k, v in d.items() if k not in ("controllers", "tune")}
    d["controllers"] = {v.name: {"design": v.design, **v.start} for v in VARIANTS}
    d["metrics"] = {**d.get("metrics", {}), "names": list(METRICS)}
    campaign = campaign_from_dict(d, base, name)
    if not campaign.random:
        raise EhatrackError(f"{name}: the study needs random bench variations ([random.*] tables) to draw from")
    if campaign.grid:
        raise EhatrackError(f"{name}: the study draws benches at random; remove the [grid.*] factors")
    return campaign


def _quantile(x, q: float, axis=-1):
    return np.percentile(x, q, axis=axis)


def paired_stats(a, b, seed: int = 0, resamples: int = 4000, level: float = 0.95) -> dict:
    """Paired statistics of ``a`` (DSMC) against ``b`` (LQR), one value of each per draw.

    Parameters
    ----------
    a, b : array_like
        The metric per draw, same draws in the same order (NaN draws are dropped in pairs).
    seed : int
        Seed of the bootstrap.
    resamples : int
        Bootstrap resamples.
    level : float
        Confidence level of the intervals.

    Returns
    -------
    dict
        ``n``; ``a`` and ``b``: ``median``, ``median_ci``, ``p95``, ``p95_ci``, ``worst``;
        ``diff`` (a - b): ``median`` (of the per-draw differences) with ``median_ci``,
        ``p95`` (difference of the 95th percentiles) with ``p95_ci``, ``worst``
        (difference of the maxima, no interval); ``a_better`` (share of draws with
        a < b) with ``a_better_ci`` (Wilson), ``wilcoxon_p`` and ``ratio_median``
        (median of a / b per draw).
    """
    from scipy import stats

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError("a and b must be 1-D arrays of the same length (one value per draw)")
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    n = int(a.size)
    nan2 = [math.nan, math.nan]
    if n == 0:
        empty = {"median": math.nan, "median_ci": nan2, "p95": math.nan, "p95_ci": nan2, "worst": math.nan}
        return {"n": 0, "a": empty, "b": dict(empty), "diff": dict(empty), "a_better": math.nan,
                "a_better_ci": nan2, "wilcoxon_p": math.nan, "ratio_median": math.nan}  # fmt: skip
    rng = np.random.default_rng(seed)

    def ci(data, statistic, paired=False):
        if n < 3 or np.ptp(np.concatenate(data)) == 0:
            v = float(statistic(*data, axis=-1))
            return [v, v]
        r = stats.bootstrap(
            data,
            statistic,
            paired=paired,
            vectorized=True,
            n_resamples=resamples,
            confidence_level=level,
            method="percentile",
            random_state=rng,
        )
        return [float(r.confidence_interval.low), float(r.confidence_interval.high)]

    def med(x, axis=-1):
        return np.median(x, axis=axis)

    def p95(x, axis=-1):
        return _quantile(x, 95, axis)

    def one(x):
        return {
            "median": float(np.median(x)),
            "median_ci": ci((x,), med),
            "p95": float(np.percentile(x, 95)),
            "p95_ci": ci((x,), p95),
            "worst": float(np.max(x)),
        }

    d = a - b
    better = int(np.sum(a < b))
    wilson = stats.binomtest(better, n).proportion_ci(level, method="wilson")
    try:
        wp = float(stats.wilcoxon(a, b).pvalue) if np.any(d != 0) else 1.0
    except ValueError:
        wp = math.nan
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = float(np.median(a / b))
    return {
        "n": n,
        "a": one(a),
        "b": one(b),
        "diff": {
            "median": float(np.median(d)),
            "median_ci": ci((d,), med),
            "p95": float(np.percentile(a, 95) - np.percentile(b, 95)),
            "p95_ci": ci((a, b), lambda x, y, axis=-1: p95(x, axis) - p95(y, axis), paired=True),
            "worst": float(np.max(a) - np.max(b)),
        },
        "a_better": better / n,
        "a_better_ci": [float(wilson.low), float(wilson.high)],
        "wilcoxon_p": wp,
        "ratio_median": ratio,
    }


def compare_pair(frame, dsmc: str, lqr: str, metrics=METRICS, seed: int = 0) -> dict:
    """:func:`paired_stats` of every metric for two controllers of a campaign frame, paired by draw.

    Parameters
    ----------
    frame : pandas.DataFrame
        Campaign rows (``controller``, ``draw``, the metrics, ``error``, ``quality``).
    dsmc, lqr : str
        The two controllers' names.
    metrics : sequence of str
        Metrics compared.
    seed : int
        Bootstrap seed.

    Returns
    -------
    dict
        ``dsmc``, ``lqr``, ``draws`` (paired draws), ``failed`` (per controller: runs with an
        error or a quality other than ok), ``metrics``: name -> :func:`paired_stats`.
    """
    rows = {}
    failed = {}
    for name in (dsmc, lqr):
        g = frame[frame["controller"] == name]
        bad = g["error"].notna() | (g["quality"].fillna("") != "ok") if "quality" in g else g["error"].notna()
        failed[name] = int(bad.sum())
        rows[name] = g[~bad].set_index("draw")
    draws = sorted(set(rows[dsmc].index) & set(rows[lqr].index))
    out: dict = {"dsmc": dsmc, "lqr": lqr, "draws": len(draws), "failed": failed, "metrics": {}}
    for i, m in enumerate(metrics):
        a = rows[dsmc].loc[draws, m].to_numpy(float) if draws else np.zeros(0)
        b = rows[lqr].loc[draws, m].to_numpy(float) if draws else np.zeros(0)
        out["metrics"][m] = paired_stats(a, b, seed=seed + i)
    return out


#: Words for the metrics in findings and figures.
METRIC_WORDS = {
    "rmse_true": "true RMSE",
    "max_error_true": "true max error",
    "move_rmse_true": "true RMSE in the moves",
    "move_max_error_true": "true max error in the moves",
    "hold_rmse_true": "true RMSE in the holds",
    "hold_max_error_true": "true max error in the holds",
    "control_tv": "control TV",
    "move_control_tv": "control TV in the moves",
    "hold_control_tv": "control TV in the holds",
}


def verdict(s: dict) -> str:
    """``"DSMC"``, ``"LQR"`` or ``"tie"``: who has the lower median paired difference, when its interval excludes 0."""
    lo, hi = s["diff"]["median_ci"]
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "tie"
    if hi < 0:
        return "DSMC"
    if lo > 0:
        return "LQR"
    return "tie"


def _unit(m: str) -> str:
    return "V" if "control_tv" in m else "mm"


def _num(x: float, m: str) -> str:
    return f"{x:,.0f}" if "control_tv" in m else f"{x:.4f}"


def findings(pair: dict) -> list[str]:
    """Plain-words findings of one pair (:func:`compare_pair`), every number from the stats.

    Parameters
    ----------
    pair : dict
        One compared pair.
    """
    ms = pair["metrics"]
    out = []
    if not pair["draws"]:
        return ["no draw where both ran and tracked: nothing to compare"]
    errors = [m for m in ms if "control_tv" not in m]
    side = {w: [METRIC_WORDS[m] for m in errors if verdict(ms[m]) == w] for w in ("DSMC", "LQR", "tie")}
    dsmc, lqr = ", ".join(side["DSMC"]) or "nothing", ", ".join(side["LQR"]) or "nothing"
    out.append(
        f"where: DSMC lower in {dsmc}; LQR lower in {lqr}"
        + (f"; no difference resolved in {', '.join(side['tie'])}" if side["tie"] else "")
        + " (median paired difference, 95 % interval)."
    )
    for m in ("rmse_true", "move_max_error_true", "hold_max_error_true", "move_rmse_true", "hold_rmse_true"):
        s = ms.get(m)
        if s is None:
            continue
        who = verdict(s)
        lo, hi = s["diff"]["median_ci"]
        share = f"DSMC lower in {100 * s['a_better']:.0f} % of {s['n']} draws"
        nums = (
            f"median {_num(s['a']['median'], m)} against {_num(s['b']['median'], m)} {_unit(m)}, paired "
            f"difference {s['diff']['median']:+.4f} [{lo:+.4f}, {hi:+.4f}]; {share}; worst "
            f"{_num(s['a']['worst'], m)} against {_num(s['b']['worst'], m)}"
        )
        head = {"DSMC": "DSMC wins", "LQR": "LQR wins", "tie": "no difference resolved"}[who]
        out.append(f"{METRIC_WORDS[m]}: {head} ({nums}).")
    sw = pair.get("switching")
    if sw:
        out.append(f"switching: {pair['dsmc']} switches +-{sw['k_sw_v']:.3g} V (rho {sw['rho']:.4g} 1/s); {sw['text']}")
    cost = pair.get("cost")
    if cost:
        (na, ca), (nb, cb) = cost.items()
        out.append(
            f"the tunings' cost (worst true RMSE + 0.1 x worst true max error + 1e-6 mm/V x mean TV) over these "
            f"draws: {na} {ca:.4f}, {nb} {cb:.4f} mm ({'DSMC' if ca < cb else 'LQR'} lower)."
        )
    tv = ms.get("control_tv")
    if tv is not None:
        hold = ms.get("hold_control_tv")
        part = ""
        if hold is not None and tv["a"]["median"] > 0:
            part = f"; {100 * hold['a']['median'] / tv['a']['median']:.0f} % of the DSMC's is spent in the holds"
        out.append(
            f"cost: the DSMC's control TV is {tv['ratio_median']:.3g} x the LQR's (median per draw; "
            f"{_num(tv['a']['median'], 'control_tv')} against {_num(tv['b']['median'], 'control_tv')} V{part})."
        )
    return out


def tuned_cost(frame, name: str) -> float:
    """The tunings' cost (:data:`COST`) of one controller over the runs of ``frame`` that ran.

    Parameters
    ----------
    frame : pandas.DataFrame
        Campaign rows with the metrics of :data:`COST`.
    name : str
        The controller.
    """
    from ehatrack.campaign.tune import COSTS

    g = frame[(frame["controller"] == name) & frame["error"].isna()]
    if g.empty:
        return math.nan
    agg = COSTS[COST["cost"]]
    cost = COST["tv_weight"] * float(g["control_tv"].mean())
    for m, w in zip(COST["metrics"], COST["weights"], strict=True):
        cost += w * agg(g[m].to_numpy(float))
    return float(cost)


def switching_facts(spec, max_position_mm: float) -> dict:
    """The DSMC's switching amplitude and whether it slides (:func:`ehatrack.design.sliding.sliding_analysis`).

    Parameters
    ----------
    spec : ControllerSpec
        A DSMC spec.
    max_position_mm : float
        Largest set point, mm (a pole near 1 adds to the uncertainty).
    """
    from ehatrack.design.sliding import sliding_analysis

    a = sliding_analysis(spec, max_position_mm=max_position_mm)
    return {"k_sw_v": float(spec.k_sw), "rho": float(spec.info.get("rho", math.nan)), "slides": bool(a.slides),
            "text": a.describe()}  # fmt: skip


@dataclass
class DsmcVsLqr:
    """A finished study.

    Attributes
    ----------
    campaign : Campaign
        The study's campaign (tuning draws: ``tune_draws`` of it; comparison: its held-out draws).
    settings : dict
        Trials, draws, seeds, cost, the variants.
    tuned : dict
        Family name -> its :class:`~ehatrack.campaign.tune.TuneResult`.
    specs : dict
        Controller name -> spec run on the comparison draws.
    frame : pandas.DataFrame
        The comparison runs.
    pairs : dict
        Pair key -> :func:`compare_pair` with ``title`` and ``findings``.
    trace : dict
        Pair key (:data:`TRACED`) -> that pair on the draw of its median paired difference of
        the moves' max error, around the move where the DSMC gains most (``draw``, ``time``,
        ``r``, and per controller ``error`` and ``u``), or empty.
    wall_s : float
        Time, s.
    """

    campaign: Campaign
    settings: dict
    tuned: dict
    specs: dict
    frame: object
    pairs: dict
    trace: dict = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def headline(self) -> str:
        """The answer in one sentence per pair: who has the lower true RMSE and true max error."""
        parts = []
        for p in self.pairs.values():
            r = verdict(p["metrics"]["rmse_true"])
            x = verdict(p["metrics"]["max_error_true"])
            word = {"DSMC": "DSMC", "LQR": "LQR", "tie": "neither (no difference resolved)"}
            parts.append(f"{p['title']}: lower true RMSE {word[r]}, lower true max error {word[x]}")
        return "; ".join(parts) + "."

    def to_json(self) -> dict:
        """The JSON document (README documents it)."""
        tuned = {}
        for name, t in self.tuned.items():
            best = {p.name: t.best[p.name] for p in t.settings.params}
            tuned[name] = {"best": best, "cost": t.best["cost"], "trials": len(t.trials), "refused": len(t.refused)}
        return {
            "headline": self.headline,
            "settings": self.settings,
            "tuned": tuned,
            "pairs": self.pairs,
            "traces": {k: t["draw"] for k, t in self.trace.items() if t},
            "wall_s": self.wall_s,
        }


def _trace(campaign: Campaign, frame, specs: dict, dsmc: str, lqr: str) -> dict:
    """Both controllers on the draw of the median paired difference of the moves' max error."""
    from ehatrack.campaign.plan import make_plan
    from ehatrack.campaign.task import RunContext, plant_config
    from ehatrack.experiment.metrics import move_mask
    from ehatrack.experiment.plant_config import build_plant
    from ehatrack.runtime.simulate import simulate

    m = "move_max_error_true"
    a = frame[frame["controller"] == dsmc].set_index("draw")[m]
    b = frame[frame["controller"] == lqr].set_index("draw")[m]
    d = (a - b).dropna()
    if d.empty:
        return {}
    draw = int((d - d.median()).abs().idxmin())
    tname = next(iter(campaign.trajectories))
    traj = campaign.trajectories[tname]
    pair = tuple(c for c in campaign.controllers if c.name in (dsmc, lqr))
    plan = make_plan(replace(campaign, draws=draw + 1, controllers=pair), {dsmc: specs[dsmc], lqr: specs[lqr]})
    run = next(r for r in plan.runs if r.draw == draw and r.trajectory == tname)
    ctx = RunContext(campaign.plant.kind, plan.nominal, None, campaign.trajectories, (), None)
    logs = {}
    for name in (dsmc, lqr):
        res = simulate(specs[name], build_plant(plant_config(ctx, run.plant, run.seed)), traj.r, y0=traj.r[0])
        logs[name] = res
    # the move (a run of move samples) where the LQR's true error exceeds the DSMC's most
    move = move_mask(traj.r, traj.ts)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], move.astype(int), [0]])))
    best, span = -math.inf, (0, traj.r.size)
    for k0, k1 in zip(edges[::2], edges[1::2], strict=True):
        ea = np.max(np.abs((logs[dsmc].r - logs[dsmc].y_true)[k0:k1]))
        eb = np.max(np.abs((logs[lqr].r - logs[lqr].y_true)[k0:k1]))
        if eb - ea > best:
            best, span = eb - ea, (k0, k1)
    k0, k1 = span
    k0 = max(0, k0 - round(0.3 / traj.ts))
    sl = slice(k0, k1)
    return {
        "draw": draw,
        "time": logs[dsmc].time[sl],
        "r": traj.r[sl],
        "controllers": {n: {"error": (res.r - res.y_true)[sl], "u": res.u[sl]} for n, res in logs.items()},
    }


def dsmc_vs_lqr(
    path,
    trials: int = 24,
    tune_draws: int = 24,
    draws: int = 100,
    executor=None,
    out=None,
    resume: bool = False,
    progress: bool = True,
    seed: int = 0,
) -> DsmcVsLqr:
    """Run the study: tune both families, run the three pairs on held-out draws, compare in pairs.

    Parameters
    ----------
    path : str or Path
        Campaign file with the bench variations (e.g. ``examples/campaign_bench.toml``).
    trials : int
        Tuning budget of each family (evaluations, each over ``tune_draws`` benches).
    tune_draws : int
        Benches each trial runs on (the campaign's first ``tune_draws`` draws).
    draws : int
        Held-out benches of the comparison.
    executor : Executor, optional
        Where runs execute (this process if None).
    out : str or Path, optional
        Folder for the tunings (``tune-<family>/``) and the comparison runs (``compare/``).
    resume : bool
        Continue runs stored in ``out``.
    progress : bool
        Progress on stderr.
    seed : int
        Seed of the tuning sampler (the same for both families) and of the bootstrap.
    """
    from ehatrack.campaign.engine import run_campaign
    from ehatrack.campaign.executors import SerialExecutor
    from ehatrack.campaign.tune import tune, tune_settings
    from ehatrack.design.api import DesignParams, design, design_all
    from ehatrack.model.integrating import integrating_model
    from ehatrack.study.reproduce import extension_designs

    for label, n, lo in (("trials", trials, 1), ("tune_draws", tune_draws, 1), ("draws", draws, 3)):
        if isinstance(n, bool) or not isinstance(n, int) or n < lo:
            raise EhatrackError(f"{label} must be an integer >= {lo}, got {n!r}")
    t0 = time.perf_counter()
    executor = executor or SerialExecutor()
    base = study_campaign(path)
    tuning = replace(base, draws=tune_draws)
    tuned = {}
    for v in VARIANTS:
        table = {"controller": v.name, "trials": trials, "seed": seed, **COST, "params": v.params}
        settings = tune_settings(table, tuning, f"the study's tuning of {v.name}")
        entry = next(c for c in tuning.controllers if c.name == v.name)
        start = {f"{v.name} (start)": design(tuning.model, entry.design, entry.params, v.name)}
        folder = None if out is None else Path(out) / f"tune-{v.name.split('+')[0].lower()}"
        tuned[v.name] = tune(tuning, settings, executor, folder, resume, progress, baselines=start)
    first = base.controllers[0].params
    assert first is not None  # the study's entries are designed ones
    limits = first.limits
    paper = DesignParams(limits=limits)
    # Table I's laws on eq. (10) with its integrator at 1, as reproduce designs them by default
    # (on the pole at 1.0018 both carry a set-point-proportional error: issue 18 item 1)
    integ = integrating_model(base.model)
    paper_model = integ.model if integ is not None else base.model
    designs = {k: s for k, s in design_all(paper_model, paper).items() if k in ("DSMC", "LQR")}
    specs = {**designs, **extension_designs(base.model, paper)}
    for v in VARIANTS:
        specs[f"{v.name} (tuned)"] = tuned[v.name].best_spec
    compare = replace(
        base,
        name=f"{base.name}-dsmc-vs-lqr",
        seed=base.seed + EVAL_SEED_OFFSET,
        draws=draws,
        controllers=tuple(ControllerEntry(n, spec=s) for n, s in specs.items()),
    )
    result = run_campaign(
        compare, executor, None if out is None else Path(out) / "compare", resume, progress, report=False
    )
    frame = result.frame
    pairs = {}
    for i, (key, (title, a, b)) in enumerate(PAIRS.items()):
        p = compare_pair(frame, a, b, seed=seed + 100 * i)
        p["cost"] = {n: tuned_cost(frame, n) for n in (a, b)}
        p["switching"] = switching_facts(specs[a], max(max(t.points or (0.0,)) for t in base.trajectories.values()))
        pairs[key] = {"title": title, **p, "findings": findings(p)}
    trace = {}
    for key in TRACED:
        _, a, b = PAIRS[key]
        trace[key] = _trace(compare, frame, specs, a, b)
    settings_doc = {
        "campaign": base.source,
        "trials": trials,
        "tune_draws": tune_draws,
        "tune_seed": base.seed,
        "draws": draws,
        "compare_seed": compare.seed,
        "sampler_seed": seed,
        "cost": COST,
        "variants": [{"name": v.name, "design": v.design, "start": v.start, "params": v.params} for v in VARIANTS],
        "paper_design_model": paper_model.name,
        "executor": executor.description,
    }
    return DsmcVsLqr(compare, settings_doc, tuned, specs, frame, pairs, trace, time.perf_counter() - t0)
