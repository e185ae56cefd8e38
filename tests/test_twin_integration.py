"""The twin's integrator (exact spool + ROS2 on the rest, ``twin.h``) against a tight reference.

Reference: scipy ``solve_ivp`` Radau (rtol 1e-9) on the C right-hand side ``eha_twin_rhs``
(all six states) with its Jacobian, restarted at every instant the held command changes
(t_k + tau_d).  Measured with the default 5 sub-steps of 1 ms:

- 0.8 s of a brisk command with a dozen passes through the valve null: 10-12 um of position
  error over 23 mm of travel, pressures within 0.65 bar (the previous scheme, ROS2 on all six
  states with a dense Jacobian and a split step at tau_d: 47-49 um);
- 0.6 s of the paper's DSMC closed loop on the twin, inside the 40 -> 60 mm move, its commands
  replayed: 10.6 um (previous scheme: 795 um; the switching term drives the spool at the
  Nyquist rate, and the spool is now integrated exactly);
- without friction the error falls with the step (4.9 um at 5 sub-steps, 1.4 um at 20); with it
  a floor of ~8 um remains, set by the friction core at velocity reversals (v_eps = 0.01 mm/s),
  which no fixed step of ~1 ms resolves.  The sensor's noise is 20 um rms, its quantum 5 um.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ehatrack.design.api import paper_designs
from ehatrack.experiment.trajectory import paper_trajectory
from ehatrack.runtime.simulate import simulate
from ehatrack.twin import TwinPlant, default_params

ATOL = np.array([1e-9, 1e-7, 1e-10, 1e-9, 1e-2, 1e-2])


def _command(n, ts):
    t = np.arange(n) * ts
    return 1.5 * np.sin(2 * np.pi * 1.3 * t) + 0.8 * np.sign(np.sin(2 * np.pi * 3.1 * t))


def _reference(plant, u, y0_mm=None, state=None):
    """Radau (rtol 1e-9) from rest at ``y0_mm`` (or from ``state``), ``u`` held with the delay."""
    p = plant.params
    ts, tau = p.sample_time_s, p.delay_s
    if state is None:
        plant.reset(y0_mm)
        state = plant.state
    y = np.array(state[:6], dtype=float)
    u_prev = float(state[6])
    out = [y[2]]

    def seg(y, uc, dt):
        if dt <= 0:
            return y
        sol = solve_ivp(
            lambda _t, x: plant.rhs(x, uc),
            (0.0, dt),
            y,
            method="Radau",
            jac=lambda _t, x: plant.rhs(x, uc, jacobian=True)[1],
            rtol=1e-9,
            atol=ATOL,
        )
        assert sol.success
        return sol.y[:, -1]

    press = []
    for uk in u:
        y = seg(y, u_prev, tau)
        y = seg(y, float(np.clip(uk, -10, 10)), ts - tau)
        u_prev = float(np.clip(uk, -10, 10))
        out.append(y[2])
        press.append(y[4:6])
    return np.array(out), np.array(press)


def _twin(plant, u, y0_mm):
    plant.reset(y0_mm)
    pos = [plant.state[2]]
    press = []
    for uk in u:
        plant.step(uk)
        s = plant.state
        pos.append(s[2])
        press.append(s[4:6])
    return np.array(pos), np.array(press)


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [0.002, None])  # 2 ms: the change on a sub-step boundary
def test_integrator_against_radau_reference_full_model(delay_s):
    params = default_params()
    if delay_s is not None:
        params = params.replace(delay_s=delay_s)
    plant = TwinPlant(params)
    u = _command(160, params.sample_time_s)  # 0.8 s, zero crossings, steps
    x_ref, p_ref = _reference(plant, u, 150.0)
    x_tw, p_tw = _twin(plant, u, 150.0)
    err_um = np.max(np.abs(x_tw - x_ref)) * 1e6
    err_bar = np.max(np.abs(p_tw - p_ref)) / 1e5
    travel_mm = np.ptp(x_ref) * 1e3
    print(f"5 x 1 ms vs Radau: max position error {err_um:.3f} um over {travel_mm:.1f} mm, {err_bar:.3f} bar")
    assert travel_mm > 20.0
    assert err_um < 20.0  # 10-12 um measured; the previous scheme: 47-49 um
    assert err_bar < 1.0


@pytest.mark.slow
def test_closed_loop_on_the_paper_trajectory_against_radau():
    """DSMC on the twin, 0.6 s inside the 40 -> 60 mm move; the loop's commands replayed in Radau."""
    params = default_params().replace(noise_mm=0.0, quantisation_mm=0.0)
    ts = params.sample_time_s
    ref = paper_trajectory(ts).r
    k0, k1 = round(22.3 / ts), round(22.9 / ts)
    res = simulate(paper_designs()["DSMC"], TwinPlant(params), ref[:k1])
    # the twin's state at k0, from the same commands (the twin is deterministic)
    plant = TwinPlant(params)
    plant.reset(ref[0])
    for k in range(k0):
        plant.step(res.u[k])
    assert plant.state[2] * 1e3 == res.y_true[k0]
    x_ref, _ = _reference(plant, res.u[k0:k1], state=plant.state)
    err_um = np.max(np.abs(res.y_true[k0:k1] - x_ref[:-1] * 1e3)) * 1e3
    travel_mm = np.ptp(res.y_true[k0:k1])
    print(f"closed loop, 0.6 s inside a move: {err_um:.2f} um over {travel_mm:.1f} mm")
    assert travel_mm > 3.0  # 4.0 mm
    assert np.mean(np.diff(np.sign(np.diff(res.u[k0:k1]))) != 0) > 0.5  # it chatters
    assert err_um < 30.0  # 10.6 um measured; the previous scheme: 795 um


@pytest.mark.slow
def test_integrator_converges_without_friction():
    """Smooth but for the valve's kinks: the error against Radau falls with the sub-step."""
    base = default_params().replace(coulomb_n=0.0, static_n=0.0)
    u = _command(160, base.sample_time_s)
    x_ref, _ = _reference(TwinPlant(base), u, 150.0)
    err = {n: np.max(np.abs(_twin(TwinPlant(base.replace(substeps=n)), u, 150.0)[0] - x_ref)) for n in (5, 20)}
    print(f"no friction, vs Radau: 5 sub-steps {err[5] * 1e6:.3f} um, 20 sub-steps {err[20] * 1e6:.3f} um")
    assert err[5] < 8e-6  # 4.9 um measured
    assert err[20] < err[5] / 2.0  # 1.4 um measured


def test_finer_substeps_change_little():
    """The default 5 sub-steps against 40 on the full model: within the sensor's noise."""
    u = _command(200, 0.005)
    fine, _ = _twin(TwinPlant(default_params().replace(substeps=40)), u, 150.0)
    coarse, _ = _twin(TwinPlant(default_params()), u, 150.0)
    diff_um = np.max(np.abs(coarse - fine)) * 1e6
    print(f"5 vs 40 sub-steps: {diff_um:.3f} um")
    assert diff_um < 20.0
