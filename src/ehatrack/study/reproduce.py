"""The paper's study recomputed: Table I (designs), Tables II-III (experiment),
and where the paper contradicts itself, each with numbers.

:func:`reproduce` returns a :class:`Reproduction`; :meth:`Reproduction.to_json`
is the document ``ehatrack reproduce --json`` prints (schema in docs/reproduce.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ehatrack import __version__
from ehatrack.design.api import DesignParams, design, design_all
from ehatrack.design.margins import loop_margins
from ehatrack.design.pid import PIDGains, ultimate_gain, ziegler_nichols
from ehatrack.design.sliding import band_occupancy, held_band, reaching_disturbance, sliding_analysis
from ehatrack.design.statefeedback import design_dsmc, design_lqr
from ehatrack.experiment.metrics import window_label
from ehatrack.experiment.plant_config import PlantConfig
from ehatrack.experiment.run import ExperimentResult, run_experiment
from ehatrack.experiment.trajectory import Trajectory, paper_trajectory
from ehatrack.jsonutil import to_plain
from ehatrack.model import paper
from ehatrack.model.discrete import DiscreteModel, as_model, paper_model
from ehatrack.model.integrating import integrating_model
from ehatrack.spec.controller_spec import ControllerSpec
from ehatrack.study.paper_identification import PaperIdentification, paper_identification
from ehatrack.study.paper_ranking import DesignCase, PaperRanking, compare_designs

__all__ = [
    "Reproduction",
    "reproduce",
    "table1",
    "inconsistencies",
    "findings",
    "run_status",
    "run_settings",
    "extension_designs",
    "sliding_report",
    "DESIGN_MODELS",
]

#: ``design_model`` choices: the model as given (eq. (10) as printed, or a model file) or its integrating version.
DESIGN_MODELS = ("integrating", "as-given")


def _poles(p) -> list:
    """Complex values as ``[re, im]`` pairs."""
    return to_plain(np.asarray(p, dtype=complex))


def table1(model: DiscreteModel, specs: dict[str, ControllerSpec], params: DesignParams) -> dict:
    """Design numbers: the paper's Table I beside what ehatrack computes.

    ``dsmc`` describes the DSMC that runs in the experiment; ``dsmc_table``
    evaluates the printed C, q, rho of Table I on the model.
    """
    ts = model.ts
    dsmc, lqr, pid = specs["DSMC"], specs["LQR"], specs["PID"]
    printed = design_dsmc(model, paper.DSMC_C, paper.DSMC_Q, paper.DSMC_RHO)
    lqr_fb = design_lqr(model, params.lqr_q, params.lqr_r)
    ku, tu = ultimate_gain(model)
    zn = ziegler_nichols(model, "classic")
    c_num, c_den = PIDGains(pid.kp, pid.ki, pid.kd, pid.alpha).polynomials()
    margins = loop_margins(np.polymul(c_num, model.num), np.polymul(c_den, model.den), ts)
    gm, pm = margins.gain_margin, margins.phase_margin_deg
    return {
        "dsmc": {
            "C": dsmc.c.tolist(),
            "q": dsmc.info["q"],
            "rho": dsmc.info["rho"],
            "K": dsmc.k.tolist(),
            "K_sw": dsmc.k_sw,
            "switching": dsmc.switching,
            "closed_loop_poles": _poles(dsmc.info["closed_loop_poles"]),
            "reaching_pole": dsmc.info["reaching_pole"],
            "quasi_sliding_band": dsmc.info["quasi_sliding_band"],
            "two_cycle_amplitude": dsmc.info["two_cycle_amplitude"],
            "max_disturbance_bound": dsmc.info["max_disturbance_bound"],
            "surface_from": params.dsmc_surface,
        },
        "dsmc_table": {
            "C": list(paper.DSMC_C),
            "q": paper.DSMC_Q,
            "rho": paper.DSMC_RHO,
            "K": printed.k.tolist(),
            "K_sw": printed.k_sw,
            "reaching_pole": printed.reaching_pole,
            "closed_loop_poles": _poles(printed.closed_loop_poles()),
            "max_abs_diff_to_paper_lqr_K": float(np.max(np.abs(printed.k - np.array(paper.LQR_K)))),
            "max_disturbance_bound": printed.max_disturbance_bound(),
        },
        "lqr": {
            "Q": lqr_fb.info["Q"],
            "R": lqr_fb.info["R"],
            "K": lqr.k.tolist(),
            "paper_K": list(paper.LQR_K),
            "max_abs_diff_to_paper": float(np.max(np.abs(lqr.k - np.array(paper.LQR_K)))),
            "closed_loop_poles": _poles(lqr.info["closed_loop_poles"]),
        },
        "pid": {
            "kp": pid.kp,
            "ki": pid.ki,
            "kd": pid.kd,
            "alpha": pid.alpha,
            "tuning": pid.info["tuning"],
            "gain_margin_db": float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else None,
            "phase_margin_deg": float(pm) if np.isfinite(pm) else None,
            "paper": {"kp": paper.PID_KP, "ki": paper.PID_KI, "kd": paper.PID_KD},
            "ziegler_nichols": {
                "Ku": ku,
                "Tu": tu,
                "kp": zn.kp,
                "ki": zn.ki,
                "kd": zn.kd,
                "alpha": zn.alpha,
                "rule": "classic",
            },
        },
        "zpetc": {
            "preview": int(dsmc.preview),
            "gain_compensation": dsmc.info["zpetc"]["gain_compensation"],
            "paper_gain_compensation": paper.EQ27_GAIN,
            "unacceptable_zeros": _poles(dsmc.info["zpetc"]["unacceptable_zeros"]),
            "acceptable_zeros": _poles(dsmc.info["zpetc"]["acceptable_zeros"]),
            "delay": dsmc.info["zpetc"]["delay"],
            "dsmc": {"b": dsmc.ff_b.tolist(), "a": dsmc.ff_a.tolist()},
            "lqr": {"b": lqr.ff_b.tolist(), "a": lqr.ff_a.tolist()},
        },
        "observer": {
            "kind": dsmc.observer_kind,
            "gain": dsmc.observer_gain.tolist(),
            "poles": _poles(dsmc.info["observer_poles"]),
            **dsmc.info["observer"],
        },
        "model": {
            "num": model.num.tolist(),
            "den": model.den.tolist(),
            "ts": ts,
            "zeros": _poles(model.zeros()),
            "poles": _poles(model.poles()),
        },
    }


def inconsistencies(model: DiscreteModel, t1: dict, metrics: dict | None = None) -> list[dict]:
    """Where the paper contradicts itself or its inputs, with the numbers.

    Each item has ``what``, ``paper`` (as printed), ``computed`` (from the
    stated inputs) and ``note``.
    """
    out = []
    printed = design_dsmc(model, paper.DSMC_C, paper.DSMC_Q, paper.DSMC_RHO)
    dcl = np.real(np.poly(printed.phi_cl))
    out.append(
        {
            "what": "eq. (22) closed-loop denominator D_cl(z)",
            "paper": list(paper.EQ22_DEN),
            "computed": dcl.tolist(),
            "note": "det(zI - Phi_cl) from Table I's C, q and eq. (10); the printed polynomial has poles "
            + np.array2string(np.roots(paper.EQ22_DEN), precision=4)
            + ", Table I's design has "
            + np.array2string(np.roots(dcl), precision=4)
            + ".",
        }
    )
    out.append(
        {
            "what": "eq. (25) numerator of the stable inverse",
            "paper": list(paper.EQ25_NUM),
            "computed": dcl.tolist(),
            "note": "eq. (25) says G_ff1 = D_cl / N_cl+, so its numerator should be D_cl(z^-1); the printed one is "
            "neither eq. (22)'s D_cl nor the computed one.",
        }
    )
    z_exact = float(np.max(np.abs(model.zeros())))
    out.append(
        {
            "what": "eq. (27) gain compensation 1/(1 - z_u)^2",
            "paper": paper.EQ27_GAIN,
            "computed": 1.0 / (1.0 - z_exact) ** 2,
            "note": f"the printed value comes from the rounded zero 11.654 (1/(1-11.654)^2 = "
            f"{1.0 / (1.0 - 11.654) ** 2:.6f}); eq. (10)'s zero is {z_exact:.4f}.",
        }
    )
    rm, win = {}, "the whole run"
    if metrics:
        first = next(iter(metrics.values()))
        win = window_label(first["rmse_window"])
        rm = {name: {"0-100 s": m.get("rmse_first_100s"), win: m["rmse"]} for name, m in metrics.items()}
    out.append(
        {
            "what": "RMSE window",
            "paper": "\u00a7V says RMSE 'for 100 seconds of tracking control'; Table III is titled '200 seconds'",
            "computed": rm,
            "note": f"both windows are computed; Table III here uses the run's window, {win}.",
        }
    )
    out.append(
        {
            "what": "damping ratio of eq. (5)",
            "paper": "xi = sqrt(4 beta_e M_t) (K_c + C_tp) / (2 A_p)",
            "computed": "xi = (K_c + C_tp) / (2 A_p) * sqrt(4 beta_e M_t / V_t)",
            "note": "deriving (5) from (2)-(4) gives V_t under the root; the printed form is not dimensionless.",
        }
    )
    return out


def findings(model: DiscreteModel, t1: dict) -> list[dict]:
    """What the paper does not say but its numbers show (not contradictions), computed on ``model``.

    Parameters
    ----------
    model : DiscreteModel
        The model the statement is about (eq. (10) for the paper's own numbers).
    t1 : dict
        :func:`table1` evaluated on ``model``.

    Returns
    -------
    list of dict
        Items with ``what``, ``paper``, ``computed`` and ``note``, like
        :func:`inconsistencies`.
    """
    printed = design_dsmc(model, paper.DSMC_C, paper.DSMC_Q, paper.DSMC_RHO)
    return [
        {
            "what": "Table I's DSMC gain is its LQR gain",
            "paper": list(paper.LQR_K),
            "computed": printed.k.tolist(),
            "note": f"on {model.name}, K_smc from Table I's C and q agrees with Table I's LQR K within "
            f"{t1['dsmc_table']['max_abs_diff_to_paper_lqr_K']:.1e}: the DSMC poles were placed where the LQR "
            f"put them (the paper says so only in words); an LQR with Q = I, R = {t1['lqr']['R']:g} reproduces "
            f"K to {t1['lqr']['max_abs_diff_to_paper']:.1e}.",
        }
    ]


def run_status(metrics: dict) -> str:
    """``"ok"``, or the run's quality status with why (``"diverged: ..."``): a diverging run is no fit.

    Parameters
    ----------
    metrics : dict
        :func:`~ehatrack.experiment.metrics.tracking_metrics` of the run (its
        ``quality`` and ``quality_detail``, :func:`~ehatrack.experiment.metrics.run_quality`).
    """
    q = metrics["quality"]
    return q if q == "ok" else f"{q}: {metrics['quality_detail']}"


def run_settings(model: DiscreteModel, params: DesignParams, plant_cfg: PlantConfig, traj: Trajectory, rmse_window,
                 run_names, sources: dict | None = None) -> dict:  # fmt: skip
    """What a run used, name -> value, for the report (config and model files, plant, laws, windows).

    Parameters
    ----------
    model, params, plant_cfg, traj, rmse_window
        The inputs of :func:`reproduce`.
    run_names : iterable of str
        Controllers run.
    sources : dict, optional
        Where inputs came from (e.g. ``{"config file": "exp.toml"}``); listed first.
    """
    out: dict = dict(sources or {})
    out["plant"] = plant_cfg.kind
    if plant_cfg.kind == "twin":
        out["twin parameters"] = plant_cfg.twin_params or "the shipped bench (`ehatrack twin params`)"
        if plant_cfg.overrides:
            out["twin overrides"] = ", ".join(f"{k} = {v:g}" for k, v in plant_cfg.overrides.items())
    else:
        out["dead band (V)"] = plant_cfg.deadband
        out["sensor noise (mm rms)"] = plant_cfg.noise_std
        out["quantisation (mm)"] = plant_cfg.quant
    out["sensor-noise seed"] = plant_cfg.seed
    out["design model"] = f"{model.name}: num {_vec(model.num)}, den {_vec(model.den)}, Ts {model.ts * 1e3:g} ms"
    law = params.switching
    if law == "boundary":
        law += f" (boundary layer {params.boundary:g})"
    elif law == "power":
        law += f" (exponent {params.exponent:g})"
    out["DSMC switching law"] = law
    out["DSMC surface"] = (
        "from the LQR's closed-loop poles" if params.dsmc_surface == "lqr" else f"as given: C = {_vec(params.dsmc_c)}"
    )
    out["DSMC rho_sw"] = params.dsmc_rho
    out["LQR weights"] = f"Q = {'I' if params.lqr_q is None else params.lqr_q}, R = {params.lqr_r:g}"
    out["feedforward"] = f"{params.feedforward}, zeros with |z| >= {params.zero_radius:g} inverted approximately"
    out["observer"] = (
        f"{params.observer}, input noise {params.input_noise:g} V, sensor noise {params.sensor_noise:g} mm"
        + (f", disturbance random walk {params.disturbance_noise:g} V/sample" if params.disturbance_noise else "")
    )
    out["PID"] = {"paper": "Table I gains", "given": "given gains"}.get(params.pid, f"Ziegler-Nichols ({params.pid})")
    lim = params.limits
    out["command limits (V)"] = f"[{lim.u_min:g}, {lim.u_max:g}]"
    out["trajectory"] = (
        f"{', '.join(f'{p:g}' for p in traj.points)} mm over {traj.duration:g} s"
        if traj.points
        else f"{traj.meta.get('source', 'custom')}, {traj.duration:g} s"
    )
    if "transition" in traj.meta:
        out["transition (s)"] = traj.meta["transition"]
    out["RMSE window (s)"] = f"[{rmse_window[0]:g}, {rmse_window[1]:g}]" if rmse_window else "the whole run"
    out["controllers run"] = ", ".join(run_names)
    out["ehatrack"] = __version__
    return out


def _vec(v) -> str:
    return "[" + ", ".join(f"{float(x):.5g}" for x in v) + "]"


@dataclass
class Reproduction:
    """Everything ``ehatrack reproduce`` computes."""

    model: DiscreteModel
    params: DesignParams
    specs: dict[str, ControllerSpec]
    table1: dict
    experiment: ExperimentResult
    inconsistencies: list[dict]
    plant_cfg: PlantConfig
    notes: list[str] = field(default_factory=list)
    findings: list[dict] = field(default_factory=list)
    settings: dict = field(default_factory=dict)
    status: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    #: The paper's identification step on the twin (None when skipped).
    identification: PaperIdentification | None = None
    #: Both design models' runs, rankings and reasons (None when the controllers came from spec files).
    ranking: PaperRanking | None = None
    #: DSMC name -> ``{"design": ..., "run": ...}``: whether it slides (:mod:`ehatrack.design.sliding`).
    sliding: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        """The JSON document (docs/reproduce.md documents the schema)."""
        exp = self.experiment
        results = {}
        for name, m in exp.metrics.items():
            results[name] = {
                k: m[k]
                for k in (
                    "rmse",
                    "sse",
                    "max_error",
                    "max_error_true",
                    "control_tv",
                    "rmse_true",
                    "rmse_window",
                    "u_rms",
                    "saturated_fraction",
                    "hold_ripple",
                    "quality",
                )
            }
            for k, v in m.items():
                if k.startswith("rmse_") and k not in results[name]:
                    results[name][k] = v
            results[name]["status"] = self.status.get(name, "ok")
        traj = exp.trajectory
        return {
            "ehatrack_version": __version__,
            "plant": exp.plant,
            "model": self.table1["model"],
            "design": {k: v for k, v in self.table1.items() if k != "model"},
            "trajectory": {
                "points": list(traj.points),
                "ts": traj.ts,
                "duration": traj.duration,
                "samples": int(traj.r.size),
                "hold_windows": [list(w) for w in traj.hold_windows],
                **{k: v for k, v in traj.meta.items()},
            },
            "results": results,
            "paper": {
                "table2_points": list(paper.TABLE2_POINTS),
                "table2": {k: list(v) for k, v in paper.TABLE2.items()},
                "table3": dict(paper.TABLE3),
                "fit_percent": paper.FIT_PERCENT,
                "fpe": paper.FPE,
            },
            "identification": self.identification.to_dict() if self.identification is not None else None,
            "ranking": self.ranking.to_dict() if self.ranking is not None else None,
            "sliding": self.sliding,
            "inconsistencies": self.inconsistencies,
            "findings": self.findings,
            "settings": self.settings,
            "warnings": self.warnings,
            "notes": self.notes,
        }


#: Disturbance-estimate random walk (V per sample) of the offset-free extensions.
EXTENSION_DISTURBANCE_NOISE = 0.01


def extension_designs(model, params: DesignParams) -> dict[str, ControllerSpec]:
    """DSMC and LQR with a disturbance-estimating observer (offset-free; not in the paper)."""
    from dataclasses import replace

    dn = params.disturbance_noise or EXTENSION_DISTURBANCE_NOISE
    dob = replace(params, disturbance_noise=dn)
    out = {}
    for name in ("DSMC", "LQR"):
        spec = design(model, name.lower(), dob, f"{name}+DOB")
        out[spec.name] = replace(spec, info={**spec.info, "extension": True})
    return out


def reproduce(
    model=None,
    params: DesignParams | None = None,
    plant_cfg: PlantConfig | None = None,
    traj: Trajectory | None = None,
    specs: dict[str, ControllerSpec] | None = None,
    rmse_window: tuple[float, float] | None = None,
    progress: bool = True,
    extensions: bool = True,
    sources: dict | None = None,
    identification: bool = True,
    design_model: str = "integrating",
) -> Reproduction:
    """Design (unless ``specs`` are given), run the experiment, collect every number.

    Parameters
    ----------
    model : DiscreteModel, optional
        Design model; eq. (10) by default.
    params : DesignParams, optional
        Design choices; the paper's by default.
    plant_cfg : PlantConfig, optional
        Plant to run on.
    traj : Trajectory, optional
        Reference; the paper's 200 s, nine-point trajectory by default.
    specs : dict, optional
        Controllers to run instead of designing them (name -> spec).
    rmse_window : tuple, optional
        RMSE window, s (default the whole run).
    extensions : bool
        Also run ``DSMC+DOB`` and ``LQR+DOB``: the same designs with an
        observer that estimates and cancels a constant input disturbance.
    sources : dict, optional
        Where the inputs came from (``{"config file": ..., "model file": ...}``),
        recorded in the settings.
    identification : bool
        Also reproduce the paper's identification step on the twin
        (:func:`~ehatrack.study.paper_identification.paper_identification`;
        about 4 s of CPU with its figure): the twin of ``plant_cfg`` when it is one, else the
        shipped twin.
    """
    given = paper_model() if model is None else as_model(model)
    if design_model not in DESIGN_MODELS:
        raise ValueError(f"design_model must be one of {DESIGN_MODELS}, got {design_model!r}")
    params = params or DesignParams()
    plant_cfg = plant_cfg or PlantConfig()
    traj = traj or paper_trajectory(given.ts)
    integ = integrating_model(given)
    eq10 = paper_model()
    printed = given.order == eq10.order and np.allclose(given.num, eq10.num) and np.allclose(given.den, eq10.den)
    models = [("as-given", f"{given.name} as printed" if printed else f"{given.name} as given", given)]
    if integ is not None:
        models.append(("integrating", f"{given.name} with its integrator at 1", integ.model))
    primary = design_model if any(k == design_model for k, _, _ in models) else "as-given"
    model = dict((k, m) for k, _, m in models)[primary]
    extra = {"first_100s": (0.0, 100.0)} if traj.duration > 100.0 else {}
    notes = []
    cases, runs = [], {}
    for key, label, m in models if not specs else [(primary, "", model)]:
        designed = design_all(m, params)
        run_specs = dict(specs) if specs else dict(designed)
        if extensions and not specs and params.disturbance_noise == 0:
            run_specs.update(extension_designs(m, params))
        exp = run_experiment(run_specs, plant_cfg, traj, rmse_window=rmse_window, extra_windows=extra,
                             progress=progress)  # fmt: skip
        runs[key] = (designed, run_specs, exp)
        cases.append(DesignCase(key, label, m, exp.metrics, run_specs, list(traj.points)))
    designed, run_specs, exp = runs[primary]
    ranking = None
    if not specs:
        ranking = compare_designs(cases, primary, integ.derivation() if integ is not None else "")
    if integ is None and not specs:
        notes.append(
            f"{given.name} has no real pole within 0.01 of 1 other than at 1 itself: it was designed on as given, "
            "with no integrating version beside it"
        )
    elif integ is not None and design_model == "integrating" and not specs:
        notes.append(f"the design model of Tables I-III and the figures: {integ.derivation()}")
    t1 = table1(model, designed, params)
    # The paper's contradictions are about its own inputs: always evaluate them on eq. (10).
    same = model.order == eq10.order and np.allclose(model.num, eq10.num) and np.allclose(model.den, eq10.den)
    t1_paper = t1 if same else table1(eq10, design_all(eq10, params), params)
    if not same:
        notes.append(
            f"designs, Table I's ehatrack column and the runs use the model {model.name!r}; the paper's "
            "contradictions and findings are about its own numbers and are evaluated on eq. (10)"
        )
    ident = None
    if identification:
        twin_params = _twin_params(plant_cfg)
        if abs(twin_params.sample_time_s - paper.BENCH["ts"]) > 1e-12:
            notes.append(
                f"the paper's identification step was not reproduced: the twin samples at "
                f"{twin_params.sample_time_s:g} s, eq. (10) at {paper.BENCH['ts']:g} s"
            )
        else:
            ident = paper_identification(twin_params, progress=progress)
    else:
        notes.append("the paper's identification step was not reproduced (--no-identification)")
    status = {n: run_status(exp.metrics[n]) for n in exp.runs}
    warnings = [f"{n}: {st}; its RMSE and errors describe a failed run, not tracking" for n, st in status.items()
                if st != "ok"]  # fmt: skip
    return Reproduction(
        model,
        params,
        run_specs,
        t1,
        exp,
        inconsistencies(eq10, t1_paper, exp.metrics),
        plant_cfg,
        notes,
        findings(eq10, t1_paper),
        run_settings(model, params, plant_cfg, traj, rmse_window, list(run_specs), sources),
        status,
        warnings,
        ident,
        ranking,
        sliding_report(run_specs, exp, traj),
    )


def sliding_report(specs: dict, exp: ExperimentResult, traj: Trajectory) -> dict:
    """Per DSMC run: does the design slide against its model's uncertainty, and how much of the run was in the band.

    Parameters
    ----------
    specs : dict
        Controller name -> spec (the DSMCs are those with a switching law).
    exp : ExperimentResult
        Their runs.
    traj : Trajectory
        The reference (its largest set point enters the model's uncertainty).

    Returns
    -------
    dict
        Name -> ``{"design": SlidingAnalysis.to_dict(), "run": {inside_design_band,
        inside_reachable_band, inside_boundary_layer, measured_disturbance_p99,
        band_for_measured_disturbance, text}}``; fractions over the metric window.
    """
    out = {}
    peak = float(np.max(np.abs(traj.r))) if traj.r.size else 0.0
    for name, spec in specs.items():
        if spec.kind != "state" or spec.switching == "none" or "q" not in (spec.info or {}) or name not in exp.runs:
            continue
        a = sliding_analysis(spec, max_position_mm=peak)
        res = exp.runs[name]
        win = tuple(exp.metrics[name]["rmse_window"])
        inside = band_occupancy(res.s, a.design_band, res.time, win)
        reach = band_occupancy(res.s, a.band, res.time, win) if np.isfinite(a.band) else float("nan")
        d = reaching_disturbance(res.s, spec)
        d_meas = float(np.percentile(np.abs(d), 99)) if d.size else float("nan")
        lam = 1.0 - float(spec.info["q"]) * spec.ts
        run = {
            "window": list(win),
            "inside_design_band": inside,
            "inside_reachable_band": reach,
            "measured_disturbance_p99": d_meas,
            "band_for_measured_disturbance": held_band(spec.switching, a.design_band, lam, d_meas, a.boundary),
        }
        text = (
            f"{100 * inside:.1f} % of the samples inside the designed band |s| <= {a.design_band:.3g}, "
            f"{100 * reach:.1f} % inside the band the design can hold (|s| <= {a.band:.3g}); the reaching law met a "
            f"disturbance of {d_meas:.3g} per sample (99th percentile), for which it can hold "
            f"|s| <= {run['band_for_measured_disturbance']:.3g}"
        )
        if spec.switching == "boundary":
            layer = band_occupancy(res.s, spec.boundary, res.time, win)
            run["inside_boundary_layer"] = layer
            text += (
                f"; {100 * layer:.1f} % inside the boundary layer |s| <= {spec.boundary:.3g}, where the law is "
                "linear" + (" (the whole run: a linear state feedback, not a sliding mode)" if layer >= 0.999 else "")
            )
        run["text"] = text
        out[name] = {"design": a.to_dict(), "run": run}
    return out


def _twin_params(plant_cfg: PlantConfig):
    """The twin the identification runs on: the run's twin, or the shipped bench for a linear run."""
    from ehatrack.twin import default_params, load_params

    if plant_cfg.kind != "twin":
        return default_params()
    params = load_params(plant_cfg.twin_params) if plant_cfg.twin_params else default_params()
    return params.replace(**plant_cfg.overrides) if plant_cfg.overrides else params
