"""Discrete plant models: the canonical state space of eq. (7)-(9).

A :class:`DiscreteModel` is a strictly proper SISO transfer function

    G(z) = (b1 z^(n-1) + ... + bn) / (z^n + a1 z^(n-1) + ... + an)

with sample time ``ts`` (s), input in V and output in mm.  Its state space is
MATLAB's ``tf2ss`` controller form, newest state first (DESIGN.md §3):

    Phi = [[-a1, -a2, ..., -an], [1, 0, ..., 0], ..., [0, ..., 1, 0]],
    Gamma = [1, 0, ..., 0]^T,  Psi = [b1, ..., bn].

python-control ``TransferFunction`` / ``StateSpace`` objects are accepted by
:func:`as_model` and returned by :meth:`DiscreteModel.tf` / :meth:`DiscreteModel.ss`.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ehatrack.errors import EhatrackError

if TYPE_CHECKING:  # python-control costs ~1.4 s to import: only where it is used
    import control

__all__ = ["DiscreteModel", "as_model", "paper_model", "PAPER_TS"]

#: Sample time of the paper's bench, s.
PAPER_TS = 0.005


def _trim_leading_zeros(p: np.ndarray) -> np.ndarray:
    nz = np.flatnonzero(p)
    return p[nz[0] :] if nz.size else np.zeros(1)


@dataclass(frozen=True)
class DiscreteModel:
    """Strictly proper discrete SISO model in descending powers of z.

    Parameters
    ----------
    num : array_like
        Numerator coefficients, descending powers of z.
    den : array_like
        Denominator coefficients, descending powers of z (normalised to monic).
    ts : float
        Sample time, s.
    name : str, optional
        Label used in reports.

    Raises
    ------
    EhatrackError
        If the model is not strictly proper, has non-finite coefficients or a
        non-positive sample time.
    """

    num: np.ndarray
    den: np.ndarray
    ts: float
    name: str = field(default="model", compare=False)

    def __post_init__(self):
        num = np.atleast_1d(np.asarray(self.num, dtype=float)).copy()
        den = np.atleast_1d(np.asarray(self.den, dtype=float)).copy()
        if num.ndim != 1 or den.ndim != 1:
            raise EhatrackError("model coefficients must be 1-D sequences")
        if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
            raise EhatrackError("model coefficients must be finite numbers")
        if not (np.isfinite(self.ts) and self.ts > 0):
            raise EhatrackError(f"sample time must be a positive number of seconds, got {self.ts!r}")
        den = _trim_leading_zeros(den)
        num = _trim_leading_zeros(num)
        if den.size < 2 or not np.any(den):
            raise EhatrackError("the denominator must have degree 1 or more")
        if not np.any(num):
            raise EhatrackError("the numerator is zero: the model has no gain")
        if num.size >= den.size:
            kind = "not proper" if num.size > den.size else "biproper (direct feed-through)"
            raise EhatrackError(
                f"the model is {kind}: ehatrack needs a strictly proper model "
                "(at least one sample of delay from u to y)"
            )
        den_lead = den[0]
        den = den / den_lead
        num = np.concatenate([np.zeros(den.size - num.size), num / den_lead])
        object.__setattr__(self, "num", num)
        object.__setattr__(self, "den", den)
        object.__setattr__(self, "ts", float(self.ts))
        self.num.setflags(write=False)
        self.den.setflags(write=False)

    # --- construction -------------------------------------------------
    @classmethod
    def from_zinv(cls, b, a, nk: int, ts: float, name: str = "model") -> DiscreteModel:
        """Model ``z^-nk B(z^-1) / A(z^-1)`` from z^-1 coefficients (``a[0] = 1``).

        Parameters
        ----------
        b : array_like
            ``B(z^-1) = b[0] + b[1] z^-1 + ...``.
        a : array_like
            ``A(z^-1) = a[0] + a[1] z^-1 + ...``.
        nk : int
            Input delay in samples, ``nk >= 1``.
        ts : float
            Sample time, s.
        """
        b = np.atleast_1d(np.asarray(b, dtype=float))
        a = np.atleast_1d(np.asarray(a, dtype=float))
        if int(nk) != nk or nk < 1:
            raise EhatrackError(f"the input delay nk must be an integer >= 1, got {nk!r}")
        nk = int(nk)
        # Multiply through by z^N with N the largest power of z^-1 present.
        big = max(a.size - 1, b.size - 1 + nk)
        den = np.concatenate([a, np.zeros(big - (a.size - 1))])
        num = np.concatenate([np.zeros(nk), b, np.zeros(big - (b.size - 1 + nk))])
        return cls(num, den, ts, name)

    # --- properties ---------------------------------------------------
    @property
    def order(self) -> int:
        """State order n."""
        return self.den.size - 1

    @property
    def a(self) -> np.ndarray:
        """``[a1, ..., an]`` of the monic denominator."""
        return self.den[1:].copy()

    @property
    def b(self) -> np.ndarray:
        """``[b1, ..., bn]``: numerator coefficients of ``z^(n-1) ... z^0``."""
        return self.num[1:].copy()

    @property
    def relative_degree(self) -> int:
        """Samples of delay d between u and y (>= 1)."""
        return int(np.flatnonzero(self.num)[0])

    def zeros(self) -> np.ndarray:
        """Zeros of G(z)."""
        return np.roots(_trim_leading_zeros(self.num))

    def poles(self) -> np.ndarray:
        """Poles of G(z)."""
        return np.roots(self.den)

    def dc_gain(self) -> float:
        """G(1), mm/V; infinite for an integrator."""
        d = np.polyval(self.den, 1.0)
        n = np.polyval(self.num, 1.0)
        return float(n / d) if d != 0 else float(np.inf * np.sign(n))

    # --- state space --------------------------------------------------
    def canonical(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Phi, Gamma, Psi)`` of eq. (7) in controller form, newest state first."""
        n = self.order
        phi = np.zeros((n, n))
        phi[0, :] = -self.den[1:]
        phi[1:, :-1] = np.eye(n - 1)
        gamma = np.zeros(n)
        gamma[0] = 1.0
        return phi, gamma, self.num[1:].copy()

    def equilibrium(self) -> tuple[np.ndarray, float]:
        """Rest state and command per mm of output.

        Returns
        -------
        x_eq : ndarray
            State x with ``x = Phi x + Gamma u`` and ``Psi x = 1`` mm.
        u_eq : float
            The command u (V) that holds it.

        Raises
        ------
        EhatrackError
            If the model has a zero at z = 1 (no output can be held).
        """
        phi, gamma, psi = self.canonical()
        n = self.order
        m = np.zeros((n + 1, n + 1))
        m[:n, :n] = np.eye(n) - phi
        m[:n, n] = -gamma
        m[n, :n] = psi
        rhs = np.zeros(n + 1)
        rhs[n] = 1.0
        try:
            sol = np.linalg.solve(m, rhs)
        except np.linalg.LinAlgError:
            raise EhatrackError("the model has a zero at z = 1: no constant position can be held") from None
        return sol[:n], float(sol[n])

    def tf(self) -> control.TransferFunction:
        """python-control ``TransferFunction`` with ``dt = ts``."""
        import control

        return control.tf(_trim_leading_zeros(self.num), self.den, self.ts)

    def ss(self) -> control.StateSpace:
        """python-control ``StateSpace`` in the canonical ordering."""
        import control

        phi, gamma, psi = self.canonical()
        return control.ss(phi, gamma[:, None], psi[None, :], 0.0, self.ts)

    def with_name(self, name: str) -> DiscreteModel:
        """Same model, another label."""
        return DiscreteModel(self.num, self.den, self.ts, name)

    def __repr__(self) -> str:
        return (
            f"DiscreteModel(num={np.array2string(self.num, precision=6)}, "
            f"den={np.array2string(self.den, precision=6)}, ts={self.ts})"
        )


def as_model(obj, ts: float | None = None, name: str = "model") -> DiscreteModel:
    """Coerce a model given as ours, python-control's, or ``(num, den)``.

    Parameters
    ----------
    obj : DiscreteModel, control.TransferFunction, control.StateSpace or tuple
        A discrete SISO model.  A continuous python-control model is rejected:
        discretise it first (:func:`ehatrack.model.physical.discretize`).
    ts : float, optional
        Sample time, s, for a ``(num, den)`` tuple.
    name : str, optional
        Label.

    Raises
    ------
    EhatrackError
        For continuous, MIMO or otherwise unusable models.
    """
    if isinstance(obj, DiscreteModel):
        return obj
    # a python-control object exists only if the caller imported python-control
    ctl = sys.modules.get("control")
    if ctl is not None and isinstance(obj, ctl.StateSpace):
        obj = ctl.ss2tf(obj)
    if ctl is not None and isinstance(obj, ctl.TransferFunction):
        if obj.ninputs != 1 or obj.noutputs != 1:
            raise EhatrackError("only single-input single-output models are supported")
        if not obj.isdtime(strict=True):
            raise EhatrackError("the model is continuous-time: discretise it first (ZOH at the sample time)")
        dt = obj.dt
        if dt is True:
            if ts is None:
                raise EhatrackError("the model has an unspecified sample time: give ts")
            dt = ts
        num = np.asarray(obj.num[0][0], dtype=float)
        den = np.asarray(obj.den[0][0], dtype=float)
        return DiscreteModel(num, den, float(dt), name)
    if isinstance(obj, (tuple, list)) and len(obj) == 2:
        if ts is None:
            raise EhatrackError("a (num, den) model needs a sample time ts")
        return DiscreteModel(obj[0], obj[1], ts, name)
    raise EhatrackError(f"cannot use {type(obj).__name__} as a discrete model")


def paper_model() -> DiscreteModel:
    """The identified model of eq. (10), ``Ts = 5 ms``, u in V, y in mm."""
    num = np.array([0.0, -0.03093, 0.3836, -0.2738])
    den = np.array([1.0, -1.887, 1.056, -0.1695])
    return DiscreteModel(num, den, PAPER_TS, "eq. (10)")
