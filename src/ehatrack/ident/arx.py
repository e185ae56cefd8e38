"""ARX estimation by linear least squares.

``A(q) y(k) = B(q) u(k - nk) + e(k)``: the one-step predictor is linear in
the parameters, so the prediction-error estimate is the least-squares
solution of ``y(k) = φ(k)ᵀ θ`` over ``k = n0 .. N-1`` with
``φ(k) = [-y(k-1) .. -y(k-na), u(k-nk) .. u(k-nk-nb+1)]``
(scaled normal equations, or :func:`numpy.linalg.lstsq` when ill conditioned).
The covariance is ``λ (ΦᵀΦ)⁻¹``,
``λ = Σε² / (N - d)``.
"""

from __future__ import annotations

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.ident.data import IOData
from ehatrack.ident.excitation import check_excitation
from ehatrack.ident.orders import check_samples, make_orders
from ehatrack.ident.quality import evaluate
from ehatrack.ident.result import IdentResult

__all__ = ["arx", "arx_regression", "arx_solve"]


def arx_regression(u: np.ndarray, y: np.ndarray, na: int, nb: int, nk: int, n0: int):
    """Regressor matrix Φ and target over ``k = n0 .. N-1`` (no zero padding)."""
    n = y.size
    rows = n - n0
    phi = np.empty((rows, na + nb))
    for i in range(1, na + 1):
        phi[:, i - 1] = -y[n0 - i : n - i]
    for j in range(nb):
        s = nk + j
        phi[:, na + j] = u[n0 - s : n - s]
    return phi, y[n0:]


def _lstsq(phi: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Least squares: scaled semi-normal equations when well conditioned, else SVD.

    The normal equations cost one ``d × N`` product (several times faster
    than an SVD for ``N = 40 000``); one step of iterative refinement on the
    residual (when the scaled condition exceeds 1e3) recovers the accuracy
    lost by squaring the condition number, up
    to a scaled condition of 1e8, above which :func:`numpy.linalg.lstsq` is used.
    """
    g = phi.T @ phi
    s = np.sqrt(np.diag(g))
    if np.all(s > 0):
        gs = g / np.outer(s, s)
        cond = np.linalg.cond(gs)
        if cond < 1e8:
            theta = np.linalg.solve(gs, (phi.T @ target) / s) / s
            if cond > 1e3:
                resid = target - phi @ theta
                theta = theta + np.linalg.solve(gs, (phi.T @ resid) / s) / s
            return theta
    theta, *_ = np.linalg.lstsq(phi, target, rcond=None)
    return theta


def arx_solve(u, y, na: int, nb: int, nk: int, n0: int | None = None):
    """Least-squares ``(a, b, residuals, phi)``; ``a`` is monic. Internal building block."""
    if n0 is None:
        n0 = max(na, nb + nk - 1)
    phi, target = arx_regression(u, y, na, nb, nk, n0)
    theta = _lstsq(phi, target)
    a = np.concatenate([[1.0], theta[:na]])
    b = theta[na:]
    return a, b, target - phi @ theta, phi, theta


def arx(
    data: IOData, na: int = 3, nb: int = 3, nk: int = 1, evaluate_fit: bool = True, closed_loop: bool = False
) -> IdentResult:
    """Estimate an ARX model ``A y = q^-nk B u + e`` by least squares.

    Parameters
    ----------
    data : IOData
        Estimation data (not modified); detrend first if it has offsets.
    na, nb, nk : int
        Orders: ``na`` poles, ``nb`` numerator parameters, ``nk >= 1`` delay (samples).
    evaluate_fit : bool, optional
        Compute fit % and residual tests on the estimation data (``.quality``).
    closed_loop : bool, optional
        Data come from a closed loop (affects the input excitation check and
        the residual independence test only; ARX is consistent in closed loop
        when the true noise model is ``1/A``).

    Returns
    -------
    IdentResult

    Raises
    ------
    EhatrackError
        For bad orders, too few samples or an input that does not excite the model.
    """
    orders = make_orders("arx", na, nb, nk)
    n0, d = check_samples(data.n, orders)
    warnings = (
        [] if closed_loop else check_excitation(data.u, orders["nb"], orders["na"], f"the input '{data.input_name}'")
    )
    if closed_loop and np.ptp(data.u) == 0:
        raise EhatrackError("the input is constant: a constant input cannot identify a dynamic model")
    a, b, e, phi, theta = arx_solve(data.u, data.y, orders["na"], orders["nb"], orders["nk"], n0)
    n = e.size
    lam = float(e @ e) / (n - d)
    try:
        cov = lam * np.linalg.inv(phi.T @ phi)
    except np.linalg.LinAlgError:
        cov = lam * np.linalg.pinv(phi.T @ phi)
    names = [f"a{i}" for i in range(1, orders["na"] + 1)] + [f"b{j}" for j in range(orders["nb"])]
    if not np.any(b):
        raise EhatrackError("the estimated numerator is zero: the output does not respond to the input")
    res = IdentResult(
        method="arx",
        b=b,
        a=a,
        nk=orders["nk"],
        ts=data.ts,
        c=np.ones(1),
        d=a.copy(),
        orders=orders,
        params=theta,
        param_names=names,
        cov=cov,
        residuals=e,
        n_used=n,
        warnings=warnings,
        input_name=data.input_name,
        output_name=data.output_name,
        u_offset=data.u_offset,
        y_offset=data.y_offset,
    )
    if evaluate_fit:
        res.quality = evaluate(res, data, closed_loop=closed_loop)
    return res
