"""Loop margins from polynomial roots (numpy only) against python-control's ``margin``."""

from __future__ import annotations

import control
import numpy as np
import pytest

import ehatrack
from ehatrack.design.margins import loop_margins
from ehatrack.design.pid import PAPER_PID, PIDGains, ultimate_gain

TS = 0.005


def _control(num, den):
    gm, pm, _, wpc, wgc, _ = control.stability_margins(control.tf(num, den, TS), method="poly")
    return gm, pm, wpc, wgc


def _check(num, den):
    ours = loop_margins(num, den, TS)
    gm, pm, wpc, wgc = _control(num, den)
    for a, b in ((ours.gain_margin, gm), (ours.phase_margin_deg, pm)):
        assert (np.isinf(a) and np.isinf(b)) or a == pytest.approx(b, rel=1e-7, abs=1e-9)
    if np.isfinite(gm):
        assert ours.phase_crossover_rad_s == pytest.approx(wpc, rel=1e-7)
    if np.isfinite(pm):
        assert ours.gain_crossover_rad_s == pytest.approx(wgc, rel=1e-7)


def test_paper_model_and_pid_loop():
    m = ehatrack.paper_model()
    _check(m.num, m.den)
    c_num, c_den = PAPER_PID.polynomials()
    _check(np.polymul(c_num, m.num), np.polymul(c_den, m.den))
    # PID polynomials are the transfer function python-control builds from the same gains
    tf = PIDGains(1.8, 0.03, 0.16, 0.3).tf(TS)
    num, den = PIDGains(1.8, 0.03, 0.16, 0.3).polynomials()
    z = np.exp(1j * np.linspace(0.1, 3.0, 7))
    assert np.allclose(np.polyval(num, z) / np.polyval(den, z), tf(z))


def test_random_loops():
    """40 random loops (1-4 poles, fewer zeros, either side of the unit circle) without a crossover at z = -1."""
    rng = np.random.default_rng(7)
    checked = 0
    while checked < 40:
        n_poles = int(rng.integers(1, 5))
        poles = rng.uniform(-0.95, 1.05, n_poles)
        zeros = rng.uniform(-3.0, 3.0, int(rng.integers(0, n_poles)))
        num = float(rng.uniform(0.05, 3.0)) * (np.poly(zeros) if zeros.size else np.ones(1))
        den = np.poly(poles)
        # L is real at z = +-1 for every real loop; python-control counts a crossover there only by chance
        if np.polyval(num, -1.0) / np.polyval(den, -1.0) < 0 or np.polyval(num, 1.0) / np.polyval(den, 1.0) < 0:
            continue
        _check(num, den)
        checked += 1


def test_nyquist_crossover():
    # 0.5 / (z - 1) at z = -1 is -0.25: gain margin 4 at pi / Ts (python-control may miss it)
    m = loop_margins([0.5], [1.0, -1.0], TS)
    assert m.gain_margin == pytest.approx(4.0) and m.phase_crossover_rad_s == pytest.approx(np.pi / TS)


def test_no_crossover_is_infinite():
    m = loop_margins([0.1, 0.0], [1.0, -0.5], TS)  # |L| < 1, and L(-1) > 0: no crossover
    assert np.isinf(m.gain_margin) and np.isinf(m.phase_margin_deg) and np.isnan(m.phase_crossover_rad_s)


def test_ultimate_gain_of_eq10():
    ku, tu = ultimate_gain(ehatrack.paper_model())
    gm, _, wpc, _ = control.margin(ehatrack.paper_model().tf())
    assert ku == pytest.approx(gm, rel=1e-9) and tu == pytest.approx(2 * np.pi / wpc, rel=1e-9)
