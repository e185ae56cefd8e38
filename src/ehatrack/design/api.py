"""The one design entry point: a model and design parameters in, a ControllerSpec out.

:func:`design` designs one controller; :func:`design_all` the paper's set.
Every path that produces a spec — the CLI, experiment files, ``reproduce``,
the variants and campaign studies, tuning — calls :func:`design`, so every
design rule and check lives here or in the functions it calls:

* LQR-2DOF: discrete LQR (``Q = I``, ``R = 27.8`` reproduces Table I's K) and
  the feedforward of its loop.
* DSMC-2DOF: the sliding surface C and rate q from the LQR's closed-loop
  poles (the paper's way, default), as given (Table I's printed C, q), or
  from chosen sliding poles; ``rho_sw = 200``; plus the feedforward of its loop.
* PID: Table I gains as printed, given gains, or Ziegler-Nichols from the model.

Every state-feedback controller gets an observer (Kalman current estimator
by default) since the canonical state is not measured.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from ehatrack.design.feedforward import FEEDFORWARD_METHODS, Feedforward, design_feedforward
from ehatrack.design.observer import Observer, design_deadbeat, design_kalman
from ehatrack.design.pid import PAPER_PID, ZN_RULES, PIDGains, ziegler_nichols
from ehatrack.design.statefeedback import (
    StateFeedback,
    design_dsmc,
    design_lqr,
    surface_from_gain,
    surface_from_poles,
)
from ehatrack.errors import EhatrackError
from ehatrack.model import paper
from ehatrack.model.discrete import as_model, paper_model
from ehatrack.schema import Field, Table
from ehatrack.spec.controller_spec import Compensation, ControllerSpec, Learning, Limits, Schedule, Valve
from ehatrack.spec.vocabulary import MAX_FF_COEFS, MAX_ORDER, MAX_PREVIEW

__all__ = [
    "DesignParams",
    "DESIGN_TABLE",
    "CONTROLLERS",
    "design",
    "design_all",
    "paper_designs",
    "design_observer",
    "state_feedback_spec",
    "pid_spec",
]

#: Controllers :func:`design` knows, by the name the CLI uses.
CONTROLLERS = ("dsmc", "lqr", "pid")
_SURFACES = ("lqr", "table", "poles")
_SWITCHING = ("sign", "boundary", "power", "none")
_OBSERVERS = ("kalman", "deadbeat")


_N = MAX_ORDER
#: Every design choice: type, unit, admissible range (checked by DesignParams, read from ``[design]``).
DESIGN_TABLE = Table(
    "design",
    (
        Field(
            "lqr_q",
            "matrix",
            "-",
            "LQR state weight Q (n x n), or its diagonal; identity if left out",
            None,
            min_len=1,
            max_len=_N,
            default_doc="identity",
        ),
        Field("lqr_r", "float", "-", "LQR input weight R", 27.8, 0.0, 1e12, lo_open=True),
        Field("dsmc_surface", "choice", "", "where C and q come from", "lqr", choices=_SURFACES),
        Field("dsmc_c", "floats", "-", "sliding surface C for dsmc_surface = 'table'", paper.DSMC_C, max_len=_N),
        Field("dsmc_q", "float", "1/s", "reaching-law rate q ('table', 'poles')", paper.DSMC_Q, 0.0, 1e7, lo_open=True),
        Field(
            "dsmc_sliding_poles",
            "complexes",
            "-",
            "the n - 1 sliding poles for dsmc_surface = 'poles'",
            (),
            max_len=_N - 1,
        ),
        Field("dsmc_rho", "float", "1/s", "switching amplitude rho_sw", paper.DSMC_RHO, 0.0, 1e7),
        Field("switching", "choice", "", "switching function", "sign", choices=_SWITCHING),
        Field(
            "boundary",
            "float",
            "-",
            "boundary-layer width (switching = 'boundary')",
            0.0,
            0.0,
            1e6,
            reason="a wider layer never switches: use switching = 'none'",
        ),
        Field(
            "exponent",
            "float",
            "-",
            "power-rate exponent (switching = 'power')",
            0.5,
            0.0,
            1.0,
            lo_open=True,
            hi_open=True,
        ),
        Field("feedforward", "choice", "", "feedforward design", "zpetc", choices=tuple(FEEDFORWARD_METHODS)),
        Field(
            "zero_radius",
            "float",
            "-",
            "zeros with |z| >= this are not inverted",
            1.0,
            0.0,
            1.0,
            lo_open=True,
            reason="a larger radius keeps zeros outside the unit circle in the inverse: "
            "the feedforward filter would be unstable",
        ),
        Field("observer", "choice", "", "estimator of the canonical state", "kalman", choices=_OBSERVERS),
        Field("input_noise", "float", "V", "Kalman input noise", 0.05, 0.0, 10.0, lo_open=True),
        Field("sensor_noise", "float", "mm", "Kalman sensor noise", 0.05, 0.0, 100.0, lo_open=True),
        Field(
            "disturbance_noise",
            "float",
            "V/sample",
            "random-walk step of the estimated input disturbance (0: no estimate)",
            0.0,
            0.0,
            10.0,
        ),
        Field(
            "deadband_comp",
            "float",
            "V",
            "valve overlap the command bridges (compensation.deadband; 0: off)",
            0.0,
            0.0,
            5.0,
        ),
        Field("deadband_width", "float", "V", "ramp width of the overlap offset", 0.05, 0.0, 10.0, lo_open=True),
        Field("friction_comp", "float", "V", "Coulomb friction offset (compensation.friction; 0: off)", 0.0, 0.0, 5.0),
        Field(
            "friction_speed",
            "float",
            "mm/s",
            "reference speed of the full friction offset",
            1.0,
            0.0,
            1e5,
            lo_open=True,
        ),
        Field("ilc_gain", "float", "-", "iterative learning gain (ilc.gain; 0: off)", 0.0, 0.0, 2.0, hi_open=True),
        Field("ilc_cutoff_hz", "float", "Hz", "corner of the learning's zero-phase low-pass (0: none)", 0.0, 0.0, 1e6),
        Field("ilc_trials", "int", "-", "learning trials before the measured run", 0, 0, 1000),
        Field(
            "hold_input_noise",
            "float",
            "V",
            "Kalman input noise of the hold design (schedule.hold_gain; 0: no schedule)",
            0.0,
            0.0,
            10.0,
        ),
        Field(
            "hold_disturbance_noise",
            "float",
            "V/sample",
            "disturbance random-walk step of the hold design (with disturbance_noise > 0)",
            0.0,
            0.0,
            10.0,
        ),
        Field("hold_lqr_r", "float", "-", "LQR input weight of the hold design (0: lqr_r)", 0.0, 0.0, 1e12),
        Field("settle_s", "float", "s", "move gains this long after a move (schedule.settle_s)", 0.3, 0.0, 3600.0),
        Field(
            "blend_s",
            "float",
            "s",
            "blend to the hold gains over this time (schedule.blend_s)",
            0.5,
            0.0,
            3600.0,
            lo_open=True,
        ),
        Field("valve_inverse", "bool", "", "the valve's inverse, learned on line ([valve])", False),
        Field("valve_edge", "float", "V", "initial overlap half-width guess (valve.edge)", 0.1, 0.0, 5.0),
        Field("valve_edge_max", "float", "V", "largest overlap the learning reaches", 1.0, 0.0, 5.0),
        Field(
            "valve_ramp_s",
            "float",
            "s",
            "dead-band crossing time; the feedforward previews as long more (valve.ramp)",
            0.05,
            0.0,
            1.0,
            lo_open=True,
        ),
        Field(
            "valve_tail_s", "float", "s", "time constant of the learning's tail means", 0.1, 0.0, 3600.0, lo_open=True
        ),
        Field("valve_rate_edge", "float", "-", "learning rate of the overlap", 0.5, 0.0, 1.0),
        Field("valve_rate_gain", "float", "-", "learning rate of the flow gain per direction", 0.5, 0.0, 1.0),
        Field("valve_margin", "float", "V", "bias of the learned overlap towards less", 0.01, 0.0, 1.0),
        Field("valve_trials", "int", "-", "repetitions to learn before the measured run", 0, 0, 1000),
        Field(
            "pid",
            "choice",
            "",
            "PID tuning: Table I gains, given gains or a Ziegler-Nichols rule",
            "paper",
            choices=("paper", "given", *ZN_RULES),
        ),
    ),
    "design choices (defaults: the paper's)",
)


@dataclass(frozen=True)
class DesignParams:
    """Design choices (defaults: the paper's).

    Attributes
    ----------
    lqr_q : list or None
        LQR state weight: an n x n matrix, or its diagonal (identity if None).
    lqr_r : float
        LQR input weight, > 0.
    dsmc_surface : {"lqr", "table", "poles"}
        ``"lqr"``: C and q from the LQR's poles (the paper's method);
        ``"table"``: ``dsmc_c`` and ``dsmc_q`` as given; ``"poles"``: C from
        ``dsmc_sliding_poles`` with rate ``dsmc_q``.
    dsmc_c : tuple
        Sliding surface for ``"table"``.
    dsmc_q : float
        Reaching-law rate for ``"table"`` and ``"poles"``, 1/s.
    dsmc_sliding_poles : tuple
        The n-1 sliding poles for ``"poles"`` (complex ones in conjugate pairs).
    dsmc_rho : float
        Switching amplitude rho_sw.
    switching : {"sign", "boundary", "power", "none"}
        ``"sign"`` (the paper), boundary layer, power-rate reaching law, or none.
    boundary : float
        Boundary-layer width for ``"boundary"``.
    exponent : float
        Power-rate exponent in (0, 1) for ``"power"``.
    feedforward : {"zpetc", "zmetc", "npz-ignore", "inverse"}
        Feedforward of the closed loop (see :mod:`ehatrack.design.feedforward`).
    zero_radius : float
        Zeros with ``|z| >= zero_radius`` are not inverted; at most 1 (a
        larger radius would put an unstable zero into the filter).
    observer : {"kalman", "deadbeat"}
        Estimator of the canonical state.
    input_noise, sensor_noise : float
        Kalman design noise levels, V and mm.
    disturbance_noise : float
        If > 0 the Kalman observer also estimates a constant input
        disturbance (random walk, V per sample) that the law cancels:
        offset-free tracking despite model error (not in the paper).
    deadband_comp, deadband_width : float
        Valve overlap compensation (:class:`~ehatrack.spec.controller_spec.Compensation`), V.
    friction_comp : float
        Coulomb friction offset, V; ``friction_speed`` (mm/s) the reference speed of its full value.
    ilc_gain, ilc_cutoff_hz, ilc_trials
        Iterative learning on the feedforward (:class:`~ehatrack.spec.controller_spec.Learning`).
    hold_input_noise, hold_disturbance_noise, hold_lqr_r : float
        The hold design of a reference schedule (:class:`~ehatrack.spec.controller_spec.Schedule`):
        Kalman noise levels (with the same ``sensor_noise``) and LQR weight for the holds, where
        the plant stands still and the sensor noise is what the loop must average;
        ``hold_input_noise = 0``: no schedule.
    settle_s, blend_s : float
        Move gains this long after a move, then the blend to the hold gains, s.
    valve_inverse : bool
        The valve's inverse learned on line (:class:`~ehatrack.spec.controller_spec.Valve`), with
        ``valve_edge`` (initial overlap guess, V), ``valve_edge_max`` (V), ``valve_ramp_s``
        (crossing time: the feedforward previews as much more), ``valve_tail_s``, the learning
        rates ``valve_rate_edge``/``valve_rate_gain``, ``valve_margin`` (V) and ``valve_trials``.
    pid : str
        ``"paper"`` (Table I gains), ``"given"`` (``pid_gains``) or a
        Ziegler-Nichols rule name.
    pid_gains : PIDGains or None
        Explicit PID gains (used when given, whatever ``pid`` says).
    limits : Limits
        Safety limits of every controller.
    """

    lqr_q: list | None = None
    lqr_r: float = 27.8
    dsmc_surface: str = "lqr"
    dsmc_c: tuple = paper.DSMC_C
    dsmc_q: float = paper.DSMC_Q
    dsmc_sliding_poles: tuple = ()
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
    deadband_comp: float = 0.0
    deadband_width: float = 0.05
    friction_comp: float = 0.0
    friction_speed: float = 1.0
    ilc_gain: float = 0.0
    ilc_cutoff_hz: float = 0.0
    ilc_trials: int = 0
    hold_input_noise: float = 0.0
    hold_disturbance_noise: float = 0.0
    hold_lqr_r: float = 0.0
    settle_s: float = 0.3
    blend_s: float = 0.5
    valve_inverse: bool = False
    valve_edge: float = 0.1
    valve_edge_max: float = 1.0
    valve_ramp_s: float = 0.05
    valve_tail_s: float = 0.1
    valve_rate_edge: float = 0.5
    valve_rate_gain: float = 0.5
    valve_margin: float = 0.01
    valve_trials: int = 0
    pid: str = "paper"
    pid_gains: PIDGains | None = None
    limits: Limits = field(default_factory=Limits)

    def __post_init__(self):
        for f in DESIGN_TABLE.fields:
            value = getattr(self, f.name)
            if isinstance(value, np.generic):
                value = value.item()
            value = f.check(value, f"design.{f.name}")
            if f.name in ("dsmc_c", "dsmc_sliding_poles"):
                value = tuple(value)
            object.__setattr__(self, f.name, value)
        if self.pid_gains is not None and not isinstance(self.pid_gains, PIDGains):
            raise EhatrackError("design pid_gains must be PIDGains")
        if self.pid == "given" and self.pid_gains is None:
            raise EhatrackError("design.pid = 'given' needs the gains (pid_kp, pid_ki, pid_kd)")
        if not isinstance(self.limits, Limits):
            raise EhatrackError("design limits must be Limits")
        if self.ilc_gain == 0 and (self.ilc_cutoff_hz or self.ilc_trials):
            raise EhatrackError("design.ilc_cutoff_hz and design.ilc_trials need design.ilc_gain > 0")
        if self.disturbance_noise > 0 and self.observer != "kalman":
            raise EhatrackError("design.disturbance_noise (the disturbance estimate) needs observer = 'kalman'")

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The parameter names."""
        return tuple(f.name for f in fields(cls))


def design_observer(model, params: DesignParams) -> Observer:
    """The observer ``params`` asks for."""
    if params.observer == "kalman":
        return design_kalman(model, params.input_noise, params.sensor_noise, params.disturbance_noise)
    if params.observer == "deadbeat":
        if params.disturbance_noise > 0:
            raise EhatrackError("the disturbance estimate needs the Kalman observer")
        return design_deadbeat(model)
    raise EhatrackError(f"observer must be 'kalman' or 'deadbeat', got {params.observer!r}")


def state_feedback_spec(
    fb: StateFeedback, ff: Feedforward, obs: Observer, name: str, limits: Limits | None = None
) -> ControllerSpec:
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
    info = {
        "design": fb.kind,
        "closed_loop_poles": fb.closed_loop_poles().tolist(),
        "observer_poles": obs.error_poles(m).tolist(),
        "observer": obs.params,
        "zpetc": {
            "unacceptable_zeros": ff.unacceptable_zeros.tolist(),
            "acceptable_zeros": ff.acceptable_zeros.tolist(),
            "gain_compensation": ff.gain_compensation,
            "delay": ff.delay,
        },
    }
    if fb.kind == "dsmc":
        info.update(
            q=fb.q,
            rho=fb.rho,
            reaching_pole=fb.reaching_pole,
            **{k: v for k, v in fb.info.items() if k != "reaching_pole"},
        )
    else:
        info.update(fb.info)
    return ControllerSpec(
        name=name,
        kind="state",
        ts=m.ts,
        model=m,
        observer_kind=obs.kind,
        disturbance=obs.disturbance,
        observer_gain=obs.gain,
        k=fb.k,
        c=fb.c,
        k_sw=fb.k_sw,
        switching=fb.switching,
        boundary=fb.boundary if fb.switching in ("boundary", "power") else 0.0,
        ff_method=ff.method,
        ff_b=ff.b,
        ff_a=ff.a,
        preview=ff.preview,
        limits=limits or Limits(),
        info=info,
    )


def pid_spec(
    gains: PIDGains, model, name: str = "PID", limits: Limits | None = None, tuning: str = "given"
) -> ControllerSpec:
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
    return ControllerSpec(
        name=name,
        kind="pid",
        ts=model.ts,
        model=model,
        kp=gains.kp,
        ki=gains.ki,
        kd=gains.kd,
        alpha=gains.alpha,
        limits=limits or Limits(),
        info={"tuning": tuning},
    )


def _state_feedback(model, controller: str, params: DesignParams) -> StateFeedback:
    """The DSMC or LQR law ``params`` asks for, checked stable on ``model``."""
    lqr_q = None if params.lqr_q is None else np.asarray(params.lqr_q, dtype=float)
    if lqr_q is not None and lqr_q.ndim == 1:
        lqr_q = np.diag(lqr_q)
    if controller == "lqr":
        fb = design_lqr(model, lqr_q, params.lqr_r)
    else:
        if params.dsmc_surface == "lqr":
            c, q = surface_from_gain(model, design_lqr(model, lqr_q, params.lqr_r).k)
        elif params.dsmc_surface == "table":
            c, q = np.asarray(params.dsmc_c, dtype=float), float(params.dsmc_q)
            if c.size != model.order:
                n = model.order
                given = "defaults to the paper's" if params.dsmc_c == paper.DSMC_C else "has"
                raise EhatrackError(
                    f"the sliding surface C (design.dsmc_c) {given} {c.size} coefficient{'s' * (c.size != 1)}; "
                    f"this order-{n} model needs {n} coefficients: give design.dsmc_c with {n}, "
                    "or let C come from the LQR poles"
                )
        else:
            q = float(params.dsmc_q)
            c = surface_from_poles(model, params.dsmc_sliding_poles, q, ("design.dsmc_sliding_poles", "design.dsmc_q"))
        fb = design_dsmc(model, c, q, params.dsmc_rho, params.switching, params.boundary, params.exponent)
    poles = fb.closed_loop_poles()
    if not np.all(np.abs(poles) < 1.0):
        raise EhatrackError(
            f"the {controller.upper()} loop is unstable on this model: poles {np.array2string(poles, precision=4)}"
        )
    return fb


def _pid_gains(model, params: DesignParams) -> tuple[PIDGains, str]:
    if params.pid_gains is not None:
        return params.pid_gains, "given"
    if params.pid == "paper":
        return PAPER_PID, "Table I"
    return ziegler_nichols(model, params.pid), f"Ziegler-Nichols ({params.pid})"


def design(
    model=None, controller: str = "dsmc", params: DesignParams | None = None, name: str | None = None, **changes
) -> ControllerSpec:
    """Design one controller: the entry point every path calls.

    Parameters
    ----------
    model : DiscreteModel or control.TransferFunction, optional
        Design model, V -> mm (eq. (10) if None).  Must be strictly proper,
        of order at most the runtime's limit, and have no zero at z = 1.
    controller : {"dsmc", "lqr", "pid"}
        DSMC-2DOF, LQR-2DOF or the PID baseline.
    params : DesignParams, optional
        Design choices (the paper's by default).
    name : str, optional
        Controller name (``"DSMC"``, ``"LQR"``, ``"PID"`` by default).
    **changes
        Fields of :class:`DesignParams` to change in ``params``, e.g.
        ``design(G, "lqr", lqr_r=10.0)`` or ``design(controller="dsmc", switching="boundary",
        boundary=0.05)``.

    Returns
    -------
    ControllerSpec
        The controller, with its design figures in ``info``.

    Raises
    ------
    EhatrackError
        For any design that cannot run safely: an unstable loop, an unstable
        feedforward filter, a model beyond the runtime's limits, parameters
        out of range.
    """
    if controller not in CONTROLLERS:
        raise EhatrackError(f"controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    model = paper_model() if model is None else as_model(model)
    params = DesignParams() if params is None else params
    if not isinstance(params, DesignParams):
        raise EhatrackError("params must be DesignParams")
    if changes:
        params = _with_changes(params, changes)
    if model.order > MAX_ORDER or (params.disturbance_noise > 0 and model.order + 1 > MAX_ORDER):
        raise EhatrackError(
            f"model order {model.order}{' plus the disturbance state' if params.disturbance_noise > 0 else ''} "
            f"exceeds the runtime's limit {MAX_ORDER}"
        )
    model.equilibrium()  # a zero at z = 1 cannot hold a position: refuse before designing
    name = name or controller.upper()
    if controller == "pid":
        gains, tuning = _pid_gains(model, params)
        return pid_spec(gains, model, name, params.limits, tuning)
    fb = _state_feedback(model, controller, params)
    ff = design_feedforward(fb.closed_loop(), params.feedforward, params.zero_radius)
    obs = design_observer(model, params)
    spec = state_feedback_spec(fb, ff, obs, name, params.limits)
    comp = Compensation(params.deadband_comp, params.deadband_width, params.friction_comp, params.friction_speed)
    ilc = Learning(params.ilc_gain, params.ilc_cutoff_hz, params.ilc_trials)
    if comp.active or ilc.gain:
        spec = replace(spec, compensation=comp, ilc=ilc)
    return _scheduled(spec, model, controller, params)


def _scheduled(spec: ControllerSpec, model, controller: str, params: DesignParams) -> ControllerSpec:
    """Add the hold design of a reference schedule and the valve's inverse that ``params`` ask for."""
    sched = params.hold_input_noise > 0
    if not (sched or params.valve_inverse):
        return spec
    what = "design.hold_input_noise (a schedule)" if sched else "design.valve_inverse"
    if controller != "lqr" and spec.switching != "none":
        raise EhatrackError(
            f"{what} needs a law that does not switch: design the LQR (or DSMC with switching = 'none')"
        )
    info = dict(spec.info)
    kw: dict = {}
    if params.valve_inverse:
        lead = max(1, round(params.valve_ramp_s / model.ts))
        if spec.preview + lead > MAX_PREVIEW or spec.ff_b.size + lead > MAX_FF_COEFS:
            raise EhatrackError(
                f"design.valve_ramp_s = {params.valve_ramp_s:g} s is {lead} samples: the feedforward would preview "
                f"{spec.preview + lead} samples with {spec.ff_b.size + lead} coefficients; the runtime takes at most "
                f"{MAX_PREVIEW} and {MAX_FF_COEFS}"
            )
        # the same filter fed lead samples earlier: v(k) is unchanged, the chain sees r(k + P + lead)
        kw.update(ff_b=np.concatenate([np.zeros(lead), spec.ff_b]), preview=spec.preview + lead)
        tail = max(1, round(params.valve_tail_s / model.ts))
        if params.valve_edge > params.valve_edge_max:
            raise EhatrackError(
                f"design.valve_edge = {params.valve_edge:g} V exceeds "
                f"design.valve_edge_max = {params.valve_edge_max:g} V"
            )
        kw["valve"] = Valve(
            params.valve_edge,
            params.valve_edge_max,
            lead,
            tail,
            params.valve_rate_edge,
            params.valve_rate_gain,
            params.valve_margin,
            params.valve_trials,
            active=True,
        )
        info["valve"] = {"preview_lead": lead, "ramp_s": lead * model.ts}
    if sched:
        if spec.disturbance and not params.hold_disturbance_noise > 0:
            raise EhatrackError(
                "design.hold_disturbance_noise must be > 0: the move design estimates a disturbance "
                "(disturbance_noise > 0) and the hold design must estimate the same state"
            )
        if not spec.disturbance and params.hold_disturbance_noise > 0:
            raise EhatrackError("design.hold_disturbance_noise needs design.disturbance_noise > 0 (the move design's)")
        hold = replace(
            params,
            input_noise=params.hold_input_noise,
            disturbance_noise=params.hold_disturbance_noise,
            lqr_r=params.hold_lqr_r or params.lqr_r,
        )
        obs = design_observer(model, hold)
        fb = _state_feedback(model, "lqr", hold)
        kw["schedule"] = Schedule(tuple(obs.gain), tuple(fb.k), params.settle_s, params.blend_s)
        info["schedule"] = {
            "hold_observer": obs.params,
            "hold_R": hold.lqr_r,
            "hold_closed_loop_poles": fb.closed_loop_poles().tolist(),
            "hold_observer_poles": obs.error_poles(model).tolist(),
        }
    return replace(spec, info=info, **kw)


def _with_changes(params: DesignParams, changes: dict) -> DesignParams:
    import difflib

    known = [f.name for f in fields(DesignParams)]
    for key in changes:
        if key not in known:
            near = difflib.get_close_matches(key, known, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else f" (the fields of DesignParams: {', '.join(known)})"
            raise EhatrackError(f"design() got an unknown design parameter {key!r}{hint}")
    return replace(params, **changes)


def design_all(model=None, params: DesignParams | None = None) -> dict[str, ControllerSpec]:
    """DSMC-2DOF, LQR-2DOF and PID designed on ``model`` (eq. 10 by default), each by :func:`design`.

    Returns
    -------
    dict
        ``{"DSMC": spec, "LQR": spec, "PID": spec}``.
    """
    return {name: design(model, name.lower(), params, name) for name in ("DSMC", "LQR", "PID")}


def paper_designs() -> dict[str, ControllerSpec]:
    """:func:`design_all` on eq. (10) with the paper's parameters."""
    return design_all(paper_model(), DesignParams())
