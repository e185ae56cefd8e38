"""The best-controller blocks: overlap compensation and iterative learning where they must help,
their spec tables, tune skipping refused designs, and the linear noise floor."""

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from ehatrack.campaign import campaign_from_dict
from ehatrack.campaign.tune import tune, tune_settings
from ehatrack.design.api import DesignParams, design
from ehatrack.errors import EhatrackError
from ehatrack.experiment.trajectory import point_to_point
from ehatrack.model.discrete import paper_model
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.runtime.simulate import simulate, simulate_learning
from ehatrack.spec.cheader import spec_to_c_header
from ehatrack.spec.controller_spec import Compensation, ControllerSpec, Learning
from ehatrack.study.noise_floor import loop_noise

# reversals 10 -> 20 -> 5 -> 15 mm: every move crosses the valve's dead band twice
TRAJ = point_to_point([20.0, 5.0, 15.0], start=10.0, duration=16.0, transition=1.0)
DEADBAND = 0.2  # V, known: the linear plant's dead zone


def _true_error(res):
    e = res.r - res.y_true
    return float(np.sqrt(np.mean(e**2))), float(np.max(np.abs(e)))


@pytest.mark.parametrize("disturbance_noise", [0.0, 0.01])
def test_overlap_compensation_removes_most_of_a_known_dead_band(disturbance_noise):
    m = paper_model()
    base = design(m, "lqr", DesignParams(disturbance_noise=disturbance_noise))
    comp = replace(base, compensation=Compensation(deadband=DEADBAND, deadband_width=0.02))
    rms0, max0 = _true_error(simulate(base, LinearPlant(m, deadband=DEADBAND, noise_std=0.0), TRAJ.r))
    rms1, max1 = _true_error(simulate(comp, LinearPlant(m, deadband=DEADBAND, noise_std=0.0), TRAJ.r))
    # without it LQR sits 0.24 mm off (no integral action) or spikes at each reversal (DOB)
    assert max0 > 0.2
    assert rms1 < 0.2 * rms0 and max1 < 0.25 * max0, (rms0, max0, rms1, max1)
    # on a plant without dead band the same offset is a disturbance: it costs, so it is a choice
    rms2, _ = _true_error(simulate(comp, LinearPlant(m, deadband=0.0, noise_std=0.0), TRAJ.r))
    rms3, _ = _true_error(simulate(base, LinearPlant(m, deadband=0.0, noise_std=0.0), TRAJ.r))
    assert rms2 > rms3


def test_learning_over_repeated_trials_reduces_the_error_of_a_dead_band():
    m = paper_model()
    spec = design(m, "lqr", DesignParams(ilc_gain=0.5, ilc_cutoff_hz=5.0, ilc_trials=6))
    assert spec.ilc == Learning(0.5, 5.0, 6)
    runs = simulate_learning(spec, lambda j: LinearPlant(m, deadband=DEADBAND, noise_std=0.0, seed=j), TRAJ.r)
    rms = [_true_error(r)[0] for r in runs]
    assert len(runs) == 7 and rms[0] > 0.2
    assert all(b < a for a, b in itertools.pairwise(rms)), rms  # monotone on this plant
    assert rms[-1] < 0.1 * rms[0], rms
    # the first trial is the controller without learning: the same as a plain run
    plain = simulate(replace(spec, ilc=Learning()), LinearPlant(m, deadband=DEADBAND, noise_std=0.0), TRAJ.r)
    np.testing.assert_array_equal(runs[0].u, plain.u)


def test_spec_tables_round_trip_and_refuse_what_has_no_effect(tmp_path):
    from ehatrack.spec.files import load_spec, save_spec

    spec = design(None, "lqr", DesignParams(disturbance_noise=0.01, deadband_comp=0.15, ilc_gain=0.3, ilc_trials=2))
    path = save_spec(spec, tmp_path / "s.toml")
    back = load_spec(path)
    assert back.compensation == Compensation(0.15) and back.ilc == Learning(0.3, 0.0, 2)
    numbers = back.config_numbers()
    assert numbers["comp_db"] == 0.15 and numbers["obs_dist"] == 1 and numbers["ilc_gain"] == 0.3
    assert numbers["comp_v_width"] == pytest.approx(1.0 * spec.ts)  # mm/s -> mm per sample
    header = spec_to_c_header(back)
    assert ".comp_db = 0.15" in header.replace("  ", " ") or "comp_db" in header
    with pytest.raises(EhatrackError, match="a PID spec has neither"):
        replace(design(None, "pid"), compensation=Compensation(0.1))
    with pytest.raises(EhatrackError, match="below the Nyquist frequency"):
        replace(spec, ilc=Learning(0.5, 100.0))
    with pytest.raises(EhatrackError, match=r"no effect with ilc\.gain = 0"):
        Learning(0.0, 5.0)
    with pytest.raises(EhatrackError, match=r"compensation\.deadband"):
        Compensation(-0.1)


CAMPAIGN = {
    "campaign": {"name": "tiny", "seed": 2, "draws": 2},
    "plant": {"kind": "linear"},
    "trajectory": {"points": [60.0, 110.0], "start": 60.0, "duration": 4.0, "transition": 1.0},
    "controllers": {"DSMC-BL": {"design": "dsmc", "switching": "boundary", "boundary": 2.0}},
    "random": {"noise_std": {"dist": "uniform", "low": 0.01, "high": 0.03}},
    "metrics": {"names": ["rmse_true", "max_error", "control_tv"]},
}


def test_tune_skips_a_boundary_layer_its_rules_refuse_without_running_it(tmp_path):
    """rho Ts / (2 - q Ts) = 200 * 0.005 / 1.265 = 0.79: half of [0.05, 1.5] cannot run."""
    campaign = campaign_from_dict(CAMPAIGN)
    table = {
        "controller": "DSMC-BL",
        "trials": 6,
        "seed": 3,
        "metrics": ["rmse_true", "max_error"],
        "weights": [1.0, 0.5],
        "params": {"boundary": {"low": 0.05, "high": 1.5}},
    }
    settings = tune_settings(table, campaign)
    res = tune(campaign, settings, out=tmp_path, progress=False)
    assert res.refused, "the sampler proposed no thin layer: the test does not test"
    thin = 200.0 * 0.005 / (2.0 - 147.0 * 0.005)
    assert all(r["boundary"] <= thin * 1.01 and "too thin" in r["error"] for r in res.refused)
    # the budget went to designs that ran: 6 trials, each with its runs, none failed
    assert len(res.trials) == 6 and all(math.isfinite(t["cost"]) for t in res.trials)
    assert all(t["boundary"] > thin * 0.99 for t in res.trials)
    assert res.runs == (6 + 2) * 2
    tuned = next(r for r in res.comparison if "(tuned)" in r["controller"])
    assert tuned["cost"] == pytest.approx(tuned["max rmse_true"] + 0.5 * tuned["max max_error"])
    assert res.summary()["refused_designs"] == len(res.refused)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"metrics": ["rmse_true"], "metric": "rmse_true"}, "give tune.metric or tune.metrics, not both"),
        ({"metrics": ["rmse_true", "max_error"], "weights": [1.0]}, "tune.weights has 1 entries"),
        ({"metrics": ["rmse_true", "rmse_true"]}, "names a metric twice"),
        ({"metrics": ["rmse_true"], "weights": [-1.0]}, "non-negative"),
        ({"metrics": ["rmse"]}, "tune.metrics: 'rmse' is not among the campaign's metrics.names"),
    ],
)
def test_bad_weighted_costs_are_refused(change, message):
    campaign = campaign_from_dict(CAMPAIGN)
    table = {"controller": "DSMC-BL", "params": {"boundary": {"low": 1.0, "high": 2.0}}, **change}
    with pytest.raises(EhatrackError, match=message.replace("(", r"\(").replace(")", r"\)")):
        tune_settings(table, campaign, "t.toml")


def test_noise_gain_against_a_lyapunov_solution():
    """sigma ||n -> y||_2 from the closed loop's impulse response equals the Lyapunov solution of
    the same loop written as one state-space system (scipy, independent of the recursion)."""
    import scipy.linalg

    from ehatrack.model.disturbance import augment_disturbance

    spec = design(None, "lqr", DesignParams(disturbance_noise=0.01, sensor_noise=0.03))
    phi, gamma, psi = spec.model.canonical()
    pa, ga, qa = augment_disturbance(phi, gamma, psi)
    k, m = np.append(spec.k, 1.0), spec.observer_gain
    n, na = phi.shape[0], pa.shape[0]
    # state z = [x(k); xhat(k)], input n(k+1):  xhat(k+1) = (I - m qa)(pa - ga k) xhat + m (psi x(k+1) + n)
    ia = np.eye(na) - np.outer(m, qa)
    f = pa - np.outer(ga, k)
    a = np.zeros((n + na, n + na))
    a[:n, :n] = phi
    a[:n, n:] = -np.outer(gamma, k)
    a[n:, :n] = np.outer(m, psi) @ phi
    a[n:, n:] = ia @ f - np.outer(m, psi) @ np.outer(gamma, k)
    b = np.concatenate([np.zeros(n), m])
    c = np.concatenate([psi, np.zeros(na)])
    p = scipy.linalg.solve_discrete_lyapunov(a, np.outer(b, b))
    # y(0) responds to n(0) only through xhat(0) -> u(0) -> x(1): the same sum from k = 1
    expected = math.sqrt(float(c @ p @ c))
    got = loop_noise(spec, 8000).noise_gain
    assert got == pytest.approx(expected, rel=1e-6)
    assert 0.2 < got < 2.0
    # the step: the DOB makes the loop offset-free, so the step response returns to zero
    ln = loop_noise(spec, 8000)
    assert ln.step_peak > 0 and ln.step_settle_s < 5.0


def test_a_spec_file_without_the_new_tables_reads_as_before():
    spec = design(None, "lqr")
    d = spec.to_dict()
    assert "compensation" not in d and "ilc" not in d
    assert ControllerSpec.from_dict(d).compensation == Compensation()
