"""Small helpers on polynomials in z^-1 and on shifted signals (internal)."""

from __future__ import annotations

import numpy as np


def shifted(x: np.ndarray, lags) -> np.ndarray:
    """Matrix whose column j is ``x`` delayed by ``lags[j]`` samples (zeros before the start)."""
    lags = list(lags)
    out = np.zeros((x.size, len(lags)))
    for j, s in enumerate(lags):
        if s == 0:
            out[:, j] = x
        elif s < x.size:
            out[s:, j] = x[:-s]
    return out


def bfull(b: np.ndarray, nk: int) -> np.ndarray:
    """``z^-nk B(z^-1)`` as one coefficient vector (leading zeros for the delay)."""
    return np.concatenate([np.zeros(nk), np.asarray(b, dtype=float)])


def max_root(p: np.ndarray) -> float:
    """Largest root magnitude of ``p(z^-1) = p0 + p1 z^-1 + ...`` (0 for a constant)."""
    p = np.trim_zeros(np.asarray(p, dtype=float), "b")
    if p.size < 2:
        return 0.0
    return float(np.max(np.abs(np.roots(p))))


def is_stable(p: np.ndarray, margin: float = 1e-9) -> bool:
    """True if every root of ``p(z^-1)`` lies strictly inside the unit circle."""
    return max_root(p) < 1.0 - margin


def stabilise(p: np.ndarray, rmax: float = 0.995) -> np.ndarray:
    """Reflect roots outside the unit circle inside it (``r -> 1/conj(r)``), capped at ``rmax``."""
    p = np.asarray(p, dtype=float)
    if p.size < 2 or is_stable(p, 1.0 - rmax):
        return p.copy()
    r = np.roots(p)
    mag = np.abs(r)
    r = np.where(mag > 1.0, 1.0 / np.conj(r), r)
    mag = np.abs(r)
    r = np.where(mag > rmax, r * rmax / np.maximum(mag, 1e-300), r)
    q = np.real(np.poly(r))
    return q * p[0]


def impulse_basis(den: np.ndarray, m: int, n: int, rtol: float = 1e-14) -> np.ndarray:
    """Impulse responses of ``1/den`` started at samples ``0 .. m-1``, truncated.

    Returns the ``L × m`` leading block (``L <= n``) outside which every
    response is below ``rtol`` of its peak, so projections cost ``O(L m)``
    rather than ``O(n m)``.
    """
    from scipy.signal import lfilter

    imp = np.zeros(n)
    imp[0] = 1.0
    h = lfilter([1.0], den, imp)
    big = np.flatnonzero(np.abs(h) > rtol * np.max(np.abs(h)))
    length = int(min(n, big[-1] + 1 + m)) if big.size else m
    return shifted(h[:length], range(m))


def project_out(h: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``x - H (H⁺ x)`` for a basis ``H`` holding the leading rows of ``x`` (in place, returned)."""
    rows = h.shape[0]
    coef, *_ = np.linalg.lstsq(h, x[:rows], rcond=None)
    x[:rows] -= h @ coef
    return x


def noise_residuals(w: np.ndarray, c: np.ndarray, n0: int):
    """``ε = (1/C) w`` from ``k = n0`` on, with the filter's initial state estimated.

    ``w`` (``A y - B u``) is only defined from ``n0``; starting ``1/C`` at rest
    there leaves a transient that decays with C's slowest root, which for an
    integrating plant in closed loop (``C ≈ A``, a root near 1) lasts hundreds
    of samples and biases the estimate.  Instead the ``nc`` initial values
    are chosen to minimise ``Σ ε²`` (MATLAB's ``InitialCondition = 'estimate'``):
    the free responses of ``1/C`` are the impulse responses ``H`` started at
    ``n0 .. n0+nc-1``, and ``ε = ε_rest + H δ`` with ``δ`` by least squares.

    Returns
    -------
    e : ndarray
        ε over all samples (0 before ``n0``).
    h : ndarray or None
        The leading rows of ``H`` over the window ``k >= n0`` (None if ``nc = 0``).
    """
    from scipy.signal import lfilter

    w = np.array(w, dtype=float)
    w[:n0] = 0.0
    e = lfilter([1.0], c, w)
    nc = c.size - 1
    if nc == 0:
        return e, None
    h = impulse_basis(c, nc, w.size - n0)
    e[n0:] = project_out(h, e[n0:].copy())
    return e, h


def oe_residuals(b: np.ndarray, f: np.ndarray, nk: int, u: np.ndarray, y: np.ndarray, n0: int):
    """Output error ``ε = y - ŷ``, ``F ŷ = q^-nk B u + v``, with the initial terms ``v`` estimated.

    ``v(k)``, non-zero for ``k < m = max(nf, nb + nk - 1)`` only, stands for
    the unknown state before the record (data rarely start at rest,
    detrended data never do).  ``ŷ = ŷ_rest + H δ`` with ``H`` the impulse
    responses of ``1/F`` at ``0 .. m-1``; ``δ`` minimises ``Σ_{k>=n0} ε²``.

    Returns
    -------
    e : ndarray
        ε over all samples.
    yhat : ndarray
        ŷ over all samples.
    h : ndarray
        The leading rows of ``H`` (samples ``0 .. L-1``).
    """
    from scipy.signal import lfilter

    m = max(f.size - 1, b.size + nk - 1)
    yhat = lfilter(bfull(b, nk), f, u)
    h = impulse_basis(f, m, u.size)
    rows = h.shape[0]
    lo = min(n0, rows)
    delta, *_ = np.linalg.lstsq(h[lo:], (y - yhat)[lo:rows], rcond=None)
    yhat[:rows] += h @ delta
    return y - yhat, yhat, h
