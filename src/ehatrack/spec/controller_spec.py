"""ControllerSpec: everything a design hands to the runtime, as plain numbers.

A spec is the only thing that crosses from design (Python) to run time (C).
It saves to and loads from TOML or JSON (by file extension) and converts to
the numbers of the C configuration struct (:meth:`ControllerSpec.config_numbers`).  Values derived
from others (``Phi_cl``, the rest state) are recomputed, never stored, so a
spec file cannot contradict itself.

File layout (TOML; JSON has the same nesting)::

    [controller]  name, kind ("state" | "pid"), ts (s)
    [model]       num, den            design model, descending powers of z
    [observer]    kind, gain, disturbance   current-estimator gain M (n, or n+1 entries
                  when disturbance = true: a constant input disturbance is estimated and cancelled)
    [law]         k, c, k_sw (V), switching ("none"|"sign"|"boundary"|"power"),
                  boundary (layer width, or the power-rate exponent in (0, 1))
    [feedforward] method, b, a (z^-1), preview (samples)
    [pid]         kp, ki, kd, alpha   per-sample gains
    [limits]      u_min, u_max (V), du_max (V/sample, 0 = off),
                  y_min, y_max (mm, optional stroke guard), u_fault (V)
    [info]        free-form design notes (not used at run time)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.jsonutil import to_plain
from ehatrack.model.discrete import DiscreteModel
from ehatrack.spec import vocabulary
from ehatrack.spec.vocabulary import SWITCHING_MODES

__all__ = ["ControllerSpec", "Limits"]


@dataclass(frozen=True)
class Limits:
    """Command limits and stroke guard applied by the runtime's safety block.

    Attributes
    ----------
    u_min, u_max : float
        Command range, V.
    du_max : float
        Largest command change per sample, V; 0 disables the rate limit.
    y_min, y_max : float or None
        Stroke guard, mm: outside it the runtime latches a fault and commands
        ``u_fault``.  None disables that side.
    u_fault : float
        Command while faulted, V.
    """

    u_min: float = -10.0
    u_max: float = 10.0
    du_max: float = 0.0
    y_min: float | None = None
    y_max: float | None = None
    u_fault: float = 0.0

    def __post_init__(self):
        for name in ("u_min", "u_max", "du_max", "u_fault"):
            if not math.isfinite(getattr(self, name)):
                raise EhatrackError(f"limits.{name} must be finite")
        if not self.u_min < self.u_max:
            raise EhatrackError(f"limits: u_min ({self.u_min}) must be below u_max ({self.u_max})")
        if self.du_max < 0:
            raise EhatrackError("limits.du_max must be >= 0 (0 disables the rate limit)")
        if not self.u_min <= self.u_fault <= self.u_max:
            raise EhatrackError("limits.u_fault must lie within [u_min, u_max]")
        lo = -math.inf if self.y_min is None else self.y_min
        hi = math.inf if self.y_max is None else self.y_max
        if not lo < hi:
            raise EhatrackError("limits: y_min must be below y_max")


@dataclass(frozen=True)
class ControllerSpec:
    """A complete controller in plain numbers.

    Build one with :func:`ehatrack.design.design`, :meth:`ControllerSpec.pid`,
    or load one with :func:`ehatrack.spec.load_spec`.
    """

    name: str
    kind: str
    ts: float
    model: DiscreteModel | None = None
    observer_kind: str = "none"
    disturbance: bool = False
    observer_gain: np.ndarray = field(default_factory=lambda: np.zeros(0))
    k: np.ndarray = field(default_factory=lambda: np.zeros(0))
    c: np.ndarray = field(default_factory=lambda: np.zeros(0))
    k_sw: float = 0.0
    switching: str = "none"
    boundary: float = 0.0
    ff_method: str = "none"
    ff_b: np.ndarray = field(default_factory=lambda: np.ones(1))
    ff_a: np.ndarray = field(default_factory=lambda: np.ones(1))
    preview: int = 0
    kp: float = 0.0
    ki: float = 0.0
    kd: float = 0.0
    alpha: float = 0.0
    limits: Limits = field(default_factory=Limits)
    info: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        for name in ("observer_gain", "k", "c", "ff_b", "ff_a"):
            arr = np.array(getattr(self, name), dtype=float).ravel()
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        self.validate()

    # --- checks -----------------------------------------------------------
    def validate(self) -> None:
        """Raise :class:`EhatrackError` for an inconsistent spec."""
        if self.kind not in ("state", "pid"):
            raise EhatrackError(f"controller.kind must be 'state' or 'pid', got {self.kind!r}")
        if not (math.isfinite(self.ts) and self.ts > 0):
            raise EhatrackError(f"controller.ts must be a positive number of seconds, got {self.ts!r}")
        if self.model is not None and abs(self.model.ts - self.ts) > 1e-12:
            raise EhatrackError(f"the model's sample time {self.model.ts} differs from controller.ts {self.ts}")
        arrays = {
            "observer.gain": self.observer_gain,
            "law.k": self.k,
            "law.c": self.c,
            "feedforward.b": self.ff_b,
            "feedforward.a": self.ff_a,
        }
        for name, arr in arrays.items():
            if not np.all(np.isfinite(arr)):
                raise EhatrackError(f"{name} must contain finite numbers")
        if not (1 <= self.ff_b.size <= vocabulary.MAX_FF_COEFS and 1 <= self.ff_a.size <= vocabulary.MAX_FF_COEFS):
            raise EhatrackError(f"feedforward.b and .a need 1 to {vocabulary.MAX_FF_COEFS} coefficients")
        if self.ff_a[0] == 0:
            raise EhatrackError("feedforward.a[0] must be non-zero")
        if abs(np.sum(self.ff_a)) < 1e-12 * abs(self.ff_a[0]):
            raise EhatrackError("the feedforward has a pole at z = 1 (a(1) = 0)")
        if int(self.preview) != self.preview or not 0 <= self.preview <= vocabulary.MAX_PREVIEW:
            raise EhatrackError(f"feedforward.preview must be an integer in 0..{vocabulary.MAX_PREVIEW}")
        for name in ("k_sw", "boundary", "kp", "ki", "kd", "alpha"):
            if not math.isfinite(getattr(self, name)):
                raise EhatrackError(f"{name} must be finite")
        if self.kind == "state":
            if self.model is None:
                raise EhatrackError("a state-feedback controller needs its design [model]")
            n = self.model.order
            if n > vocabulary.MAX_ORDER:
                raise EhatrackError(f"model order {n} exceeds the runtime's limit {vocabulary.MAX_ORDER}")
            if self.disturbance and n + 1 > vocabulary.MAX_ORDER:
                raise EhatrackError(f"model order {n} plus a disturbance state exceeds the runtime's limit")
            no = n + 1 if self.disturbance else n
            if self.observer_gain.size != no:
                raise EhatrackError(
                    f"observer.gain has {self.observer_gain.size} entries; it needs {no} "
                    f"(model order {n}{' + disturbance state' if self.disturbance else ''})"
                )
            for name, arr in (("law.k", self.k), ("law.c", self.c)):
                if arr.size != n:
                    raise EhatrackError(f"{name} has {arr.size} entries; the model order is {n}")
            if self.switching not in SWITCHING_MODES:
                raise EhatrackError(f"law.switching must be one of {sorted(SWITCHING_MODES)}, got {self.switching!r}")
            if self.k_sw < 0:
                raise EhatrackError("law.k_sw must be >= 0")
            if self.switching == "boundary" and not self.boundary > 0:
                raise EhatrackError("law.boundary must be > 0 for switching = 'boundary'")
            if self.switching == "power" and not 0 < self.boundary < 1:
                raise EhatrackError("law.boundary (the power-rate exponent) must lie in (0, 1) for switching = 'power'")
        elif not 0.0 <= self.alpha < 1.0:
            raise EhatrackError("pid.alpha must be in [0, 1)")

    # --- constructors -------------------------------------------------------
    @classmethod
    def pid(
        cls,
        kp: float,
        ki: float = 0.0,
        kd: float = 0.0,
        ts: float = 0.005,
        alpha: float = 0.0,
        model: DiscreteModel | None = None,
        limits: Limits | None = None,
        name: str = "PID",
    ) -> ControllerSpec:
        """A PID spec on ``e = r - y`` (no feedforward); ``model`` only sets the rest command."""
        return cls(
            name=name, kind="pid", ts=ts, model=model, kp=kp, ki=ki, kd=kd, alpha=alpha, limits=limits or Limits()
        )

    def with_limits(self, limits: Limits) -> ControllerSpec:
        """Same controller with other safety limits."""
        return replace(self, limits=limits)

    # --- runtime numbers ---------------------------------------------------
    def config_numbers(self) -> dict:
        """The numbers of the C ``eha_controller_config_t``, by field name.

        See :func:`ehatrack.spec.numbers.config_numbers`.
        """
        from ehatrack.spec.numbers import config_numbers

        return config_numbers(self)

    # --- serialisation --------------------------------------------------------
    def to_dict(self) -> dict:
        """Nested plain-Python dictionary (the file layout)."""
        d: dict = {"controller": {"name": self.name, "kind": self.kind, "ts": self.ts}}
        if self.model is not None:
            d["model"] = {"num": self.model.num.tolist(), "den": self.model.den.tolist()}
        if self.kind == "state":
            d["observer"] = {
                "kind": self.observer_kind,
                "gain": self.observer_gain.tolist(),
                "disturbance": self.disturbance,
            }
            d["law"] = {
                "k": self.k.tolist(),
                "c": self.c.tolist(),
                "k_sw": self.k_sw,
                "switching": self.switching,
                "boundary": self.boundary,
            }
        d["feedforward"] = {
            "method": self.ff_method,
            "b": self.ff_b.tolist(),
            "a": self.ff_a.tolist(),
            "preview": int(self.preview),
        }
        if self.kind == "pid":
            d["pid"] = {"kp": self.kp, "ki": self.ki, "kd": self.kd, "alpha": self.alpha}
        lim = {k: v for k, v in vars(self.limits).items() if v is not None}
        d["limits"] = lim
        if self.info:
            d["info"] = to_plain(self.info, nonfinite="keep")
        return d

    @classmethod
    def from_dict(cls, d: dict, source: str = "spec") -> ControllerSpec:
        """Inverse of :meth:`to_dict`, with checks that name the offending key."""
        r = _Reader(d, source)
        kind = r.get("controller", "kind", str)
        ts = r.get("controller", "ts", float)
        model = None
        if "model" in d:
            model = DiscreteModel(r.get("model", "num", list), r.get("model", "den", list), ts)
        kw: dict = dict(name=r.get("controller", "name", str, "controller"), kind=kind, ts=ts, model=model)
        if kind == "state":
            if model is None:
                raise EhatrackError(f"{source}: a state-feedback controller needs its design [model] (num, den)")
            kw.update(
                observer_kind=r.get("observer", "kind", str, "custom"),
                disturbance=r.get("observer", "disturbance", bool, False),
                observer_gain=r.get("observer", "gain", list),
                k=r.get("law", "k", list),
                c=r.get("law", "c", list, None) or [0.0] * len(r.get("law", "k", list)),
                k_sw=r.get("law", "k_sw", float, 0.0),
                switching=r.get("law", "switching", str, "none"),
                boundary=r.get("law", "boundary", float, 0.0),
            )
        elif kind == "pid":
            kw.update(
                kp=r.get("pid", "kp", float),
                ki=r.get("pid", "ki", float, 0.0),
                kd=r.get("pid", "kd", float, 0.0),
                alpha=r.get("pid", "alpha", float, 0.0),
            )
        if "feedforward" in d:
            kw.update(
                ff_method=r.get("feedforward", "method", str, "custom"),
                ff_b=r.get("feedforward", "b", list),
                ff_a=r.get("feedforward", "a", list),
                preview=r.get("feedforward", "preview", int, 0),
            )
        if "limits" in d:
            lim = d["limits"]
            if not isinstance(lim, dict):
                raise EhatrackError(f"{source}: [limits] must be a table")
            unknown = set(lim) - set(vars(Limits()))
            if unknown:
                raise EhatrackError(f"{source}: unknown key(s) in [limits]: {', '.join(sorted(unknown))}")
            try:
                kw["limits"] = Limits(**{k: float(v) for k, v in lim.items()})
            except (TypeError, ValueError) as exc:
                if isinstance(exc, EhatrackError):
                    raise EhatrackError(f"{source}: {exc}") from None
                raise EhatrackError(f"{source}: [limits] values must be numbers") from None
        kw["info"] = d.get("info", {}) if isinstance(d.get("info", {}), dict) else {}
        try:
            return cls(**kw)
        except EhatrackError as exc:
            raise EhatrackError(f"{source}: {exc}") from None


class _Reader:
    """Typed access to a nested dict with messages that name the key."""

    def __init__(self, d, source):
        if not isinstance(d, dict):
            raise EhatrackError(f"{source}: a controller spec must be a table/object")
        self.d, self.source = d, source

    _MISSING = object()

    def get(self, table, key, typ, default=_MISSING):
        tab = self.d.get(table)
        if tab is None or key not in tab:
            if default is not _Reader._MISSING:
                return default
            raise EhatrackError(f"{self.source}: missing key {table}.{key}")
        if not isinstance(tab, dict):
            raise EhatrackError(f"{self.source}: [{table}] must be a table")
        val = tab[key]
        if typ is float:
            if isinstance(val, bool) or not isinstance(val, (int, float)):
                raise EhatrackError(f"{self.source}: {table}.{key} must be a number, got {val!r}")
            return float(val)
        if typ is int:
            if isinstance(val, bool) or not isinstance(val, int):
                raise EhatrackError(f"{self.source}: {table}.{key} must be an integer, got {val!r}")
            return val
        if typ is list:
            if (
                not isinstance(val, list)
                or not val
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in val)
            ):
                raise EhatrackError(f"{self.source}: {table}.{key} must be a non-empty list of numbers")
            return [float(x) for x in val]
        if not isinstance(val, typ):
            raise EhatrackError(f"{self.source}: {table}.{key} must be a {typ.__name__}, got {val!r}")
        return val
