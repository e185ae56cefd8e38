"""Does the DSMC slide? The quasi-sliding band against the model's uncertainty, and in a run.

The reaching law (13) with a bounded matched disturbance ``|d(k)| <= D`` (units
of s per sample) reads ``s(k+1) = lam s(k) - rho Ts sw(s(k)) + d(k)`` with
``lam = 1 - q Ts``.  With sign switching the smallest band ``|s| <= b`` that it
keeps s in once there is (for ``0 < s <= b`` the next value lies in
``[-rho Ts - D, lam b - rho Ts + D]``)::

    b(D) = max(rho Ts + D, (D - rho Ts) / (1 - lam))

so the designed band ``|s| <= rho Ts`` holds only for ``D = 0``; while
``D < rho Ts`` the switching dominates and s stays within ``rho Ts + D`` (less
than twice the designed band): the controller *slides*.  For ``D >= rho Ts``
the disturbance outweighs the switching and only the linear part of the law
holds s, in the band ``(D - rho Ts)/(1 - lam)``: it does not slide.

The uncertainty of a design model against the actuator it stands for, as a
matched input disturbance ``w`` (V) that enters s through ``C Gamma``
(``D = |C Gamma| w``):

* a misplaced integrator: a pole near 1 asks for ``y A(1)/B(1)`` V at rest
  (:mod:`ehatrack.model.integrating`), up to the largest set point;
* the valve's overlap dead band and the friction the model leaves out: an
  input uncertainty the caller states (:data:`DEFAULT_INPUT_UNCERTAINTY_V`).

A boundary layer ``sat(s/phi)`` wider than the band s reaches makes the law
linear: inside it ``u = v - (K + K_sw/phi C) x_hat + ...``, state feedback.

:func:`sliding_analysis` answers for a design, :func:`band_occupancy` for a run
(the fraction of samples inside a band), :func:`reaching_disturbance` measures
``d(k)`` on a run's log.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "DEFAULT_INPUT_UNCERTAINTY_V",
    "SlidingAnalysis",
    "sliding_analysis",
    "reachable_band",
    "held_band",
    "band_occupancy",
    "reaching_disturbance",
]

#: Input uncertainty a design model leaves out, V: a proportional valve's overlap
#: dead band of 2 % of the command range (0.2 V), the usual order of the friction's
#: command equivalent too.
DEFAULT_INPUT_UNCERTAINTY_V = 0.2


def reachable_band(rho_ts: float, lam: float, d: float) -> float:
    """Smallest band ``|s| <= b`` the reaching law keeps s in against ``|d| <= D``.

    Parameters
    ----------
    rho_ts : float
        ``rho Ts``, units of s.
    lam : float
        ``1 - q Ts`` in (0, 1).
    d : float
        Disturbance bound D, units of s per sample.
    """
    return float(max(rho_ts + d, (d - rho_ts) / (1.0 - lam)))


def held_band(switching: str, rho_ts: float, lam: float, d: float, phi: float = float("nan")) -> float:
    """The band a switching law holds s in against ``|d| <= D``: :func:`reachable_band` for sign (and power)
    switching; inside a boundary layer ``phi`` the law is linear, ``s(k+1) = (lam - rho Ts/phi) s + d``, so
    ``D / (1 - |lam - rho Ts/phi|)``; without switching ``D / (1 - lam)``.
    """
    if switching == "boundary":
        inner = lam - rho_ts / phi
        return float(d / (1.0 - abs(inner))) if abs(inner) < 1 else float("inf")
    if switching == "none":
        return float(d / (1.0 - lam))
    return reachable_band(rho_ts, lam, d)


@dataclass(frozen=True)
class SlidingAnalysis:
    """Whether a DSMC design can slide against its model's uncertainty.

    Attributes
    ----------
    switching : str
        The switching law.
    design_band : float
        ``rho Ts``: the band the design intends, units of s.
    input_uncertainty_v : float
        Matched input uncertainty, V (stated plus the misplaced integrator's command at rest).
    disturbance : float
        D = ``|C Gamma| w``, units of s per sample.
    band : float
        :func:`reachable_band` for D.
    slides : bool
        True when the switching dominates the uncertainty (``D < rho Ts``).
    boundary : float
        Boundary-layer width phi (NaN unless ``switching == "boundary"``).
    linear : bool
        True when a boundary layer is at least as wide as the band s reaches:
        the law is a linear state feedback there.
    parts : dict
        The uncertainty's parts, V.
    """

    switching: str
    design_band: float
    input_uncertainty_v: float
    disturbance: float
    band: float
    slides: bool
    boundary: float
    linear: bool
    parts: dict

    def describe(self) -> str:
        """The answer in words, with the numbers."""
        parts = " + ".join(f"{v:.3g} V {k}" for k, v in self.parts.items() if v > 0) or "none"
        head = (
            f"with an input uncertainty of {self.input_uncertainty_v:.3g} V ({parts}), s is disturbed by up to "
            f"{self.disturbance:.3g} per sample against a switching step rho Ts = {self.design_band:.3g}: "
        )
        if self.linear:
            return head + (
                f"s stays within {self.band:.3g}, inside the boundary layer phi = {self.boundary:.3g}: the law is a "
                "linear state feedback there, not a sliding mode"
            )
        if self.slides:
            return head + (
                f"the switching dominates and holds |s| <= {self.band:.3g} (the designed band {self.design_band:.3g} "
                "only without uncertainty): it slides"
            )
        return head + (
            f"the uncertainty outweighs the switching, only the linear part holds s, in |s| <= {self.band:.3g}: "
            f"the designed band |s| <= {self.design_band:.3g} is not reachable and the law does not slide"
        )

    def to_dict(self) -> dict:
        """Plain numbers for JSON."""
        return {
            "switching": self.switching,
            "design_band": self.design_band,
            "input_uncertainty_v": self.input_uncertainty_v,
            "uncertainty_parts_v": dict(self.parts),
            "disturbance_per_sample": self.disturbance,
            "reachable_band": self.band,
            "slides": self.slides,
            "boundary": self.boundary,
            "linear": self.linear,
            "text": self.describe(),
        }


def sliding_analysis(spec, input_uncertainty_v: float = DEFAULT_INPUT_UNCERTAINTY_V, max_position_mm: float = 0.0):
    """Whether the quasi-sliding band of a DSMC spec is reachable with its rho, q and the model's uncertainty.

    Parameters
    ----------
    spec : ControllerSpec or StateFeedback
        A DSMC design (``c``, ``k_sw``, ``switching``, ``model``; ``info["q"]``,
        ``info["rho"]`` for a spec).
    input_uncertainty_v : float
        Matched input uncertainty the model leaves out (dead band, friction), V.
    max_position_mm : float
        Largest set point, mm: a pole near 1 adds ``|A(1)/B(1)|`` V/mm times it.

    Returns
    -------
    SlidingAnalysis
    """
    model = spec.model
    info = getattr(spec, "info", {}) or {}
    q = float(info.get("q", getattr(spec, "q", np.nan)))
    rho = float(info.get("rho", getattr(spec, "rho", np.nan)))
    lam = 1.0 - q * model.ts
    _, gamma, _ = model.canonical()
    cg = abs(float(np.asarray(spec.c, dtype=float) @ gamma))
    b1 = float(np.polyval(model.num, 1.0))
    rest = abs(float(np.polyval(model.den, 1.0)) / b1) if b1 else 0.0
    parts = {"stated (dead band, friction)": float(input_uncertainty_v),
             "misplaced integrator at the largest set point": rest * float(max_position_mm)}  # fmt: skip
    w = sum(parts.values())
    d = cg * w
    rho_ts = rho * model.ts
    slides = spec.switching in ("sign", "power") and d < rho_ts
    phi = float(getattr(spec, "boundary", np.nan)) if spec.switching == "boundary" else float("nan")
    band = held_band(spec.switching, rho_ts, lam, d, phi)
    linear = spec.switching == "boundary" and band <= phi
    return SlidingAnalysis(spec.switching, rho_ts, w, d, float(band), bool(slides), phi, bool(linear), parts)


def band_occupancy(s, band: float, time=None, window=None) -> float:
    """Fraction of samples with ``|s| <= band`` (within ``window = (t0, t1)`` s, if given).

    Parameters
    ----------
    s : array_like
        The sliding variable of a run.
    band : float
        Half-width of the band.
    time : array_like, optional
        Sample instants, s (needed with ``window``).
    window : tuple of float, optional
        ``(t0, t1)``, samples with ``t0 <= t < t1``.
    """
    s = np.asarray(s, dtype=float)
    if window is not None:
        t = np.asarray(time, dtype=float)
        s = s[(t >= window[0]) & (t < window[1])]
    return float(np.mean(np.abs(s) <= band)) if s.size else float("nan")


def reaching_disturbance(s, spec) -> np.ndarray:
    """``d(k) = s(k+1) - lam s(k) + rho Ts sw(s(k))`` of a run: what the reaching law met, per sample.

    Parameters
    ----------
    s : array_like
        The sliding variable logged by the runtime.
    spec : ControllerSpec
        The DSMC that ran (its ``q``, ``rho``, switching law and width).
    """
    s = np.asarray(s, dtype=float)
    info = spec.info or {}
    lam = 1.0 - float(info["q"]) * spec.model.ts
    rho_ts = float(info["rho"]) * spec.model.ts
    if spec.switching == "boundary":
        sw = np.clip(s / spec.boundary, -1.0, 1.0)
    elif spec.switching == "power":
        sw = np.abs(s) ** spec.boundary * np.sign(s)
    elif spec.switching == "none":
        sw = np.zeros_like(s)
    else:
        sw = np.sign(s)
    return s[1:] - lam * s[:-1] + rho_ts * sw[:-1]
