"""The paper's controller set, designed from a model, as ControllerSpecs.

* LQR-2DOF: discrete LQR (``Q = I``, ``R = 27.8`` reproduces Table I's K) and
  the ZPETC of its loop.
* DSMC-2DOF: the paper's way by default — the sliding surface C and rate q
  that give the LQR's closed-loop poles, ``rho_sw = 200``; or Table I's
  printed C, q as given; plus the ZPETC of its loop.
* PID: Table I gains as printed, or Ziegler-Nichols from the model.

Every state-feedback controller gets an observer (Kalman current estimator
by default) since the canonical state is not measured.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ehatrack.model import paper
from ehatrack.errors import EhatrackError
from ehatrack.model.discrete import as_model, paper_model
from ehatrack.design.observer import Observer, design_deadbeat, design_kalman
from ehatrack.design.pid import PAPER_PID, PIDGains, ziegler_nichols
from ehatrack.spec.controller_spec import ControllerSpec, Limits
from ehatrack.design.statefeedback import StateFeedback, design_dsmc, design_lqr, surface_from_gain
from ehatrack.design.feedforward import Feedforward, design_feedforward

__all__ = ["DesignParams", "state_feedback_spec", "pid_spec", "design_all", "paper_designs",
           "design_observer"]


@dataclass(frozen=True)
class DesignParams:
    """Design choices for the three controllers (defaults: the paper's).

    Attributes
    ----------
    lqr_q : list or None
        LQR state weight (identity if None).
    lqr_r : float
        LQR input weight.
    dsmc_surface : str
        ``"lqr"`` (C and q from the LQR's poles, the paper's method) or
        ``"table"`` (``dsmc_c`` and ``dsmc_q`` as given).
    dsmc_c : tuple
        Sliding surface for ``"table"``.
    dsmc_q : float
        Reaching-law rate for ``"table"``, 1/s.
    dsmc_rho : float
        Switching amplitude rho_sw.
    switching : str
        ``"sign"`` (the paper), ``"boundary"`` or ``"power"`` (power-rate reaching law).
    boundary : float
        Boundary-layer width for ``"boundary"``.
    exponent : float
        Power-rate exponent in (0, 1) for ``"power"``.
    feedforward : str
        ``"zpetc"`` (the paper), ``"zmetc"`` or ``"npz-ignore"`` (see :mod:`ehatrack.design.feedforward`).
    zero_radius : float
        ZPETC: zeros with ``|z| >= zero_radius`` are not inverted.
    observer : str
        ``"kalman"`` or ``"deadbeat"``.
    input_noise, sensor_noise : float
        Kalman design noise levels, V and mm.
    disturbance_noise : float
        If > 0 the Kalman observer also estimates a constant input
        disturbance (random walk, V per sample) that the law cancels:
        offset-free tracking despite model error (not in the paper).
    pid : str
        ``"paper"`` (Table I gains) or a Ziegler-Nichols rule name.
    pid_gains : PIDGains or None
        Explicit PID gains (override ``pid``).
    limits : Limits
        Safety limits of every controller.
    """

    lqr_q: list | None = None
    lqr_r: float = 27.8
    dsmc_surface: str = "lqr"
    dsmc_c: tuple = paper.DSMC_C
    dsmc_q: float = paper.DSMC_Q
    dsmc_rho: float = paper.DSMC_RHO
    switching: str = "sign"
    boundary: float = 0.0
    exponent: float = 0.5
    feedforward: str = "zpetc"
    zero_radius: float = 1.0
    observer: str = "kalman"
    input_noise: float = 0.05
    sensor_noise: float = 0.05
    disturbance_noise: float = 0.0
    pid: str = "paper"
    pid_gains: PIDGains | None = None
    limits: Limits = field(default_factory=Limits)


def design_observer(model, params: DesignParams) -> Observer:
    """The observer ``params`` asks for."""
    if params.observer == "kalman":
        return design_kalman(model, params.input_noise, params.sensor_noise, params.disturbance_noise)
    if params.observer == "deadbeat":
        if params.disturbance_noise > 0:
            raise EhatrackError("the disturbance estimate needs the Kalman observer")
        return design_deadbeat(model)
    raise EhatrackError(f"observer must be 'kalman' or 'deadbeat', got {params.observer!r}")


def state_feedback_spec(fb: StateFeedback, ff: Feedforward, obs: Observer, name: str,
                        limits: Limits | None = None) -> ControllerSpec:
    """Bundle a state-feedback law, its feedforward and observer into a spec.

    Parameters
    ----------
    fb : StateFeedback
        DSMC or LQR law (gain, surface, switching) on its design model.
    ff : Feedforward
        Feedforward of the law's closed loop (ZPETC and friends).
    obs : Observer
        Current-estimator gain for the model's canonical state.
    name : str
        Controller name.
    limits : Limits, optional
        Safety limits (default +-10 V, no stroke guard).

    Returns
    -------
    ControllerSpec
        Design details (poles, ZPETC zeros, reaching-law figures) go into ``info``.
    """
    m = fb.model
    info = {"design": fb.kind, "closed_loop_poles": fb.closed_loop_poles().tolist(),
            "observer_poles": obs.error_poles(m).tolist(), "observer": obs.params,
            "zpetc": {"unacceptable_zeros": ff.unacceptable_zeros.tolist(),
                      "acceptable_zeros": ff.acceptable_zeros.tolist(),
                      "gain_compensation": ff.gain_compensation, "delay": ff.delay}}
    if fb.kind == "dsmc":
        info.update(q=fb.q, rho=fb.rho, reaching_pole=fb.reaching_pole, **{
            k: v for k, v in fb.info.items() if k != "reaching_pole"})
    else:
        info.update(fb.info)
    return ControllerSpec(name=name, kind="state", ts=m.ts, model=m, observer_kind=obs.kind,
                          disturbance=obs.disturbance, observer_gain=obs.gain, k=fb.k, c=fb.c, k_sw=fb.k_sw, switching=fb.switching,
                          boundary=fb.boundary, ff_method=ff.method, ff_b=ff.b, ff_a=ff.a,
                          preview=ff.preview, limits=limits or Limits(), info=info)


def pid_spec(gains: PIDGains, model, name: str = "PID", limits: Limits | None = None,
             tuning: str = "given") -> ControllerSpec:
    """A PID spec on ``e = r - y``.

    Parameters
    ----------
    gains : PIDGains
        Per-sample gains.
    model : DiscreteModel or control.TransferFunction
        Sets the sample time and the rest command used at reset.
    name : str
        Controller name.
    limits : Limits, optional
        Safety limits (default +-10 V).
    tuning : str
        Where the gains come from, for reports.
    """
    model = as_model(model)
    return ControllerSpec(name=name, kind="pid", ts=model.ts, model=model, kp=gains.kp, ki=gains.ki,
                          kd=gains.kd, alpha=gains.alpha, limits=limits or Limits(),
                          info={"tuning": tuning})


def design_all(model=None, params: DesignParams | None = None) -> dict[str, ControllerSpec]:
    """DSMC-2DOF, LQR-2DOF and PID designed on ``model`` (eq. 10 by default).

    Returns
    -------
    dict
        ``{"DSMC": spec, "LQR": spec, "PID": spec}``.
    """
    model = paper_model() if model is None else as_model(model)
    params = params or DesignParams()
    model.equilibrium()  # a zero at z = 1 cannot hold a position: refuse before designing
    obs = design_observer(model, params)
    lqr = design_lqr(model, params.lqr_q, params.lqr_r)
    if params.dsmc_surface == "lqr":
        c, q = surface_from_gain(model, lqr.k)
    elif params.dsmc_surface == "table":
        c, q = np.asarray(params.dsmc_c, dtype=float), float(params.dsmc_q)
    else:
        raise EhatrackError(f"dsmc_surface must be 'lqr' or 'table', got {params.dsmc_surface!r}")
    dsmc = design_dsmc(model, c, q, params.dsmc_rho, params.switching, params.boundary, params.exponent)
    specs = {}
    for name, fb in (("DSMC", dsmc), ("LQR", lqr)):
        if not np.all(np.abs(fb.closed_loop_poles()) < 1.0):
            raise EhatrackError(f"the {name} loop is unstable on this model: poles "
                                f"{np.array2string(fb.closed_loop_poles(), precision=4)}")
        ff = design_feedforward(fb.closed_loop(), params.feedforward, params.zero_radius)
        specs[name] = state_feedback_spec(fb, ff, obs, name, params.limits)
    if params.pid_gains is not None:
        gains, tuning = params.pid_gains, "given"
    elif params.pid == "paper":
        gains, tuning = PAPER_PID, "Table I"
    else:
        gains, tuning = ziegler_nichols(model, params.pid), f"Ziegler-Nichols ({params.pid})"
    specs["PID"] = pid_spec(gains, model, "PID", params.limits, tuning)
    return specs


def paper_designs() -> dict[str, ControllerSpec]:
    """:func:`design_all` on eq. (10) with the paper's parameters."""
    return design_all(paper_model(), DesignParams())
