"""Input signals for identification experiments and the input excitation check.

* :func:`prbs` – a maximum-length pseudo-random binary sequence (as MATLAB's
  ``idinput(..., 'prbs')``) with a clock period of one or more samples;
* :func:`multisine` – a sum of sines with Schroeder phases (low crest factor);
* :func:`excitation_order` / :func:`check_excitation` – the order of
  persistent excitation of an input, and a clear error for an input that
  cannot identify the requested model (a constant input above all).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import max_len_seq

from ehatrack.errors import EhatrackError

__all__ = ["prbs", "multisine", "excitation_order", "check_excitation"]


def prbs(n: int, amplitude: float = 1.0, hold: int = 1, nbits: int | None = None, seed: int = 0) -> np.ndarray:
    """Maximum-length pseudo-random binary sequence.

    Parameters
    ----------
    n : int
        Number of samples.
    amplitude : float, optional
        Levels are ``±amplitude`` (units of the input, e.g. V).
    hold : int, optional
        Clock period in samples: each bit is held ``hold`` samples, which
        puts the power below ``1/(hold·Ts)`` Hz.
    nbits : int, optional
        Shift-register length; default the smallest giving a period of at
        least ``n / hold`` bits (at most 24).
    seed : int, optional
        Chooses the initial register state (reproducible).

    Returns
    -------
    ndarray
        ``n`` samples of ``±amplitude``.
    """
    n, hold = int(n), int(hold)
    if n < 1 or hold < 1:
        raise EhatrackError("prbs needs n >= 1 samples and a hold of at least one sample")
    nbit_needed = -(-n // hold)
    if nbits is None:
        nbits = int(min(24, max(2, np.ceil(np.log2(nbit_needed + 1)))))
    rng = np.random.default_rng(seed)
    state = rng.integers(0, 2, size=nbits)
    if not state.any():
        state[0] = 1
    seq, _ = max_len_seq(nbits, state=state, length=nbit_needed)
    return amplitude * (2.0 * np.repeat(seq.astype(float), hold)[:n] - 1.0)


def multisine(
    n: int, ts: float, f_min: float, f_max: float, amplitude: float = 1.0, n_lines: int | None = None
) -> np.ndarray:
    """Multisine with Schroeder phases on the DFT grid of ``n`` samples.

    Parameters
    ----------
    n : int
        Number of samples (one period).
    ts : float
        Sample time, s.
    f_min, f_max : float
        Band, Hz, ``0 < f_min <= f_max < 1/(2 ts)``.
    amplitude : float, optional
        Peak value of the signal (units of the input).
    n_lines : int, optional
        Number of excited frequency lines, spread evenly in the band; default
        all grid lines in the band (at most 200).

    Returns
    -------
    ndarray
        ``n`` samples with peak ``amplitude``.
    """
    n = int(n)
    f_nyq = 0.5 / ts
    if n < 4 or not (0 < f_min <= f_max < f_nyq):
        raise EhatrackError(f"multisine needs n >= 4 and 0 < f_min <= f_max < {f_nyq:g} Hz")
    df = 1.0 / (n * ts)
    k_lo, k_hi = max(1, int(np.ceil(f_min / df))), min(n // 2 - 1, int(np.floor(f_max / df)))
    if k_hi < k_lo:
        raise EhatrackError(f"the band {f_min:g}-{f_max:g} Hz holds no line of the {df:g} Hz grid; use more samples")
    lines = np.arange(k_lo, k_hi + 1)
    m = n_lines or min(200, lines.size)
    lines = np.unique(lines[np.round(np.linspace(0, lines.size - 1, m)).astype(int)])
    m = lines.size
    phases = -np.pi * np.arange(1, m + 1) * np.arange(m) / m
    k = np.arange(n)
    x = np.cos(2 * np.pi * np.outer(k, lines) / n + phases).sum(axis=1)
    return amplitude * x / np.max(np.abs(x))


def excitation_order(u, max_order: int = 50, rtol: float = 1e-9) -> int:
    """Order of persistent excitation of a signal.

    The largest ``n <= max_order`` for which the ``n × n`` matrix
    ``R = Σ_k φ(k) φ(k)ᵀ / N`` of lagged samples ``φ(k) = [u(k), ..., u(k-n+1)]``
    (the sample version of Ljung's ``R̄_u``) is non-singular, judged by its
    smallest eigenvalue relative to the largest.  White noise and a PRBS are
    exciting of every order up to their period, a single sine of order 2, a
    non-zero constant of order 1 and zero of order 0.

    Parameters
    ----------
    u : array_like
        The input signal.
    max_order : int, optional
        Largest order tested.
    rtol : float, optional
        Relative eigenvalue threshold.
    """
    u = np.asarray(u, dtype=float)
    n = u.size
    max_order = int(min(max_order, n // 2))
    if max_order < 1 or not np.any(u):
        return 0
    rows = n - max_order + 1
    phi = np.column_stack([u[max_order - 1 - i : max_order - 1 - i + rows] for i in range(max_order)])
    g = phi.T @ phi / rows
    order = 0
    for m in range(1, max_order + 1):
        w = np.linalg.eigvalsh(g[:m, :m])
        if w[0] <= rtol * w[-1]:
            break
        order = m
    return order


def check_excitation(u, nb: int, na: int = 0, name: str = "the input") -> list[str]:
    """Check that an input can identify a model with ``nb`` numerator parameters.

    Parameters
    ----------
    u : array_like
        Input samples.
    nb, na : int
        Numerator and denominator orders of the model to be estimated.
    name : str, optional
        Signal name for messages.

    Returns
    -------
    list of str
        Warnings (empty if the input excites ``na + nb`` orders or more).

    Raises
    ------
    EhatrackError
        If the input is constant, or excites fewer than ``nb`` orders.
    """
    u = np.asarray(u, dtype=float)
    if u.size == 0 or np.ptp(u) == 0:
        raise EhatrackError(f"{name} is constant: a constant input cannot identify a dynamic model")
    order = excitation_order(u, max_order=na + nb)
    if order < nb:
        raise EhatrackError(
            f"{name} is persistently exciting of order {order} only; a model with nb = {nb} "
            f"needs at least {nb} (use a PRBS or a multisine)"
        )
    if order < na + nb:
        return [
            f"{name} is persistently exciting of order {order}, below na + nb = {na + nb}: "
            "the estimate may not be unique"
        ]
    return []
