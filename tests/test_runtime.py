"""The C runtime against transfer functions, identities and python-control.

Nothing here re-implements a run-time step: expected values come from
python-control / scipy simulations of the design's transfer functions or from
algebraic identities of the 2-DOF structure (DESIGN.md §3).
"""

import control
import numpy as np
import pytest
import scipy.signal

from ehatrack import EhatrackError, paper_model
from ehatrack.design.api import DesignParams, design_all, pid_spec
from ehatrack.design.pid import PIDGains
from ehatrack.design.statefeedback import design_lqr
from ehatrack.experiment.trajectory import point_to_point
from ehatrack.model import paper as P
from ehatrack.runtime.controller import Controller
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.runtime.simulate import simulate

M = paper_model()
TS = M.ts


def _ref(n=4000):
    # starts at 0 with zero history: every filter and state starts consistent
    traj = point_to_point([30.0, 10.0, 45.0], start=0.0, duration=n * TS, transition=1.5, ts=TS, sse_window=0.5)
    return traj.r


def _specs(**kw):
    return design_all(M, DesignParams(**kw))


def _lfilter_from_rest(b, a, x):
    return scipy.signal.lfilter(b, a, x)


def test_lqr_output_follows_T_of_v_exactly():
    spec = _specs()["LQR"]
    r = _ref()
    res = simulate(spec, LinearPlant(M), r, y0=0.0)
    T = design_lqr(M, None, 27.8).closed_loop().tf()
    y_expect = control.forced_response(T, T=np.arange(r.size) * TS, U=res.v).outputs
    assert np.max(np.abs(res.y_true - y_expect)) < 1e-9


def _openloop_zpetc(r):
    """ZPETC of the open-loop plant A B-* / (B+ B-(1)^2) applied to r(k + 2)."""
    zu = 11.641814740415718
    zs = 0.7603837723550567
    b = np.convolve(M.den, [-zu, 1.0]) / (1.0 - zu) ** 2
    a = -0.03093 * np.array([1.0, -zs])
    r_ahead = np.concatenate([r[2:], np.full(2, r[-1])])
    return _lfilter_from_rest(b, a, r_ahead)


@pytest.mark.parametrize("name,kw", [("LQR", {}), ("DSMC", {"switching": "boundary", "boundary": 2.0})])
def test_feedback_part_is_zero_on_the_nominal_plant(name, kw):
    spec = _specs(**kw)[name]
    r = _ref()
    res = simulate(spec, LinearPlant(M), r, y0=0.0)
    u_ff = _openloop_zpetc(r)
    assert np.max(np.abs(res.u - u_ff)) < 1e-8
    assert np.max(np.abs(res.s)) < 1e-9


def test_zpetc_tracking_has_zero_phase_and_the_predicted_gain():
    spec = _specs()["LQR"]
    n = 6000
    f = 2.0  # Hz
    t = np.arange(n) * TS
    r = 50.0 + 5.0 * np.sin(2 * np.pi * f * t) * (1 - np.exp(-t / 0.2))
    res = simulate(spec, LinearPlant(M), r, y0=50.0)
    sel = t > 10.0
    w = 2 * np.pi * f
    basis = np.column_stack([np.sin(w * t[sel]), np.cos(w * t[sel]), np.ones(sel.sum())])
    cy = np.linalg.lstsq(basis, res.y_true[sel], rcond=None)[0]
    phase = np.degrees(np.arctan2(cy[1], cy[0]))
    zu = 11.641814740415718
    gain = abs(1 - zu * np.exp(-1j * w * TS)) ** 2 / (1 - zu) ** 2
    assert abs(phase) < 0.05
    assert np.isclose(np.hypot(cy[0], cy[1]) / 5.0, gain, rtol=1e-4)


def test_reaching_law_holds_step_by_step():
    spec = design_all(M, DesignParams(dsmc_surface="table"))["DSMC"]
    res = simulate(spec, LinearPlant(M), _ref(), y0=0.0)
    s = res.s
    lam = 1 - P.DSMC_Q * TS
    pred = lam * s[:-1] - P.DSMC_RHO * TS * np.sign(s[:-1])
    assert np.max(np.abs(s[1:] - pred)) < 1e-7
    # the variable stays inside the quasi-sliding band rho Ts
    assert np.max(np.abs(s[10:])) <= P.DSMC_RHO * TS + 1e-9


def test_pid_loop_matches_python_control_feedback():
    gains = PIDGains(1.8, 0.03, 0.16, 0.3)
    spec = pid_spec(gains, M)
    r = _ref(3000) * 0.1  # small steps: no saturation
    res = simulate(spec, LinearPlant(M), r, y0=0.0)
    assert np.max(np.abs(res.u)) < 10.0
    cl = control.feedback(gains.tf(TS) * M.tf(), 1)
    y_expect = control.forced_response(cl, T=np.arange(r.size) * TS, U=r).outputs
    assert np.max(np.abs(res.y_true - y_expect)) < 1e-8


def test_observer_converges_from_a_wrong_start_and_deadbeat_in_n_steps():
    spec = _specs(observer="deadbeat")["LQR"]
    ctl = Controller(spec)
    phi, gamma, psi = M.canonical()
    # the controller believes the plant is at rest at 0; it is not.  After n = 3
    # samples the deadbeat estimate is exact, so the LQR applies u = -K x (r = 0).
    plant_x = np.array([1.0, -0.5, 0.25])
    ctl.reset(0.0, 0.0)
    traj = []
    for _k in range(10):
        u = ctl.step(psi @ plant_x, 0.0)
        traj.append((plant_x.copy(), u))
        plant_x = phi @ plant_x + gamma * u
    for x, u in traj[3:]:
        assert np.isclose(u, -spec.k @ x, atol=1e-9)


def test_saturation_and_dead_band_of_the_plant():
    spec = pid_spec(PIDGains(1.8, 0.0, 0.0), M)  # stable on eq. (10), 180 V asked at the first step
    r = np.full(400, 100.0)
    res = simulate(spec, LinearPlant(M, deadband=0.5), r, y0=0.0)
    assert np.max(np.abs(res.u)) <= 10.0 and np.max(np.abs(res.u_raw)) > 10.0


def test_seeded_noise_is_reproducible_and_caller_reference_untouched():
    spec = _specs()["LQR"]
    r = _ref(2000)
    r_copy = r.copy()
    a = simulate(spec, LinearPlant(M, noise_std=0.05, seed=3), r, y0=0.0)
    b = simulate(spec, LinearPlant(M, noise_std=0.05, seed=3), r, y0=0.0)
    c = simulate(spec, LinearPlant(M, noise_std=0.05, seed=4), r, y0=0.0)
    assert np.array_equal(a.y, b.y) and not np.array_equal(a.y, c.y)
    assert np.array_equal(r, r_copy) and r.flags.writeable
    noise = a.y - a.y_true
    assert 0.04 < np.std(noise) < 0.06


def test_bad_run_inputs():
    spec = _specs()["LQR"]
    with pytest.raises(EhatrackError, match="NaN"):
        simulate(spec, LinearPlant(M), np.array([0.0, np.nan]))
    with pytest.raises(EhatrackError, match="empty"):
        simulate(spec, LinearPlant(M), np.array([]))
    with pytest.raises(EhatrackError, match="Ts"):
        from ehatrack.model.discrete import DiscreteModel

        simulate(spec, LinearPlant(DiscreteModel(M.num, M.den, 0.01)), np.zeros(5))
    with pytest.raises(EhatrackError, match="seed"):
        LinearPlant(M, seed=-1)


def test_diverging_loop_is_reported():
    # a spec stable on its own model (specs cannot be unstable there) on a plant far from it:
    # a pole at z = 4 with the opposite gain runs away to inf within a few hundred samples
    from ehatrack.model.discrete import DiscreteModel

    spec = pid_spec(PIDGains(1.8, 0.0, 0.0), M)
    wild = LinearPlant(DiscreteModel([0.0, -1.0], [1.0, -4.0], TS), u_limits=(-1e300, 1e300))
    with pytest.raises(EhatrackError, match="diverged"):
        simulate(spec, wild, np.full(2000, 10.0), y0=0.0)


def test_disturbance_observer_keeps_the_identity_and_removes_offset():
    specs = _specs(disturbance_noise=0.01)
    r = _ref()
    # nominal plant: the disturbance estimate stays zero, the feedback part is zero
    res = simulate(specs["LQR"], LinearPlant(M), r, y0=0.0)
    assert np.max(np.abs(res.u - _openloop_zpetc(r))) < 1e-8
    # a plant that is a pure integrator where eq. (10) has its pole at 1.0018: plain
    # state feedback leaves an error growing with position, the estimate removes it
    from ehatrack.model.discrete import DiscreteModel

    poles = np.roots(M.den)
    den = np.real(np.poly([1.0 if abs(p - 1.0018) < 1e-3 else p for p in poles]))
    integrating = DiscreteModel(M.num, den, TS)
    traj = point_to_point([40.0, 100.0], start=0.0, duration=40.0, transition=2.0, ts=TS)
    plain = simulate(_specs()["LQR"], LinearPlant(integrating), traj.r, y0=0.0)
    dob = simulate(specs["LQR"], LinearPlant(integrating), traj.r, y0=0.0)
    end = slice(-200, None)
    assert abs(np.mean(plain.error[end])) > 0.1
    assert abs(np.mean(dob.error[end])) < 1e-6
