"""PID baseline: discrete positional PID and Ziegler-Nichols tuning.

The runtime law (control/pid.h) is ``u = Kp e + Ki sum(e) + Kd d`` with per-sample
gains and a first-order filtered difference ``d``.  Continuous settings map
as ``Ki = Kp Ts / Ti`` and ``Kd = Kp Td / Ts``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.model.discrete import as_model

if TYPE_CHECKING:
    import control

__all__ = ["PIDGains", "ultimate_gain", "ziegler_nichols", "PAPER_PID", "ZN_RULES"]

ZN_RULES = {
    # Kp/Ku, Ti/Tu, Td/Tu
    "classic": (0.6, 0.5, 0.125),
    "pessen": (0.7, 0.4, 0.15),
    "some-overshoot": (0.33, 0.5, 1.0 / 3.0),
    "no-overshoot": (0.2, 0.5, 1.0 / 3.0),
}


@dataclass(frozen=True)
class PIDGains:
    """Per-sample PID gains.

    Attributes
    ----------
    kp : float
        Proportional gain, V/mm.
    ki : float
        Integral gain per sample, V/(mm sample).
    kd : float
        Derivative gain per sample, V sample/mm.
    alpha : float
        Derivative filter pole in [0, 1); 0 is no filter.
    """

    kp: float
    ki: float
    kd: float
    alpha: float = 0.0

    def __post_init__(self):
        for name in ("kp", "ki", "kd", "alpha"):
            if not np.isfinite(getattr(self, name)):
                raise EhatrackError(f"PID {name} must be finite")
        if not (0.0 <= self.alpha < 1.0):
            raise EhatrackError(f"the derivative filter pole must be in [0, 1), got {self.alpha}")

    def polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator of C(z) (descending powers of z; the form of :meth:`tf`)."""
        a = self.alpha
        num = (
            self.kp * np.polymul([1, -1], [1, -a])
            + self.ki * np.polymul([1, 0], [1, -a])
            + self.kd * (1 - a) * np.polymul([1, -1], [1, -1])
        )
        return num, np.polymul([1.0, -1.0], [1.0, -a])

    def tf(self, ts: float) -> control.TransferFunction:
        """The controller C(z) = Kp + Ki z/(z-1) + Kd (1-alpha)(z-1)/(z-alpha), ``dt = ts``."""
        import control

        z = control.tf([1, 0], [1], ts)
        return self.kp + self.ki * z / (z - 1) + self.kd * (1 - self.alpha) * (z - 1) / (z - self.alpha)

    @classmethod
    def from_continuous(cls, kp: float, ti: float, td: float, ts: float, n_filter: float = 0.0) -> PIDGains:
        """From ``Kp, Ti, Td`` (s); a derivative filter ``Td/N`` with N = n_filter (0: none)."""
        if not (ti > 0 and td >= 0 and ts > 0):
            raise EhatrackError("Ti must be > 0, Td >= 0 and Ts > 0")
        alpha = 0.0
        if n_filter > 0 and td > 0:
            tf_ = td / n_filter
            alpha = tf_ / (tf_ + ts)
        return cls(kp, kp * ts / ti, kp * td / ts, alpha)


#: The paper's Table I gains, as printed.
PAPER_PID = PIDGains(1.8, 0.03, 0.16, 0.0)


def ultimate_gain(model) -> tuple[float, float]:
    """Ultimate gain Ku (V/mm) and period Tu (s) of proportional feedback on the model.

    Ku is the gain margin at the phase crossover
    (:func:`ehatrack.design.margins.loop_margins`, python-control's method).

    Raises
    ------
    EhatrackError
        If the loop has no finite phase crossover (no ultimate gain).
    """
    from ehatrack.design.margins import loop_margins

    model = as_model(model)
    m = loop_margins(model.num, model.den, model.ts)
    gm, wcg = m.gain_margin, m.phase_crossover_rad_s
    if not (np.isfinite(gm) and np.isfinite(wcg) and wcg > 0 and gm > 0):
        raise EhatrackError(
            "proportional feedback never reaches the stability limit: "
            "Ziegler-Nichols has no ultimate gain for this model"
        )
    return float(gm), float(2.0 * np.pi / wcg)


def ziegler_nichols(model, rule: str = "classic", n_filter: float = 10.0) -> PIDGains:
    """Ziegler-Nichols PID from the model's ultimate gain and period.

    Parameters
    ----------
    rule : {"classic", "pessen", "some-overshoot", "no-overshoot"}
        Tuning table.
    n_filter : float
        Derivative filter ``Td / N`` (0 for none).
    """
    if rule not in ZN_RULES:
        raise EhatrackError(f"unknown Ziegler-Nichols rule {rule!r}; choose from {sorted(ZN_RULES)}")
    model = as_model(model)
    ku, tu = ultimate_gain(model)
    a, b, c = ZN_RULES[rule]
    return PIDGains.from_continuous(a * ku, b * tu, c * tu, model.ts, n_filter)
