"""Small-signal (sampled) response of the C twin at an operating point.

The twin's sample map ``z(k+1) = F(z(k), u(k))`` (one call of the C step,
sub-steps and command delay included) is linearised by central finite
differences around the piston at rest at ``y0``:

    z(k+1) ~ A z(k) + B u(k),   y(k) = C z(k)  (mm),

with ``z = [x_s, v_s, x, v, p_A, p_B, u(k-1)]``.  The discrete frequency
response ``C (e^{jwTs} I - A)^-1 B`` is then the twin's small-signal
response sampled at Ts, directly comparable with eq. (10).

Coulomb/Stribeck friction and the overlap dead band have no linearisation at
rest (the response to a small signal is zero or amplitude dependent, a
describing function), so :func:`small_signal_params` switches them off for
the linearisation.  At the null the flow gain differs between the two
directions; the central difference gives their mean, which is the describing
function of a small sinusoid through the null.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehatrack.twin.params import TwinParams
from ehatrack.twin.plant import NSTATE, TwinPlant

__all__ = ["SampledLinearization", "linearize", "small_signal_params"]

# Finite-difference steps per state (SI) and for the command (V).
_STEPS = np.array([1e-6, 1e-4, 1e-8, 1e-7, 10.0, 10.0, 1e-5])
_STEP_U = 1e-5


@dataclass(frozen=True)
class SampledLinearization:
    """``z(k+1) = A z(k) + B u(k)``, ``y(k) = C z(k)`` (mm) at sample time ``ts``."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    ts: float

    def freqresp(self, freq_hz) -> np.ndarray:
        """Complex response y/u (mm/V) at the frequencies ``freq_hz`` (Hz)."""
        freq_hz = np.atleast_1d(np.asarray(freq_hz, dtype=float))
        n = self.a.shape[0]
        out = np.empty(freq_hz.size, dtype=complex)
        for i, f in enumerate(freq_hz):
            z = np.exp(1j * 2 * np.pi * f * self.ts)
            out[i] = self.c @ np.linalg.solve(z * np.eye(n) - self.a, self.b)
        return out


def small_signal_params(params: TwinParams) -> TwinParams:
    """``params`` without the hard nonlinearities at the null (Coulomb, Stribeck, overlap)."""
    return params.replace(coulomb_n=0.0, static_n=0.0, overlap=0.0)


def linearize(
    params: TwinParams, y0_mm: float | None = None, hard_nonlinearities: bool = False
) -> SampledLinearization:
    """Linearise the twin's 5 ms sample map at rest at ``y0_mm`` (mid-stroke by default).

    Parameters
    ----------
    params : TwinParams
        Bench parameters.
    y0_mm : float, optional
        Operating position, mm.
    hard_nonlinearities : bool
        Keep Coulomb/Stribeck friction and overlap (default: switched off,
        see the module notes).
    """
    if not hard_nonlinearities:
        params = small_signal_params(params)
    plant = TwinPlant(params.replace(noise_mm=0.0, quantisation_mm=0.0))
    plant.reset(0.5 * params.stroke_mm if y0_mm is None else y0_mm)
    z0 = plant.state

    def fmap(z, u):
        plant.state = z
        plant.step(u)
        return plant.state

    m = NSTATE + 1
    a = np.empty((m, m))
    for j in range(m):
        dz = np.zeros(m)
        dz[j] = _STEPS[j]
        a[:, j] = (fmap(z0 + dz, 0.0) - fmap(z0 - dz, 0.0)) / (2 * _STEPS[j])
    b = (fmap(z0, _STEP_U) - fmap(z0, -_STEP_U)) / (2 * _STEP_U)
    c = np.zeros(m)
    c[2] = 1000.0
    return SampledLinearization(a, b, c, params.sample_time_s)
