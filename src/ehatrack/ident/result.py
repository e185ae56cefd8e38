"""The result of an estimation: polynomials, parameters, their uncertainty and quality.

Model structure (MATLAB System Identification Toolbox conventions, z^-1):

    A(q) y(k) = B(q)/F(q) u(k - nk) + C(q)/D(q) e(k)

* ARX:   ``F = C = D = 1``      -> ``y = B/A u + 1/A e``
* ARMAX: ``F = D = 1``          -> ``y = B/A u + C/A e``
* OE:    ``A = C = D = 1``      -> ``y = B/F u + e``
* BJ:    ``A = 1``              -> ``y = B/F u + C/D e``

:class:`IdentResult` stores the plant part as ``b`` and ``a`` (``a`` is ``A``
for ARX/ARMAX and ``F`` for OE, always ``a[0] = 1``) and the noise part as
``c`` / ``d`` so that ``G = q^-nk B/a`` and ``H = c/d``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ehatrack.ident.quality import Quality
from ehatrack.model.discrete import DiscreteModel

if TYPE_CHECKING:  # python-control costs over a second to import: only where it is used
    import control

__all__ = ["IdentResult"]


@dataclass
class IdentResult:
    """An identified SISO model with its statistics.

    Attributes
    ----------
    method : str
        ``"arx"``, ``"armax"`` or ``"oe"``.
    b : ndarray
        ``B(z^-1) = b[0] + b[1] z^-1 + ...`` (the input delay is ``nk``).
    a : ndarray
        Plant denominator in z^-1, ``a[0] = 1`` (``A`` or ``F``).
    nk : int
        Input delay, samples (``>= 1``).
    ts : float
        Sample time, s.
    c, d : ndarray
        Noise model ``H = c/d`` in z^-1.
    orders : dict
        ``na, nb, nc, nk`` (``na`` is ``nf`` for OE).
    params : ndarray
        Estimated parameter vector, in the order of ``param_names``.
    param_names : list of str
        ``a1.., b0.., c1..`` (``f1..`` for OE); ``bj`` multiplies ``u(k-nk-j)``.
    cov : ndarray
        Parameter covariance, ``λ (ψᵀψ)⁻¹`` with ``λ = Σε²/(N-d)``.
    residuals : ndarray
        One-step prediction errors ε(k) over the criterion window (units of y).
    n_used : int
        Number of residuals in the criterion (samples ``n0 .. N-1``).
    iterations : int
        Gauss–Newton / Levenberg–Marquardt iterations (0 for ARX).
    converged : bool
        True if the iterative search met its tolerance.
    quality : Quality or None
        Fit %, FPE, loss and residual tests on the estimation data
        (:func:`ehatrack.ident.quality.evaluate`).
    warnings : list of str
        Notes about the data or the estimate.
    info : dict
        Method-specific results (``"subspace"``: the
        :class:`~ehatrack.ident.subspace.SubspaceInfo` of an N4SID estimate).
    """

    method: str
    b: np.ndarray
    a: np.ndarray
    nk: int
    ts: float
    c: np.ndarray
    d: np.ndarray
    orders: dict
    params: np.ndarray
    param_names: list
    cov: np.ndarray
    residuals: np.ndarray
    n_used: int
    iterations: int = 0
    converged: bool = True
    quality: Quality | None = None
    warnings: list = field(default_factory=list)
    input_name: str = "u"
    output_name: str = "y"
    u_offset: float = 0.0
    y_offset: float = 0.0
    info: dict = field(default_factory=dict)

    # --- models -----------------------------------------------------------
    @property
    def model(self) -> DiscreteModel:
        """The plant ``z^-nk B/A`` as the project's :class:`~ehatrack.model.discrete.DiscreteModel`."""
        o = self.orders
        if self.method == "bj":
            name = f"BJ({o['nb']},{o['nc']},{o['nd']},{o['na']},{o['nk']})"
        elif self.method == "n4sid":
            w = self.info["subspace"].weighting if "subspace" in self.info else ""
            name = f"N4SID({o['na']}{', ' + w if w else ''})"
        else:
            name = f"{self.method.upper()}({o['na']},{o['nb']},{o['nk']})"
        return DiscreteModel.from_zinv(self.b, self.a, self.nk, self.ts, name)

    def tf(self) -> control.TransferFunction:
        """The plant as a python-control ``TransferFunction`` (``dt = ts``)."""
        return self.model.tf()

    def noise_tf(self) -> control.TransferFunction:
        """The noise model ``H = C/D`` as a python-control ``TransferFunction``."""
        import control

        n = max(self.c.size, self.d.size)
        num = np.concatenate([self.c, np.zeros(n - self.c.size)])
        den = np.concatenate([self.d, np.zeros(n - self.d.size)])
        return control.tf(num, den, self.ts)

    # --- statistics -------------------------------------------------------
    @property
    def n_params(self) -> int:
        """Number of estimated parameters d."""
        return int(self.params.size)

    @property
    def param_std(self) -> np.ndarray:
        """Parameter standard deviations, square roots of ``diag(cov)``."""
        return np.sqrt(np.clip(np.diag(self.cov), 0.0, None))

    @property
    def loss(self) -> float:
        """Loss function ``V = det(Σεεᵀ/N) = mean(ε²)``, units of y squared."""
        return float(np.mean(self.residuals**2))

    @property
    def fpe(self) -> float:
        """Akaike's final prediction error ``V (1 + d/N) / (1 - d/N)``."""
        n, d = self.n_used, self.n_params
        return float(self.loss * (1 + d / n) / (1 - d / n))

    @property
    def aic(self) -> float:
        """MATLAB's normalised AIC ``log V + 2 d / N``."""
        return float(np.log(self.loss) + 2 * self.n_params / self.n_used) if self.loss > 0 else -np.inf

    @property
    def fit_simulation(self) -> float:
        """Fit %, ŷ by simulation, on the estimation data (NaN when not evaluated)."""
        return self.quality.fit_simulation if self.quality is not None else float("nan")

    @property
    def fit_prediction(self) -> float:
        """Fit %, ŷ by one-step prediction, on the estimation data (NaN when not evaluated)."""
        return self.quality.fit_prediction if self.quality is not None else float("nan")

    def to_dict(self) -> dict:
        """Plain-number summary (the ``--json`` document of ``ehatrack identify``)."""
        out = {
            "model": {
                "b": [float(v) for v in self.b],
                "a": [float(v) for v in self.a],
                "nk": int(self.nk),
                "ts": float(self.ts),
                "name": self.model.name,
            },
            "method": self.method,
            "orders": {k: int(v) for k, v in self.orders.items()},
            "noise": {"c": [float(v) for v in self.c], "d": [float(v) for v in self.d]},
            "parameters": {
                n: {"value": float(v), "std": float(s)}
                for n, v, s in zip(self.param_names, self.params, self.param_std, strict=True)
            },
            "loss": self.loss,
            "fpe": self.fpe,
            "aic": self.aic,
            "n_used": self.n_used,
            "iterations": self.iterations,
            "converged": bool(self.converged),
            "operating_point": {self.input_name: self.u_offset, self.output_name: self.y_offset},
            "warnings": list(self.warnings),
        }
        for key, value in self.info.items():
            out[key] = value.to_dict() if hasattr(value, "to_dict") else value
        if self.quality is not None:
            out.update(self.quality.to_dict())
        return out

    def summary(self) -> str:
        """A few lines for the terminal; every fit says how ŷ was obtained."""
        m = self.model
        lines = [
            f"{m.name} estimated from {self.n_used} residuals, Ts = {self.ts:g} s",
            "  B(z^-1) = " + " ".join(f"{v:+.6g}" for v in self.b) + f"   (delay nk = {self.nk})",
            "  A(z^-1) = " + " ".join(f"{v:+.6g}" for v in self.a),
            "  poles: " + ", ".join(f"{p:.4g}" for p in m.poles()),
            "  zeros: " + (", ".join(f"{z:.4g}" for z in m.zeros()) or "none"),
        ]
        if self.method == "bj":
            lines[2] = "  F(z^-1) = " + " ".join(f"{v:+.6g}" for v in self.a)
            lines.insert(3, "  D(z^-1) = " + " ".join(f"{v:+.6g}" for v in self.d))
        if self.method in ("armax", "bj", "n4sid"):
            lines.insert(3, "  C(z^-1) = " + " ".join(f"{v:+.6g}" for v in self.c))
        sub = self.info.get("subspace")
        if sub is not None:
            sv = ", ".join(f"{v:.3g}" for v in sub.singular_values[: min(12, sub.singular_values.size)])
            how = "chosen from the canonical correlations" if sub.order_chosen else "given"
            lines.append(
                f"  subspace ({sub.weighting.upper()} weighting, horizons {sub.horizon[0]}/{sub.horizon[1]}): "
                f"singular values {sv}; order {sub.order} ({how})"
            )
        if self.quality is not None:
            lines.append(self.quality.summary())
        lines.append(f"  loss function V = {self.loss:.6g}, FPE = {self.fpe:.6g}, AIC = {self.aic:.6g}")
        lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)
