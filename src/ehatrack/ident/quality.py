"""Quality measures of an identified model, MATLAB-compatible and labelled.

* fit % (``compare``): ``100 (1 - ‖y - ŷ‖ / ‖y - mean(y)‖)``, with ŷ either the
  **simulation** ``G u`` (initial state estimated by least squares, or zero)
  or the **one-step prediction** ``ŷ(k|k-1) = y - H⁻¹(y - G u)``;
* loss function ``V = det(Σεεᵀ/N)`` (the mean squared one-step error for SISO),
  FPE ``V (1 + d/N)/(1 - d/N)`` and normalised AIC ``log V + 2d/N``;
* residual analysis (``resid``): auto-correlation of ε and cross-correlation
  of u and ε with 99 % confidence bounds, and the two portmanteau tests.

Samples ``0 .. n0-1`` (``n0 = max(na, nb + nk - 1, nc, nd)``) are the initial
conditions of the predictor; fits, losses and correlations use ``k >= n0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import toeplitz
from scipy.signal import lfilter
from scipy.stats import chi2, norm

from ehatrack.errors import EhatrackError
from ehatrack.ident._poly import bfull, bj_residuals, noise_residuals, oe_residuals

__all__ = [
    "fit_percent",
    "simulation_fit",
    "format_fit",
    "DIVERGENCE_RATIO",
    "loss",
    "fpe",
    "aic",
    "simulate",
    "prediction_errors",
    "predict",
    "residual_analysis",
    "evaluate",
    "ResidualTest",
    "Quality",
    "warmup",
]


def fit_percent(y, yhat) -> float:
    """MATLAB's normalised root-mean-square fit, %.

    ``100 (1 - ‖y - ŷ‖ / ‖y - mean(y)‖)``; 100 is a perfect fit, 0 is no
    better than the mean, and it can be negative.

    Raises
    ------
    EhatrackError
        If ``y`` is constant or the lengths differ.
    """
    y = np.asarray(y, dtype=float)
    yhat = np.asarray(yhat, dtype=float)
    if y.shape != yhat.shape:
        raise EhatrackError(f"fit: y and ŷ differ in length ({y.size} and {yhat.size})")
    den = np.linalg.norm(y - y.mean())
    if den == 0:
        raise EhatrackError("fit: the measured output is constant, the fit is undefined")
    num = np.linalg.norm(y - yhat)
    return float(100.0 * (1.0 - num / den)) if np.isfinite(num) else -np.inf


#: A simulation whose error norm exceeds this multiple of the output's spread
#: ``‖y - mean y‖`` (a "fit" below -900 %) is reported as diverging, not as a fit.
DIVERGENCE_RATIO = 10.0


def simulation_fit(y, yhat) -> tuple[float, bool]:
    """Fit % of a simulated output, or NaN and ``True`` when the simulation diverges.

    A simulation diverges when it is not finite or its error is more than
    :data:`DIVERGENCE_RATIO` times the output's spread: an unstable (or
    integrating) model driven open loop runs away from the data, and the
    number ``fit_percent`` would give (e.g. -1e137 %) says nothing.

    Returns
    -------
    fit : float
        Fit %, NaN if diverged.
    diverged : bool
    """
    y = np.asarray(y, dtype=float)
    yhat = np.asarray(yhat, dtype=float)
    if not np.all(np.isfinite(yhat)):
        return float("nan"), True
    with np.errstate(over="ignore", invalid="ignore"):
        fit = fit_percent(y, yhat)
    if not np.isfinite(fit) or fit < 100.0 * (1.0 - DIVERGENCE_RATIO):
        return float("nan"), True
    return fit, False


def format_fit(fit, diverged: bool = False) -> str:
    """``"95.48 %"``, or ``"diverges"`` for a diverging simulation."""
    if diverged or fit is None or not np.isfinite(fit):
        return "diverges"
    return f"{fit:.2f} %"


def loss(e) -> float:
    """Loss function ``V = det(Σ e eᵀ / N)``; for one output the mean of ``e²``."""
    e = np.asarray(e, dtype=float)
    return float(np.mean(e**2))


def fpe(e, d: int) -> float:
    """Akaike's final prediction error ``V (1 + d/N) / (1 - d/N)``, ``N = len(e)``.

    Parameters
    ----------
    e : array_like
        One-step prediction errors over the criterion window.
    d : int
        Number of estimated parameters.
    """
    n = np.asarray(e).size
    if n <= d:
        raise EhatrackError(f"FPE needs more residuals ({n}) than parameters ({d})")
    return float(loss(e) * (1 + d / n) / (1 - d / n))


def aic(e, d: int) -> float:
    """MATLAB's normalised Akaike information criterion ``log V + 2 d / N``."""
    n = np.asarray(e).size
    return float(np.log(loss(e)) + 2.0 * d / n)


def warmup(res) -> int:
    """The number n0 of leading samples used as predictor initial conditions."""
    o = res.orders
    return int(max(o["na"], o["nb"] + o["nk"] - 1, o.get("nc", 0), o.get("nd", 0)))


def simulate(res, u, y=None, ic: str = "estimate") -> np.ndarray:
    """Simulated output ``G(q) u`` of an identified model.

    Parameters
    ----------
    res : IdentResult
        The model (``b``, ``a``, ``nk``).
    u : array_like
        Input, same units as the estimation data (detrended if they were).
    y : array_like, optional
        Measured output; needed for ``ic="estimate"``.
    ic : {"estimate", "zero"}, optional
        ``zero`` starts the filter at rest; ``estimate`` (MATLAB ``compare``'s
        default) adds the free response whose initial state best fits ``y`` in
        the least-squares sense.

    Returns
    -------
    ndarray
        ŷ, units of y.
    """
    u = np.asarray(u, dtype=float)
    num, den = bfull(res.b, res.nk), np.asarray(res.a, dtype=float)
    ysim = lfilter(num, den, u)
    if ic == "zero":
        return ysim
    if ic != "estimate":
        raise EhatrackError(f"unknown initial condition '{ic}' (use estimate or zero)")
    if y is None:
        raise EhatrackError("estimating the initial state needs the measured output y")
    y = np.asarray(y, dtype=float)
    nz = max(num.size, den.size) - 1
    basis = np.empty((u.size, nz))
    zeros = np.zeros(u.size)
    for i in range(nz):
        zi = np.zeros(nz)
        zi[i] = 1.0
        basis[:, i], _ = lfilter(num, den, zeros, zi=zi)
    with np.errstate(all="ignore"):
        ok = np.all(np.isfinite(basis)) and np.all(np.isfinite(ysim))
        if not ok:
            return ysim
        x0, *_ = np.linalg.lstsq(basis, y - ysim, rcond=None)
        return ysim + basis @ x0


def prediction_errors(res, u, y) -> np.ndarray:
    """One-step prediction errors ``ε = H⁻¹ (y - G u) = (D/C)(y - B/F u)``.

    For ARX/ARMAX ``ε = (A y - B u)/C`` with ``A y - B u`` taken from
    ``k = n0`` on (ε = 0 before) and the initial state of ``1/C`` estimated
    (as in the estimator); for OE ``ε = y - B/F u`` with the initial state
    estimated; for Box–Jenkins ``ε = (D/C)(y - B/F u)`` with both initial
    states estimated.
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if res.d.size == res.a.size and np.array_equal(res.d, res.a):
        # ARX / ARMAX: ε = (A y - B u)/C, never forms the (possibly unstable) B/A u;
        # A y - B u exists from k = n0 on, where the 1/C filter starts at rest.
        w = lfilter(res.a, [1.0], y) - lfilter(bfull(res.b, res.nk), [1.0], u)
        return noise_residuals(w, np.asarray(res.c, dtype=float), warmup(res))[0]
    if res.c.size == 1 and res.d.size == 1:
        # OE: ε = y - B/F u with the initial state estimated (as in the estimator).
        return (
            oe_residuals(np.asarray(res.b, float), np.asarray(res.a, float), res.nk, u, y, warmup(res))[0]
            / res.c[0]
            * res.d[0]
        )
    # Box-Jenkins (and any other H = C/D): ε = (D/C)(y - B/F u), initial states estimated.
    return bj_residuals(res.b, res.a, res.c, res.d, res.nk, u, y, warmup(res))[0]


def predict(res, u, y) -> np.ndarray:
    """One-step-ahead prediction ``ŷ(k|k-1) = y(k) - ε(k)``."""
    return np.asarray(y, dtype=float) - prediction_errors(res, u, y)


def _xcorr(x: np.ndarray, z: np.ndarray, maxlag: int) -> np.ndarray:
    """``R(τ) = (1/N) Σ_k x(k) z(k-τ)`` for ``τ = -maxlag .. maxlag``."""
    n = x.size
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    c = np.fft.irfft(np.fft.rfft(x, nfft) * np.conj(np.fft.rfft(z, nfft)), nfft) / n
    return np.concatenate([c[-maxlag:], c[: maxlag + 1]]) if maxlag else c[:1]


@dataclass
class ResidualTest:
    """Residual auto-correlation and input–residual cross-correlation.

    Attributes
    ----------
    lags : ndarray
        ``0 .. M`` for the auto-correlation.
    auto : ndarray
        Normalised auto-correlation ``ρ_ε(τ)``.
    auto_bound : float
        99 % bound ``z₀.₉₉₅ / √N`` for a white ε.
    cross_lags : ndarray
        ``-M .. M``; positive τ pairs ε(k) with the earlier input u(k-τ).
    cross : ndarray
        Normalised ``ρ_εu(τ)``.
    cross_bound : float
        99 % bound ``z₀.₉₉₅ √(Σ ρ_ε(k) ρ_u(k) / N)`` (accounts for a coloured input).
    q_white, p_white : float
        Ljung–Box statistic over lags 1..M and its χ²(M) p-value.
    q_indep, p_indep : float
        ``N r̂ᵀ R_u⁻¹ r̂`` over lags ``tau0 .. M`` and its χ² p-value.
    white, independent : bool
        Tests passed at the 1 % level.
    tau0 : int
        First lag of the independence test: 0, or 1 for closed-loop data
        (where u(k) legitimately depends on ε(k) through the controller).
    """

    lags: np.ndarray
    auto: np.ndarray
    auto_bound: float
    cross_lags: np.ndarray
    cross: np.ndarray
    cross_bound: float
    q_white: float
    p_white: float
    q_indep: float
    p_indep: float
    tau0: int
    confidence: float = 0.99

    @property
    def white(self) -> bool:
        """ε passes the whiteness test."""
        return bool(self.p_white >= 1 - self.confidence)

    @property
    def independent(self) -> bool:
        """ε passes the independence-from-past-inputs test."""
        return bool(self.p_indep >= 1 - self.confidence)

    def to_dict(self) -> dict:
        """Plain numbers."""
        return {
            "confidence": self.confidence,
            "max_lag": int(self.lags[-1]),
            "auto_correlation": [float(v) for v in self.auto],
            "auto_bound": self.auto_bound,
            "cross_correlation": [float(v) for v in self.cross],
            "cross_bound": self.cross_bound,
            "auto_outside": int(np.sum(np.abs(self.auto[1:]) > self.auto_bound)),
            "cross_outside": int(np.sum(np.abs(self.cross) > self.cross_bound)),
            "white": self.white,
            "p_white": self.p_white,
            "independent": self.independent,
            "p_independent": self.p_indep,
            "independence_from_lag": self.tau0,
        }


def residual_analysis(e, u, maxlag: int = 25, confidence: float = 0.99, closed_loop: bool = False) -> ResidualTest:
    """Residual tests of MATLAB's ``resid`` with portmanteau summaries.

    Parameters
    ----------
    e : array_like
        Prediction errors over the criterion window.
    u : array_like
        Input over the same window.
    maxlag : int, optional
        Largest lag M, samples.
    confidence : float, optional
        Confidence level of the bounds and tests.
    closed_loop : bool, optional
        Start the independence test at lag 1 (feedback makes u(k) depend on ε(k)).
    """
    e = np.asarray(e, dtype=float)
    u = np.asarray(u, dtype=float)
    n = e.size
    maxlag = int(min(maxlag, n // 4))
    if maxlag < 1:
        raise EhatrackError(f"residual analysis needs at least 8 residuals, got {n}")
    uc = u - u.mean()
    ree = _xcorr(e, e, maxlag)[maxlag:]
    ruu = _xcorr(uc, uc, maxlag)[maxlag:]
    if ruu[0] <= 0:
        raise EhatrackError("residual analysis: the input is constant over the window")
    if ree[0] <= 0:  # a perfect fit: nothing left to correlate
        ree = np.zeros(maxlag + 1)
        ree[0] = 1.0
        e = np.zeros_like(e)
    rho_e = ree / ree[0]
    rho_u = ruu / ruu[0]
    reu = _xcorr(e, uc, maxlag) / np.sqrt(ree[0] * ruu[0])
    z = norm.ppf(0.5 + confidence / 2)
    auto_bound = float(z / np.sqrt(n))
    sym_e = np.concatenate([rho_e[:0:-1], rho_e])
    sym_u = np.concatenate([rho_u[:0:-1], rho_u])
    cross_bound = float(z * np.sqrt(max(np.sum(sym_e * sym_u), 0.0) / n))
    k = np.arange(1, maxlag + 1)
    q_white = float(n * (n + 2) * np.sum(rho_e[1:] ** 2 / (n - k)))
    p_white = float(chi2.sf(q_white, maxlag))
    tau0 = 1 if closed_loop else 0
    r = reu[maxlag + tau0 :]
    ru = toeplitz(rho_u[: r.size])
    try:
        q_indep = float(n * r @ np.linalg.solve(ru, r))
    except np.linalg.LinAlgError:
        q_indep = float(n * r @ np.linalg.pinv(ru) @ r)
    p_indep = float(chi2.sf(q_indep, r.size))
    return ResidualTest(
        np.arange(maxlag + 1),
        rho_e,
        auto_bound,
        np.arange(-maxlag, maxlag + 1),
        reu,
        cross_bound,
        q_white,
        p_white,
        q_indep,
        p_indep,
        tau0,
        confidence,
    )


@dataclass
class Quality:
    """Quality of a model on one data set.

    Attributes
    ----------
    label : str
        ``"estimation"`` or ``"validation"``.
    fit_simulation : float
        Fit %, ŷ = simulation ``G u`` (initial state per ``ic``).
    fit_prediction : float
        Fit %, ŷ = one-step-ahead prediction.
    mse_prediction : float
        Mean squared one-step prediction error, units of y squared.
    n0 : int
        Leading samples excluded (initial conditions).
    ic : str
        Initial state of the simulation (``estimate`` or ``zero``).
    resid : ResidualTest
        Residual tests.
    time, y, y_sim, y_pred, e, u : ndarray
        Signals over the window, kept for plots.
    fit_closed_loop : float or None
        Fit %, ŷ = simulation of the identified plant in the experiment's
        closed loop ``r -> y`` (closed-loop data only).
    y_cl : ndarray or None
        That closed-loop simulation over the window.
    sim_diverged, cl_diverged : bool
        The open-loop (closed-loop) simulation diverges (:func:`simulation_fit`);
        its fit is then NaN and reported as "diverges".
    """

    label: str
    fit_simulation: float
    fit_prediction: float
    mse_prediction: float
    n0: int
    ic: str
    resid: ResidualTest
    time: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    y_sim: np.ndarray = field(repr=False)
    y_pred: np.ndarray = field(repr=False)
    e: np.ndarray = field(repr=False)
    u: np.ndarray = field(repr=False)
    fit_closed_loop: float | None = None
    y_cl: np.ndarray | None = field(default=None, repr=False)
    sim_diverged: bool = False
    cl_diverged: bool = False

    def set_closed_loop(self, y_cl: np.ndarray) -> None:
        """Store the closed-loop simulation over the window and its fit (or its divergence)."""
        self.y_cl = y_cl
        self.fit_closed_loop, self.cl_diverged = simulation_fit(self.y, y_cl)

    @property
    def fit_validated(self) -> tuple[float | None, str]:
        """The fit that judges the plant model on these data, and what it is.

        The closed-loop simulation for closed-loop data, else the open-loop
        simulation; ``(None, ...)`` when that simulation diverges.
        """
        if self.fit_closed_loop is not None or self.cl_diverged:
            return (None if self.cl_diverged else self.fit_closed_loop), "closed-loop simulation r -> y"
        return (None if self.sim_diverged else self.fit_simulation), "simulation"

    def to_dict(self) -> dict:
        """Plain numbers, keys prefixed by nothing for estimation data, ``validation_`` otherwise."""
        out = {
            "fit_simulation": self.fit_simulation,
            "fit_prediction": self.fit_prediction,
            "mse_prediction": self.mse_prediction,
            "fit_definition": (
                "fit % = 100 (1 - |y - yhat| / |y - mean(y)|); fit_simulation: "
                f"yhat = G u, initial state {self.ic}; fit_prediction: yhat = "
                "one-step-ahead prediction"
            ),
            "simulation_diverged": self.sim_diverged,
            "residual_test": self.resid.to_dict(),
        }
        if self.fit_closed_loop is not None or self.cl_diverged:
            out["fit_closed_loop_simulation"] = self.fit_closed_loop
            out["closed_loop_simulation_diverged"] = self.cl_diverged
        if self.label != "estimation":
            out = {f"{self.label}_{k}": v for k, v in out.items()}
        return out

    def summary(self) -> str:
        """Labelled fits and residual test verdicts."""
        r = self.resid
        cl = self.fit_closed_loop is not None or self.cl_diverged
        s = (
            f"  {self.label} data: fit {format_fit(self.fit_simulation, self.sim_diverged)} (simulation, "
            f"ic {self.ic}), {self.fit_prediction:.2f} % (one-step prediction)"
        )
        if cl:
            s += f", {format_fit(self.fit_closed_loop, self.cl_diverged)} (closed-loop simulation r -> y)"
        if self.sim_diverged:
            s += (
                f"\n  note: the open-loop simulation diverges (its error exceeds {DIVERGENCE_RATIO:g} times the "
                "output's spread): the model is integrating or unstable and the logged input drives it away; "
                "judge it by the " + ("closed-loop simulation and the " if cl else "") + "frequency response"
            )
        elif self.fit_simulation < 0:
            s += (
                "\n  note: the open-loop simulation drifts (an integrating or unstable model "
                "driven by the logged input); judge it by the "
                + ("closed-loop simulation and the " if cl else "")
                + "frequency response"
            )
        s += (
            f"\n  residuals ({self.label}): whiteness {'passed' if r.white else 'FAILED'} "
            f"(p = {r.p_white:.3g}), independence from u {'passed' if r.independent else 'FAILED'} "
            f"(p = {r.p_indep:.3g}), 99 % bounds, {int(r.lags[-1])} lags"
        )
        return s


def evaluate(
    res, data, label: str = "estimation", ic: str = "estimate", maxlag: int = 25, closed_loop: bool = False
) -> Quality:
    """Fit %, prediction error and residual tests of ``res`` on ``data``.

    Parameters
    ----------
    res : IdentResult
        The model.
    data : IOData
        Data prepared like the estimation data (same detrending).
    label : str, optional
        ``estimation`` or ``validation``.
    ic : {"estimate", "zero"}, optional
        Initial state of the simulation.
    maxlag : int, optional
        Lags of the residual analysis.
    closed_loop : bool, optional
        Data from a closed loop (see :func:`residual_analysis`).
    """
    n0 = warmup(res)
    if data.n - n0 < 8:
        raise EhatrackError(f"{data.n} samples are too few to evaluate a model that needs {n0} initial ones")
    with np.errstate(all="ignore"):
        e = prediction_errors(res, data.u, data.y)
        ysim = simulate(res, data.u, data.y, ic=ic)
    w = slice(n0, None)
    y = data.y[w]
    fit_sim, diverged = simulation_fit(y, ysim[w])
    q = Quality(
        label=label,
        fit_simulation=fit_sim,
        sim_diverged=diverged,
        fit_prediction=fit_percent(y, y - e[w]),
        mse_prediction=loss(e[w]),
        n0=n0,
        ic=ic,
        resid=residual_analysis(e[w], data.u[w], maxlag=maxlag, closed_loop=closed_loop),
        time=data.time[w],
        y=y,
        y_sim=ysim[w],
        y_pred=y - e[w],
        e=e[w],
        u=data.u[w],
    )
    return q
