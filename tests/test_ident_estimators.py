"""Estimators recover known models (ARX, OE, ARMAX truths), with tolerances that shrink with N."""

import numpy as np
import pytest
from scipy.signal import lfilter

from ehatrack.errors import EhatrackError
from ehatrack.ident import armax, arx, from_arrays, identify, oe, prbs
from ehatrack.model.discrete import DiscreteModel

A = np.array([1.0, -1.5, 0.7, -0.1])  # poles 0.73, 0.43, 0.34 (stable)
B = np.array([1.0, 0.5, 0.2])  # nk = 1
C = np.array([1.0, 0.5, 0.2])
F = np.array([1.0, -1.6, 0.89, -0.18])


def _data(kind, n, sigma, seed=0, nk=1):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    e = sigma * rng.standard_normal(n)
    bf = np.concatenate([np.zeros(nk), B])
    if kind == "arx":
        y = lfilter(bf, A, u) + lfilter([1.0], A, e)
    elif kind == "armax":
        y = lfilter(bf, A, u) + lfilter(C, A, e)
    else:
        y = lfilter(bf, F, u) + e
    return from_arrays(u, y, ts=0.005)


def _err(res, a_true):
    return max(np.max(np.abs(res.a - a_true)), np.max(np.abs(res.b - B)))


@pytest.mark.parametrize("kind, fn, a_true", [("arx", arx, A), ("oe", oe, F), ("armax", armax, A)])
def test_noise_free_data_give_the_true_model(kind, fn, a_true):
    res = fn(_data(kind, 600, 0.0), 3, 3, nk=1) if kind != "armax" else armax(_data("arx", 600, 0.0), 3, 3, 2, 1)
    assert _err(res, a_true) < 1e-6
    assert res.fit_simulation > 99.999
    assert res.fit_prediction > 99.999


@pytest.mark.parametrize(
    "kind, fn, a_true, const",
    [
        ("arx", lambda d: arx(d, 3, 3, 1), A, 4.0),
        ("oe", lambda d: oe(d, 3, 3, 1), F, 6.0),
        ("armax", lambda d: armax(d, 3, 3, 2, 1), A, 6.0),
    ],
)
def test_recovery_with_noise_tolerance_shrinks_with_n(kind, fn, a_true, const):
    """Stated tolerance: max coefficient error <= const / sqrt(N) (noise std 0.3, unit white input)."""
    errs = []
    for n in (2000, 32000):
        res = fn(_data(kind, n, 0.3, seed=n))
        err = _err(res, a_true)
        assert err < const / np.sqrt(n), (n, err)
        errs.append(err)
        # the reported standard deviations are honest: every error within 4.5 sigma
        true = np.concatenate([a_true[1:], B]) if kind != "oe" else np.concatenate([B, a_true[1:]])
        est = res.params[: true.size]
        assert np.all(np.abs(est - true) < 4.5 * res.param_std[: true.size] + 1e-12)
    assert errs[1] < errs[0]


def test_armax_recovers_the_noise_model():
    res = armax(_data("armax", 20000, 0.3, seed=3), 3, 3, 2, 1)
    assert np.max(np.abs(res.c - C)) < 0.05
    assert res.converged


def test_oe_beats_arx_on_oe_data():
    d = _data("oe", 8000, 0.5, seed=5)
    assert _err(oe(d, 3, 3, 1), F) < 0.2 * _err(arx(d, 3, 3, 1), F)


def test_delay_nk_is_recovered():
    d = _data("arx", 4000, 0.1, seed=2, nk=3)
    res = arx(d, 3, 3, 3)
    assert _err(res, A) < 0.05
    assert res.model.relative_degree == 3


def test_result_gives_project_and_python_control_models():
    res = arx(_data("arx", 3000, 0.05), 3, 3, 1)
    m = res.model
    assert isinstance(m, DiscreteModel) and m.ts == 0.005
    np.testing.assert_allclose(m.den, res.a)
    np.testing.assert_allclose(m.num[1:], res.b)
    tf = res.tf()
    assert tf.dt == 0.005
    np.testing.assert_allclose(tf.den[0][0], res.a)
    h = res.noise_tf()
    np.testing.assert_allclose(h.den[0][0], res.a)


def test_identify_dispatch_and_orders_forms():
    d = _data("armax", 3000, 0.2, seed=9)
    r1 = identify(d, "armax", "3,3,2,1")
    r2 = identify(d, "armax", (3, 3, 2, 1))
    r3 = identify(d, "armax", {"na": 3, "nb": 3, "nc": 2, "nk": 1})
    np.testing.assert_allclose(r1.params, r2.params)
    np.testing.assert_allclose(r1.params, r3.params)
    assert identify(d, "armax", "3,3,1").orders["nc"] == 3


def test_estimators_do_not_modify_caller_arrays():
    rng = np.random.default_rng(0)
    u = rng.standard_normal(500)
    y = lfilter([0, 1.0, 0.5], [1, -0.5], u)
    u0, y0 = u.copy(), y.copy()
    d = from_arrays(u, y, ts=0.01)
    for fn in (lambda: arx(d, 1, 2, 1), lambda: oe(d, 1, 2, 1), lambda: armax(d, 1, 2, 1, 1)):
        fn()
    np.testing.assert_array_equal(u, u0)
    np.testing.assert_array_equal(y, y0)
    assert not d.u.flags.writeable


def test_oe_warns_on_an_integrating_plant():
    u = prbs(3000, 1.0, hold=4, seed=1)
    y = lfilter([0, 0.1, 0.05], [1, -1.5, 0.5], u)  # pole at 1
    res = oe(from_arrays(u - u.mean(), y - y.mean(), ts=0.005), 2, 2, 1)
    assert any("integrating" in w for w in res.warnings)


@pytest.mark.parametrize(
    "orders, msg",
    [
        ((3, 0, 1), "nb must be at least 1"),
        ((3, 3, 0), "nk must be at least 1"),
        ((-1, 3, 1), "must not be negative"),
        ((2.5, 3, 1), "must be an integer"),
    ],
)
def test_bad_orders_are_rejected(orders, msg):
    d = _data("arx", 200, 0.1)
    with pytest.raises(EhatrackError, match=msg):
        identify(d, "arx", orders)


def test_too_few_samples_and_constant_input():
    d = _data("arx", 12, 0.1)
    with pytest.raises(EhatrackError, match="too few samples"):
        arx(d, 3, 3, 1)
    with pytest.raises(EhatrackError, match="constant"):
        oe(from_arrays(np.ones(300), np.arange(300.0), ts=0.1), 2, 2, 1)
    with pytest.raises(EhatrackError, match="constant"):
        arx(from_arrays(np.ones(300), np.arange(300.0), ts=0.1), 2, 2, 1)
    with pytest.raises(EhatrackError, match="OE needs a denominator"):
        identify(_data("oe", 300, 0.1), "oe", (0, 2, 1))
