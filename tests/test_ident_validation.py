"""Validation that guides: diverging simulations, the verdict for control design and its reasons."""

import re

import numpy as np
import pytest
from scipy.signal import lfilter

from ehatrack.ident import armax, assess, evaluate, from_arrays, oe, welch
from ehatrack.ident.quality import DIVERGENCE_RATIO, format_fit, simulation_fit
from ehatrack.ident.result import IdentResult

B = np.array([0.2, 0.1, 0.05])
F = np.array([1.0, -1.6, 0.89, -0.18])


def _data(n=20000, sigma=0.05, seed=0):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = lfilter(np.r_[0.0, B], F, u) + sigma * rng.standard_normal(n)
    return from_arrays(u, y, ts=0.005)


def _model(b, a, orders=(3, 3, 1)):
    na, nb, nk = orders
    return IdentResult(
        "oe", np.asarray(b, float), np.asarray(a, float), nk, 0.005, np.ones(1), np.ones(1),
        {"na": na, "nb": nb, "nc": 0, "nd": 0, "nk": nk}, np.zeros(na + nb), [], np.eye(na + nb), np.zeros(1), 1,
    )  # fmt: skip


def test_simulation_fit_reports_divergence_not_a_number():
    y = np.sin(np.arange(200) / 5.0)
    assert simulation_fit(y, y) == (100.0, False)
    fit, div = simulation_fit(y, y + 0.5 * (DIVERGENCE_RATIO + 1) * np.std(y) * np.ones(200) * 2)
    assert div and np.isnan(fit)
    assert simulation_fit(y, np.full(200, np.inf))[1]
    assert format_fit(float("nan"), True) == "diverges" and format_fit(95.478) == "95.48 %"


def test_an_unstable_model_is_reported_as_diverging():
    d = _data(6000)
    unstable = _model(B, np.real(np.poly([1.01, 0.6, 0.3])))  # a pole at 1.01: 1.01^6000 ~ 1e26
    q = evaluate(unstable, d, label="validation")
    assert q.sim_diverged and np.isnan(q.fit_simulation)
    assert "fit diverges (simulation" in q.summary() and "e+" not in q.summary()
    doc = q.to_dict()
    assert doc["validation_simulation_diverged"] is True and np.isnan(doc["validation_fit_simulation"])
    v = assess(unstable, q, None)
    assert not v.adequate and "diverges" in v.reasons[0]


def test_the_true_structure_is_adequate():
    est, val = _data(20000, seed=1), _data(20000, seed=2)
    res = oe(est, 3, 3, 1)
    q = evaluate(res, val, label="validation")
    v = assess(res, q, welch(val))
    assert v.adequate, v.summary()
    assert v.verdict.startswith("adequate for control design in 0.5-30 Hz")
    assert v.frequency["max_relative_error"] < 0.1
    assert any("residual tests pass" in r for r in v.reasons)
    assert v.to_dict()["adequate_for_control_design"] is True


def test_a_wrong_gain_is_not_adequate_and_says_where():
    val = _data(20000, seed=2)
    wrong = _model(1.6 * B, F)
    v = assess(wrong, evaluate(wrong, val, label="validation"), welch(val))
    assert not v.adequate and v.verdict.startswith("NOT adequate")
    assert re.search(r"frequency response off by 6\d %", v.verdict)
    assert any("exceeds it at" in r for r in v.reasons)


def test_an_error_at_low_frequency_only_is_adequate_around_crossover():
    """The plant times a lag-lead that doubles the gain at DC and is 1 above a few Hz: the low band fails only."""
    val = _data(40000, seed=3)
    wrong = _model(np.convolve(B, [1.0, -0.96]), np.convolve(F, [1.0, -0.98]), (4, 4, 1))
    v = assess(wrong, evaluate(wrong, val, label="validation"), welch(val), band_hz=(0.5, 30.0))
    assert not v.adequate
    assert v.adequate_from_hz is not None and v.adequate_from_hz < 10.0
    assert f"from {v.adequate_from_hz:.3g} to 30 Hz" in v.verdict


def test_failed_residual_tests_come_with_their_meaning():
    """ARMAX(1,1,1) on third-order data: residual tests fail, and the verdict says what that means."""
    est, val = _data(20000, 0.05, 4), _data(20000, 0.05, 5)
    res = armax(est, 1, 2, 1, 1)
    q = evaluate(res, val, label="validation")
    assert not (q.resid.white and q.resid.independent)
    v = assess(res, q, welch(val))
    text = " ".join(v.reasons)
    assert "not white" in text or "correlate with past inputs" in text
    assert "noise model" in text or "not in the model" in text
    assert v.verdict.split()[0] in ("adequate", "NOT")


def test_without_frequency_response_the_fit_alone_decides():
    val = _data(8000, seed=6)
    res = oe(val, 3, 3, 1)
    v = assess(res, res.quality, None)
    assert v.adequate and "simulation fit alone" in v.verdict and v.data_label == "estimation"
    assert "no held-out data" in v.reasons[0]


@pytest.mark.parametrize("band", [(0.5, 30.0), (2.0, 10.0)])
def test_band_is_reported(band):
    val = _data(20000, seed=7)
    res = oe(val, 3, 3, 1)
    v = assess(res, res.quality, welch(val), band_hz=band)
    assert v.band_hz == band and f"{band[0]:g}-{band[1]:g} Hz" in v.verdict
