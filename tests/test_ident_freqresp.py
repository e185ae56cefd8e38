"""Non-parametric frequency response (spa, Welch) against known systems, open and closed loop."""

import numpy as np
import pytest
from scipy.signal import lfilter

from ehatrack.errors import EhatrackError
from ehatrack.ident import compare_response, from_arrays, model_response, prbs, spa, welch
from ehatrack.model.discrete import DiscreteModel

B = np.array([0.2, 0.1, 0.05])
F = np.array([1.0, -1.6, 0.89, -0.18])
TRUE = DiscreteModel.from_zinv(B, F, 1, 0.005)


def _open_loop(n, sigma, seed):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = lfilter(np.r_[0.0, B], F, u) + lfilter([1.0, 0.5], [1.0, -0.8], sigma * rng.standard_normal(n))
    return from_arrays(u, y, ts=0.005)


def _closed_loop(n, sigma, seed, kp=0.5):
    """P control, reference PRBS; the noise enters the loop through the measurement."""
    rng = np.random.default_rng(seed)
    r = prbs(n, 1.0, hold=1, seed=seed)
    v = lfilter([1.0], [1.0, -0.5], sigma * rng.standard_normal(n))
    x, u = np.zeros(n), np.zeros(n)
    for k in range(n):
        x[k] = sum(-F[i] * x[k - i] + B[i - 1] * u[k - i] for i in (1, 2, 3) if k - i >= 0)
        u[k] = kp * (r[k] - x[k] - v[k])
    return from_arrays(u, x + v, ts=0.005, extra={"r": r})


@pytest.mark.parametrize("estimator", [spa, welch])
def test_bands_cover_the_true_response(estimator):
    """Over 12 records the true response lies in the 99 % disc at about 99 % of the frequencies."""
    cover = []
    for seed in range(12):
        frf = estimator(_open_loop(8000, 0.5, seed))
        g = model_response(TRUE, frf.freq_hz)
        cover.append(np.mean(np.abs(g - frf.response) <= frf.region_radius()))
        assert frf.freq_hz[0] > 0 and frf.freq_hz[-1] < 100.0
    assert 0.97 <= np.mean(cover) <= 1.0


def test_estimate_converges_to_the_truth_and_models_are_judged():
    frf = welch(_open_loop(40000, 0.05, 1))
    cmp = compare_response(TRUE, frf, (0.5, 30.0))
    assert cmp["judged"] > 100 and cmp["max_relative_error"] < 0.1
    assert np.median(cmp["relative_error"]) < 0.03
    wrong = DiscreteModel.from_zinv(1.5 * B, F, 1, 0.005)  # +3.5 dB everywhere
    cmp = compare_response(wrong, frf, (0.5, 30.0))
    assert np.median(cmp["relative_error"]) == pytest.approx(0.5, abs=0.02)
    assert cmp["max_relative_error"] > 0.45
    assert cmp["gain_error_db"] > 20 * np.log10(1.5) - 0.2


def test_closed_loop_needs_the_reference_as_instrument():
    """From u the estimate is pulled towards -1/K (the noise drives u too); with r as instrument it is consistent."""
    d = _closed_loop(40000, 0.3, 2)
    for est in (spa, welch):
        good, biased = est(d, reference="r"), est(d)
        for frf in (good, biased):
            sel = (frf.freq_hz >= 0.2) & (frf.freq_hz <= 20.0)
            g = model_response(TRUE, frf.freq_hz[sel])
            inside = np.abs(g - frf.response[sel]) <= frf.region_radius()[sel]
            rel = np.median(np.abs(frf.response[sel] / g - 1))
            if frf is good:
                assert np.mean(inside) > 0.9 and rel < 0.15, (est.__name__, np.mean(inside), rel)
            else:
                assert np.mean(inside) < 0.5 and rel > 0.3, (est.__name__, np.mean(inside), rel)
        assert good.info["instrument"] == "r" and "consistent in closed loop" in good.description


def test_settings_are_described():
    frf = spa(_open_loop(4000, 0.1, 0), lags=100)
    assert frf.info["lags"] == 100 and "Hann lag window M = 100" in frf.description
    frf = welch(_open_loop(4000, 0.1, 0), segment=512)
    assert frf.info["segment"] == 512 and frf.info["effective_averages"] > 10
    doc = frf.to_dict()
    assert len(doc["magnitude"]) == len(doc["freq_hz"]) == len(doc["coherence"])


def test_bad_input():
    d = _open_loop(4000, 0.1, 0)
    with pytest.raises(EhatrackError, match="at least 64 samples"):
        spa(d[:40])
    with pytest.raises(EhatrackError, match="constant"):
        welch(from_arrays(np.ones(500), d.y[:500], ts=0.005))
    with pytest.raises(EhatrackError, match="lag window"):
        spa(d, lags=3000)
    with pytest.raises(EhatrackError, match="segment"):
        welch(d, segment=8)
    with pytest.raises(EhatrackError, match="no reference signal 'r'"):
        welch(d, reference="r")
    with pytest.raises(EhatrackError, match=r"frequencies must lie in \(0, 100\) Hz"):
        spa(d, freq_hz=[1.0, 150.0])
