"""Observers of the unmeasured canonical state (current estimators).

The runtime applies ``xhat(k) = xbar + M (y(k) - Psi xbar)`` with
``xbar = Phi xhat(k-1) + Gamma u(k-1)``; the estimation error obeys
``e(k) = (I - M Psi) Phi e(k-1)``.  This module designs M.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.model.discrete import as_model
from ehatrack.model.disturbance import augment_disturbance

__all__ = ["Observer", "design_kalman", "design_deadbeat"]


@dataclass(frozen=True)
class Observer:
    """Innovation gain M of a current estimator, with its error poles."""

    gain: np.ndarray
    kind: str
    params: dict
    disturbance: bool = False

    def error_poles(self, model) -> np.ndarray:
        """Eigenvalues of ``(I - M Psi) Phi`` (of the augmented model with a disturbance state)."""
        phi, gamma, psi = as_model(model).canonical()
        if self.disturbance:
            phi, gamma, psi = augment_disturbance(phi, gamma, psi)
        n = phi.shape[0]
        return np.linalg.eigvals((np.eye(n) - np.outer(self.gain, psi)) @ phi)


def design_kalman(
    model, input_noise: float = 0.05, sensor_noise: float = 0.05, disturbance_noise: float = 0.0
) -> Observer:
    """Steady-state Kalman current estimator.

    Parameters
    ----------
    model : DiscreteModel
        Design model.
    input_noise : float
        Standard deviation of a disturbance entering with the command, V.
    sensor_noise : float
        Standard deviation of the position noise, mm.
    disturbance_noise : float
        If > 0, also estimate a constant input disturbance (V) modelled as a
        random walk with this step standard deviation, V per sample.

    Returns
    -------
    Observer
        ``M = P Psi' (Psi P Psi' + R)^-1`` with P the a-priori covariance (DARE).
    """
    model = as_model(model)
    if not (np.isfinite(input_noise) and input_noise > 0):
        raise EhatrackError(f"input noise must be a positive number (V), got {input_noise!r}")
    if not (np.isfinite(sensor_noise) and sensor_noise > 0):
        raise EhatrackError(f"sensor noise must be a positive number (mm), got {sensor_noise!r}")
    if not (np.isfinite(disturbance_noise) and disturbance_noise >= 0):
        raise EhatrackError(f"disturbance noise must be >= 0 (V per sample), got {disturbance_noise!r}")
    phi, gamma, psi = model.canonical()
    qn = np.outer(gamma, gamma) * input_noise**2
    if disturbance_noise > 0:
        phi, gamma, psi = augment_disturbance(phi, gamma, psi)
        qn = np.pad(qn, ((0, 1), (0, 1)))
        qn[-1, -1] = disturbance_noise**2
    rn = np.array([[sensor_noise**2]])
    try:
        import scipy.linalg

        p = scipy.linalg.solve_discrete_are(phi.T, psi[:, None], qn, rn)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise EhatrackError(f"the Kalman Riccati equation has no solution: {exc}") from None
    m = p @ psi / (psi @ p @ psi + sensor_noise**2)
    return Observer(
        m,
        "kalman",
        {
            "input_noise": float(input_noise),
            "sensor_noise": float(sensor_noise),
            "disturbance_noise": float(disturbance_noise),
        },
        disturbance_noise > 0,
    )


def design_deadbeat(model) -> Observer:
    """Deadbeat current estimator: ``(I - M Psi) Phi`` nilpotent (error zero after n samples)."""
    model = as_model(model)
    phi, _, psi = model.canonical()
    n = phi.shape[0]
    # (I - M Psi) Phi = Phi - M (Psi Phi): place the poles of the dual pair at zero.
    import control

    try:
        mt = control.acker(phi.T, (psi @ phi)[:, None], np.zeros(n))
    except Exception as exc:
        raise EhatrackError(f"the model is not observable enough for a deadbeat estimator: {exc}") from None
    return Observer(np.asarray(mt).ravel(), "deadbeat", {})
