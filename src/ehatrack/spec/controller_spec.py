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
    [compensation] deadband, deadband_width (V), friction (V), speed_width (mm/s):
                  valve overlap and friction offsets added to the law's command (optional)
    [ilc]         gain, cutoff_hz, trials: iterative learning on the feedforward (optional)
    [schedule]    hold_gain, hold_k, settle_s, blend_s, threshold: hold gains by the reference (optional)
    [valve]       edge, edge_max, ramp, tail, rate_edge, rate_gain, margin, trials: the valve's
                  inverse, learned on line (optional)
    [limits]      u_min, u_max (V), du_max (V/sample, 0 = off),
                  y_min, y_max (mm, optional stroke guard), u_fault (V)
    [info]        free-form design notes (not used at run time)
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.fileformat import read_header
from ehatrack.jsonutil import to_plain
from ehatrack.model.discrete import DiscreteModel
from ehatrack.spec import vocabulary
from ehatrack.spec.dynamics import check_dynamics
from ehatrack.spec.schema import LIMITS_TABLE, SPEC_SCHEMA, SPEC_TABLES_BY_KIND

__all__ = ["ControllerSpec", "Limits", "Compensation", "Learning", "Schedule", "Valve"]


def _check(table: str, key: str, value):
    """``value`` checked against the file schema's declaration of ``table.key``."""
    if isinstance(value, np.generic):
        value = value.item()  # numpy scalars from design code count as the Python numbers they hold
    return SPEC_SCHEMA.table(table).by_name[key].check(value, f"{table}.{key}")


@dataclass(frozen=True)
class Limits:
    """Command limits and stroke guard applied by the runtime's safety block.

    The admissible ranges are those of the spec file's ``[limits]`` table
    (:data:`ehatrack.spec.schema.LIMITS_TABLE`).

    Attributes
    ----------
    u_min, u_max : float
        Command range, V (within +-10 V, the valve command).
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
        for f in LIMITS_TABLE.fields:
            object.__setattr__(self, f.name, _check("limits", f.name, getattr(self, f.name)))
        if not self.u_min < self.u_max:
            raise EhatrackError(f"limits: u_min ({self.u_min:g} V) must be below u_max ({self.u_max:g} V)")
        if not self.u_min <= self.u_fault <= self.u_max:
            raise EhatrackError(
                f"limits.u_fault ({self.u_fault:g} V) must lie within [u_min, u_max] = "
                f"[{self.u_min:g}, {self.u_max:g}] V"
            )
        if self.y_min is not None and self.y_max is not None and not self.y_min < self.y_max:
            raise EhatrackError(f"limits: y_min ({self.y_min:g} mm) must be below y_max ({self.y_max:g} mm)")

    def to_dict(self) -> dict:
        """The ``[limits]`` table (sides of the stroke guard that are off are left out)."""
        return {f.name: getattr(self, f.name) for f in LIMITS_TABLE.fields if getattr(self, f.name) is not None}


@dataclass(frozen=True)
class Compensation:
    """Valve overlap and Coulomb friction compensation (``eha/control/compensation.h``).

    The runtime adds ``deadband sat(u_nom / deadband_width) + friction sat(dr / (speed_width Ts))``
    to the law's command, where ``u_nom`` is the noise-free command the design model asks for
    (feedforward, desired state and disturbance estimate; no feedback on the estimation error)
    and ``dr`` the previewed reference step; the observer is handed the command without it.

    Attributes
    ----------
    deadband : float
        Overlap half-width to bridge, V (0: off).
    deadband_width : float
        Ramp width of ``u_nom``, V: the offset turns over ``|u_nom| < deadband_width``.
    friction : float
        Coulomb friction offset, V (0: off).
    speed_width : float
        Reference speed at which the friction offset is complete, mm/s.
    """

    deadband: float = 0.0
    deadband_width: float = 0.05
    friction: float = 0.0
    speed_width: float = 1.0

    def __post_init__(self):
        for f in SPEC_SCHEMA.table("compensation").fields:
            object.__setattr__(self, f.name, _check("compensation", f.name, getattr(self, f.name)))

    @property
    def active(self) -> bool:
        """True if it adds anything."""
        return self.deadband > 0 or self.friction > 0

    def to_dict(self) -> dict:
        """The ``[compensation]`` table."""
        return {f.name: getattr(self, f.name) for f in SPEC_SCHEMA.table("compensation").fields}


@dataclass(frozen=True)
class Learning:
    """Iterative learning control on the feedforward (``eha/control/ilc.h``).

    Between trials of a repeated trajectory the runtime learns
    ``dv <- Q[dv + gain L e]`` with ``L`` the spec's feedforward filter (with its preview as
    lead) and ``Q`` a zero-phase first-order low-pass with corner ``cutoff_hz``.

    Attributes
    ----------
    gain : float
        Learning gain in [0, 2); 0: no learning.
    cutoff_hz : float
        Corner of Q, Hz (0: no filter); below the Nyquist frequency.
    trials : int
        Learning trials a simulation or campaign runs before the run it measures.
    """

    gain: float = 0.0
    cutoff_hz: float = 0.0
    trials: int = 0

    def __post_init__(self):
        for f in SPEC_SCHEMA.table("ilc").fields:
            object.__setattr__(self, f.name, _check("ilc", f.name, getattr(self, f.name)))
        if self.gain == 0 and (self.cutoff_hz or self.trials):
            raise EhatrackError("ilc.cutoff_hz and ilc.trials have no effect with ilc.gain = 0")

    def pole(self, ts: float) -> float:
        """Pole ``exp(-2 pi cutoff Ts)`` of each pass of Q (0 without a filter)."""
        return float(np.exp(-2.0 * np.pi * self.cutoff_hz * ts)) if self.cutoff_hz > 0 else 0.0

    def to_dict(self) -> dict:
        """The ``[ilc]`` table."""
        return {f.name: getattr(self, f.name) for f in SPEC_SCHEMA.table("ilc").fields}


@dataclass(frozen=True)
class Schedule:
    """Reference-scheduled gains (``eha/control/schedule.h``): a second design for the holds.

    While the previewed reference moves, and ``settle_s`` after it stops, the runtime uses the
    spec's own observer gain and state gain (the move design); then it blends them linearly
    over ``blend_s`` into ``hold_gain`` and ``hold_k``.  The feedforward and the desired state
    are the move design's throughout (the law in its error form ``u = v - K_m x_d - K(x - x_d)``).

    Attributes
    ----------
    hold_gain : tuple of float
        Innovation gain of the hold design (the size of ``observer.gain``).
    hold_k : tuple of float
        State gain of the hold design (model order entries), V.
    settle_s, blend_s : float
        Seconds of move gains after a move, and of the blend, s.
    threshold : float
        Previewed reference step that counts as motion, mm per sample.
    """

    hold_gain: tuple = ()
    hold_k: tuple = ()
    settle_s: float = 0.3
    blend_s: float = 0.5
    threshold: float = 1e-9

    def __post_init__(self):
        for name in ("hold_gain", "hold_k"):
            v = getattr(self, name)
            try:
                v = tuple(float(x) for x in np.asarray(v, dtype=float).ravel())
            except (TypeError, ValueError):
                raise EhatrackError(f"schedule.{name} must be a list of numbers") from None
            object.__setattr__(self, name, v)
        if self.active:
            for f in SPEC_SCHEMA.table("schedule").fields:
                object.__setattr__(self, f.name, _check("schedule", f.name, getattr(self, f.name)))

    @property
    def active(self) -> bool:
        """True if the spec has a hold design."""
        return bool(self.hold_gain or self.hold_k)

    def samples(self, ts: float, lead: int = 0) -> tuple[int, int]:
        """``(settle, ramp)`` in samples at ``ts``; the settle counts from a preview ``lead`` samples early."""
        return round(self.settle_s / ts) + int(lead), max(1, round(self.blend_s / ts))

    def to_dict(self) -> dict:
        """The ``[schedule]`` table."""
        out = {}
        for f in SPEC_SCHEMA.table("schedule").fields:
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out


@dataclass(frozen=True)
class Valve:
    """The valve's inverse, learned on line (``eha/control/valve.h``).

    The runtime adds an offset that moves, by the previewed reference's direction, to the
    learned overlap edge on the side the spool must be on (the direction of a move, the learned
    hold side in a hold), crossing the dead band over ``ramp`` samples, scales the command by a
    learned flow gain per direction, and hands the observer the opening past the edge.  What it
    learns is kept across the runs of one controller (a rig that repeats its task).

    Attributes
    ----------
    edge : float
        Initial guess of the overlap half-width, V (0: start from none).
    edge_max : float
        Largest overlap the learning reaches, V.
    ramp : int
        Samples of the crossing; the feedforward previews as many samples more, so the ramp
        ends as the reference starts.
    tail : int
        Time constant of the tail means read at the end of each phase, samples.
    rate_edge, rate_gain : float
        Learning rates in [0, 1] (0: fixed).
    margin : float
        Bias of the learned overlap towards less, V.
    trials : int
        Repetitions a simulation or campaign runs to learn before the run it measures.
    """

    edge: float = 0.0
    edge_max: float = 1.0
    ramp: int = 1
    tail: int = 20
    rate_edge: float = 0.5
    rate_gain: float = 0.5
    margin: float = 0.01
    trials: int = 0
    active: bool = False

    def __post_init__(self):
        for f in SPEC_SCHEMA.table("valve").fields:
            object.__setattr__(self, f.name, _check("valve", f.name, getattr(self, f.name)))
        if self.edge > self.edge_max:
            raise EhatrackError(f"valve.edge = {self.edge:g} V exceeds valve.edge_max = {self.edge_max:g} V")

    def to_dict(self) -> dict:
        """The ``[valve]`` table."""
        return {f.name: getattr(self, f.name) for f in SPEC_SCHEMA.table("valve").fields}


#: ControllerSpec attribute -> (table, key) of the file.
_FILE_KEYS = {
    "name": ("controller", "name"),
    "kind": ("controller", "kind"),
    "ts": ("controller", "ts"),
    "observer_kind": ("observer", "kind"),
    "disturbance": ("observer", "disturbance"),
    "k_sw": ("law", "k_sw"),
    "switching": ("law", "switching"),
    "boundary": ("law", "boundary"),
    "ff_method": ("feedforward", "method"),
    "preview": ("feedforward", "preview"),
    "kp": ("pid", "kp"),
    "ki": ("pid", "ki"),
    "kd": ("pid", "kd"),
    "alpha": ("pid", "alpha"),
}
_FILE_ARRAYS = {
    "observer_gain": ("observer", "gain"),
    "k": ("law", "k"),
    "c": ("law", "c"),
    "ff_b": ("feedforward", "b"),
    "ff_a": ("feedforward", "a"),
}


@dataclass(frozen=True)
class ControllerSpec:
    """A complete controller in plain numbers.

    Build one with :func:`ehatrack.design.design`, :meth:`ControllerSpec.pid`,
    or load one with :func:`ehatrack.spec.load_spec`.  Every construction is
    checked against the file schema (types, units, ranges,
    :data:`ehatrack.spec.schema.SPEC_SCHEMA`), for consistency (lengths,
    orders within the runtime's limits) and for the dynamic rules of
    :mod:`ehatrack.spec.dynamics` (stable loop on its own model, stable
    observer and feedforward filter).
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
    compensation: Compensation = field(default_factory=Compensation)
    ilc: Learning = field(default_factory=Learning)
    schedule: Schedule = field(default_factory=Schedule)
    valve: Valve = field(default_factory=Valve)
    limits: Limits = field(default_factory=Limits)
    info: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        for name in _FILE_ARRAYS:
            try:
                arr = np.array(getattr(self, name), dtype=float).ravel()
            except (TypeError, ValueError):
                table, key = _FILE_ARRAYS[name]
                raise EhatrackError(f"{table}.{key} must be a list of numbers") from None
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        self.validate()

    # --- checks -----------------------------------------------------------
    def validate(self) -> None:
        """Raise :class:`EhatrackError` for a spec that breaks the schema, is inconsistent or unstable."""
        for name, (table, key) in _FILE_KEYS.items():
            if (self.kind != "pid" and table == "pid") or (self.kind == "pid" and table in ("observer", "law")):
                continue
            object.__setattr__(self, name, _check(table, key, getattr(self, name)))
        if not isinstance(self.limits, Limits):
            raise EhatrackError("limits must be a Limits")
        if not isinstance(self.compensation, Compensation) or not isinstance(self.ilc, Learning):
            raise EhatrackError("compensation must be a Compensation and ilc a Learning")
        if self.kind == "pid" and (self.compensation.active or self.ilc.gain):
            raise EhatrackError(
                "[compensation] and [ilc] act on the state-feedback chain (kind = 'state'); a PID spec has neither"
            )
        self._validate_extended()
        if self.ilc.cutoff_hz >= 0.5 / self.ts:
            raise EhatrackError(
                f"ilc.cutoff_hz = {self.ilc.cutoff_hz:g} Hz must lie below the Nyquist frequency {0.5 / self.ts:g} Hz"
            )
        if self.model is not None and not isinstance(self.model, DiscreteModel):
            raise EhatrackError("model must be a DiscreteModel")
        if self.model is not None and abs(self.model.ts - self.ts) > 1e-12 * max(1.0, self.ts):
            raise EhatrackError(f"the model's sample time {self.model.ts} s differs from controller.ts {self.ts} s")
        _check("feedforward", "b", self.ff_b.tolist())
        _check("feedforward", "a", self.ff_a.tolist())
        if self.ff_a[0] == 0:
            raise EhatrackError("feedforward.a[0] must be non-zero")
        if abs(np.sum(self.ff_a)) < 1e-12 * abs(self.ff_a[0]):
            raise EhatrackError("feedforward.a: the filter has a pole at z = 1 (a(1) = 0): it has no steady state")
        if self.model is not None:
            if self.model.order > vocabulary.MAX_ORDER:
                raise EhatrackError(
                    f"model: order {self.model.order} exceeds the runtime's limit {vocabulary.MAX_ORDER}"
                )
            try:
                self.model.equilibrium()
            except EhatrackError as exc:
                raise EhatrackError(f"model: {exc}") from None
        if self.kind == "state":
            self._validate_state()
            if self.kp or self.ki or self.kd or self.alpha:
                raise EhatrackError("PID gains are for kind = 'pid'; a state-feedback spec has none")
        else:
            for name in ("observer_gain", "k", "c"):
                if getattr(self, name).size:
                    table, key = _FILE_ARRAYS[name]
                    raise EhatrackError(f"{table}.{key} is for kind = 'state'; a PID spec has none")
            if self.disturbance or self.k_sw or self.switching != "none" or self.boundary:
                raise EhatrackError("a PID spec has no observer or switching law (kind = 'state' has)")
        check_dynamics(self)

    def _validate_extended(self) -> None:
        """[schedule] and [valve]: the scheduled chain of the state kind, without switching."""
        if not isinstance(self.schedule, Schedule) or not isinstance(self.valve, Valve):
            raise EhatrackError("schedule must be a Schedule and valve a Valve")
        sch, valve = self.schedule.active, self.valve.active
        if not (sch or valve):
            return
        what = "[schedule]" if sch else "[valve]"
        if self.kind != "state":
            raise EhatrackError(f"{what} acts on the state-feedback chain (kind = 'state'); a PID spec has none")
        if self.switching != "none":
            raise EhatrackError(f"{what} needs law.switching = 'none' (the scheduled law does not switch)")
        if valve and self.compensation.active:
            raise EhatrackError("[valve] and [compensation] both compensate the valve's overlap: keep one")
        if valve and self.valve.ramp > self.preview:
            raise EhatrackError(
                f"valve.ramp = {self.valve.ramp} samples needs a feedforward preview of at least as many "
                f"(feedforward.preview = {self.preview}): the ramp crosses the dead band before the reference moves"
            )
        if sch:
            if len(self.schedule.hold_gain) != self.observer_gain.size:
                raise EhatrackError(
                    f"schedule.hold_gain has {len(self.schedule.hold_gain)} entries; observer.gain has "
                    f"{self.observer_gain.size}"
                )
            if len(self.schedule.hold_k) != self.k.size:
                raise EhatrackError(f"schedule.hold_k has {len(self.schedule.hold_k)} entries; law.k has {self.k.size}")

    @property
    def learning_trials(self) -> int:
        """Repetitions a simulation or campaign runs to learn before the run it measures."""
        return max(self.ilc.trials if self.ilc.gain else 0, self.valve.trials if self.valve.active else 0)

    def _validate_state(self) -> None:
        if self.model is None:
            raise EhatrackError("a state-feedback controller needs its design [model]")
        n = self.model.order
        if self.disturbance and n + 1 > vocabulary.MAX_ORDER:
            raise EhatrackError(
                f"model order {n} plus a disturbance state exceeds the runtime's limit {vocabulary.MAX_ORDER}"
            )
        for name in ("observer_gain", "k", "c"):
            table, key = _FILE_ARRAYS[name]
            _check(table, key, getattr(self, name).tolist())
        no = n + 1 if self.disturbance else n
        if self.observer_gain.size != no:
            raise EhatrackError(
                f"observer.gain has {self.observer_gain.size} entries; it needs {no} "
                f"(model order {n}{' + disturbance state' if self.disturbance else ''})"
            )
        for name, arr in (("law.k", self.k), ("law.c", self.c)):
            if arr.size != n:
                raise EhatrackError(f"{name} has {arr.size} entries; the model order is {n}")
        if self.switching == "none" and self.k_sw != 0:
            raise EhatrackError(f"law.k_sw = {self.k_sw:g} V has no effect with switching = 'none'")
        if self.switching in ("sign", "boundary", "power") and not np.any(self.c):
            raise EhatrackError(f"law.c is zero: switching = '{self.switching}' needs a sliding surface")
        if self.switching == "boundary" and not self.boundary > 0:
            raise EhatrackError("law.boundary (the layer width) must be > 0 for switching = 'boundary'")
        if self.switching == "power" and not 0 < self.boundary < 1:
            raise EhatrackError(
                f"law.boundary (the power-rate exponent) must lie in (0, 1) for switching = 'power', "
                f"got {self.boundary:g}"
            )
        if self.switching in ("none", "sign") and self.boundary != 0:
            raise EhatrackError(
                f"law.boundary = {self.boundary:g} has no effect with switching = '{self.switching}' "
                "(it is the layer width for 'boundary' and the exponent for 'power')"
            )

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

    def to_iosys(self, name: str | None = None):
        """The controller as a discrete python-control ``nlsys`` (switching and limits kept).

        Inputs ``y`` and ``r_ahead`` (``r(k + preview)``), outputs ``u``, ``v``, ``s``, ``r``; see
        :func:`ehatrack.spec.iosys.controller_iosys` (and there the feedforward as a transfer
        function, the closed loop as a state space or an interconnection).
        """
        from ehatrack.spec.iosys import controller_iosys

        return controller_iosys(self, name)

    # --- serialisation --------------------------------------------------------
    def to_dict(self) -> dict:
        """Nested plain-Python dictionary (the file layout of :data:`~ehatrack.spec.schema.SPEC_SCHEMA`)."""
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
        if self.compensation.active:
            d["compensation"] = self.compensation.to_dict()
        if self.ilc.gain:
            d["ilc"] = self.ilc.to_dict()
        if self.schedule.active:
            d["schedule"] = self.schedule.to_dict()
        if self.valve.active:
            d["valve"] = self.valve.to_dict()
        d["limits"] = self.limits.to_dict()
        if self.info:
            d["info"] = to_plain(self.info, nonfinite="keep")
        return d

    @classmethod
    def from_dict(cls, d: dict, source: str = "spec") -> ControllerSpec:
        """Inverse of :meth:`to_dict`, checked against the file schema.

        Unknown tables and keys, tables the controller kind does not use,
        wrong types, values out of range and unstable dynamics are errors
        that name the key (``"<source>: law.switching must be one of ..."``).
        A ``format``/``version`` header (:mod:`ehatrack.fileformat`) is checked and set aside.
        """
        _, d = read_header(d, "spec", source, hint=" (from `ehatrack design`)")
        v = SPEC_SCHEMA.read(d, source)
        kind = v["controller"]["kind"]
        extra = [t for t in v if t not in SPEC_TABLES_BY_KIND[kind]]
        if extra:
            other = "pid" if kind == "state" else "state"
            raise EhatrackError(
                f"{source}: [{extra[0]}] is not used by a controller of kind = '{kind}' "
                f"(it belongs to kind = '{other}'); remove it or fix controller.kind"
            )

        def get(table, key):
            return SPEC_SCHEMA.table(table).value(v.get(table, {}), key)

        ts = v["controller"]["ts"]
        try:
            model = None
            if "model" in v:
                model = DiscreteModel(v["model"]["num"], v["model"]["den"], ts)
            kw: dict = dict(name=get("controller", "name"), kind=kind, ts=ts, model=model)
            if kind == "state":
                if model is None:
                    raise EhatrackError("a state-feedback controller needs its design [model] (num, den)")
                for table in ("observer", "law"):
                    if table not in v:
                        raise EhatrackError(f"a state-feedback controller needs its [{table}] table")
                k = v["law"]["k"]
                kw.update(
                    observer_kind=get("observer", "kind"),
                    disturbance=get("observer", "disturbance"),
                    observer_gain=v["observer"]["gain"],
                    k=k,
                    c=get("law", "c") if "c" in v["law"] else [0.0] * len(k),
                    k_sw=get("law", "k_sw"),
                    switching=get("law", "switching"),
                    boundary=get("law", "boundary"),
                )
            else:
                if "pid" not in v:
                    raise EhatrackError(
                        "missing key pid.kp (kind = 'pid' needs a [pid] table: kp; ki, kd, alpha optional)"
                    )
                kw.update(kp=get("pid", "kp"), ki=get("pid", "ki"), kd=get("pid", "kd"), alpha=get("pid", "alpha"))
            if "feedforward" in v:
                kw.update(
                    ff_method=get("feedforward", "method"),
                    ff_b=v["feedforward"]["b"],
                    ff_a=v["feedforward"]["a"],
                    preview=get("feedforward", "preview"),
                )
            if "limits" in v:
                kw["limits"] = Limits(**v["limits"])
            if "compensation" in v:
                kw["compensation"] = Compensation(**v["compensation"])
            if "ilc" in v:
                kw["ilc"] = Learning(**v["ilc"])
            if "schedule" in v:
                kw["schedule"] = Schedule(**v["schedule"])
            if "valve" in v:
                kw["valve"] = Valve(**v["valve"], active=True)
            kw["info"] = v.get("info", {})
            return cls(**kw)
        except EhatrackError as exc:
            raise EhatrackError(f"{source}: {exc}") from None
