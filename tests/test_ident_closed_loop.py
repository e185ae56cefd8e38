"""Closed-loop experiment (P control, reference excitation) and the round trip identify -> design -> simulate."""

import numpy as np
import pytest

from ehatrack.ident import identify_closed_loop
from ehatrack.ident.closed_loop import closed_loop_simulation, reference_signal
from ehatrack.model.discrete import paper_model
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.study.ident_experiment import run_closed_loop_experiment


@pytest.fixture(scope="module")
def experiment():
    return run_closed_loop_experiment(LinearPlant(paper_model(), noise_std=0.05, seed=3), kp=1.0, n=20000, seed=1)


def _coef_err(model, truth):
    return max(np.max(np.abs(model.num - truth.num)), np.max(np.abs(model.den - truth.den)))


def test_experiment_logs_u_y_and_r(experiment):
    d = experiment.data
    assert d.n == 20000 and d.ts == 0.005 and "r" in d.extra
    np.testing.assert_allclose(d.u, 1.0 * (d.extra["r"] - d.y), atol=1e-9)  # u = kp (r - y)
    assert abs(d.y.mean() - 150.0) < 5.0


def test_direct_armax_recovers_the_integrating_plant_from_closed_loop_data(experiment):
    res, vq = identify_closed_loop(experiment, (3, 3, 1), "armax", validation=0.3)
    truth = paper_model()
    assert _coef_err(res.model, truth) < 2e-3
    poles = np.sort(np.abs(res.model.poles()))
    np.testing.assert_allclose(poles, np.sort(np.abs(truth.poles())), atol=5e-3)
    nmp = max(abs(z) for z in res.model.zeros())
    assert abs(nmp - 11.642) < 0.3  # the non-minimum-phase zero
    assert vq.resid.white and vq.resid.independent
    assert vq.fit_closed_loop > 90 and vq.fit_prediction > 90


def test_arx_and_oe_are_biased_in_closed_loop(experiment):
    truth = paper_model()
    good, _ = identify_closed_loop(experiment, (3, 3, 1), "armax", validation=0)
    e_armax = _coef_err(good.model, truth)
    for method in ("arx", "oe"):
        res, _ = identify_closed_loop(experiment, (3, 3, 1), method, validation=0)
        assert _coef_err(res.model, truth) > 5 * e_armax
        assert any("biased" in w for w in res.warnings)


def test_closed_loop_simulation_of_the_truth_reproduces_noise_free_output():
    from ehatrack.ident import arx

    exp = run_closed_loop_experiment(
        LinearPlant(paper_model(), noise_std=0.0), kp=1.0, n=3000, kind="multisine", amplitude=3.0, band=(0.2, 30.0)
    )
    d = exp.data  # raw: A y - B u = 0 holds exactly
    res = arx(d, 3, 3, 1, closed_loop=True)  # so least squares is exact on noise-free data
    assert _coef_err(res.model, paper_model()) < 1e-8
    y = closed_loop_simulation(res, d.extra["r"] - d.y_offset, 1.0, d.u_offset, d.y)
    assert np.max(np.abs(y - d.y)) < 1e-6
    y0 = closed_loop_simulation(res, d.extra["r"] - d.y_offset, 1.0, d.u_offset)  # from rest
    assert np.max(np.abs(y0 - d.y)[-500:]) < 1e-3  # transient gone
    armax_res, _ = identify_closed_loop(exp, (3, 3, 1), "armax", validation=0)
    assert armax_res.quality.fit_closed_loop > 99.0


def test_reference_signals():
    r = reference_signal(1000, kind="prbs", amplitude=2.0, r0=150.0)
    assert set(np.unique(r)) == {148.0, 152.0}
    r = reference_signal(1000, kind="multisine", amplitude=2.0, band=(1.0, 10.0))
    assert np.max(np.abs(r - 150.0)) == pytest.approx(2.0)


def test_bad_experiment_settings():
    from ehatrack.errors import EhatrackError

    plant = LinearPlant(paper_model())
    with pytest.raises(EhatrackError, match="kp must be a positive"):
        run_closed_loop_experiment(plant, kp=-1.0)
    with pytest.raises(EhatrackError, match=r"saturates|diverged|left the operating region"):
        run_closed_loop_experiment(plant, kp=5.0, n=4000)  # kp = 5 destabilises eq. (10)
    with pytest.raises(EhatrackError, match="unknown excitation"):
        run_closed_loop_experiment(plant, kind="chirp")


def test_round_trip_identify_design_simulate(experiment, tmp_path):
    """The identified model, through a model file, gives designs that track on the true plant."""
    from ehatrack.design.api import design_all
    from ehatrack.experiment.trajectory import point_to_point
    from ehatrack.ident import load_model, save_model
    from ehatrack.runtime.simulate import simulate

    res, _ = identify_closed_loop(experiment, (3, 3, 1), "armax")
    model = load_model(save_model(res, tmp_path / "model.toml"))
    traj = point_to_point([40.0, 80.0, 20.0], start=20.0, duration=30.0)
    on_true = design_all(paper_model())
    on_ident = design_all(model)
    for name in ("DSMC", "LQR", "PID"):
        plant = LinearPlant(paper_model(), noise_std=0.02, seed=4)
        e_ident = simulate(on_ident[name], plant, traj.r).error
        e_true = simulate(on_true[name], LinearPlant(paper_model(), noise_std=0.02, seed=4), traj.r).error
        rmse_i, rmse_t = np.sqrt(np.mean(e_ident**2)), np.sqrt(np.mean(e_true**2))
        assert np.all(np.isfinite(e_ident))
        assert rmse_i < 1.2 * rmse_t + 0.02, (name, rmse_i, rmse_t)
