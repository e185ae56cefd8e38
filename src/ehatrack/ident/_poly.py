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

    # filter only as long as the slowest root needs to decay below rtol (plus slack)
    r = max_root(den)
    span = n if r >= 1.0 else int(np.log(rtol) / np.log(max(r, 1e-3)) * 1.5) + 4 * den.size + 16
    imp = np.zeros(min(n, max(span, 1)))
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


def noise_filter(x: np.ndarray, c: np.ndarray, d: np.ndarray, n0: int) -> np.ndarray:
    """``(D/C) x`` from ``k = n0`` on: ``D x`` needs no sample before 0, ``1/C`` starts at rest at ``n0``.

    ``x`` may be a signal or a matrix of signals in columns; the result is 0 before ``n0``.
    """
    from scipy.signal import lfilter

    s = lfilter(d, [1.0], x, axis=0) if d.size > 1 else x * d[0]
    s = np.array(s, dtype=float)
    s[:n0] = 0.0
    return lfilter([1.0], c, s, axis=0) if c.size > 1 else s / c[0]


def bj_residuals(b, f, c, d, nk: int, u: np.ndarray, y: np.ndarray, n0: int):
    """Box–Jenkins prediction errors ``ε = (D/C)(y - q^-nk B/F u)`` with every initial state estimated.

    The plant part's unknown initial terms (the impulse responses ``H_f`` of
    ``1/F`` at ``0 .. m-1``, as in :func:`oe_residuals`) and the ``nc``
    initial values of the ``1/C`` filter (``H_c``, as in
    :func:`noise_residuals`) enter ε linearly:
    ``ε = (D/C)(v - H_f δ_f) + H_c δ_c``, ``v = y - B/F u``; the ``δ`` minimise ``Σ_{k>=n0} ε²``.

    Returns
    -------
    e : ndarray
        ε over all samples (0 before ``n0``).
    w : ndarray
        The plant part ``B/F u`` with its initial response (the simulated output).
    basis : ndarray
        Columns ``[(D/C) H_f, H_c]`` over ``k >= n0`` (what the initial terms
        absorb), leading rows only: beyond them every column is below 1e-14
        of its peak.
    """
    from scipy.signal import lfilter

    b, f, c, d = (np.asarray(p, dtype=float) for p in (b, f, c, d))
    n = u.size
    m = max(f.size - 1, b.size + nk - 1)
    w = lfilter(bfull(b, nk), f, u)
    # The initial terms only reach as far as 1/F's and then 1/C's impulse responses last:
    # the basis is non-zero in its leading rows only, and the projections use just those.
    hf_lead = impulse_basis(f, m, n)
    c_len = impulse_basis(c, 1, n).shape[0] if c.size > 1 else 1
    rows = int(min(n, hf_lead.shape[0] + c_len + d.size))
    hf = np.zeros((rows, m))
    hf[: hf_lead.shape[0]] = hf_lead
    cols = [noise_filter(hf, c, d, n0)[n0:]]
    if c.size > 1:
        hc_lead = impulse_basis(c, c.size - 1, n - n0)
        hc = np.zeros((max(rows - n0, 0), c.size - 1))
        k = min(hc.shape[0], hc_lead.shape[0])
        hc[:k] = hc_lead[:k]
        cols.append(hc)
    basis = np.hstack(cols)
    e = noise_filter(y - w, c, d, n0)
    lead = basis.shape[0]
    if lead:
        delta, *_ = np.linalg.lstsq(basis, e[n0 : n0 + lead], rcond=None)
        e[n0 : n0 + lead] -= basis @ delta
        w[:rows] += hf @ delta[:m]
    return e, w, basis
