"""The twin's ROS2 sub-stepping against a tight reference on the same equations.

Reference: scipy ``solve_ivp`` Radau (rtol 1e-9) on the C right-hand side
``eha_twin_rhs`` with its Jacobian, restarted at every instant the held
command changes (t_k + tau_d).  Measured (default bench, 5 sub-steps of 1 ms,
0.8 s of a brisk command with a dozen passes through the valve null):
piston position error 42 um over 22 mm of travel (0.2 %), pressures within
0.85 bar.  The error comes from the kinks of the flow map at the null
(overlap, edge switching), where a fixed-step method drops to first order;
on smooth stretches the method is second order (10 sub-steps: 1/4.4 of the
error).  The sensor's noise is 20 um rms, its quantum 5 um.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ehatrack.twin import TwinPlant, default_params


def _command(n, ts):
    t = np.arange(n) * ts
    return 1.5 * np.sin(2 * np.pi * 1.3 * t) + 0.8 * np.sign(np.sin(2 * np.pi * 3.1 * t))


def _reference(plant, u, y0_mm):
    p = plant.params
    ts, tau = p.sample_time_s, p.delay_s
    plant.reset(y0_mm)
    y = plant.state[:6]
    out = [y[2]]
    u_prev = 0.0
    atol = np.array([1e-9, 1e-7, 1e-10, 1e-9, 1e-2, 1e-2])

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
            atol=atol,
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
def test_ros2_against_radau_reference_full_model():
    params = default_params().replace(delay_s=0.002)  # exercise the split sub-step
    plant = TwinPlant(params)
    u = _command(160, params.sample_time_s)  # 0.8 s, zero crossings, steps
    x_ref, p_ref = _reference(plant, u, 150.0)
    x_tw, p_tw = _twin(plant, u, 150.0)
    err_um = np.max(np.abs(x_tw - x_ref)) * 1e6
    err_bar = np.max(np.abs(p_tw - p_ref)) / 1e5
    travel_mm = np.ptp(x_ref) * 1e3
    print(
        f"ROS2 5x1 ms vs Radau: max position error {err_um:.3f} um over {travel_mm:.1f} mm travel, "
        f"max pressure error {err_bar:.3f} bar"
    )
    assert travel_mm > 5.0
    assert err_um < 80.0
    assert err_bar < 3.0


def test_ros2_converges_with_finer_substeps():
    """Against 80 sub-steps: 5 sub-steps within 90 um, 10 sub-steps at most a third of that.

    (80.4 um with the spool calibrated over 0.5-30 Hz, 212 rad/s; 6 sub-steps give 59 um
    but push the 200 s closed loop to ~95 ms of its 100 ms budget.)
    """
    base = default_params().replace(coulomb_n=0.0, static_n=0.0)  # smooth: the order shows
    u = _command(200, base.sample_time_s)
    fine, _ = _twin(TwinPlant(base.replace(substeps=80)), u, 150.0)
    e5 = np.max(np.abs(_twin(TwinPlant(base.replace(substeps=5)), u, 150.0)[0] - fine))
    e10 = np.max(np.abs(_twin(TwinPlant(base.replace(substeps=10)), u, 150.0)[0] - fine))
    print(f"position error vs 80 sub-steps: 5 -> {e5 * 1e6:.3f} um, 10 -> {e10 * 1e6:.3f} um")
    assert e5 < 90e-6
    assert e10 < e5 / 3.0
