"""The physically consistent (integrating) version of an identified actuator model.

A valve-controlled cylinder integrates: at rest, with the valve at null, it
stays where it is.  An identified model carries that integrator as a real pole
*near* 1 (eq. (10): 1.0018, a slowly unstable plant; an output-error fit: a pole
just inside, 0.998).  A design on such a model asks for a command at rest that
grows with the position (``y A(1)/B(1)``: -0.0063 V/mm on eq. (10)) where the
actuator needs none, and a controller without integral action then carries a
steady-state error that grows with the set point.

:func:`integrating_model` moves that pole to exactly 1 and keeps everything
else: the numerator (its zeros and gain) and the other poles.  The denominator
factor ``(z - p)`` becomes ``(z - 1)``, so

* the velocity gain of the result, ``B(1) / (prod_{i>1} (1 - p_i) Ts)``
  (mm/s per V), is the one the model shows over times short against the slow
  pole's time constant ``Ts / |ln p|`` (2.8 s on eq. (10)): the step response
  of both starts on the same ramp;
* above the slow pole's corner frequency the two responses agree (on eq. (10):
  within 0.06 dB and 6.4 degrees at 0.5 Hz, 0.01 dB and 0.3 degrees at 10 Hz).

:data:`NEAR_UNIT` bounds what counts as "near": a real pole with
``|p - 1| <= 0.01`` (a time constant of 0.5 s or longer at 5 ms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehatrack.model.discrete import DiscreteModel

__all__ = ["NEAR_UNIT", "IntegratingModel", "near_unit_pole", "integrating_model"]

#: Largest ``|p - 1|`` of a real pole taken for an integrator that identification misplaced.
NEAR_UNIT = 0.01


def near_unit_pole(model: DiscreteModel, tol: float = NEAR_UNIT) -> float | None:
    """The real pole nearest 1 within ``tol`` that is not exactly 1, or None.

    Parameters
    ----------
    model : DiscreteModel
        The identified model.
    tol : float
        Largest ``|p - 1|``.
    """
    poles = model.poles()
    real = poles[np.abs(poles.imag) < 1e-9].real
    if real.size == 0:
        return None
    p = float(real[np.argmin(np.abs(real - 1.0))])
    if abs(p - 1.0) > tol or abs(p - 1.0) < 1e-12:
        return None
    return p


@dataclass(frozen=True)
class IntegratingModel:
    """An identified model and its integrating version, with how one was derived from the other.

    Attributes
    ----------
    original : DiscreteModel
        The model as identified (or printed).
    model : DiscreteModel
        The same model with its near-unit pole at exactly 1.
    moved_pole : float
        The pole that was moved.
    velocity_gain : float
        Velocity gain of ``model``, mm/s per V.
    rest_command_per_mm : float
        Command the original asks for at rest per mm of position, ``A(1)/B(1)``, V/mm.
    time_constant_s : float
        ``Ts / |ln p|``, s: the original departs from the integrator over this time.
    gain_db_at, phase_deg_at : dict
        Frequency (Hz) -> gain (dB) and phase (degrees) of the original against the result.
    """

    original: DiscreteModel
    model: DiscreteModel
    moved_pole: float
    velocity_gain: float
    rest_command_per_mm: float
    time_constant_s: float
    gain_db_at: dict
    phase_deg_at: dict

    def derivation(self) -> str:
        """How the model was derived, in one sentence with its numbers."""
        f = sorted(self.gain_db_at)
        return (
            f"{self.original.name}'s pole at {self.moved_pole:.4f} moved to exactly 1 (the actuator integrates); "
            "numerator and the other poles kept, so the velocity gain "
            f"B(1)/(prod(1 - p_i) Ts) = {self.velocity_gain:.1f} mm/s/V and the response above the slow pole's corner "
            f"are kept (the two differ by {abs(self.gain_db_at[f[0]]):.2f} dB, {abs(self.phase_deg_at[f[0]]):.1f} deg "
            f"at {f[0]:g} Hz; {abs(self.gain_db_at[f[-1]]):.3f} dB, {abs(self.phase_deg_at[f[-1]]):.1f} deg at "
            f"{f[-1]:g} Hz); the original asks for {self.rest_command_per_mm:+.4f} V/mm at rest, the result for none"
        )

    def to_dict(self) -> dict:
        """Plain numbers for JSON."""
        return {
            "original": {
                "name": self.original.name,
                "num": self.original.num.tolist(),
                "den": self.original.den.tolist(),
            },
            "model": {"name": self.model.name, "num": self.model.num.tolist(), "den": self.model.den.tolist()},
            "moved_pole": self.moved_pole,
            "velocity_gain_mm_s_v": self.velocity_gain,
            "rest_command_v_per_mm": self.rest_command_per_mm,
            "time_constant_s": self.time_constant_s,
            "gain_db_at_hz": {f"{k:g}": v for k, v in self.gain_db_at.items()},
            "phase_deg_at_hz": {f"{k:g}": v for k, v in self.phase_deg_at.items()},
            "derivation": self.derivation(),
        }


def integrating_model(model: DiscreteModel, tol: float = NEAR_UNIT, name: str | None = None) -> IntegratingModel | None:
    """``model`` with its near-unit real pole at exactly 1, or None when it has none.

    Parameters
    ----------
    model : DiscreteModel
        The identified model (eq. (10), or a model file's).
    tol : float
        Largest ``|p - 1|`` that counts as a misplaced integrator (:data:`NEAR_UNIT`).
    name : str, optional
        Name of the result; ``"<name>, integrating"`` by default.

    Returns
    -------
    IntegratingModel or None
        None when no real pole lies within ``tol`` of 1 (or one is exactly 1 already).
    """
    p = near_unit_pole(model, tol)
    if p is None:
        return None
    others = np.polydiv(model.den, np.array([1.0, -p]))[0]  # (z - p) divides the denominator up to round-off
    den = np.asarray(np.polymul(others, [1.0, -1.0]), dtype=float)
    out = DiscreteModel(model.num, den, model.ts, name or f"{model.name}, integrating")
    ts = model.ts
    b1 = float(np.polyval(model.num, 1.0))
    vel = b1 / (float(np.polyval(others, 1.0)) * ts)
    rest = float(np.polyval(model.den, 1.0)) / b1
    gains, phases = {}, {}
    for f in (0.5, 10.0):
        z = np.exp(1j * 2 * np.pi * f * ts)
        ratio = (np.polyval(model.num, z) / np.polyval(model.den, z)) / (
            np.polyval(out.num, z) / np.polyval(out.den, z)
        )
        gains[f] = float(20 * np.log10(abs(ratio)))
        phases[f] = float(np.degrees(np.angle(ratio)))
    return IntegratingModel(model, out, p, vel, rest, ts / abs(np.log(p)), gains, phases)
