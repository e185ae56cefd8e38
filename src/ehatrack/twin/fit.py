"""Fit the twin's physical parameters to a rig's measured records (nonlinear least squares on C simulations).

``ehatrack twin fit DATA.csv`` estimates the parameters a user frees –
valve natural frequency and damping, rated flow, overlap, Coulomb friction,
viscous friction, internal leakage, delay – so that the C twin, driven the way
the rig was, reproduces the measured position:

* **closed-loop records** (a column ``r`` and the loop's controller known,
  as a PID spec): the twin runs in the same loop on the same reference
  (:func:`ehatrack.runtime.simulate.simulate`), and the residuals are the
  position and command errors, each scaled by its measured spread.  A loop
  keeps an integrating actuator on the stroke, so the records may be long;
* **open-loop records**: the logged command replayed
  (:meth:`~ehatrack.twin.plant.TwinPlant.run_open_loop`) from rest at the
  first measured position; residual the position error less its mean (the
  start position is only known to the sensor noise).  Keep them short: an
  integrator's replay drifts.

The search is :func:`scipy.optimize.least_squares` (trust-region reflective,
bounds, finite-difference Jacobian) over the free parameters, positive ones in
log scale.  The twin runs without sensor noise in the fit (the data have
theirs).  **Uncertainty**: ``cov = (JᵀJ)⁻¹ (Σ_ℓ w_ℓ Γ_ℓ) (JᵀJ)⁻¹`` with the
residuals' lag covariances ``Γ_ℓ`` (Newey–West, Bartlett weights up to the lag
where their auto-correlation dies out): residuals of a model that is not
exact are correlated, and the textbook ``s² (JᵀJ)⁻¹`` would then be
optimistic.  Each parameter's standard deviation, the correlations and a
validation fit on held-out records are reported.

The calibration against eq. (10) (:mod:`ehatrack.twin.calibrate`) is one
case of the same fit, :func:`fit_parameters`, with the target the reference
model's frequency response instead of measured records.  A third target is
**a published table** (:func:`fit_table`): numbers such as a paper's RMSEs and
steady-state errors (:class:`TableEntry`), each the outcome of experiments the
caller runs on the twin (``evaluate(params) -> {key: value}``); the residual of
an entry is its distance to the published value in its own scale.  Such
objectives are rough (dead band, friction and a seeded noise make them
piecewise smooth), so the search starts from the best of a space-filling
screen of the box as well as from the given parameters.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from ehatrack.errors import EhatrackError
from ehatrack.ident.data import IOData
from ehatrack.ident.quality import simulation_fit
from ehatrack.twin.params import SCHEMA, TwinParams

__all__ = [
    "FREE_PARAMETERS",
    "DEFAULT_FREE",
    "ParameterFit",
    "TwinFit",
    "TableEntry",
    "TableFit",
    "fit_parameters",
    "fit_table",
    "fit_twin",
    "robust_cost",
    "LOSSES",
    "simulate_records",
]


@dataclass(frozen=True)
class FreeParameter:
    """Search range of a parameter (file units) and its scale."""

    low: float
    high: float | None  # None: the sample time (delay)
    log: bool
    doc: str


#: The parameters ``twin fit`` may free.
FREE_PARAMETERS: dict[str, FreeParameter] = {
    "natural_frequency_rad_s": FreeParameter(30.0, 3000.0, True, "spool natural frequency"),
    "damping": FreeParameter(0.05, 3.0, True, "spool damping ratio"),
    "rated_flow_l_min": FreeParameter(2.0, 400.0, True, "rated flow per control edge"),
    "overlap": FreeParameter(0.0, 0.3, False, "overlap dead band, fraction of spool stroke"),
    "coulomb_n": FreeParameter(0.0, 3000.0, False, "Coulomb friction (static_n keeps its ratio to it)"),
    "viscous_n_s_m": FreeParameter(0.0, 3e4, False, "viscous friction"),
    "internal_leakage_m3_s_pa": FreeParameter(0.0, 1e-10, False, "leakage across the piston"),
    "delay_s": FreeParameter(0.0, None, False, "sample instant to valve, at most Ts"),
    "bulk_modulus_mpa": FreeParameter(100.0, 2500.0, True, "effective bulk modulus"),
    "mass_kg": FreeParameter(1.0, 500.0, True, "moving mass"),
    "force_n": FreeParameter(-1e4, 1e4, False, "external load opposing extension"),
    "supply_bar": FreeParameter(10.0, 350.0, True, "supply pressure (absolute)"),
    "laminar_transition_bar": FreeParameter(0.1, 20.0, True, "orifice flow turns laminar below this drop"),
    "null_leakage_m3_s_pa": FreeParameter(0.0, 1e-10, False, "laminar leakage of each valve edge at null"),
    "noise_mm": FreeParameter(0.0, 1.0, False, "sensor noise (fit a table: the twin's runs carry it)"),
}
#: Freed when the user names none: what position records determine well.  Coulomb friction trades
#: off against the overlap dead band in position data (both delay the start of a move); free it when
#: the records hold slow moves, or measure it apart (a force test).
DEFAULT_FREE = ("natural_frequency_rad_s", "damping", "rated_flow_l_min", "overlap", "delay_s")


def _with_values(params: TwinParams, names: Sequence[str], values) -> TwinParams:
    changes = {n: float(v) for n, v in zip(names, values, strict=True)}
    if "coulomb_n" in changes and params.coulomb_n > 0:
        changes["static_n"] = changes["coulomb_n"] * params.static_n / params.coulomb_n
    elif "coulomb_n" in changes:
        changes["static_n"] = max(params.static_n, changes["coulomb_n"])
    return params.replace(**changes)


@dataclass
class ParameterFit:
    """Outcome of :func:`fit_parameters`.

    Attributes
    ----------
    params : TwinParams
        The fitted parameters.
    names : list of str
        The free parameters.
    values, initial, std : ndarray
        Estimates, start values and standard deviations (file units).
    correlation : ndarray
        Correlation matrix of the estimates.
    residuals : ndarray
        Final (scaled) residuals.
    cost, initial_cost : float
        ``Σ r²`` at the end and at the start.
    evaluations : int
        Simulations (residual evaluations) spent.
    converged : bool
        The search met its tolerance.
    message : str
        Its stopping reason.
    at_bound : list of str
        Parameters that ended on a search bound (their std is not meaningful).
    """

    params: TwinParams
    names: list
    values: np.ndarray
    initial: np.ndarray
    std: np.ndarray
    correlation: np.ndarray
    residuals: np.ndarray
    cost: float
    initial_cost: float
    evaluations: int
    converged: bool
    message: str
    at_bound: list = field(default_factory=list)

    def table(self) -> list[dict]:
        """One row per free parameter: name, unit, start, estimate, std."""
        return [
            {
                "name": n,
                "unit": SCHEMA[n].unit,
                "initial": float(i),
                "value": float(v),
                "std": float(s),
                "at_bound": n in self.at_bound,
            }
            for n, i, v, s in zip(self.names, self.initial, self.values, self.std, strict=True)
        ]


def _bounds(names, params: TwinParams, bounds=None):
    """Search ranges (file units) and scales; ``bounds`` (name -> (low, high)) narrows them."""
    lo, hi, logs = [], [], []
    for n in names:
        if n not in FREE_PARAMETERS:
            raise EhatrackError(f"'{n}' cannot be fitted; free parameters are: {', '.join(FREE_PARAMETERS)}")
        fp = FREE_PARAMETERS[n]
        a, b = fp.low, params.sample_time_s if fp.high is None else fp.high
        if bounds and n in bounds:
            na, nb = (float(v) for v in bounds[n])
            if not (a <= na < nb <= b):
                raise EhatrackError(f"range of {n} must satisfy {a:g} <= low < high <= {b:g}, got [{na:g}, {nb:g}]")
            a, b = na, nb
        if fp.log and a <= 0:
            raise EhatrackError(f"range of {n} must be positive (it is searched in log scale), got low = {a:g}")
        lo.append(a)
        hi.append(b)
        logs.append(fp.log)
    return np.array(lo), np.array(hi), np.array(logs)


def _hac(jac: np.ndarray, e: np.ndarray, max_lag: int | None = None) -> tuple[np.ndarray, int]:
    """Newey–West ``Σ_ℓ w_ℓ (Γ_ℓ + Γ_ℓᵀ)`` of the score ``J_k e_k``, Bartlett weights; and the lag used."""
    n = e.size
    ec = e - e.mean()
    den = float(ec @ ec) or 1.0
    bound = 2.6 / np.sqrt(n)
    lag = 0
    cap = max_lag if max_lag is not None else max(1, n // 50)
    for ell in range(1, cap + 1):
        rho = float(ec[ell:] @ ec[:-ell]) / den
        if abs(rho) < bound:
            break
        lag = ell
    g = jac * e[:, None]
    s = g.T @ g
    for ell in range(1, lag + 1):
        w = 1.0 - ell / (lag + 1.0)
        gl = g[ell:].T @ g[:-ell]
        s += w * (gl + gl.T)
    return s, lag


def fit_parameters(
    params: TwinParams,
    names: Sequence[str],
    residual: Callable[[TwinParams], np.ndarray],
    powers: Sequence[float] = (1.0,),
    diff_step: float = 3e-2,
    max_evaluations: int = 400,
    progress: Callable[[int], None] | None = None,
    robust_covariance: bool = True,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    loss: str = "linear",
    f_scale: float = 1.0,
) -> ParameterFit:
    """Least squares over the free parameters of the twin for any residual (records or a response).

    Parameters
    ----------
    params : TwinParams
        Start values and the fixed bench parameters.
    names : sequence of str
        Free parameters (keys of :data:`FREE_PARAMETERS`).
    residual : callable
        ``residual(params) -> ndarray`` (scaled, dimensionless).
    powers : sequence of float, optional
        Successive passes with the residuals raised to these powers (signs
        kept): ``(1, 4)`` approaches a min-max fit (as the eq. (10) calibration
        asks); the uncertainty is that of the first power.
    diff_step : float, optional
        Finite-difference step of the Jacobian, in the scaled coordinates
        (log of positive parameters, range fraction of the others).  Steps
        of a few per cent step over the small kinks that friction and the
        dead band put into the residuals of records; smaller ones see them
        and stall (a smooth target such as a frequency response takes 1e-4).
    max_evaluations : int, optional
        Residual evaluations allowed per pass, Jacobian columns included.
    progress : callable, optional
        Called with the evaluation count after each evaluation.
    robust_covariance : bool, optional
        Newey–West covariance (default) rather than ``s² (JᵀJ)⁻¹``.
    bounds : mapping, optional
        Narrower search ranges, name -> ``(low, high)`` in file units, within
        those of :data:`FREE_PARAMETERS`.
    loss : {"linear", "soft_l1", "cauchy"}, optional
        :func:`scipy.optimize.least_squares`' loss: ``"cauchy"`` lets a
        residual far beyond ``f_scale`` (a target no parameter set explains)
        stop pulling the others.  The uncertainty is the linear one at the end.
    f_scale : float, optional
        Residual size where a robust loss starts to give way.

    Returns
    -------
    ParameterFit
    """
    names = list(names)
    if loss not in LOSSES:
        raise EhatrackError(f"loss must be one of {', '.join(LOSSES)}, got {loss!r}")
    if not f_scale > 0:
        raise EhatrackError(f"f_scale must be positive, got {f_scale!r}")
    if not names:
        raise EhatrackError("no free parameter: name at least one")
    if len(set(names)) != len(names):
        raise EhatrackError(f"a free parameter is named twice: {names}")
    lo, hi, logs = _bounds(names, params, bounds)
    start = np.clip(np.array([getattr(params, n) for n in names], dtype=float), lo, hi)
    for i in np.flatnonzero(logs):
        if start[i] <= 0:
            raise EhatrackError(f"{names[i]} must start positive to be fitted in log scale")
    # linear parameters are scaled by their range so that every coordinate is O(1)
    span = np.where(logs, 1.0, hi - lo)
    base = np.where(logs, 0.0, lo)

    def to_values(x):
        z = base + span * x
        return np.where(logs, np.exp(np.where(logs, z, 0.0)), z)

    def to_x(v):
        z = np.where(logs, np.log(np.maximum(v, 1e-300)), v)
        return (z - base) / span

    lo_s, hi_s = to_x(lo), to_x(hi)
    count = [0]
    first = np.asarray(residual(_with_values(params, names, start)), dtype=float)
    n_res = first.size
    if n_res <= len(names):
        raise EhatrackError(f"{n_res} residuals cannot determine {len(names)} parameters")
    initial_cost = float(first @ first)

    def fun(x, power):
        count[0] += 1
        if progress is not None:
            progress(count[0])
        try:
            r = residual(_with_values(params, names, to_values(x)))
        except EhatrackError:
            return np.full(n_res, 1e3)
        r = np.nan_to_num(np.asarray(r, dtype=float), nan=1e3, posinf=1e3, neginf=-1e3)
        return np.sign(r) * np.abs(r) ** power if power != 1.0 else r

    x = np.clip(to_x(start), lo_s + 1e-12, hi_s - 1e-12)
    sol = None
    first_pass = None
    for power in powers:
        sol = least_squares(
            fun,
            x,
            args=(power,),
            bounds=(lo_s, hi_s),
            diff_step=diff_step,
            x_scale="jac",
            xtol=1e-10,
            ftol=1e-10,
            gtol=1e-10,
            max_nfev=max(2, max_evaluations // (len(names) + 1)),
            loss=loss,
            f_scale=f_scale,
        )
        x = sol.x
        if first_pass is None:
            first_pass = sol
    assert sol is not None and first_pass is not None
    values = to_values(x)
    e = sol.fun if powers[-1] == 1.0 else fun(x, 1.0)
    jac = first_pass.jac if len(powers) == 1 else _jacobian(lambda z: fun(z, 1.0), x, diff_step)
    # derivatives with respect to the values themselves (file units)
    dz = np.where(logs, values, 1.0) * span  # dv/dx
    j_v = jac / dz[None, :]
    jtj = j_v.T @ j_v
    try:
        inv = np.linalg.inv(jtj)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(jtj)
    dof = max(e.size - len(names), 1)
    if robust_covariance:
        meat, _ = _hac(j_v, e)
        cov = inv @ meat @ inv * (e.size / dof)
    else:
        cov = inv * float(e @ e) / dof
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    at_bound = [n for n, xi, a, b in zip(names, x, lo_s, hi_s, strict=True) if xi <= a + 1e-6 or xi >= b - 1e-6]
    return ParameterFit(
        params=_with_values(params, names, values),
        names=names,
        values=values,
        initial=start,
        std=std,
        correlation=np.nan_to_num(corr),
        residuals=e,
        cost=float(e @ e),
        initial_cost=initial_cost,
        evaluations=count[0],
        converged=bool(sol.status > 0),
        message=str(sol.message),
        at_bound=at_bound,
    )


#: Losses of :func:`fit_parameters` (scipy's names).
LOSSES = ("linear", "soft_l1", "cauchy")


def robust_cost(r: np.ndarray, loss: str = "linear", f_scale: float = 1.0) -> float:
    """``Σ ρ(r²)`` of scipy's loss ``loss`` at scale ``f_scale`` (``Σ r²`` for ``"linear"``).

    Parameters
    ----------
    r : ndarray
        Residuals.
    loss : {"linear", "soft_l1", "cauchy"}
        The loss.
    f_scale : float
        Its scale.
    """
    z = (np.asarray(r, dtype=float) / f_scale) ** 2
    if loss == "linear":
        rho = z
    elif loss == "soft_l1":
        rho = 2.0 * (np.sqrt(1.0 + z) - 1.0)
    elif loss == "cauchy":
        rho = np.log1p(z)
    else:
        raise EhatrackError(f"loss must be one of {', '.join(LOSSES)}, got {loss!r}")
    return float(f_scale**2 * np.sum(rho))


def _jacobian(f, x, step):
    f0 = f(x)
    jac = np.empty((f0.size, x.size))
    for i in range(x.size):
        h = step * max(1.0, abs(x[i]))
        xp = x.copy()
        xp[i] += h
        jac[:, i] = (f(xp) - f0) / h
    return jac


# --- published tables -----------------------------------------------------------


@dataclass(frozen=True)
class TableEntry:
    """One published number the twin should reproduce (a target of :func:`fit_table`).

    Attributes
    ----------
    key : str
        Unique name; ``evaluate`` returns the twin's value under it.
    published : float
        The published value (its unit, e.g. mm).
    scale : float
        Residual unit (same unit): the entry's residual is
        ``(twin - published) / scale``, so entries of different size or
        trust weigh as the caller decides.
    label : str, optional
        What it is, for reports ("Table III, DSMC RMSE").
    table : str, optional
        Which table it comes from, for grouping.
    """

    key: str
    published: float
    scale: float
    label: str = ""
    table: str = ""

    def __post_init__(self):
        if not (np.isfinite(self.published) and np.isfinite(self.scale) and self.scale > 0):
            raise EhatrackError(f"table entry {self.key!r}: published value must be finite and scale positive")


@dataclass
class TableFit:
    """Outcome of :func:`fit_table`.

    Attributes
    ----------
    fit : ParameterFit
        The least-squares fit of the best start (its residuals are the
        entries' then the extra ones).
    entries : list of TableEntry
        The targets.
    values, start_values : dict
        The twin's value of every entry (key -> value) with the fitted and
        with the start parameters.
    bounds : dict
        Search range of every free parameter, name -> (low, high), file units.
    screen : list of dict
        The screened points, best first: ``{"values": {name: value}, "cost": float}``.
    starts : list of dict
        Each least-squares start: ``{"values", "cost", "from"}`` (``from``:
        ``"given"`` or ``"screen"``).
    extra_cost : float
        Part of the final cost from the extra residuals.
    """

    fit: ParameterFit
    entries: list
    values: dict
    start_values: dict
    bounds: dict
    screen: list = field(default_factory=list)
    starts: list = field(default_factory=list)
    extra_cost: float = 0.0

    def rows(self) -> list[dict]:
        """One row per entry: key, label, table, published, twin (fitted), start, error, relative error."""
        out = []
        for e in self.entries:
            v = float(self.values.get(e.key, np.nan))
            err = v - e.published
            out.append(
                {
                    "key": e.key,
                    "label": e.label,
                    "table": e.table,
                    "published": e.published,
                    "twin": v,
                    "start": float(self.start_values.get(e.key, np.nan)),
                    "error": err,
                    "relative_error": err / e.published if e.published != 0 else float("nan"),
                    "scaled_error": err / e.scale,
                }
            )
        return out

    def to_dict(self) -> dict:
        """Plain numbers."""
        f = self.fit
        return {
            "entries": self.rows(),
            "parameters": f.table(),
            "bounds": {k: [float(a), float(b)] for k, (a, b) in self.bounds.items()},
            "cost": f.cost,
            "extra_cost": self.extra_cost,
            "initial_cost": f.initial_cost,
            "evaluations": f.evaluations,
            "converged": f.converged,
            "message": f.message,
            "at_bound": list(f.at_bound),
            "screened_points": len(self.screen),
            "screen": self.screen[:SCREEN_KEPT],
            "starts": self.starts,
            "residual_definition": "(twin - published) / scale per entry, then the extra residuals",
        }


#: Best screened points :meth:`TableFit.to_dict` keeps.
SCREEN_KEPT = 10


def _screen_points(names, params, bounds, n, seed) -> list[TwinParams]:
    """``n`` Latin-hypercube points of the box (log scale for the log parameters)."""
    from scipy.stats import qmc

    lo, hi, logs = _bounds(names, params, bounds)
    if n <= 0:
        return []
    unit = qmc.LatinHypercube(d=len(names), seed=seed).random(n)
    a = np.where(logs, np.log(np.where(logs, lo, 1.0)), lo)
    b = np.where(logs, np.log(np.where(logs, hi, 1.0)), hi)
    z = a + unit * (b - a)
    vals = np.where(logs, np.exp(np.where(logs, z, 0.0)), z)
    out = []
    for row in vals:
        try:
            out.append(_with_values(params, names, row))
        except EhatrackError:  # an inconsistent corner of the box (e.g. friction above the stall force)
            continue
    return out


def fit_table(
    entries: Sequence[TableEntry],
    evaluate: Callable[[TwinParams], Mapping[str, float]],
    params: TwinParams,
    free: Sequence[str],
    bounds: Mapping[str, tuple[float, float]] | None = None,
    extra: Callable[[TwinParams], np.ndarray] | None = None,
    screen: int = 0,
    refine: int = 2,
    max_evaluations: int = 400,
    diff_step: float = 6e-2,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
    loss: str = "linear",
    f_scale: float = 1.0,
) -> TableFit:
    """Fit free twin parameters so that experiments on the twin give a published table.

    Parameters
    ----------
    entries : sequence of TableEntry
        The published numbers.
    evaluate : callable
        ``evaluate(params) -> {key: value}``: runs the experiments on the twin
        and returns every entry's value (NaN for a run that failed).  It
        should be deterministic (seeded noise), or the search sees noise.
    params : TwinParams
        Start values and the fixed parameters.
    free : sequence of str
        Parameters to fit (:data:`FREE_PARAMETERS`).
    bounds : mapping, optional
        Search range per free parameter, name -> (low, high), file units:
        the plausible range of the bench (default: :data:`FREE_PARAMETERS`).
    extra : callable, optional
        ``extra(params) -> ndarray``: further scaled residuals appended to
        the entries' (e.g. the distance to an identified model).
    screen : int, optional
        Latin-hypercube points of the box evaluated before the search.
    refine : int, optional
        Best screened points the search also starts from (beside ``params``).
    max_evaluations : int, optional
        Evaluations of the least-squares searches, shared by the starts.
    diff_step : float, optional
        Finite-difference step, in the scaled coordinates (see :func:`fit_parameters`).
        Tables of closed-loop runs are rougher than records (a steady-state error is
        the mean of one second of a loop that dithers a dead band with seeded noise):
        6 % of a range steps over their bumps where 3 % settles in one.
    seed : int, optional
        Seed of the screen.
    progress : callable, optional
        Called with the evaluations so far (screen included).
    loss, f_scale : optional
        The search's loss (see :func:`fit_parameters`); the screen ranks its
        points and the best start is chosen by the same loss.

    Returns
    -------
    TableFit
    """
    entries = list(entries)
    keys = [e.key for e in entries]
    if not entries:
        raise EhatrackError("no table entry to fit")
    if len(set(keys)) != len(keys):
        raise EhatrackError("a table entry key is used twice")
    free = list(free)
    lo, hi, _ = _bounds(free, params, bounds)
    box = {n: (float(a), float(b)) for n, a, b in zip(free, lo, hi, strict=True)}
    published = np.array([e.published for e in entries])
    scales = np.array([e.scale for e in entries])
    done = [0]

    def counted(n=1):
        done[0] += n
        if progress is not None:
            progress(done[0])

    def table_residual(p: TwinParams) -> np.ndarray:
        got = evaluate(p)
        v = np.array([float(got.get(k, np.nan)) for k in keys])
        r = (v - published) / scales
        return np.concatenate([r, np.asarray(extra(p), dtype=float)]) if extra is not None else r

    def cost_of(p: TwinParams) -> float:
        try:
            r = table_residual(p)
        except EhatrackError:
            return float("inf")
        finally:
            counted()
        r = np.nan_to_num(r, nan=1e3, posinf=1e3, neginf=-1e3)
        return robust_cost(r, loss, f_scale)

    start = _with_values(params, free, np.clip([getattr(params, n) for n in free], lo, hi))
    screened = [(p, cost_of(p)) for p in _screen_points(free, params, bounds, screen, seed)]
    screened.sort(key=lambda pc: pc[1])
    starts = [(start, "given")] + [(p, "screen") for p, c in screened[: max(0, refine)] if np.isfinite(c)]
    budget = max(2 * (len(free) + 1), max_evaluations // len(starts))
    best, start_rows = None, []
    given_cost = float("nan")
    for p, origin in starts:
        offset = done[0]

        def step(n: int, o: int = offset) -> None:
            if progress is not None:
                progress(o + n)

        trial = fit_parameters(
            p, free, table_residual, diff_step=diff_step, max_evaluations=budget, progress=step,
            robust_covariance=False, bounds=box, loss=loss, f_scale=f_scale,
        )  # fmt: skip
        done[0] = offset + trial.evaluations
        start_rows.append(
            {
                "values": {n: float(getattr(p, n)) for n in free},
                "cost": trial.initial_cost,
                "fitted_cost": trial.cost,
                "from": origin,
            }
        )
        if origin == "given":
            given_cost = trial.initial_cost
        if best is None or robust_cost(trial.residuals, loss, f_scale) < robust_cost(best.residuals, loss, f_scale):
            best = trial
    assert best is not None
    best.evaluations = done[0]
    best.initial = np.array([getattr(params, n) for n in free], dtype=float)
    best.initial_cost = given_cost  # at the given parameters, not at the best start
    values = dict(evaluate(best.params))
    first = dict(evaluate(start))
    extra_cost = float(np.sum(best.residuals[len(entries) :] ** 2)) if extra is not None else 0.0
    return TableFit(
        fit=best,
        entries=entries,
        values={k: float(values.get(k, np.nan)) for k in keys},
        start_values={k: float(first.get(k, np.nan)) for k in keys},
        bounds=box,
        screen=[{"values": {n: float(getattr(p, n)) for n in free}, "cost": c} for p, c in screened],
        starts=start_rows,
        extra_cost=extra_cost,
    )


# --- records ----------------------------------------------------------------


def _record_mode(rec: IOData, controller) -> str:
    return "closed_loop" if (controller is not None and "r" in rec.extra) else "open_loop"


#: Seed of the twin's sensor noise in closed-loop fits.
NOISE_SEED = 20260401


def simulate_records(params: TwinParams, records: Sequence[IOData], controller=None, noise: bool = True) -> list[dict]:
    """The twin driven like each record: ``{"y", "u", "mode"}`` per record.

    Parameters
    ----------
    params : TwinParams
        Twin parameters.
    records : sequence of IOData
        Measured records (u in V, y in mm, raw: not detrended).
    controller : ControllerSpec, optional
        The loop of closed-loop records (they carry ``r``).
    noise : bool, optional
        Closed-loop runs with the twin's sensor noise (``params.noise_mm``,
        fixed seed :data:`NOISE_SEED`), see the note in the code.
    """
    from ehatrack.runtime.simulate import simulate
    from ehatrack.twin.plant import TwinPlant

    # Closed loop: the twin's sensor noise stays on (a fixed seed: common random numbers, so the fit's
    # objective is deterministic), because noise fed back through the dead band and friction changes the
    # loop's mean behaviour (it dithers the dead band); a noise-free twin biases the fit by several standard
    # deviations.  Its quantisation is off: a staircase in the parameters that stalls the search, and a
    # dither far below the noise's.  Open loop: noise does not act on the plant, the replay runs without it.
    noisy = TwinPlant(params.replace(seed=NOISE_SEED, quantisation_mm=0.0)) if noise else None
    plant = TwinPlant(params.replace(noise_mm=0.0, quantisation_mm=0.0))
    out = []
    for rec in records:
        if abs(rec.ts - params.sample_time_s) > 1e-9 * params.sample_time_s:
            raise EhatrackError(
                f"a record is sampled at {rec.ts:g} s, the twin at {params.sample_time_s:g} s: resample the data"
            )
        y0 = float(rec.y[0])
        if _record_mode(rec, controller) == "closed_loop":
            sim = simulate(controller, noisy or plant, rec.extra["r"], y0=y0)
            out.append({"y": sim.y, "u": sim.u, "y_true": sim.y_true, "mode": "closed_loop"})
        else:
            run = plant.run_open_loop(rec.u, y0=y0)
            out.append({"y": run["y"], "u": np.asarray(rec.u, dtype=float), "mode": "open_loop"})
    return out


def _record_residual(records, controller, scales):
    def residual(p: TwinParams) -> np.ndarray:
        parts = []
        for rec, sim, (sy, su) in zip(records, simulate_records(p, records, controller), scales, strict=True):
            if sim["mode"] == "closed_loop":
                parts += [(rec.y - sim["y"]) / sy, (rec.u - sim["u"]) / su]
            else:  # the replay starts at a noisy measurement: its offset is an unknown, fitted away
                err = rec.y - sim["y"]
                parts.append((err - err.mean()) / sy)
        return np.concatenate(parts)

    return residual


def _check_record(rec: IOData, i: int) -> None:
    if rec.n < 200:
        raise EhatrackError(f"record {i + 1} has {rec.n} samples; a twin fit needs at least 200 per record")
    if np.ptp(rec.u) == 0:
        raise EhatrackError(f"record {i + 1}: the command is constant, it cannot excite the twin")
    if np.ptp(rec.y) == 0:
        raise EhatrackError(f"record {i + 1}: the position does not move")


@dataclass
class TwinFit:
    """Outcome of :func:`fit_twin`.

    Attributes
    ----------
    fit : ParameterFit
        Estimates, uncertainty, correlations.
    records, validation : list of IOData
        Estimation and held-out records.
    fits_before, fits_after : list of float
        Position fit % of the twin simulation on each estimation record, with
        the start and the fitted parameters.
    validation_fits_before, validation_fits_after : list of float
        The same on the held-out records (the evidence that counts).
    simulations : list of dict
        The fitted twin's runs of every record (estimation, then validation).
    modes : list of str
        ``closed_loop`` or ``open_loop`` per estimation record.
    """

    fit: ParameterFit
    records: list
    validation: list
    fits_before: list
    fits_after: list
    validation_fits_before: list
    validation_fits_after: list
    simulations: list
    modes: list

    def to_dict(self) -> dict:
        """Plain numbers."""
        f = self.fit
        return {
            "parameters": f.table(),
            "correlation": f.correlation.tolist(),
            "cost": f.cost,
            "initial_cost": f.initial_cost,
            "evaluations": f.evaluations,
            "converged": f.converged,
            "message": f.message,
            "at_bound": list(f.at_bound),
            "records": [{"samples": r.n, "mode": m} for r, m in zip(self.records, self.modes, strict=True)],
            "fit_percent_before": self.fits_before,
            "fit_percent_after": self.fits_after,
            "validation_records": [{"samples": r.n} for r in self.validation],
            "validation_fit_percent_before": self.validation_fits_before,
            "validation_fit_percent_after": self.validation_fits_after,
            "fit_definition": "fit % = 100 (1 - |y - y_twin| / |y - mean(y)|), y_twin the twin (no sensor noise) "
            "driven like the record",
            "uncertainty": "Newey-West (heteroscedasticity and autocorrelation consistent) covariance of the "
            "least-squares estimate",
        }


def _fits(records, sims) -> list:
    out = []
    for rec, sim in zip(records, sims, strict=True):
        fit, _ = simulation_fit(rec.y, sim["y"])
        out.append(fit)
    return out


def fit_twin(
    records: Sequence[IOData],
    params: TwinParams | None = None,
    free: Sequence[str] = DEFAULT_FREE,
    controller=None,
    validation: Sequence[IOData] = (),
    progress: Callable[[int], None] | None = None,
    max_evaluations: int = 1000,
) -> TwinFit:
    """Estimate free twin parameters from measured records.

    Parameters
    ----------
    records : sequence of IOData
        Estimation records (raw u in V, y in mm; closed-loop ones with ``r``).
    params : TwinParams, optional
        Start and fixed values; the shipped bench if None.
    free : sequence of str, optional
        Parameters to estimate (:data:`FREE_PARAMETERS`).
    controller : ControllerSpec, optional
        The controller of closed-loop records (a PID spec; the experiment's P law).
    validation : sequence of IOData, optional
        Held-out records, judged but not fitted.
    progress : callable, optional
        Called with the number of simulations so far.
    max_evaluations : int, optional
        Simulations allowed.

    Returns
    -------
    TwinFit

    Raises
    ------
    EhatrackError
        For no or too short records, a constant command, a sample time
        different from the twin's, or an unknown parameter.
    """
    from ehatrack.twin.params import default_params

    params = default_params() if params is None else params
    records = list(records)
    validation = list(validation)
    if not records:
        raise EhatrackError("no record to fit")
    for i, rec in enumerate(records + validation):
        _check_record(rec, i)
    modes = [_record_mode(r, controller) for r in records]
    scales = []
    for rec in records:
        sy = float(np.std(rec.y)) or 1.0
        su = float(np.std(rec.u)) or 1.0
        scales.append((sy, su))
    residual = _record_residual(records, controller, scales)
    before = simulate_records(params, records + validation, controller)
    # The valve's lag and the command delay trade off (both add phase): from one start the search can
    # settle on either side.  With the delay free, two more starts spread over [0, Ts] and the lowest cost wins.
    starts = [params]
    if "delay_s" in free:
        ts = params.sample_time_s
        starts += [params.replace(delay_s=f * ts) for f in (0.35, 0.7) if abs(f * ts - params.delay_s) > 0.1 * ts]
    budget = max(10, max_evaluations // (2 * len(starts))) if len(starts) > 1 else max_evaluations
    done = [0]

    def counted(n):
        if progress is not None:
            progress(done[0] + n)

    fit = None
    initial_cost = None
    for p in starts:
        trial = fit_parameters(p, free, residual, progress=counted, max_evaluations=budget)
        initial_cost = trial.initial_cost if initial_cost is None else initial_cost
        done[0] += trial.evaluations
        if fit is None or trial.cost < fit.cost:
            fit = trial
    assert fit is not None
    if len(starts) > 1 and max_evaluations - done[0] > 10:  # the best start, carried on with the rest
        more = fit_parameters(fit.params, free, residual, progress=counted, max_evaluations=max_evaluations - done[0])
        done[0] += more.evaluations
        fit = more if more.cost <= fit.cost else fit
    fit.initial = np.array([getattr(params, n) for n in fit.names], dtype=float)
    fit.initial_cost = float(initial_cost if initial_cost is not None else fit.initial_cost)
    fit.evaluations = done[0]
    after = simulate_records(fit.params, records + validation, controller)
    k = len(records)
    return TwinFit(
        fit=fit,
        records=records,
        validation=validation,
        fits_before=_fits(records, before[:k]),
        fits_after=_fits(records, after[:k]),
        validation_fits_before=_fits(validation, before[k:]),
        validation_fits_after=_fits(validation, after[k:]),
        simulations=after,
        modes=modes,
    )
