"""Fit %, loss, FPE, AIC and residual tests against hand-computed values."""

import numpy as np
import pytest
from scipy.signal import lfilter

from ehatrack.errors import EhatrackError
from ehatrack.ident import arx, fit_percent, fpe, from_arrays, oe, residual_analysis, simulate
from ehatrack.ident.quality import aic, loss

U = np.array([1.0, 0.0, -1.0, 1.0, 1.0, 0.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0, 1.0, -1.0])
Y = np.array([0.0, 0.9, 0.6, -0.8, 0.5, 1.3, 0.7, -0.6, -0.2, 1.1, -0.4, -0.1, 1.0, 1.4])


def test_fit_percent_by_hand():
    # ||y - yhat|| = 1, ||y - mean|| = sqrt(5)
    assert fit_percent([1, 2, 3, 4], [1, 2, 3, 3]) == pytest.approx(100 * (1 - 1 / np.sqrt(5)))
    assert fit_percent([1, 2, 3], [1, 2, 3]) == 100.0
    assert fit_percent([1, 2, 3], [2, 2, 2]) == pytest.approx(0.0)
    with pytest.raises(EhatrackError, match="constant"):
        fit_percent([2, 2, 2], [1, 2, 3])


def test_loss_fpe_aic_by_hand():
    e = np.array([1.0, -1.0, 1.0, -1.0])
    assert loss(e) == 1.0
    assert fpe(e, 1) == pytest.approx((1 + 1 / 4) / (1 - 1 / 4))
    assert aic(e, 1) == pytest.approx(0.0 + 2 / 4)
    with pytest.raises(EhatrackError):
        fpe(e, 4)


def test_arx_first_order_on_small_data_matches_hand_computation():
    # ARX(1,1,1): y(k) = -a1 y(k-1) + b0 u(k-1), k = 1..13 (13 equations)
    phi = np.column_stack([-Y[:-1], U[:-1]])
    t = Y[1:]
    g = phi.T @ phi
    det = g[0, 0] * g[1, 1] - g[0, 1] ** 2
    rhs = phi.T @ t
    a1 = (g[1, 1] * rhs[0] - g[0, 1] * rhs[1]) / det  # Cramer's rule
    b0 = (g[0, 0] * rhs[1] - g[0, 1] * rhs[0]) / det
    e = t - phi @ np.array([a1, b0])
    n, d = e.size, 2
    v = np.sum(e**2) / n
    res = arx(from_arrays(U, Y, ts=0.1), 1, 1, 1)
    assert res.a[1] == pytest.approx(a1, rel=1e-12)
    assert res.b[0] == pytest.approx(b0, rel=1e-12)
    assert res.n_used == 13
    assert res.loss == pytest.approx(v, rel=1e-12)
    assert res.fpe == pytest.approx(v * (1 + d / n) / (1 - d / n), rel=1e-12)
    assert res.aic == pytest.approx(np.log(v) + 2 * d / n, rel=1e-12)
    fit_pred = 100 * (1 - np.linalg.norm(e) / np.linalg.norm(t - t.mean()))
    assert res.fit_prediction == pytest.approx(fit_pred, rel=1e-12)
    # covariance lambda (Phi^T Phi)^-1 with lambda = sum e^2 / (N - d)
    cov = np.sum(e**2) / (n - d) * np.linalg.inv(g)
    np.testing.assert_allclose(res.param_std, np.sqrt(np.diag(cov)), rtol=1e-10)
    # simulation from rest, by a hand loop
    ys = np.zeros_like(Y)
    for k in range(1, Y.size):
        ys[k] = -a1 * ys[k - 1] + b0 * U[k - 1]
    np.testing.assert_allclose(simulate(res, U, ic="zero"), ys, atol=1e-12)
    # estimated initial state never fits worse than rest
    assert fit_percent(Y, simulate(res, U, Y, ic="estimate")) >= fit_percent(Y, ys) - 1e-9


def test_fit_labels_in_summary_and_json():
    res = arx(from_arrays(U, Y, ts=0.1), 1, 1, 1)
    s = res.summary()
    assert "(simulation" in s and "(one-step prediction)" in s
    doc = res.to_dict()
    assert "one-step" in doc["fit_definition"] and "simulation" in doc["fit_definition"]
    assert doc["model"]["a"][0] == 1.0


def _third_order(n=4000, seed=0):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = lfilter([0, 0.5, 0.4, 0.3], [1, -1.2, 0.61, -0.12], u) + 0.05 * rng.standard_normal(n)
    return from_arrays(u, y, ts=0.005)


def test_residual_tests_flag_a_model_of_too_low_order():
    d = _third_order()
    low = arx(d, 1, 1, 1).quality.resid
    assert not low.white and not low.independent
    assert np.sum(np.abs(low.auto[1:]) > low.auto_bound) > 3
    good = oe(d, 3, 3, 1).quality.resid
    assert good.white and good.independent


def test_residual_bounds_are_the_99_percent_values():
    rng = np.random.default_rng(4)
    e, u = rng.standard_normal(10000), rng.standard_normal(10000)
    r = residual_analysis(e, u, maxlag=20)
    assert r.auto_bound == pytest.approx(2.5758 / 100, rel=1e-4)
    assert r.cross_bound == pytest.approx(2.5758 / 100, rel=0.05)  # white u: same bound
    assert r.auto[0] == 1.0 and r.cross_lags[0] == -20 and r.cross.size == 41
    # residual correlated with the previous input is caught at lag 1
    r2 = residual_analysis(e + 0.3 * np.roll(u, 1), u, maxlag=20)
    assert not r2.independent
    assert abs(r2.cross[21]) > r2.cross_bound


def test_validation_quality_and_no_mutation():
    d = _third_order(3000, seed=2)
    y0 = d.y.copy()
    from ehatrack.ident import evaluate, split

    est, val = split(d, 0.6)
    res = oe(est, 3, 3, 1)
    q = evaluate(res, val, label="validation")
    assert q.fit_simulation > 90 and q.to_dict()["validation_fit_simulation"] == q.fit_simulation
    np.testing.assert_array_equal(d.y, y0)
