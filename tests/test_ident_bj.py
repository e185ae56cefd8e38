"""Box–Jenkins by PEM against known systems: open loop, coloured noise, non-minimum phase, closed loop."""

import numpy as np
import pytest
from scipy.signal import lfilter

from ehatrack.errors import EhatrackError
from ehatrack.ident import armax, bj, from_arrays, identify, oe, parse_orders, prbs

B = np.array([0.2, 0.1, 0.05])
F = np.array([1.0, -1.6, 0.89, -0.18])
C = np.array([1.0, 0.5])
D = np.array([1.0, -0.9])  # slow, strongly coloured disturbance
TRUTH = np.concatenate([B, C[1:], D[1:], F[1:]])  # parameter order b, c, d, f

# A stable relative of eq. (10): its zeros (0.7604 and the non-minimum-phase 11.642), poles 0.98, 0.6061, 0.2792.
NMP_B = -0.03093 * np.real(np.poly([0.7604, 11.642]))
NMP_F = np.real(np.poly([0.98, 0.6061, 0.2792]))


def _data(n, sigma, seed, b=B, f=F, c=C, d=D):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = lfilter(np.concatenate([[0.0], b]), f, u) + lfilter(c, d, sigma * rng.standard_normal(n))
    return from_arrays(u, y, ts=0.005)


def test_noise_free_data_give_the_true_plant():
    res = bj(_data(800, 0.0, 0), 3, 1, 1, 3, 1)
    np.testing.assert_allclose(res.b, B, atol=1e-7)
    np.testing.assert_allclose(res.a, F, atol=1e-7)
    assert res.fit_simulation > 99.999


def test_recovers_plant_and_noise_model_within_reported_uncertainty():
    """Over several records, every parameter within 4 standard deviations; rms of the z-scores near 1."""
    z = []
    for seed in range(4):
        res = bj(_data(10000, 0.3, seed + 10), 3, 1, 1, 3, 1, evaluate_fit=False)
        assert res.converged
        z.append((res.params - TRUTH) / res.param_std)
    z = np.array(z)
    assert np.all(np.abs(z) < 4.0), z
    assert 0.3 < np.sqrt(np.mean(z**2)) < 1.6


def test_plant_error_shrinks_with_n():
    errs = []
    for n in (4000, 40000):
        res = bj(_data(n, 0.3, n), 3, 1, 1, 3, 1, evaluate_fit=False)
        errs.append(max(np.max(np.abs(res.b - B)), np.max(np.abs(res.a - F))))
    assert errs[1] < 0.6 * errs[0]


def test_bj_beats_armax_and_oe_under_coloured_noise():
    """ARMAX ties the noise to the plant's denominator and OE ignores the colour: both lose to BJ on the plant."""
    d = _data(8000, 0.3, 5)

    def plant_err(r):
        return max(np.max(np.abs(r.b - B)), np.max(np.abs(r.a - F)))

    e_bj = plant_err(bj(d, 3, 1, 1, 3, 1, evaluate_fit=False))
    e_armax = plant_err(armax(d, 3, 3, 3, 1, evaluate_fit=False))
    e_oe = plant_err(oe(d, 3, 3, 1, evaluate_fit=False))
    assert e_bj < 0.7 * e_armax and e_bj < e_oe


def test_non_minimum_phase_zero_is_recovered():
    d = _data(20000, 0.01, 3, b=NMP_B, f=NMP_F)
    res = bj(d, 3, 1, 1, 3, 1)
    z = res.model.zeros()
    assert np.min(np.abs(z - 11.642)) < 0.05 * 11.642
    assert np.min(np.abs(z - 0.7604)) < 0.02
    np.testing.assert_allclose(np.sort(np.abs(res.model.poles())), [0.2792, 0.6061, 0.98], atol=5e-3)
    assert res.quality.resid.white and res.quality.resid.independent


def test_closed_loop_direct_bj_with_the_true_noise_orders():
    """Under P control with a coloured disturbance, BJ (direct method) stays consistent; OE (H = 1) is biased."""
    rng = np.random.default_rng(7)
    n, kp = 15000, 0.5
    r = prbs(n, 1.0, hold=3, seed=7)
    v = lfilter(C, D, 0.1 * rng.standard_normal(n))
    x = np.zeros(n)  # noise-free plant output: F x = q^-1 B u, stepped with the loop
    u = np.zeros(n)
    for k in range(n):
        past = [(k - i) for i in (1, 2, 3)]
        x[k] = sum(-F[i] * x[j] + B[i - 1] * u[j] for i, j in zip((1, 2, 3), past, strict=True) if j >= 0)
        u[k] = kp * (r[k] - x[k] - v[k])
    d = from_arrays(u, x + v, ts=0.005)
    res = bj(d, 3, 1, 1, 3, 1, closed_loop=True, evaluate_fit=False)
    e_bj = max(np.max(np.abs(res.b - B)), np.max(np.abs(res.a - F)))
    r_oe = oe(d, 3, 3, 1, closed_loop=True, evaluate_fit=False)
    e_oe = max(np.max(np.abs(r_oe.b - B)), np.max(np.abs(r_oe.a - F)))
    assert e_bj < 0.05
    assert e_oe > 2 * e_bj


def test_orders_syntax_and_identify_dispatch():
    o = parse_orders("3,1,1,3,1", "bj")
    assert (o["nb"], o["nc"], o["nd"], o["na"], o["nk"]) == (3, 1, 1, 3, 1)
    res = identify(_data(3000, 0.1, 1), "bj", "3,1,1,3,1")
    assert res.method == "bj" and res.model.name == "BJ(3,1,1,3,1)"
    assert [n[0] for n in res.param_names] == list("bbbcdfff")
    text = res.summary()
    assert "F(z^-1)" in text and "C(z^-1)" in text and "D(z^-1)" in text
    with pytest.raises(EhatrackError, match="nb,nc,nd,nf,nk"):
        parse_orders("3,3,1", "bj")
    with pytest.raises(EhatrackError, match="no noise denominator"):
        identify(_data(300, 0.1, 1), "armax", {"na": 2, "nb": 2, "nk": 1, "nd": 1})


def test_bad_data():
    with pytest.raises(EhatrackError, match="too few samples"):
        bj(_data(20, 0.1, 0), 3, 2, 2, 3, 1)
    d = _data(500, 0.1, 0)
    with pytest.raises(EhatrackError, match="constant"):
        bj(from_arrays(np.ones(500), d.y, ts=0.005), 3, 1, 1, 3, 1)
    with pytest.raises(EhatrackError, match="persistently exciting"):
        bj(from_arrays(np.sin(0.3 * np.arange(500)), d.y, ts=0.005), 3, 1, 1, 3, 1)
