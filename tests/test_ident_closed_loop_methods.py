"""Two-stage and indirect closed-loop identification against known loops, beside the direct method."""

import numpy as np
import pytest
from scipy.signal import lfilter

from ehatrack.errors import EhatrackError
from ehatrack.ident import from_arrays, prbs
from ehatrack.ident.closed_loop_methods import (
    GUIDANCE,
    closed_loop_response,
    compare_methods,
    controller_polynomials,
    indirect,
    two_stage,
)
from ehatrack.ident.data import split
from ehatrack.model.discrete import paper_model
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.study.ident_experiment import controller_tf, run_closed_loop_experiment

B = np.array([0.2, 0.1, 0.05])
F = np.array([1.0, -1.6, 0.89, -0.18])


def _coef_err(res, b, a):
    return max(np.max(np.abs(res.b - b)), np.max(np.abs(res.a - a)))


def _loop(n, kp, colour, sigma, seed, ki=0.0):
    """Stable plant B/F under PI control ``u = kp e + ki Σe``, disturbance ``colour`` at the output."""
    rng = np.random.default_rng(seed)
    r = prbs(n, 1.0, hold=3, seed=seed)
    v = lfilter(*colour, sigma * rng.standard_normal(n))
    x, u, acc = np.zeros(n), np.zeros(n), 0.0
    for k in range(n):
        x[k] = sum(-F[i] * x[k - i] + B[i - 1] * u[k - i] for i in (1, 2, 3) if k - i >= 0)
        e = r[k] - x[k] - v[k]
        acc += e
        u[k] = kp * e + ki * acc
    return from_arrays(u, x + v, ts=0.005, extra={"r": r})


@pytest.fixture(scope="module")
def eq10_loop():
    """Eq. (10) (integrating, non-minimum phase) under P control, white sensor noise."""
    exp = run_closed_loop_experiment(LinearPlant(paper_model(), noise_std=0.05, seed=3), kp=1.0, n=20000, hold=8)
    return exp.data


def test_indirect_recovers_the_integrating_non_minimum_phase_plant(eq10_loop):
    truth = paper_model()
    res = indirect(eq10_loop, 1.0, (3, 3, 1))
    err = max(np.max(np.abs(res.model.num - truth.num)), np.max(np.abs(res.model.den - truth.den)))
    assert err < 3e-3
    assert np.max(np.abs(res.model.poles())) == pytest.approx(1.0018, abs=2e-3)
    assert np.max(np.abs(res.model.zeros())) == pytest.approx(11.642, rel=0.05)
    assert res.method == "indirect" and res.quality.fit_closed_loop > 90
    # the reported uncertainty covers the error
    true = np.concatenate([truth.den[1:], truth.num[1:]])
    assert np.all(np.abs(res.params - true) < 4.5 * res.param_std + 1e-9)


def test_two_stage_holds_the_integrator_inside_and_says_so(eq10_loop):
    res = two_stage(eq10_loop, (3, 3, 1), controller=1.0)
    assert res.info["first_stage_fit"] > 80
    assert np.max(np.abs(res.model.poles())) < 1.0  # OE keeps F stable: the integrating pole comes out below 1
    assert any("OE predictor is held stable" in w or "two-stage" in w for w in res.warnings)
    assert res.quality.fit_closed_loop > 85


def test_coloured_noise_two_stage_and_indirect_are_consistent_where_armax_is_not():
    """A slow output disturbance under P control: ARMAX's noise model C/A cannot hold it, OE-based routes can."""
    d = _loop(30000, 0.5, ([1.0], [1.0, -0.95]), 0.05, 1)
    ts_res = two_stage(d, (3, 3, 1), controller=0.5)
    ind = indirect(d, 0.5, (3, 3, 1))
    rows = compare_methods(d, 0.5, (3, 3, 1))
    direct = rows[0]["result"]
    assert [r["method"] for r in rows] == ["direct", "two-stage", "indirect"]
    assert _coef_err(ts_res, B, F) < 0.05 and _coef_err(ind, B, F) < 0.05
    assert _coef_err(direct, B, F) > 1.5 * max(_coef_err(ind, B, F), 0.01)


def test_indirect_with_a_pi_controller_as_a_transfer_function():
    import control

    d = _loop(20000, 0.4, ([1.0], [1.0]), 0.02, 2, ki=0.01)
    z = control.tf([1, 0], [1], 0.005)
    k = 0.4 + 0.01 * z / (z - 1)
    res = indirect(d, k, (3, 3, 1))
    assert _coef_err(res, B, F) < 0.02


def test_a_wrong_controller_biases_the_indirect_estimate():
    d = _loop(20000, 0.5, ([1.0], [1.0]), 0.02, 3)
    right = indirect(d, 0.5, (3, 3, 1))
    wrong = indirect(d, 0.6, (3, 3, 1))  # 20 % off
    g_right = right.model.dc_gain()
    g_wrong = wrong.model.dc_gain()
    assert abs(g_right / (np.sum(B) / np.sum(F)) - 1) < 0.03
    assert abs(g_wrong / g_right - 1) > 0.1


def test_closed_loop_response_of_the_truth_matches_the_noise_free_loop():
    d = _loop(3000, 0.5, ([1.0], [1.0]), 0.0, 4)
    y = closed_loop_response(B, F, 1, 0.5, d.extra["r"])
    np.testing.assert_allclose(y, d.y, atol=1e-10)


def test_controller_polynomials_and_the_spec_conversion():
    import control

    from ehatrack.spec.controller_spec import ControllerSpec

    n, dd = controller_polynomials(2.0)
    assert n.tolist() == [2.0] and dd.tolist() == [1.0]
    k = controller_tf(ControllerSpec.pid(1.8, 0.03, 0.16, ts=0.005))
    n, dd = controller_polynomials(k)
    # K(z) = Kp + Ki z/(z-1) + Kd (z-1)/z at z = e^{jw}: the polynomials give the same value
    zz = np.exp(0.3j)
    kz = 1.8 + 0.03 * zz / (zz - 1) + 0.16 * (zz - 1) / zz
    assert np.polyval(n[::-1], 1 / zz) / np.polyval(dd[::-1], 1 / zz) == pytest.approx(kz)
    assert controller_polynomials(controller_tf(ControllerSpec.pid(1.0)))[0].tolist() == [1.0]
    with pytest.raises(EhatrackError, match="continuous-time"):
        controller_polynomials(control.tf([1], [1, 1]))
    with pytest.raises(EhatrackError, match="improper"):
        controller_polynomials(control.tf([1, 0, 0], [1, 0.5], 0.005))
    with pytest.raises(EhatrackError, match="finite non-zero"):
        controller_polynomials(0.0)


def test_state_feedback_specs_are_refused_for_the_indirect_method():
    from ehatrack.design.api import design

    with pytest.raises(EhatrackError, match="state controller"):
        controller_tf(design(paper_model(), "lqr"))


def test_bad_data():
    d = _loop(2000, 0.5, ([1.0], [1.0]), 0.01, 5)
    with pytest.raises(EhatrackError, match="reference signal 'w'"):
        indirect(d, 0.5, (3, 3, 1), reference="w")
    flat = from_arrays(d.u, d.y, ts=0.005, extra={"r": np.ones(d.n)})
    with pytest.raises(EhatrackError, match="constant"):
        two_stage(flat, (3, 3, 1))
    with pytest.raises(EhatrackError, match="FIR needs"):
        two_stage(d, (3, 3, 1), fir_length=5000)


def test_compare_from_the_cli_with_guidance(tmp_path, capsys):
    from ehatrack.cli import main

    assert (
        main(["identify", "--from-twin", "--samples", "12000", "--cl-method", "compare", "--out", str(tmp_path)]) == 0
    )
    md = (tmp_path / "report.md").read_text()
    assert "## Closed-loop methods compared" in md and "| indirect |" in md and "| two-stage |" in md
    for g in GUIDANCE:
        assert g[:40] in md


def test_indirect_on_a_data_file_with_a_spec(tmp_path, capsys, eq10_loop):
    from ehatrack.cli import main
    from ehatrack.spec.controller_spec import ControllerSpec
    from ehatrack.spec.files import save_spec

    est, _ = split(eq10_loop, 0.5)
    p = tmp_path / "loop.csv"
    np.savetxt(p, np.c_[est.time, est.u, est.y, est.extra["r"]], delimiter=",", header="t,u,y,r", comments="")
    spec = save_spec(ControllerSpec.pid(1.0, name="P"), tmp_path / "p.toml")
    args = ["identify", str(p), "--closed-loop", "--cl-method", "indirect", "--controller", str(spec), "--json"]
    args += ["--out", str(tmp_path / "out")]
    assert main(args) == 0
    import json

    doc = json.loads(capsys.readouterr().out)
    assert doc["method"] == "indirect" and doc["model"]["a"][1] == pytest.approx(-1.887, abs=0.01)
    assert main(["identify", str(p), "--cl-method", "indirect"]) == 2
    assert "closed-loop data" in capsys.readouterr().err
