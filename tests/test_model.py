"""Models of eq. (1)-(10) against python-control and the paper's stated facts."""

import control
import numpy as np
import pytest

from ehatrack import DiscreteModel, EhatrackError, as_model, paper_model
from ehatrack.model.physical import LinearisedEHA, continuous_tf, discretize


def test_paper_model_zeros_and_poles_match_design_facts():
    m = paper_model()
    assert np.allclose(sorted(m.zeros().real), [0.7604, 11.642], atol=5e-4)
    assert np.allclose(sorted(m.poles().real), [0.2792, 0.6061, 1.0018], atol=5e-4)
    assert m.relative_degree == 1 and m.order == 3


def test_canonical_state_space_realises_the_transfer_function():
    m = paper_model()
    phi, gamma, psi = m.canonical()
    assert np.array_equal(phi[0], -m.den[1:]) and np.array_equal(gamma, [1, 0, 0])
    tf = control.ss2tf(control.ss(phi, gamma[:, None], psi[None, :], 0, m.ts))
    num = np.trim_zeros(np.asarray(tf.num[0][0]), "f")
    assert np.allclose(num / tf.den[0][0][0], [-0.03093, 0.3836, -0.2738], atol=1e-12)
    assert np.allclose(tf.den[0][0] / tf.den[0][0][0], m.den, atol=1e-12)
    # Psi (zI - Phi)^-1 Gamma at a test point, eq. (9)
    z = 0.3 + 0.8j
    g = psi @ np.linalg.solve(z * np.eye(3) - phi, gamma)
    assert np.isclose(g, np.polyval(m.num, z) / np.polyval(m.den, z))


def test_python_control_round_trip_and_from_zinv():
    m = paper_model()
    back = as_model(m.tf())
    assert np.allclose(back.num, m.num) and np.allclose(back.den, m.den) and back.ts == m.ts
    assert np.allclose(as_model(m.ss()).den, m.den)
    z = DiscreteModel.from_zinv([-0.03093, 0.3836, -0.2738], [1, -1.887, 1.056, -0.1695], 1, 0.005)
    assert np.allclose(z.num, m.num) and np.allclose(z.den, m.den)
    d2 = DiscreteModel.from_zinv([0.5], [1, -0.5], 2, 0.01)
    assert d2.relative_degree == 2 and np.allclose(d2.den, [1, -0.5, 0])


def test_equilibrium_is_a_fixed_point_with_unit_output():
    m = paper_model()
    x, u = m.equilibrium()
    phi, gamma, psi = m.canonical()
    assert np.allclose(phi @ x + gamma * u, x) and np.isclose(psi @ x, 1.0)
    assert np.isclose(u, 1.0 / m.dc_gain())


@pytest.mark.parametrize(
    "num,den,msg",
    [
        ([1, 2, 3], [1, 0.5], "not proper"),
        ([1, 0.2], [1, 0.5], "biproper"),
        ([0, 0], [1, 0.5], "no gain"),
        ([1, np.nan], [1, 0.5, 0.1], "finite"),
    ],
)
def test_bad_models_are_rejected(num, den, msg):
    with pytest.raises(EhatrackError, match=msg):
        DiscreteModel(num, den, 0.005)


def test_continuous_model_is_rejected_and_caller_arrays_untouched():
    with pytest.raises(EhatrackError, match="continuous"):
        as_model(control.tf([1], [1, 1, 0]))
    num = np.array([0.0, 1.0, 0.5])
    den = np.array([2.0, -1.0, 0.2])
    DiscreteModel(num, den, 0.01)
    assert np.array_equal(num, [0.0, 1.0, 0.5]) and np.array_equal(den, [2.0, -1.0, 0.2])


def test_physical_model_eq5_and_zoh():
    p = LinearisedEHA(k_v=1e-4, k_q=1.5, k_c=1e-11, c_tp=1e-12, a_p=3.117e-3, beta_e=1e9, v_t=4e-4, m_t=20.0)
    wn = p.a_p * np.sqrt(4 * 1e9 / (4e-4 * 20.0))
    assert np.isclose(p.natural_frequency, wn)
    g = continuous_tf(p)
    poles = np.sort_complex(g.poles())
    assert np.isclose(np.max(np.abs(poles)), wn, rtol=1e-9)
    # damping from the complex pair
    pair = poles[np.abs(poles) > 1]
    assert np.isclose(-pair[0].real / abs(pair[0]), p.damping, rtol=1e-6)
    d = discretize(p, 0.005)
    # integrator velocity gain survives the ZOH: (z-1) G(z) / Ts at z -> 1, in mm/s per V
    vel = np.polyval(d.num, 1.0) / np.polyval(np.polydiv(d.den, [1, -1])[0], 1.0) / 0.005
    assert np.isclose(vel, p.gain * 1000.0, rtol=1e-6)
    with pytest.raises(EhatrackError):
        LinearisedEHA(k_v=-1, k_q=1, k_c=0, c_tp=0, a_p=1, beta_e=1, v_t=1, m_t=1)
