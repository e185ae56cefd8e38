"""The paper's bench reconstructed: a twin on which Table I's controllers give Tables II and III.

The paper reports what its three controllers did on its bench (Table II:
steady-state error per set-point, Table III: RMSE over the run) but not the
bench's imperfections: valve overlap, friction, load, sensor noise, valve
dynamics.  This study asks whether a *plausible* bench explains those tables:
the twin's uncertain parameters are fitted, within ranges a real bench of this
kind can have (:data:`PLAUSIBLE`), so that the controllers designed as
``ehatrack reproduce`` designs them, run on the paper's trajectory, give the
published numbers.  The fit is the twin fit's engine
(:func:`ehatrack.twin.fit.fit_table`) with the tables as its target.

The bench must also remain the one eq. (10) was identified on: its sampled
small-signal response at mid-stroke is held within the calibration's
acceptance of eq. (10) (1 dB, 5 deg; :func:`consistency_residual`) over
:data:`CONSISTENCY_BAND_HZ`, so that valve dynamics, delay and flow gain
cannot buy a table entry with a bench eq. (10) does not describe.

The result is shipped as a twin file (``ehatrack twin params --bench paper``,
``data/twin_paper_bench.toml``) with the table it gives beside it
(``data/twin_paper_bench.json``); :func:`write_report` writes the markdown and
HTML report with the figure comparing the paper and the reconstruction per entry.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ehatrack.design.api import DesignParams, design_all
from ehatrack.errors import EhatrackError
from ehatrack.experiment.plant_config import PlantConfig
from ehatrack.experiment.run import run_experiment
from ehatrack.experiment.trajectory import Trajectory, paper_trajectory
from ehatrack.model import paper
from ehatrack.model.discrete import DiscreteModel, paper_model
from ehatrack.spec.controller_spec import ControllerSpec
from ehatrack.twin.calibrate import BAND_HZ, compare, response_residual
from ehatrack.twin.fit import TableEntry, TableFit, fit_table
from ehatrack.twin.params import SCHEMA, TwinParams, default_params, load_params

__all__ = [
    "Range",
    "PLAUSIBLE",
    "DEFAULT_FREE",
    "DESIGNS",
    "DEFAULT_DESIGN",
    "design_model",
    "CONTROLLERS",
    "TABLE2_SCALE_MM",
    "TABLE3_SCALE",
    "GOAL",
    "LOSS",
    "LOSS_SCALE",
    "table2_scales",
    "CONSISTENCY_BAND_HZ",
    "CONSISTENCY_WEIGHT",
    "consistency_residual",
    "paper_entries",
    "bench_designs",
    "bench_table",
    "bench_metrics",
    "RUN_METRICS",
    "pid_gain_margin_db",
    "PaperBench",
    "reconstruct",
    "shipped_params",
    "shipped_table",
    "SHIPPED_TOML",
    "SHIPPED_JSON",
]


@dataclass(frozen=True)
class Range:
    """Plausible range of a bench parameter (file units) and why."""

    low: float
    high: float
    why: str


#: What a real bench of the paper's kind can have (63/30/300 mm cylinder, Rexroth 4WREE6
#: proportional valve rated 32 L/min at 10 bar, 80 bar supply, draw-wire sensor, NI DAQ at 5 ms).
PLAUSIBLE: dict[str, Range] = {
    "overlap": Range(0.0, 0.15, "proportional spools are lapped positively: 0-15 % of the stroke (0-1.5 V)"),
    "coulomb_n": Range(50.0, 1500.0, "seal friction of a 63 mm cylinder, 0.2-6 % of its 25 kN force"),
    "viscous_n_s_m": Range(200.0, 5000.0, "seals and oil shear: a few hundred to a few thousand N s/m"),
    "force_n": Range(-2000.0, 2000.0, "a horizontal bench: fixture, cable and hose forces within 2 kN"),
    "noise_mm": Range(
        0.005,
        0.3,
        "draw-wire sensor on an analog line beside valve amplifiers: up to 0.1 % of its 300 mm "
        "(10 mV rms of 10 V); DESIGN.md quotes 0.02-0.1 mm",
    ),
    "null_leakage_m3_s_pa": Range(0.0, 5e-13, "valve leakage at null up to about 0.1 L/min per edge at 40 bar"),
    "natural_frequency_rad_s": Range(100.0, 600.0, "the spool of a 6-size proportional valve: 16-95 Hz"),
    "damping": Range(0.2, 1.2, "a position-controlled spool, neither ringing nor sluggish"),
    "rated_flow_l_min": Range(20.0, 50.0, "the 4WREE6's 32 L/min nominal flow within its tolerance"),
    "delay_s": Range(0.0, 0.005, "from the sample instant to the valve: at most one sample"),
    "mass_kg": Range(10.0, 150.0, "piston and rod (about 8 kg) plus a fixture"),
    "bulk_modulus_mpa": Range(300.0, 1600.0, "oil with hoses and some air"),
    "supply_bar": Range(70.0, 90.0, "the paper's 80 bar within a pressure relief's setting"),
}
#: Freed unless the caller names others: what the tables depend on (the rest stays as shipped).
DEFAULT_FREE = (
    "overlap",
    "coulomb_n",
    "force_n",
    "noise_mm",
    "null_leakage_m3_s_pa",
    "natural_frequency_rad_s",
    "damping",
    "rated_flow_l_min",
    "delay_s",
    "mass_kg",
)
#: The paper's controllers, in its order.
CONTROLLERS = ("DSMC", "LQR", "PID")
#: Residual unit of a Table II entry, mm: None takes each controller's own column, the RMS of its
#: nine published errors (DSMC 0.022, LQR 0.248, PID 0.426 mm).  The per-point signs of a column
#: scatter around zero, so a bench is asked to give errors of the size the paper measured, each
#: entry within that size of its value, and no column outweighs another.
TABLE2_SCALE_MM: float | None = None
#: Residual unit of a Table III entry, a fraction of the published RMSE.
TABLE3_SCALE = 0.05
#: The goal: every Table III RMSE within this fraction of the paper's.
GOAL = 0.15
#: The search's loss: soft L1, linear beyond the goal (GOAL / TABLE3_SCALE residual units), so that an entry
#: no plausible bench explains pulls less on the others.  Measured on the paper's tables (the report's
#: numbers): plain least squares let the PID's RMSE, which no bench within eq. (10)'s acceptance gives, drag
#: the sensor noise up and DSMC to +30 %; Cauchy gave up LQR with PID (-50 %); soft L1 keeps DSMC and LQR
#: within the goal.
LOSS = "soft_l1"
LOSS_SCALE = GOAL / TABLE3_SCALE
#: Band where the bench's response is held to eq. (10)'s, Hz: the calibration's acceptance band, from where a
#: physical (integrating) bench can match eq. (10)'s unstable pole within 5 deg (DESIGN.md).  (The calibrated
#: twin itself is 9 deg off at 30 Hz, so the band stops at the calibration's 20 Hz.)
CONSISTENCY_BAND_HZ = (0.6, BAND_HZ[1])
#: Residual per unit of a frequency's excess beyond the acceptance (1 dB of gain, 5 deg of phase): 3 makes
#: an excess of 1/3 dB at one frequency cost as much as a table entry off by its residual unit.
CONSISTENCY_WEIGHT = 3.0

SHIPPED_TOML = "twin_paper_bench.toml"
SHIPPED_JSON = "twin_paper_bench.json"


def table2_scales(table2_scale_mm: float | None = TABLE2_SCALE_MM) -> dict[str, float]:
    """Residual unit of each controller's Table II entries, mm (see :data:`TABLE2_SCALE_MM`)."""
    if table2_scale_mm is not None:
        return {c: float(table2_scale_mm) for c in CONTROLLERS}
    return {c: float(np.sqrt(np.mean(np.square(paper.TABLE2[c])))) for c in CONTROLLERS}


def paper_entries(
    table2_scale_mm: float | None = TABLE2_SCALE_MM, table3_scale: float = TABLE3_SCALE
) -> list[TableEntry]:
    """The 30 published numbers: Table III's RMSEs, then Table II's steady-state errors per point.

    Parameters
    ----------
    table2_scale_mm : float or None
        Residual unit of a steady-state error, mm; None: each column's RMS.
    table3_scale : float
        Residual unit of an RMSE, as a fraction of the published value.
    """
    if not ((table2_scale_mm is None or table2_scale_mm > 0) and table3_scale > 0):
        raise EhatrackError("the residual scales of the tables must be positive")
    s2 = table2_scales(table2_scale_mm)
    out = [
        TableEntry(f"III/{c}", paper.TABLE3[c], table3_scale * paper.TABLE3[c], f"{c} RMSE", "Table III")
        for c in CONTROLLERS
    ]
    for c in CONTROLLERS:
        for i, (pt, v) in enumerate(zip(paper.TABLE2_POINTS, paper.TABLE2[c], strict=True)):
            out.append(
                TableEntry(
                    f"II/{c}/{i + 1}", v, s2[c], f"{c} steady-state error, point {i + 1} ({pt:g} mm)", "Table II"
                )
            )
    return out


#: Design models: eq. (10) as printed (Table I's), or eq. (10) with its pole at 1.0018 put at 1.
DESIGNS = ("integrating", "eq10")
#: The design of the shipped paper bench and the study's default.
DEFAULT_DESIGN = "integrating"


def design_model(which: str = DEFAULT_DESIGN) -> DiscreteModel:
    """Eq. (10) as printed (``"eq10"``), or its integrating version (``"integrating"``).

    The integrating version is :func:`~ehatrack.model.integrating.integrating_model`'s: the pole at
    1.0018 moved to exactly 1, numerator and other poles kept (the cylinder integrates; 1.0018 is an
    identification error).  Designed on it, DSMC and LQR carry no set-point-proportional
    steady-state error on an integrating bench.
    """
    from ehatrack.model.integrating import integrating_model

    m = paper_model()
    if which == "eq10":
        return m
    if which != "integrating":
        raise EhatrackError(f"design model must be one of {', '.join(DESIGNS)}, got {which!r}")
    integ = integrating_model(m)
    assert integ is not None  # eq. (10) has its pole at 1.0018
    return integ.model


def bench_designs(model: DiscreteModel | None = None, params: DesignParams | None = None) -> dict[str, ControllerSpec]:
    """The paper's three controllers as ``ehatrack reproduce`` designs them (on eq. (10) by default)."""
    specs = design_all(paper_model() if model is None else model, params or DesignParams())
    return {c: specs[c] for c in CONTROLLERS}


def bench_table(params: TwinParams, specs: Mapping[str, ControllerSpec], traj: Trajectory) -> dict[str, float]:
    """Run the controllers on the twin ``params`` (noise seed: its ``[sensor] seed``) and read off the tables.

    Returns
    -------
    dict
        ``"III/<controller>"``: RMSE of the measured position over the run, mm;
        ``"II/<controller>/<i>"``: steady-state error of point ``i`` (1-based), mm.
        NaN where a run left the stroke or diverged.
    """
    out: dict[str, float] = {}
    for name, m in bench_metrics(params, specs, traj).items():
        out[f"III/{name}"] = float(m["rmse"])
        for i, v in enumerate(m["sse"]):
            out[f"II/{name}/{i + 1}"] = float(v)
    return out


#: Metrics of each run kept for the report (those of :func:`~ehatrack.experiment.metrics.tracking_metrics`).
RUN_METRICS = ("rmse", "rmse_true", "sse", "max_error", "max_error_true", "control_tv")


def bench_metrics(params: TwinParams, specs: Mapping[str, ControllerSpec], traj: Trajectory) -> dict[str, dict]:
    """The runs of :func:`bench_table`: controller -> its :data:`RUN_METRICS`.

    Parameters
    ----------
    params : TwinParams
        The bench (its ``[sensor] seed`` seeds the noise).
    specs : mapping
        Controller name -> spec.
    traj : Trajectory
        The reference.
    """
    cfg = PlantConfig(kind="twin", overrides=_as_overrides(params), seed=params.seed)
    exp = run_experiment(dict(specs), cfg, traj, progress=False)
    return {name: {k: m[k] for k in RUN_METRICS} for name, m in exp.metrics.items()}


def _as_overrides(params: TwinParams) -> dict:
    return {name: getattr(params, name) for name in SCHEMA}


def consistency_residual(params: TwinParams, reference: DiscreteModel | None = None, n_freq: int = 40) -> Callable:
    """How far a twin's small-signal response leaves the calibration's acceptance of eq. (10), as a function.

    Per frequency of :data:`CONSISTENCY_BAND_HZ` (log-spaced), the calibration's residual
    (:func:`~ehatrack.twin.calibrate.response_residual`: gain error in dB, phase error in units of
    5 deg) beyond 1, times :data:`CONSISTENCY_WEIGHT`: zero inside the acceptance, and a bench 1.33 dB
    off at one frequency costs as much as one table entry off by its residual unit.

    Parameters
    ----------
    params : TwinParams
        Any twin with the reference's sample time (fixes the sample time only).
    reference : DiscreteModel, optional
        Eq. (10) if None.
    n_freq : int
        Frequencies.
    """
    base = compare(params, reference, n_freq, CONSISTENCY_BAND_HZ)
    freq, ref = base.freq_hz, base.reference

    def excess(p: TwinParams) -> np.ndarray:
        r = response_residual(p, freq, ref)
        return CONSISTENCY_WEIGHT * np.sign(r) * np.maximum(np.abs(r) - 1.0, 0.0)

    return excess


@dataclass
class PaperBench:
    """Outcome of :func:`reconstruct`.

    Attributes
    ----------
    table : TableFit
        The fit: entries, fitted parameters, screened points and starts.
    params : TwinParams
        The reconstructed bench.
    start : TwinParams
        Where the fit started (and the fixed parameters).
    design_model : DiscreteModel
        The model the controllers were designed on.
    consistency : dict
        Max gain (dB) and phase (deg) error of the reconstructed bench's
        small-signal response against eq. (10) over the calibration's
        acceptance band, and whether within 1 dB / 5 deg.
    settings : dict
        What the run used.
    other_designs : dict
        The same bench with the controllers designed on the other models of
        :data:`DESIGNS`: name -> ``{"model": label, "table": {key: value}}``.
    runs : dict
        The three runs on the reconstructed bench: controller -> :data:`RUN_METRICS`.
    """

    table: TableFit
    params: TwinParams
    start: TwinParams
    design_model: DiscreteModel
    consistency: dict
    settings: dict = field(default_factory=dict)
    other_designs: dict = field(default_factory=dict)
    runs: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Plain numbers (the shipped JSON's content)."""
        return {
            "design_model": {
                "name": self.design_model.name,
                "num": self.design_model.num.tolist(),
                "den": self.design_model.den.tolist(),
                "ts": self.design_model.ts,
            },
            "fit": self.table.to_dict(),
            "plausible_ranges": {
                k: {"low": v[0], "high": v[1], "why": PLAUSIBLE[k].why if k in PLAUSIBLE else ""}
                for k, v in self.table.bounds.items()
            },
            "eq10_consistency": self.consistency,
            "other_designs": self.other_designs,
            "runs": self.runs,
            "settings": self.settings,
        }


def pid_gain_margin_db(pid: ControllerSpec, params: TwinParams | None = None) -> float:
    """Gain margin (dB) of a PID spec on the twin's small-signal model at mid-stroke, or on eq. (10) if None.

    How close Table I's PID is to oscillating on a bench: its sensor-noise amplification and its
    limit cycles follow from it.
    """
    import control

    from ehatrack.design.pid import PIDGains
    from ehatrack.twin.linearize import linearize

    c = PIDGains(pid.kp, pid.ki, pid.kd, pid.alpha).tf(pid.ts)
    if params is None:
        plant = paper_model().tf()
    else:
        lin = linearize(params)
        plant = control.ss(lin.a, lin.b, lin.c, 0.0, lin.ts)
    gm = control.margin(c * plant)[0]
    return float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else float("nan")


def _consistency(params: TwinParams, pid: ControllerSpec) -> dict:
    c = compare(params, None, 60, CONSISTENCY_BAND_HZ)
    return {
        "band_hz": list(CONSISTENCY_BAND_HZ),
        "max_gain_error_db": c.max_gain_error_db,
        "max_phase_error_deg": c.max_phase_error_deg,
        "within_1db_5deg": c.within(),
        "within_from_hz": c.within_from_hz(),
        "pid_gain_margin_db": pid_gain_margin_db(pid, params),
        "pid_gain_margin_db_eq10": pid_gain_margin_db(pid, None),
    }


def reconstruct(
    design: DiscreteModel | str = DEFAULT_DESIGN,
    free: Sequence[str] = DEFAULT_FREE,
    start: TwinParams | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    traj: Trajectory | None = None,
    screen: int = 160,
    refine: int = 4,
    max_evaluations: int = 1600,
    consistency: bool = True,
    table2_scale_mm: float | None = TABLE2_SCALE_MM,
    table3_scale: float = TABLE3_SCALE,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
    loss: str = LOSS,
    loss_scale: float = LOSS_SCALE,
) -> PaperBench:
    """Fit the twin's uncertain parameters to the paper's Tables II and III.

    Parameters
    ----------
    design : DiscreteModel or str
        The model the three controllers are designed on, or its name in
        :data:`DESIGNS` (see :func:`design_model`).
    free : sequence of str
        Parameters fitted (:data:`DEFAULT_FREE`).
    start : TwinParams, optional
        Start and fixed values (the shipped twin by default).
    bounds : mapping, optional
        Search range per free parameter (default :data:`PLAUSIBLE`).
    traj : Trajectory, optional
        The reference (the paper's 200 s trajectory by default).
    screen, refine : int
        Latin-hypercube points screened and best of them refined (see
        :func:`~ehatrack.twin.fit.fit_table`).
    max_evaluations : int
        Evaluations (three 200 s runs each) of the least-squares searches.
    consistency : bool
        Hold the bench's small-signal response to eq. (10) (see the module notes).
    table2_scale_mm, table3_scale : float
        Residual units of the entries (see :func:`paper_entries`).
    seed : int
        Seed of the screen.
    progress : callable, optional
        Called with the number of evaluations so far.
    loss, loss_scale : optional
        The search's loss and its scale in residual units (see :data:`LOSS`).
    """
    model = design_model(design) if isinstance(design, str) else design
    start = default_params() if start is None else start
    traj = traj or paper_trajectory(model.ts)
    free = list(free)
    box: dict[str, tuple[float, float]] = {}
    for n in free:
        if bounds is not None and n in bounds:
            lo, hi = bounds[n]
            box[n] = (float(lo), float(hi))
        elif n in PLAUSIBLE:
            box[n] = (PLAUSIBLE[n].low, PLAUSIBLE[n].high)
    specs = bench_designs(model)
    entries = paper_entries(table2_scale_mm, table3_scale)
    extra = consistency_residual(start) if consistency else None

    def evaluate(p: TwinParams) -> dict:
        return bench_table(p, specs, traj)

    fit = fit_table(
        entries,
        evaluate,
        start,
        free,
        bounds=box,
        extra=extra,
        screen=screen,
        refine=refine,
        max_evaluations=max_evaluations,
        seed=seed,
        progress=progress,
        loss=loss,
        f_scale=loss_scale,
    )
    others = {}
    for name in DESIGNS:
        other = design_model(name)
        if not (other.order == model.order and np.allclose(other.den, model.den) and np.allclose(other.num, model.num)):
            others[name] = {"model": other.name, "table": bench_table(fit.fit.params, bench_designs(other), traj)}
    settings = {
        "design model": model.name,
        "free parameters": ", ".join(free),
        "screened points": screen,
        "refined starts": refine,
        "eq. (10) consistency": (
            f"within 1 dB, 5 deg over {CONSISTENCY_BAND_HZ[0]:g}-{CONSISTENCY_BAND_HZ[1]:g} Hz "
            f"(beyond it, weight {CONSISTENCY_WEIGHT:g} per unit of excess)"
            if consistency
            else "off"
        ),
        "Table II residual unit": ", ".join(f"{c} {v:.3g} mm" for c, v in table2_scales(table2_scale_mm).items())
        + (" (each column's RMS)" if table2_scale_mm is None else ""),
        "Table III residual unit": f"{100 * table3_scale:g} % of the published RMSE",
        "loss": f"{loss}, scale {loss_scale:g} residual units",
        "trajectory": f"{', '.join(f'{p:g}' for p in traj.points)} mm over {traj.duration:g} s",
        "sensor-noise seed": start.seed,
    }
    return PaperBench(fit, fit.fit.params, start, model, _consistency(fit.fit.params, specs["PID"]), settings, others,
                      bench_metrics(fit.fit.params, specs, traj))  # fmt: skip


def _data_file(name: str) -> Path:
    return Path(str(resources.files("ehatrack") / "data" / name))


def shipped_params() -> TwinParams:
    """The reconstructed paper bench shipped with the package (``data/twin_paper_bench.toml``)."""
    return load_params(_data_file(SHIPPED_TOML))


def shipped_table() -> dict:
    """What the shipped paper bench was fitted to give: the fit's JSON (``data/twin_paper_bench.json``)."""
    from ehatrack.readfile import read_text

    path = _data_file(SHIPPED_JSON)
    try:
        return json.loads(read_text(path, "paper-bench table", 1 << 22))
    except ValueError as exc:
        raise EhatrackError(f"{path.name}: not a paper-bench table ({exc})") from None
