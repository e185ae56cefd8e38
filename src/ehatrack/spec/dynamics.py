"""The dynamic rules every spec obeys: what makes a controller safe to hand to a valve.

A spec that exists satisfies them (its constructor calls
:func:`check_dynamics`), so a spec loaded from a file, one made by the design
functions and one changed with ``dataclasses.replace`` are held to the same
rules:

* the closed loop on the spec's own design model is stable (state feedback:
  ``eig(Phi - Gamma K)``; PID: the roots of ``A(z) D_C(z) + B(z) N_C(z)``);
* the observer error dynamics ``(I - M Psi) Phi`` are stable (of the
  disturbance-augmented model when the spec estimates a disturbance); with
  M = 0 this is the model itself, so an observer-less spec needs a stable model;
* inside a boundary layer the linear loop ``Phi - Gamma (K + k_sw/phi C)`` is stable;
* the feedforward filter ``b/a`` is stable (the roots of ``a`` inside the unit circle);
* a ZPETC (and friends) gives unit tracking gain at DC on the spec's own loop,
  ``b(1)/a(1) T(1) = 1``: a filter designed for another K or model is refused;
* with a ``[schedule]``, the loop and the observer are stable at every blend
  ``K_h + s (K - K_h)``, ``M_h + s (M - M_h)`` of a grid of s in [0, 1] (the schedule freezes
  the blend for no more than a sample; the ramp keeps it slow).

Poles are computed with numpy; a pole counts as unstable at ``|z| >= 1``.
"""

from __future__ import annotations

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.model.disturbance import augment_disturbance

__all__ = [
    "state_loop_poles",
    "pid_loop_poles",
    "observer_error_poles",
    "boundary_layer_poles",
    "feedforward_poles",
    "tracking_dc_gain",
    "schedule_poles",
    "check_dynamics",
]

#: Blends of the move and hold designs that a schedule is checked at.
SCHEDULE_GRID = np.linspace(0.0, 1.0, 11)


def _fmt(poles: np.ndarray) -> str:
    poles = np.asarray(poles)
    order = np.argsort(-np.abs(poles), kind="stable")
    parts = []
    for z in poles[order][:8]:
        z = complex(z)
        parts.append(f"{z.real:.4g}" if abs(z.imag) < 1e-12 else f"{z.real:.4g}{z.imag:+.4g}j")
    more = f" and {poles.size - 8} more" if poles.size > 8 else ""
    return ", ".join(parts) + more


def _unstable(poles: np.ndarray) -> bool:
    return bool(poles.size) and (not np.all(np.isfinite(poles)) or float(np.max(np.abs(poles))) >= 1.0)


def state_loop_poles(spec) -> np.ndarray:
    """Eigenvalues of ``Phi - Gamma K`` on the spec's design model."""
    phi, gamma, _ = spec.model.canonical()
    with np.errstate(over="ignore", invalid="ignore"):
        a = phi - np.outer(gamma, spec.k)
    return np.linalg.eigvals(_finite(a, "law.k"))


def pid_loop_poles(spec) -> np.ndarray:
    """Closed-loop poles of the runtime's PID on the spec's design model.

    ``C(z) = Kp + Ki z/(z-1) + Kd (1-alpha)(z-1)/(z-alpha)`` (the law of
    ``control/pid.h``); a term whose gain is zero adds no state.
    """
    m = spec.model
    z1, za = np.array([1.0, -1.0]), np.array([1.0, -spec.alpha])
    den_c = np.ones(1)
    if spec.ki != 0.0:
        den_c = np.polymul(den_c, z1)
    if spec.kd != 0.0:
        den_c = np.polymul(den_c, za)
    num_c = spec.kp * den_c
    if spec.ki != 0.0:
        num_c = np.polyadd(num_c, spec.ki * np.polymul([1.0, 0.0], za if spec.kd != 0.0 else [1.0]))
    if spec.kd != 0.0:
        num_c = np.polyadd(num_c, spec.kd * (1.0 - spec.alpha) * np.polymul(z1, z1 if spec.ki != 0.0 else [1.0]))
    with np.errstate(over="ignore", invalid="ignore"):
        char = np.polyadd(np.polymul(m.den, den_c), np.polymul(m.num, num_c))
    char = np.trim_zeros(_finite(char, "pid"), "f")
    return np.roots(char) if char.size > 1 else np.zeros(0)


def _finite(a, what: str) -> np.ndarray:
    """``a`` if every entry is finite; else a clear error (huge coefficients overflow into inf/NaN)."""
    a = np.asarray(a)
    if not np.all(np.isfinite(a)):
        raise EhatrackError(
            f"{what}: the numbers overflow (inf or NaN in the loop); are the model's coefficients right?"
        )
    return a


def observer_error_poles(spec) -> np.ndarray:
    """Eigenvalues of ``(I - M Psi) Phi`` (augmented with the disturbance state if estimated)."""
    phi, gamma, psi = spec.model.canonical()
    if spec.disturbance:
        phi, gamma, psi = augment_disturbance(phi, gamma, psi)
    n = phi.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):
        a = (np.eye(n) - np.outer(spec.observer_gain, psi)) @ phi
    return np.linalg.eigvals(_finite(a, "observer.gain"))


def boundary_layer_poles(spec) -> np.ndarray:
    """Eigenvalues of ``Phi - Gamma (K + k_sw/phi C)``: the loop while ``|s| < phi``."""
    phi, gamma, _ = spec.model.canonical()
    with np.errstate(over="ignore", invalid="ignore"):
        a = phi - np.outer(gamma, spec.k + spec.k_sw / spec.boundary * spec.c)
    return np.linalg.eigvals(_finite(a, "law.boundary"))


def feedforward_poles(spec) -> np.ndarray:
    """Poles of the feedforward filter ``b(z^-1)/a(z^-1)``: the roots of ``a``."""
    a = np.trim_zeros(np.asarray(spec.ff_a, dtype=float), "b")
    if a.size <= 1:
        return np.zeros(0)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        companion = a[1:] / a[0]
    _finite(companion, "feedforward.a")
    return np.roots(a)


#: Feedforward designs that give the compensated loop unit gain at DC.
UNIT_DC_METHODS = ("zpetc", "zmetc", "npz-ignore", "inverse")


def tracking_dc_gain(spec) -> float:
    """DC gain from r to y on the design model: the filter's ``b(1)/a(1)`` times the loop's ``T(1)``."""
    phi, gamma, psi = spec.model.canonical()
    with np.errstate(over="ignore", invalid="ignore"):
        t1 = psi @ np.linalg.solve(np.eye(phi.shape[0]) - (phi - np.outer(gamma, spec.k)), gamma)
        return float(np.sum(spec.ff_b) / np.sum(spec.ff_a) * t1)


def schedule_poles(spec, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Loop and observer-error poles of the blend ``s`` (1: the move design, 0: the hold design)."""
    phi, gamma, psi = spec.model.canonical()
    k = np.asarray(spec.schedule.hold_k) + s * (spec.k - np.asarray(spec.schedule.hold_k))
    m = np.asarray(spec.schedule.hold_gain) + s * (spec.observer_gain - np.asarray(spec.schedule.hold_gain))
    with np.errstate(over="ignore", invalid="ignore"):
        loop = np.linalg.eigvals(_finite(phi - np.outer(gamma, k), "schedule.hold_k"))
        if spec.disturbance:
            phi, gamma, psi = augment_disturbance(phi, gamma, psi)
        obs = np.linalg.eigvals(_finite((np.eye(phi.shape[0]) - np.outer(m, psi)) @ phi, "schedule.hold_gain"))
    return loop, obs


def check_dynamics(spec) -> None:
    """Raise :class:`EhatrackError` if any rule of this module fails for ``spec``.

    The message names the key to look at and lists the offending poles.
    """
    ff = feedforward_poles(spec)
    if _unstable(ff):
        raise EhatrackError(
            f"feedforward.a: the feedforward filter is unstable: its poles {_fmt(ff)} are not all inside the unit "
            "circle (a ZPETC keeps the loop's outer zeros out of the denominator: redesign it)"
        )
    if spec.model is None:
        return
    if spec.kind == "pid":
        poles = pid_loop_poles(spec)
        if _unstable(poles):
            raise EhatrackError(
                f"pid: the PID loop is unstable on the spec's own model: closed-loop poles {_fmt(poles)} "
                "(|z| >= 1); lower the gains or check the model"
            )
        return
    poles = state_loop_poles(spec)
    if _unstable(poles):
        raise EhatrackError(
            f"law.k: the loop is unstable on the spec's own model: poles of Phi - Gamma K {_fmt(poles)} (|z| >= 1); "
            "was K designed for another model?"
        )
    if spec.ff_method in UNIT_DC_METHODS:
        g = tracking_dc_gain(spec)
        if not abs(g - 1.0) <= 1e-6:
            raise EhatrackError(
                f"feedforward.b: a {spec.ff_method} filter gives unit tracking gain at DC, this one {g:.6g} "
                "on the spec's loop; was it designed for another K or model (or is it method = 'custom')?"
            )
    obs = observer_error_poles(spec)
    if _unstable(obs):
        what = " with the disturbance state" if spec.disturbance else ""
        hint = (
            "a zero gain runs the model open loop, which needs a stable model"
            if not np.any(spec.observer_gain)
            else "was the gain designed for another model?"
        )
        raise EhatrackError(
            f"observer.gain: the observer error dynamics (I - M Psi) Phi{what} are unstable: poles {_fmt(obs)}; " + hint
        )
    if spec.schedule.active:
        for s in SCHEDULE_GRID:
            loop, obs = schedule_poles(spec, float(s))
            for what, poles, key in (("loop", loop, "hold_k"), ("observer", obs, "hold_gain")):
                if _unstable(poles):
                    raise EhatrackError(
                        f"schedule.{key}: the {what} is unstable at the blend {s:.1f} of the move and hold designs: "
                        f"poles {_fmt(poles)}; design the hold gains for this model"
                    )
    if spec.switching == "boundary":
        bl = boundary_layer_poles(spec)
        if _unstable(bl):
            raise EhatrackError(
                f"law.boundary = {spec.boundary:g} is too thin: inside the layer the loop "
                f"Phi - Gamma (K + k_sw/phi C) has poles {_fmt(bl)} (|z| >= 1); widen the layer"
            )
