"""Physics of the C twin checked against independent facts."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from ehatrack.experiment.trajectory import paper_trajectory
from ehatrack.twin import TwinPlant, default_params
from ehatrack.twin.calibrate import compare


def _hydraulic_eigs(params, y_mm):
    plant = TwinPlant(params)
    plant.reset(y_mm)
    _, jac = plant.rhs(plant.state[:6], 0.0, jacobian=True)
    block = jac[2:, 2:]  # x, v, p_A, p_B
    lam = np.linalg.eigvals(block)
    return lam[np.argmax(np.abs(lam.imag))]


@pytest.mark.parametrize("y_mm", [50.0, 150.0, 260.0])
def test_hydraulic_natural_frequency(y_mm):
    """|lambda| of the pressure-mass mode = sqrt(beta (A_A^2/V_A + A_B^2/V_B) / m)."""
    p = default_params().replace(coulomb_n=0.0, static_n=0.0)
    a_a = math.pi / 4 * 0.063**2
    a_b = a_a - math.pi / 4 * 0.030**2
    x = y_mm / 1000
    v_a = 100e-6 + a_a * x
    v_b = 100e-6 + a_b * (0.3 - x)
    w_h = math.sqrt(1e9 * (a_a**2 / v_a + a_b**2 / v_b) / 20.0)
    lam = _hydraulic_eigs(p, y_mm)
    assert abs(lam) == pytest.approx(w_h, rel=0.01)
    assert abs(lam) == pytest.approx(p.hydraulic_frequency(y_mm), rel=0.01)
    assert -lam.real / abs(lam) < 0.2  # lightly damped


def test_jacobian_matches_finite_differences():
    plant = TwinPlant()
    y = np.array([0.12, 3.0, 0.14, 0.02, 41e5, 47e5])
    _f0, jac = plant.rhs(y, 1.3, jacobian=True)
    for j, h in enumerate([1e-7, 1e-5, 1e-8, 1e-8, 1.0, 1.0]):
        dy = np.zeros(6)
        dy[j] = h
        fd = (plant.rhs(y + dy, 1.3) - plant.rhs(y - dy, 1.3)) / (2 * h)
        np.testing.assert_allclose(jac[:, j], fd, rtol=1e-4, atol=1e-6 * np.abs(fd).max() + 1e-9)


def test_reset_at_rest_with_force_balance():
    p = default_params().replace(force_n=800.0)
    plant = TwinPlant(p)
    plant.reset(42.0)
    s = plant.state
    assert s[2] == pytest.approx(0.042) and s[3] == 0.0 and s[6] == 0.0
    assert s[4] * p.area_a_m2 - s[5] * p.area_b_m2 == pytest.approx(800.0, abs=1e-6)
    assert plant.position() == pytest.approx(42.0)


def test_closed_loop_pressures_stay_within_tank_and_supply():
    """A proportional loop over the first 30 s of the paper trajectory."""
    p = default_params()
    plant = TwinPlant(p)
    r = paper_trajectory().r[:6000]
    plant.reset(r[0])
    pmin, pmax = np.inf, -np.inf
    y_true = []
    for rk in r:
        y = plant.measure()
        plant.step(np.clip(0.8 * (rk - y), -10, 10))
        s = plant.state
        pmin, pmax = min(pmin, s[4], s[5]), max(pmax, s[4], s[5])
        y_true.append(plant.position())
    assert pmin >= p.tank_bar * 1e5
    assert pmax <= p.supply_bar * 1e5
    assert np.abs(np.array(y_true[-200:]) - r[-1]).max() < 1.0  # it tracks


def test_end_stops_finite_and_bounded():
    p = default_params()
    plant = TwinPlant(p)
    u = np.r_[np.full(1200, 10.0), np.full(1500, -10.0), np.full(300, 3.0)]
    out = plant.run_open_loop(u, 150.0)
    assert np.all(np.isfinite(out["y_true"])) and np.all(np.isfinite(out["p_a"]))
    assert out["y_true"].max() < 301.0 and out["y_true"].min() > -1.0
    assert out["y_true"][1199] > 299.0 and out["y_true"][2699] < 1.0
    assert out["y_true"][-1] > 20.0  # and it leaves the stop again
    assert max(out["p_a"].max(), out["p_b"].max()) <= 1.01 * p.supply_bar * 1e5
    assert min(out["p_a"].min(), out["p_b"].min()) >= 0.0


def test_identical_seeds_identical_runs():
    u = np.sin(np.arange(800) * 0.02)
    a = TwinPlant(seed=5).run_open_loop(u, 100.0)
    b = TwinPlant(seed=5).run_open_loop(u, 100.0)
    c = TwinPlant(seed=6).run_open_loop(u, 100.0)
    np.testing.assert_array_equal(a["y"], b["y"])
    assert np.any(a["y"] != c["y"])
    np.testing.assert_array_equal(a["y_true"], c["y_true"])  # noise only in the sensor
    noise = a["y"] - a["y_true"]
    assert np.std(noise) == pytest.approx(default_params().noise_mm, rel=0.15)


def test_steady_velocity_gain_matches_design_note():
    """~55 mm/s per V extending and ~48 retracting (DESIGN.md section 5) at 1 V."""
    p = default_params()
    for u, lo, hi in ((1.0, 45.0, 56.0), (-1.0, -50.0, -38.0)):
        out = TwinPlant(p).run_open_loop(np.full(200, u), 150.0)
        v = (out["y_true"][-1] - out["y_true"][-101]) / 0.5
        assert lo < v < hi


def test_default_parameters_are_calibrated_against_eq10():
    res = compare(default_params())
    assert res.max_gain_error_db <= 1.0
    band = res.freq_hz >= 0.65
    assert np.abs(res.phase_error_deg[band]).max() <= 5.0
    # below, eq. (10)'s unstable pole (1.0018) costs 6.25 deg at 0.5 Hz vs an integrator
    assert res.max_phase_error_deg < 6.5


def test_cli_calibrate_json(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "ehatrack", "twin", "calibrate", "--out", str(tmp_path), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["max_gain_error_db"] <= 1.0 and doc["max_phase_error_deg"] < 6.5
    assert set(doc["fitted"]) == {"natural_frequency_rad_s", "damping", "delay_s", "rated_flow_l_min"}
    assert (tmp_path / "bode_twin_vs_eq10.png").stat().st_size > 10000
    assert (tmp_path / "twin_calibrated.toml").exists()
