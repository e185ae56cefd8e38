"""Physical model of the actuator, eq. (1)-(6).

Servo valve as a gain (1), linearised flow (2), load-pressure dynamics (3) and
piston force balance (4) give the third-order position model (5)

    Y(s)/U(s) = K wn^2 / (s (s^2 + 2 xi wn s + wn^2)),

which the zero-order hold turns into the discrete model (6).  SI units
throughout (m, s, Pa, m^3/s); :func:`discretize` returns mm per V.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.model.discrete import DiscreteModel, as_model

if TYPE_CHECKING:
    import control

__all__ = ["LinearisedEHA", "continuous_tf", "discretize"]


@dataclass(frozen=True)
class LinearisedEHA:
    """Coefficients of the linearised actuator, eq. (1)-(4).

    Parameters
    ----------
    k_v : float
        Servo valve gain, spool m per V (eq. 1).
    k_q : float
        Flow gain, m^3/s per m of spool (eq. 2).
    k_c : float
        Flow-pressure coefficient, m^3/(s Pa) (eq. 2).
    c_tp : float
        Total leakage coefficient, m^3/(s Pa) (eq. 3).
    a_p : float
        Piston area, m^2.
    beta_e : float
        Effective bulk modulus, Pa.
    v_t : float
        Total compressed oil volume, m^3.
    m_t : float
        Total moving mass, kg.
    """

    k_v: float
    k_q: float
    k_c: float
    c_tp: float
    a_p: float
    beta_e: float
    v_t: float
    m_t: float

    def __post_init__(self):
        for name in ("k_v", "k_q", "a_p", "beta_e", "v_t", "m_t"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val > 0):
                raise EhatrackError(f"{name} must be a positive finite number, got {val!r}")
        for name in ("k_c", "c_tp"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val >= 0):
                raise EhatrackError(f"{name} must be a non-negative finite number, got {val!r}")

    @property
    def gain(self) -> float:
        """Velocity gain K = Kq Kv / Ap, m/s per V."""
        return self.k_q * self.k_v / self.a_p

    @property
    def natural_frequency(self) -> float:
        """Hydraulic natural frequency wn = Ap sqrt(4 beta / (Vt Mt)), rad/s."""
        return self.a_p * np.sqrt(4.0 * self.beta_e / (self.v_t * self.m_t))

    @property
    def damping(self) -> float:
        """Damping ratio xi = (Kc + Ctp) / (2 Ap) sqrt(4 beta Mt / Vt).

        The paper prints ``sqrt(4 beta Mt)`` without ``Vt``; deriving (5) from
        (2)-(4) gives the ``Vt`` shown here (and only this form is
        dimensionless).
        """
        return (self.k_c + self.c_tp) / (2.0 * self.a_p) * np.sqrt(4.0 * self.beta_e * self.m_t / self.v_t)


def continuous_tf(p: LinearisedEHA) -> control.TransferFunction:
    """Eq. (5) as a continuous python-control transfer function, m per V."""
    import control

    wn, xi = p.natural_frequency, p.damping
    return control.tf([p.gain * wn**2], [1.0, 2.0 * xi * wn, wn**2, 0.0])


def discretize(sys, ts: float, name: str = "ZOH model") -> DiscreteModel:
    """Zero-order-hold discretisation, eq. (6).

    Parameters
    ----------
    sys : control.TransferFunction or control.StateSpace or LinearisedEHA
        Continuous model, m per V (a :class:`LinearisedEHA` is converted with
        :func:`continuous_tf`).
    ts : float
        Sample time, s.

    Returns
    -------
    DiscreteModel
        The discrete model in mm per V.
    """
    import control

    if isinstance(sys, LinearisedEHA):
        sys = continuous_tf(sys)
    if not (np.isfinite(ts) and ts > 0):
        raise EhatrackError(f"sample time must be positive, got {ts!r}")
    if not sys.isctime(strict=True):
        raise EhatrackError("discretize needs a continuous-time model")
    dsys = control.sample_system(control.tf(sys) * 1000.0, ts, method="zoh")
    return as_model(dsys, name=name)
