"""A constant input disturbance as an extra model state (offset-free estimation)."""

from __future__ import annotations

import numpy as np

__all__ = ["augment_disturbance"]


def augment_disturbance(phi, gamma, psi):
    """Model with a constant input disturbance d as an extra state.

    ``x(k+1) = Phi x + Gamma (u + d)``, ``d(k+1) = d``, ``y = Psi x``: an
    estimate of d lets the law cancel model error and load at DC (offset-free).
    """
    n = phi.shape[0]
    pa = np.zeros((n + 1, n + 1))
    pa[:n, :n] = phi
    pa[:n, n] = gamma
    pa[n, n] = 1.0
    return pa, np.concatenate([gamma, [0.0]]), np.concatenate([psi, [0.0]])
