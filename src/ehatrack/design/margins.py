"""Gain and phase margins of a discrete SISO loop, exactly, from polynomial roots.

The method is python-control's ``stability_margins(method="poly")`` for discrete
systems: on the unit circle ``z^-1 = conj(z)``, so the loop ``L = N/D`` is real
where ``N(z) D(1/z) - N(1/z) D(z) = 0`` and has unit gain where
``N(z) N(1/z) - D(z) D(1/z) = 0``; both are polynomials once multiplied by a
power of z, and their roots on the unit circle are the crossover frequencies.
Unlike python-control, a phase crossover exactly at the Nyquist frequency
(``L(-1) < 0``, which python-control finds or misses depending on the sign of a
rounding error) is always counted.  It lives here, in numpy alone, because importing python-control costs more
than a second -- most of ``ehatrack reproduce``'s start-up for two numbers of
Table I.  ``tests/test_margins.py`` holds it against python-control's ``margin``.

Example
-------
>>> from ehatrack.design.margins import loop_margins
>>> m = loop_margins([0.5], [1.0, -1.0], 0.005)   # 0.5 / (z - 1): gain margin 4 at Nyquist
>>> round(m.gain_margin, 6), round(m.phase_crossover_rad_s * 0.005, 6)
(4.0, 3.141593)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Margins", "loop_margins"]


@dataclass(frozen=True)
class Margins:
    """Stability margins of a loop ``L(z)`` under unit negative feedback.

    Attributes
    ----------
    gain_margin : float
        Factor by which the loop gain may grow at the phase crossover (inf if
        the phase never crosses -180 deg); the crossover of smallest
        ``|log gm|`` when there are several, as python-control reports it.
    phase_margin_deg : float
        Phase margin at the gain crossover, deg (inf if ``|L|`` never equals 1).
    phase_crossover_rad_s : float
        Frequency of that phase crossover, rad/s (nan if none).
    gain_crossover_rad_s : float
        Frequency of that gain crossover, rad/s (nan if none).
    """

    gain_margin: float
    phase_margin_deg: float
    phase_crossover_rad_s: float
    gain_crossover_rad_s: float


def _unit_circle_roots(p: np.ndarray, ts: float, tol: float) -> np.ndarray:
    """Frequencies (rad/s, in [0, pi/ts]) of the roots of ``p`` that lie on the unit circle."""
    p = np.trim_zeros(np.asarray(p, dtype=float), "f")
    if p.size < 2:
        return np.array([])
    z = np.roots(p)
    on = np.abs(np.abs(z) - 1.0) < tol
    # conjugate pairs give +-w: keep w >= 0 (a real root at z = -1 may come out as angle -pi)
    w = np.abs(np.angle(z[on])) / ts
    return np.unique(np.round(w, 12).clip(0.0, np.pi / ts))


def loop_margins(num, den, ts: float, tol: float = 1e-6) -> Margins:
    """Gain and phase margins of ``L(z) = num(z) / den(z)`` (coefficients in descending powers of z).

    Parameters
    ----------
    num, den : array_like
        Numerator and denominator of the loop transfer function.
    ts : float
        Sample time, s (frequencies are returned in rad/s).
    tol : float
        How close to ``|z| = 1`` a root must be to count as a crossover.

    Returns
    -------
    Margins
        The margins and their frequencies.
    """
    n = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    d = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if n.size == 0:
        return Margins(float("inf"), float("inf"), float("nan"), float("nan"))
    dn, dd = n.size - 1, d.size - 1
    k = max(dn, dd)

    def shift(p: np.ndarray, m: int) -> np.ndarray:  # p(z) * z^m
        return np.concatenate([p, np.zeros(m)])

    # L real on the circle: N(z) D(1/z) - N(1/z) D(z) = 0, times z^k
    real = np.polysub(shift(np.polymul(n, d[::-1]), k - dd), shift(np.polymul(n[::-1], d), k - dn))
    # |L| = 1 on the circle: N(z) N(1/z) - D(z) D(1/z) = 0, times z^k
    unit = np.polysub(shift(np.polymul(n, n[::-1]), k - dn), shift(np.polymul(d, d[::-1]), k - dd))

    def response(w: np.ndarray) -> np.ndarray:
        z = np.exp(1j * w * ts)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.polyval(n, z) / np.polyval(d, z)

    w180 = _unit_circle_roots(real, ts, tol)
    l180 = response(w180)
    keep = np.isfinite(l180) & (l180.real <= 0.0)
    w180, l180 = w180[keep], l180[keep]
    wc = _unit_circle_roots(unit, ts, tol)
    lc = response(wc)
    keep = np.isfinite(lc)
    wc, lc = wc[keep], lc[keep]

    gm, w_gm = float("inf"), float("nan")
    if w180.size:
        with np.errstate(divide="ignore"):
            gms = 1.0 / np.abs(l180)
            i = int(np.argmin(np.abs(np.log(gms))))
        gm, w_gm = float(gms[i]), float(w180[i])
    pm, w_pm = float("inf"), float("nan")
    if wc.size:
        pms = np.remainder(np.angle(lc, deg=True), 360.0) - 180.0
        i = int(np.argmin(np.abs(pms)))
        pm, w_pm = float(pms[i]), float(wc[i])
    return Margins(gm, pm, w_gm, w_pm)
