"""State-feedback designs in the 2-DOF structure: DSMC (eq. 11-20) and LQR.

Both produce a :class:`StateFeedback`: the gain K, the sliding surface C and
switching gain, the closed-loop matrix ``Phi_cl = Phi - Gamma K`` and the loop
``T(z) = Psi (zI - Phi_cl)^-1 Gamma`` (eq. 20) that the feedforward inverts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.model.discrete import DiscreteModel, as_model
from ehatrack.spec.vocabulary import SWITCHING_MODES

__all__ = ["StateFeedback", "design_dsmc", "design_lqr", "surface_from_gain", "surface_from_poles", "SWITCHING_MODES"]


@dataclass(frozen=True)
class StateFeedback:
    """A state-feedback law ``u = v - K x - K_sw sw(C (x - x_d))``.

    Attributes
    ----------
    model : DiscreteModel
        The design model.
    k : ndarray
        State gain K, V per state unit.
    c : ndarray
        Sliding surface C (zeros for LQR).
    k_sw : float
        Switching gain ``(C Gamma)^-1 rho Ts``, V (0 for LQR).
    switching : str
        ``"none"``, ``"sign"``, ``"boundary"`` or ``"power"``.
    boundary : float
        Boundary-layer width in units of s (``"boundary"``), or the exponent
        alpha in (0, 1) of the power-rate law ``|s|^alpha sign(s)`` (``"power"``).
    q, rho : float
        Reaching-law parameters (NaN for LQR).
    kind : str
        ``"dsmc"`` or ``"lqr"``.
    info : dict
        Design details for reports (weights, conditions).
    """

    model: DiscreteModel
    k: np.ndarray
    c: np.ndarray
    k_sw: float
    switching: str
    boundary: float
    q: float
    rho: float
    kind: str
    info: dict = field(default_factory=dict, compare=False)

    @property
    def phi_cl(self) -> np.ndarray:
        """Closed-loop matrix ``Phi - Gamma K``."""
        phi, gamma, _ = self.model.canonical()
        return phi - np.outer(gamma, self.k)

    def closed_loop_poles(self) -> np.ndarray:
        """Eigenvalues of ``Phi_cl``, sorted by decreasing magnitude."""
        ev = np.linalg.eigvals(self.phi_cl)
        return ev[np.argsort(-np.abs(ev), kind="stable")]

    def closed_loop(self) -> DiscreteModel:
        """``T(z) = Psi (zI - Phi_cl)^-1 Gamma``, eq. (20)."""
        m = self.model
        return DiscreteModel(m.num, np.real(np.poly(self.phi_cl)), m.ts, f"T(z) {self.kind}")

    @property
    def reaching_pole(self) -> float:
        """``1 - q Ts`` of the reaching law (13)."""
        return 1.0 - self.q * self.model.ts

    def quasi_sliding_band(self) -> float:
        """Half-width of the band |s| <= rho Ts that the reaching law (13) keeps s in.

        Once s has crossed zero, ``s(k+1) = (1-qTs) s(k) - rho Ts sign(s(k))``
        stays within ``rho Ts``; its steady two-cycle is ``+-rho Ts/(2-qTs)``.
        """
        return self.rho * self.model.ts

    def max_disturbance_bound(self) -> float:
        """Largest L_d meeting eq. (18) with ``rho = eta + L_d``: ``rho / (1 + 2(1-qTs))``."""
        return self.rho / (1.0 + 2.0 * self.reaching_pole)


def _dlqr_gain(phi: np.ndarray, gamma: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """LQR gain from the discrete Riccati equation: python-control's ``dlqr`` without slycot, step for step.

    scipy's DARE solver is what ``control.dlqr`` calls when slycot is absent;
    calling it directly gives the same K (bit for bit) without importing
    python-control, which costs more than a second at start-up.
    """
    import scipy.linalg

    n_cross = np.zeros((phi.shape[0], gamma.shape[1]))
    try:
        x = scipy.linalg.solve_discrete_are(phi, gamma, Q, R, e=None, s=n_cross)
        k = scipy.linalg.solve(gamma.T @ x @ gamma + R, gamma.T @ x @ phi + n_cross.T)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise EhatrackError(f"the LQR Riccati equation has no stabilising solution: {exc}") from None
    return np.asarray(k).ravel()


def _check_model(model) -> DiscreteModel:
    model = as_model(model)
    if model.order > 8:
        raise EhatrackError(f"model order {model.order} exceeds the runtime's limit of 8")
    return model


def design_dsmc(
    model, c, q: float, rho: float, switching: str = "sign", boundary: float = 0.0, exponent: float = 0.5
) -> StateFeedback:
    """Discrete sliding mode control with the reaching law (13), eq. (19).

    Parameters
    ----------
    model : DiscreteModel or control.TransferFunction
        Design model (canonical state of eq. 7).
    c : array_like
        Sliding surface ``C_smc`` (length n), eq. (11).
    q : float
        Reaching-law rate, 1/s; needs ``0 < 1 - q Ts < 1``.
    rho : float
        Switching amplitude ``rho_sw = eta + L_d`` (units of s per s), >= 0.
    switching : {"sign", "boundary", "power", "none"}
        Switching function: ``sign`` (sign(0) = 0, the paper's), boundary
        layer ``sat(s/phi)``, or the power-rate reaching law
        ``s(k+1) = (1-qTs) s - rho Ts |s|^alpha sign(s)`` (less chattering near s = 0).
    boundary : float
        Boundary-layer width phi (units of s) for ``switching="boundary"``.
    exponent : float
        alpha in (0, 1) for ``switching="power"``.

    Returns
    -------
    StateFeedback
        ``K_smc = (C Gamma)^-1 [C Phi - (1 - q Ts) C]``, ``K_sw = (C Gamma)^-1 rho Ts``.

    Raises
    ------
    EhatrackError
        If ``1 - q Ts`` is outside (0, 1), ``C Gamma = 0``, rho < 0, or the
        shapes do not fit.
    """
    model = _check_model(model)
    phi, gamma, _ = model.canonical()
    c = np.asarray(c, dtype=float).ravel().copy()
    n = model.order
    if c.size != n:
        raise EhatrackError(f"the sliding surface C needs {n} coefficients (model order), got {c.size}")
    if not np.all(np.isfinite(c)):
        raise EhatrackError("the sliding surface C must be finite")
    if not np.isfinite(q):
        raise EhatrackError(f"q must be finite, got {q!r}")
    lam = 1.0 - q * model.ts
    if not (0.0 < lam < 1.0):
        raise EhatrackError(
            f"1 - q Ts = {lam:.6g} is outside (0, 1): the reaching law (13) needs 0 < q < 1/Ts = {1 / model.ts:g} 1/s"
        )
    if not (np.isfinite(rho) and rho >= 0):
        raise EhatrackError(f"rho_sw must be a non-negative number, got {rho!r}")
    if switching not in SWITCHING_MODES:
        raise EhatrackError(f"switching must be one of {sorted(SWITCHING_MODES)}, got {switching!r}")
    if switching == "boundary" and not (np.isfinite(boundary) and boundary > 0):
        raise EhatrackError(f"the boundary layer needs a positive width, got {boundary!r}")
    if switching == "power" and not (np.isfinite(exponent) and 0.0 < exponent < 1.0):
        raise EhatrackError(f"the power-rate exponent must lie in (0, 1), got {exponent!r}")
    if switching == "boundary" and boundary <= rho * model.ts / (1.0 + lam):
        # Inside the layer s(k+1) = (lam - rho Ts / phi) s: stable only if rho Ts / phi < 1 + lam.
        raise EhatrackError(
            f"boundary layer width {boundary:g} is too thin: inside it s(k+1) = (1 - qTs - rho Ts/phi) s "
            f"diverges; use phi > rho Ts / (2 - q Ts) = {rho * model.ts / (1.0 + lam):.4g}"
        )
    cg = float(c @ gamma)
    if abs(cg) < 1e-12:
        raise EhatrackError("C Gamma = 0: the sliding surface does not see the input")
    k = (c @ phi - lam * c) / cg
    k_sw = rho * model.ts / cg if switching != "none" else 0.0
    if k_sw < 0:
        raise EhatrackError("C Gamma < 0 makes the switching gain negative: flip the sign of C")
    param = float(exponent) if switching == "power" else float(boundary)
    fb = StateFeedback(model, k, c, float(k_sw), switching, param, float(q), float(rho), "dsmc")
    poles = fb.closed_loop_poles()
    if switching == "power":
        # s = rho Ts s^alpha / (1 + lam) at the steady two-cycle
        cycle = (rho * model.ts / (1.0 + lam)) ** (1.0 / (1.0 - exponent)) if rho > 0 else 0.0
    elif switching == "sign":
        cycle = rho * model.ts / (1.0 + lam)
    else:
        cycle = 0.0  # inside a stable boundary layer s decays to zero on the nominal plant
    info = {
        "reaching_pole": lam,
        "c_gamma": cg,
        "quasi_sliding_band": fb.quasi_sliding_band(),
        "two_cycle_amplitude": cycle,
        "max_disturbance_bound": fb.max_disturbance_bound(),
        "stable": bool(np.all(np.abs(poles) < 1.0)),
    }
    object.__setattr__(fb, "info", info)
    return fb


def design_lqr(model, Q=None, R: float = 1.0) -> StateFeedback:
    """Discrete LQR ``u = v - K x`` minimising ``sum x'Qx + R u^2`` (DARE).

    Parameters
    ----------
    model : DiscreteModel or control.TransferFunction
        Design model.
    Q : array_like, optional
        State weight (n x n, symmetric positive semidefinite); identity if None.
    R : float
        Input weight, > 0.  ``Q = I, R = 27.8`` reproduces the paper's Table I
        LQR gains.
    """
    model = _check_model(model)
    phi, gamma, _ = model.canonical()
    n = model.order
    Q = np.eye(n) if Q is None else np.array(Q, dtype=float)
    if Q.shape != (n, n):
        raise EhatrackError(f"Q must be {n} x {n}, got shape {Q.shape}")
    if not np.all(np.isfinite(Q)) or not np.allclose(Q, Q.T) or np.min(np.linalg.eigvalsh(Q)) < -1e-12:
        raise EhatrackError("Q must be symmetric positive semidefinite")
    if not (np.isfinite(R) and R > 0):
        raise EhatrackError(f"R must be a positive number, got {R!r}")
    k = _dlqr_gain(phi, gamma[:, None], Q, np.array([[R]]))
    fb = StateFeedback(
        model, k, np.zeros(n), 0.0, "none", 0.0, float("nan"), float("nan"), "lqr", {"Q": Q.tolist(), "R": float(R)}
    )
    return fb


def surface_from_gain(model, k) -> tuple[np.ndarray, float]:
    """Sliding surface and q that make the DSMC gain equal a given K.

    The paper's way ("DSMC parameters are determined based on the closed loop
    poles as given by the LQR controller"): ``K_smc = K`` holds iff C is a left
    eigenvector of ``Phi - Gamma K`` for a real eigenvalue ``lambda = 1 - q Ts``.
    The real eigenvalue in (0, 1) of largest damping (smallest) is used and C
    is scaled to ``c1 = 1``.

    Returns
    -------
    c : ndarray
        Sliding surface.
    q : float
        Reaching-law rate, 1/s.
    """
    model = _check_model(model)
    phi, gamma, _ = model.canonical()
    k = np.asarray(k, dtype=float).ravel()
    if k.size != model.order:
        raise EhatrackError(f"K needs {model.order} entries, got {k.size}")
    phi_cl = phi - np.outer(gamma, k)
    w = np.linalg.eigvals(phi_cl)
    real = [z.real for z in w if abs(z.imag) < 1e-9 and 0.0 < z.real < 1.0]
    if not real:
        raise EhatrackError("Phi - Gamma K has no real eigenvalue in (0, 1) to serve as 1 - q Ts")
    lam = min(real)
    return _surface_for(phi_cl, lam), float((1.0 - lam) / model.ts)


def _surface_for(phi_cl: np.ndarray, lam: float) -> np.ndarray:
    """Left eigenvector C of ``Phi_cl`` for the eigenvalue ``lam`` (C Phi_cl = lam C), scaled to c1 = 1."""
    w, vl = np.linalg.eig(phi_cl.T)
    c = np.real(vl[:, int(np.argmin(np.abs(w - lam)))])
    if abs(c[0]) < 1e-12:
        raise EhatrackError("the left eigenvector has c1 = 0 and cannot be normalised")
    return c / c[0]


#: Poles closer than this are one pole given twice (pole placement would fail or be ill-conditioned).
_SAME_POLE = 1e-6


def _distinct_poles(poles: np.ndarray, lam: float, q: float, names: tuple[str, str]) -> None:
    """Refuse a loop pole given twice, naming the two (a sliding pole may be the reaching pole)."""
    pole_name, q_name = names
    for i, p in enumerate(poles):
        if abs(p - lam) < _SAME_POLE:
            raise EhatrackError(
                f"{pole_name} {_pole_text(p)} is also the reaching pole 1 - q Ts = {lam:.6g} ({q_name} = {q:g} 1/s): "
                "a single-input loop places each pole once; choose another q or other sliding poles"
            )
        for other in poles[i + 1 :]:
            if abs(p - other) < _SAME_POLE:
                raise EhatrackError(
                    f"{pole_name} {_pole_text(p)} is given twice: a single-input loop places each pole once"
                )


def _pole_text(p: complex) -> str:
    return f"{p.real:.6g}" if abs(p.imag) < 1e-12 else f"{p.real:.6g}{p.imag:+.6g}j"


def surface_from_poles(model, sliding_poles, q: float, names: tuple[str, str] = ("sliding pole", "q")) -> np.ndarray:
    """Sliding surface C whose sliding dynamics have the given n-1 poles.

    The full loop then has the sliding poles and the reaching pole ``1 - q Ts``.

    Parameters
    ----------
    sliding_poles : array_like
        n-1 poles inside the unit circle (complex ones in conjugate pairs), all different.
    q : float
        Reaching-law rate, 1/s; the reaching pole ``1 - q Ts`` must differ from every sliding pole.
    names : tuple of str
        What the caller calls the sliding poles and ``q``, for messages.

    Raises
    ------
    EhatrackError
        For a wrong number of poles, a pole on or outside the unit circle, ``1 - q Ts``
        outside (0, 1), or a pole given twice (a single-input loop places each pole once:
        the message names the two that clash).
    """
    model = _check_model(model)
    poles = np.asarray(sliding_poles, dtype=complex).ravel()
    if poles.size != model.order - 1:
        raise EhatrackError(f"give {model.order - 1} sliding poles for an order-{model.order} model")
    if np.any(np.abs(poles) >= 1.0):
        raise EhatrackError("sliding poles must lie inside the unit circle")
    lam = 1.0 - q * model.ts
    if not (0.0 < lam < 1.0):
        raise EhatrackError(f"1 - q Ts = {lam:.6g} is outside (0, 1)")
    _distinct_poles(poles, lam, q, names)
    phi, gamma, _ = model.canonical()
    import control

    try:
        k = control.place(phi, gamma[:, None], np.concatenate([poles, [lam]]))
    except Exception as exc:
        raise EhatrackError(f"cannot place the poles: {exc}") from None
    return _surface_for(phi - np.outer(gamma, np.asarray(k).ravel()), lam)
