"""The numba peer of the benchmarks: the paper's DSMC-2DOF loop written as a Python user would.

One plain-Python function of the whole closed loop (a plant of gain ``g`` on eq. (10), the ZPETC
feedforward with preview, the current observer, the sliding variable on the error to the nominal
desired state, sign switching and saturation), compiled by each benchmark with the numba options
it times (``njit`` once per run, or inside a ``prange`` over runs).  numba is imported by the
caller, so that importing this module needs only numpy.
"""

from __future__ import annotations

import numpy as np


def law(phi, gamma, psi, g, m, k, c, k_sw, phi_cl, b, a, preview, u_lo, u_hi, ref, y_out, u_out):
    """Run the loop over ``ref`` into ``y_out`` (position, mm) and ``u_out`` (command, V)."""
    n, nb, na, n_ref = phi.shape[0], b.size, a.size, ref.size
    x = np.zeros(n)  # plant
    xhat = np.zeros(n)
    xd = np.zeros(n)
    u_prev = 0.0
    nr = max(nb, preview + 1)
    rh = np.full(nr, ref[0])
    vh = np.full(max(na - 1, 1), ref[0] * b.sum() / a.sum())
    xbar = np.zeros(n)
    xn = np.zeros(n)
    for kk in range(n_ref):
        y = 0.0
        for i in range(n):
            y += g * psi[i] * x[i]
        # feedforward with preview
        for i in range(nr - 1, 0, -1):
            rh[i] = rh[i - 1]
        rh[0] = ref[min(kk + preview, n_ref - 1)]
        acc = 0.0
        for i in range(nb):
            acc += b[i] * rh[i]
        for j in range(1, na):
            acc -= a[j] * vh[j - 1]
        v = acc / a[0]
        for j in range(na - 2, 0, -1):
            vh[j] = vh[j - 1]
        vh[0] = v
        # current observer
        for i in range(n):
            s_ = 0.0
            for j in range(n):
                s_ += phi[i, j] * xhat[j]
            xbar[i] = s_ + gamma[i] * u_prev
        innov = y
        for i in range(n):
            innov -= psi[i] * xbar[i]
        for i in range(n):
            xhat[i] = xbar[i] + m[i] * innov
        # sliding variable on the error to the nominal desired state, switching, saturation
        s = 0.0
        kx = 0.0
        for i in range(n):
            s += c[i] * (xhat[i] - xd[i])
            kx += k[i] * xhat[i]
        u = v - kx - k_sw * ((s > 0.0) - (s < 0.0))
        u = min(max(u, u_lo), u_hi)
        for i in range(n):
            s_ = 0.0
            for j in range(n):
                s_ += phi_cl[i, j] * xd[j]
            xn[i] = s_ + gamma[i] * v
        xd[:] = xn
        u_prev = u
        # plant
        for i in range(n):
            s_ = 0.0
            for j in range(n):
                s_ += phi[i, j] * x[j]
            xn[i] = s_ + gamma[i] * u
        x[:] = xn
        y_out[kk] = y
        u_out[kk] = u


def law_args(spec, phi, gamma, ref) -> tuple:
    """The arguments of :func:`law` after ``g`` (up to ``ref``) for a state-feedback spec."""
    return (
        spec.observer_gain,
        spec.k,
        spec.c,
        float(spec.k_sw),
        phi - np.outer(gamma, spec.k),
        spec.ff_b,
        spec.ff_a,
        int(spec.preview),
        spec.limits.u_min,
        spec.limits.u_max,
        ref,
    )
