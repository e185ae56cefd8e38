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
        ``H`` over the window ``k >= n0`` (None if ``nc = 0``).
    """
    from scipy.signal import lfilter

    w = np.array(w, dtype=float)
    w[:n0] = 0.0
    e = lfilter([1.0], c, w)
    nc = c.size - 1
    if nc == 0:
        return e, None
    imp = np.zeros(w.size - n0)
    imp[0] = 1.0
    h = shifted(lfilter([1.0], c, imp), range(nc))
    delta, *_ = np.linalg.lstsq(h, -e[n0:], rcond=None)
    e[n0:] += h @ delta
    return e, h
