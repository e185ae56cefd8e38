"""DSMC, LQR, ZPETC, observers and PID against independent facts."""

import control
import numpy as np
import pytest
import scipy.linalg

from ehatrack import EhatrackError, paper_model
from ehatrack.design.feedforward import design_inverse, design_zpetc
from ehatrack.design.observer import design_deadbeat, design_kalman
from ehatrack.design.pid import PAPER_PID, PIDGains, ultimate_gain, ziegler_nichols
from ehatrack.design.statefeedback import design_dsmc, design_lqr, surface_from_gain, surface_from_poles
from ehatrack.model import paper as P

M = paper_model()


def test_table1_dsmc_gives_the_lqr_gain():
    fb = design_dsmc(M, P.DSMC_C, P.DSMC_Q, P.DSMC_RHO)
    assert abs(fb.reaching_pole - 0.2649) < 1e-4
    assert np.max(np.abs(fb.k - np.array(P.LQR_K))) < 1e-3
    assert np.isclose(fb.k_sw, P.DSMC_RHO * M.ts / 1.0)
    # C Phi_cl = (1 - q Ts) C: the sliding variable obeys the reaching law's linear part
    assert np.allclose(fb.c @ fb.phi_cl, fb.reaching_pole * fb.c)


def test_lqr_reproduces_table1_and_solves_the_dare():
    fb = design_lqr(M, None, 27.8)
    assert np.max(np.abs(fb.k - np.array(P.LQR_K))) < 5e-4
    phi, gamma, _ = M.canonical()
    p = scipy.linalg.solve_discrete_are(phi, gamma[:, None], np.eye(3), np.array([[27.8]]))
    g = gamma[:, None]
    k = np.linalg.solve(27.8 + g.T @ p @ g, g.T @ p @ phi)
    assert np.allclose(fb.k, np.ravel(k), atol=1e-10)


def test_surface_from_lqr_and_from_poles():
    lqr = design_lqr(M, None, 27.8)
    c, q = surface_from_gain(M, lqr.k)
    fb = design_dsmc(M, c, q, 200.0)
    assert np.allclose(fb.k, lqr.k, atol=1e-10) and c[0] == 1.0
    assert abs(c[1] - P.DSMC_C[1]) < 1e-3 and abs(q - P.DSMC_Q) < 0.1
    want = [0.6 + 0.2j, 0.6 - 0.2j]
    c2 = surface_from_poles(M, want, 100.0)
    fb2 = design_dsmc(M, c2, 100.0, 10.0)
    got = np.sort_complex(fb2.closed_loop_poles())
    assert np.allclose(got, np.sort_complex([*want, 1 - 100.0 * M.ts]), atol=1e-8)


@pytest.mark.parametrize("q", [0.0, -5.0, 200.0, 250.0, np.nan])
def test_reaching_law_condition_is_enforced(q):
    with pytest.raises(EhatrackError, match=r"1 - q Ts|finite"):
        design_dsmc(M, P.DSMC_C, q, 200.0)


def test_dsmc_bad_surface_and_rho():
    with pytest.raises(EhatrackError, match="3 coefficients"):
        design_dsmc(M, [1.0, -1.0], 147.0, 200.0)
    with pytest.raises(EhatrackError, match="rho"):
        design_dsmc(M, P.DSMC_C, 147.0, -1.0)
    with pytest.raises(EhatrackError, match="C Gamma = 0"):
        design_dsmc(M, [0.0, 1.0, 0.0], 147.0, 200.0)
    with pytest.raises(EhatrackError, match="boundary"):
        design_dsmc(M, P.DSMC_C, 147.0, 200.0, "boundary", 0.0)
    with pytest.raises(EhatrackError, match="too thin"):
        design_dsmc(M, P.DSMC_C, 147.0, 200.0, "boundary", 0.5)


def _zpetc_loop():
    return design_dsmc(M, P.DSMC_C, P.DSMC_Q, P.DSMC_RHO).closed_loop()


def test_zpetc_zero_phase_and_unit_dc_gain():
    loop = _zpetc_loop()
    ff = design_zpetc(loop)
    assert ff.preview == 2 and ff.delay == 1 and ff.method == "zpetc"
    assert np.isclose(ff.gain_compensation, 1.0 / (1.0 - 11.641814740) ** 2, rtol=1e-8)
    w = np.linspace(0.01, np.pi / M.ts * 0.999, 400)
    resp = loop.tf()(np.exp(1j * w * M.ts)) * ff.frequency_response(w, M.ts)
    assert np.max(np.abs(resp.imag)) < 1e-9 and np.all(resp.real > 0)
    assert np.isclose(ff.dc_gain() * loop.dc_gain(), 1.0)
    # the gain error grows towards Nyquist: |B-(e^jw)|^2 / B-(1)^2
    zu = 11.641814740
    expect = np.abs(1 - zu * np.exp(-1j * w * M.ts)) ** 2 / (1 - zu) ** 2
    assert np.allclose(resp.real, expect, rtol=1e-8)


def test_direct_inverse_and_its_refusal():
    good = control.tf([0.5, -0.2], [1, -1.2, 0.5], 0.01)
    ff = design_inverse(good)
    assert ff.method == "inverse" and ff.preview == 1
    w = np.linspace(0.1, 300, 50)
    resp = good(np.exp(1j * w * 0.01)) * ff.frequency_response(w, 0.01)
    assert np.allclose(resp, 1.0)
    with pytest.raises(EhatrackError, match="unstable; use ZPETC"):
        design_inverse(_zpetc_loop())


def test_zpetc_bad_inputs():
    with pytest.raises(EhatrackError, match="unstable"):
        design_zpetc(M)  # open loop has a pole at 1.0018
    with pytest.raises(EhatrackError, match="z = 1"):
        design_zpetc(control.tf([1, -1], [1, -0.5, 0.1], 0.01))
    with pytest.raises(EhatrackError, match="radius"):
        design_zpetc(_zpetc_loop(), 0.0)
    # a zero on the unit circle at z = -1 goes to B- and keeps zero phase
    ff = design_zpetc(control.tf([1, 1], [1, -0.5, 0.1], 0.01))
    assert ff.unacceptable_zeros.size == 1 and ff.preview == 2


def test_kalman_current_estimator_matches_dlqe():
    obs = design_kalman(M, 0.05, 0.05)
    phi, gamma, psi = M.canonical()
    L, _, _ = control.dlqe(phi, gamma[:, None], psi[None, :], np.array([[0.05**2]]), np.array([[0.05**2]]))
    assert np.allclose(phi @ obs.gain, np.ravel(L), rtol=1e-8, atol=1e-12)
    assert np.all(np.abs(obs.error_poles(M)) < 1)
    with pytest.raises(EhatrackError):
        design_kalman(M, 0.0, 0.05)


def test_deadbeat_estimator_is_nilpotent():
    obs = design_deadbeat(M)
    phi, _, psi = M.canonical()
    a = (np.eye(3) - np.outer(obs.gain, psi)) @ phi
    assert np.allclose(np.linalg.matrix_power(a, 3), 0, atol=1e-9)


def test_ultimate_gain_puts_a_pole_on_the_unit_circle():
    ku, tu = ultimate_gain(M)
    cl = control.feedback(ku * M.tf(), 1)
    assert np.isclose(np.max(np.abs(cl.poles())), 1.0, atol=1e-6)
    # the oscillation period: the pole angle
    p = cl.poles()[np.argmin(np.abs(np.abs(cl.poles()) - 1.0) + (np.abs(np.angle(cl.poles())) < 1e-6))]
    assert np.isclose(2 * np.pi / abs(np.angle(p)) * M.ts, tu, rtol=1e-4)
    zn = ziegler_nichols(M, "classic", n_filter=0)
    assert np.isclose(zn.kp, 0.6 * ku) and np.isclose(zn.ki, zn.kp * M.ts / (0.5 * tu))
    assert np.isclose(zn.kd, zn.kp * 0.125 * tu / M.ts)
    with pytest.raises(EhatrackError, match="rule"):
        ziegler_nichols(M, "bogus")


def test_paper_pid_is_stable_on_eq10():
    cl = control.feedback(PAPER_PID.tf(M.ts) * M.tf(), 1)
    assert np.max(np.abs(cl.poles())) < 1.0
    with pytest.raises(EhatrackError):
        PIDGains(1.0, 0.0, 0.0, alpha=1.0)


def test_zmetc_is_all_pass_and_npz_ignore_has_unit_dc_gain():
    from ehatrack.design.feedforward import design_feedforward

    loop = _zpetc_loop()
    w = np.linspace(0.01, np.pi / M.ts * 0.999, 300)
    T = loop.tf()(np.exp(1j * w * M.ts))
    zm = design_feedforward(loop, "zmetc")
    assert zm.preview == 1 and zm.method == "zmetc"
    assert np.allclose(np.abs(T * zm.frequency_response(w, M.ts)), 1.0, atol=1e-9)
    npz = design_feedforward(loop, "npz-ignore")
    assert npz.preview == 2 and np.isclose(npz.dc_gain() * loop.dc_gain(), 1.0)
    zu = 11.641814740415718
    expect = (np.exp(1j * w * M.ts) - zu) / (1 - zu)  # z^s B-(z^-1) / B-(1)
    assert np.allclose(T * npz.frequency_response(w, M.ts), expect, atol=1e-9)
    with pytest.raises(EhatrackError, match="feedforward must be"):
        design_feedforward(loop, "magic")


def test_power_rate_reaching_law_holds_after_the_deadbeat_observer_settles():
    from ehatrack.design.api import DesignParams, design_all
    from ehatrack.runtime.controller import Controller

    spec = design_all(M, DesignParams(switching="power", exponent=0.5, observer="deadbeat", dsmc_surface="table"))[
        "DSMC"
    ]
    assert spec.switching == "power" and spec.boundary == 0.5
    ctl = Controller(spec)
    phi, gamma, psi = M.canonical()
    lam = 1 - P.DSMC_Q * M.ts
    rho_ts = P.DSMC_RHO * M.ts
    ctl.reset(0.0, 0.0)
    x = np.array([2.0, 1.5, 1.0])
    xd = np.zeros(3)
    svals = []
    for k in range(60):
        u = ctl.step(psi @ x, 0.0)
        if k >= 3:  # estimate exact from here on: s = C (x - x_d), x_d stays 0 with r = 0
            svals.append(spec.c @ (x - xd))
        x = phi @ x + gamma * u
    svals = np.array(svals)
    pred = lam * svals[:-1] - rho_ts * np.sign(svals[:-1]) * np.abs(svals[:-1]) ** 0.5
    assert abs(svals[0]) > 0.1
    assert np.allclose(svals[1:], pred, atol=1e-9)
    with pytest.raises(EhatrackError, match="exponent"):
        design_dsmc(M, P.DSMC_C, P.DSMC_Q, P.DSMC_RHO, "power", exponent=1.5)


def test_one_entry_point_serves_the_paper_set_and_the_cli(tmp_path):
    from ehatrack.cli import main
    from ehatrack.design.api import DesignParams, design, design_all
    from ehatrack.spec.files import load_spec

    specs = design_all()
    for name, spec in specs.items():
        assert design(None, name.lower(), DesignParams(), name).to_dict() == spec.to_dict()
    out = tmp_path / "dsmc.toml"
    assert main(["design", "dsmc", "-o", str(out)]) == 0
    assert load_spec(out).to_dict() == specs["DSMC"].to_dict()


@pytest.mark.parametrize(
    "params, match",
    [
        (dict(zero_radius=20.0), r"feedforward filter would be unstable"),
        (dict(feedforward="inverse"), r"direct inverse is unstable"),
        (dict(dsmc_surface="table", dsmc_c=(1.0, -1.0)), r"needs 3 coefficients"),
        (dict(switching="sign_"), r"switching must be one of"),
        (dict(lqr_r="big"), r"lqr_r must be a number"),
        (dict(dsmc_c=5), r"dsmc_c must be a list of numbers"),
    ],
)
def test_design_rules_live_behind_the_entry_point(params, match):
    from ehatrack.design.api import DesignParams, design

    with pytest.raises(EhatrackError, match=match):
        design(None, "dsmc", DesignParams(**params))


def test_cli_design_refuses_what_the_library_refuses(capsys):
    from ehatrack.cli import main

    assert main(["design", "dsmc", "--zero-radius", "20"]) == 2
    assert "feedforward filter would be unstable" in capsys.readouterr().err
