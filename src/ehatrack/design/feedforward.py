"""Zero phase error tracking feedforward (Tomizuka 1987), eq. (21)-(27).

For a loop ``T(z^-1) = z^-d B+(z^-1) B-(z^-1) / A(z^-1)`` whose zeros in ``B-``
lie on or outside a radius (they would be unstable poles of the inverse),

    v(k) = A(z^-1) B-*(z^-1) / (B+(z^-1) B-(1)^2) . r(k + d + s),

with ``B-*`` the coefficient-reversed ``B-`` and ``s = deg B-``.  The
compensated loop ``B-(z^-1) B-(z) / B-(1)^2`` has zero phase at every
frequency and unit gain at DC.  With no unacceptable zero this is the direct
inverse ``A / B+`` with preview d.

Two alternatives for the unacceptable zeros, side by side (as in
arminwitte/llsi's controller designer):

* ZMETC (zero magnitude error): ``v = A / (B+ B-*) . r(k+d)``; the loop
  ``B- / B-*`` is all-pass: unit gain at every frequency, a phase error.
* NPZ-ignore: ``v = A / (B+ B-(1)) . r(k+d+s)``; the loop
  ``z^s B-(z^-1) / B-(1)``: unit DC gain, small gain and phase errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.model.discrete import DiscreteModel, as_model

__all__ = [
    "Feedforward",
    "design_zpetc",
    "design_zmetc",
    "design_npz_ignore",
    "design_inverse",
    "design_feedforward",
    "passthrough",
    "FEEDFORWARD_METHODS",
]


@dataclass(frozen=True)
class Feedforward:
    """A causal filter ``b(z^-1)/a(z^-1)`` fed with ``r(k + preview)``.

    Attributes
    ----------
    b, a : ndarray
        Filter coefficients in powers of z^-1 (``a[0] != 0``).
    preview : int
        Samples of reference preview, ``d + s``.
    delay : int
        Relative degree d of the inverted loop.
    unacceptable_zeros, acceptable_zeros : ndarray
        Zeros of the loop in ``B-`` and ``B+``.
    gain_compensation : float
        ``1 / B-(1)^2`` (1 for the direct inverse).
    method : str
        ``"zpetc"``, ``"inverse"`` or ``"none"``.
    """

    b: np.ndarray
    a: np.ndarray
    preview: int
    delay: int
    unacceptable_zeros: np.ndarray
    acceptable_zeros: np.ndarray
    gain_compensation: float
    method: str

    def frequency_response(self, omega: np.ndarray, ts: float) -> np.ndarray:
        """Response of ``z^preview b/a`` at ``z = exp(j omega ts)`` (omega in rad/s)."""
        z = np.exp(1j * np.asarray(omega, dtype=float) * ts)
        zi = 1.0 / z
        return z**self.preview * np.polyval(self.b[::-1], zi) / np.polyval(self.a[::-1], zi)

    def dc_gain(self) -> float:
        """``b(1)/a(1)``."""
        return float(np.sum(self.b) / np.sum(self.a))


def _split(loop: DiscreteModel, radius: float):
    num = loop.num[np.flatnonzero(loop.num)[0] :]
    zeros = np.roots(num) if num.size > 1 else np.zeros(0, dtype=complex)
    bad = np.abs(zeros) >= radius
    return num[0], zeros[~bad], zeros[bad]


def _real_poly(roots) -> np.ndarray:
    p = np.poly(roots) if len(roots) else np.ones(1)
    return np.real_if_close(p, tol=1e6).real


def design_zpetc(loop, radius: float = 1.0) -> Feedforward:
    """ZPETC of a closed loop ``T`` (DSMC or LQR, eq. 20).

    Parameters
    ----------
    loop : DiscreteModel or control.TransferFunction
        The loop from v to y; must be stable.
    radius : float
        Zeros with ``|z| >= radius`` are not cancelled (``B-``).  1.0 splits
        at the unit circle; a value below 1 also keeps lightly damped zeros
        out of the inverse.

    Raises
    ------
    EhatrackError
        If the loop is unstable, has a zero at z = 1 (``B-(1) = 0``), or the
        radius is not positive.
    """
    loop = as_model(loop)
    if not (np.isfinite(radius) and radius > 0):
        raise EhatrackError(f"the zero radius threshold must be positive, got {radius!r}")
    if np.any(np.abs(loop.poles()) >= 1.0):
        raise EhatrackError(
            "the loop to invert is unstable (a pole on or outside the unit circle): design the feedback first"
        )
    lead, good, bad = _split(loop, radius)
    unstable = good[np.abs(good) >= 1.0]
    if unstable.size:
        raise EhatrackError(
            f"zero radius {radius:g} keeps the zero(s) {np.array2string(unstable, precision=4)} on or outside the "
            "unit circle in the inverse: the feedforward filter would be unstable; use a radius of at most 1"
        )
    if np.any(np.abs(bad - 1.0) < 1e-9):
        raise EhatrackError("the loop has a zero at z = 1: no feedforward can give unit DC gain")
    d = loop.relative_degree
    s = bad.size
    b_minus = _real_poly(bad)  # 1 + m1 z^-1 + ... (monic in z^-1)
    b_minus_star = b_minus[::-1]  # reversed coefficients
    b_plus = lead * _real_poly(good)
    gain = 1.0 / np.sum(b_minus) ** 2
    b = np.convolve(loop.den, b_minus_star) * gain
    method = "zpetc" if s else "inverse"
    return Feedforward(b, b_plus, d + s, d, bad, good, float(gain), method)


def design_inverse(loop) -> Feedforward:
    """Direct inverse ``T^-1`` with preview d; only for loops with all zeros inside the unit circle.

    Raises
    ------
    EhatrackError
        If a zero lies on or outside the unit circle (the inverse would be unstable).
    """
    loop = as_model(loop)
    _, _, bad = _split(loop, 1.0)
    if bad.size:
        raise EhatrackError(
            f"the loop has zeros on or outside the unit circle ({np.array2string(bad, precision=4)}): "
            "its direct inverse is unstable; use ZPETC"
        )
    return design_zpetc(loop, 1.0)


def passthrough() -> Feedforward:
    """No feedforward: ``v = r`` (used by the PID baseline)."""
    return Feedforward(np.ones(1), np.ones(1), 0, 0, np.zeros(0), np.zeros(0), 1.0, "none")


def design_zmetc(loop, radius: float = 1.0) -> Feedforward:
    """Zero magnitude error tracking feedforward: unit gain at every frequency, phase error.

    The unacceptable zeros are mirrored into the unit circle: ``v = A / (B+ B-*) r(k + d)``.
    """
    base = design_zpetc(loop, radius)
    if base.unacceptable_zeros.size == 0:
        return base
    b_minus_star = _real_poly(base.unacceptable_zeros)[::-1]
    loop = as_model(loop)
    return Feedforward(
        loop.den.copy(),
        np.convolve(base.a, b_minus_star),
        base.delay,
        base.delay,
        base.unacceptable_zeros,
        base.acceptable_zeros,
        1.0,
        "zmetc",
    )


def design_npz_ignore(loop, radius: float = 1.0) -> Feedforward:
    """Non-minimum-phase-zero-ignore feedforward: ``v = A / (B+ B-(1)) r(k + d + s)``."""
    base = design_zpetc(loop, radius)
    if base.unacceptable_zeros.size == 0:
        return base
    loop = as_model(loop)
    gain = float(np.sum(_real_poly(base.unacceptable_zeros)))
    return Feedforward(
        loop.den / gain,
        base.a.copy(),
        base.preview,
        base.delay,
        base.unacceptable_zeros,
        base.acceptable_zeros,
        1.0 / gain,
        "npz-ignore",
    )


#: Feedforward designers by name.
FEEDFORWARD_METHODS = {
    "zpetc": design_zpetc,
    "zmetc": design_zmetc,
    "npz-ignore": design_npz_ignore,
    "inverse": lambda loop, radius=1.0: design_inverse(loop),
}


def design_feedforward(loop, method: str = "zpetc", radius: float = 1.0) -> Feedforward:
    """The feedforward ``method`` (see :data:`FEEDFORWARD_METHODS`) of ``loop``."""
    if method not in FEEDFORWARD_METHODS:
        raise EhatrackError(f"feedforward must be one of {', '.join(FEEDFORWARD_METHODS)}, got {method!r}")
    return FEEDFORWARD_METHODS[method](loop, radius)
