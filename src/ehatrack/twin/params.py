"""Parameters of the nonlinear twin: a TOML file with units, validated on load.

The file has one table per part of the bench and every key carries its unit
in its name (``supply_bar``, ``bore_mm``, ``mass_kg`` ...).  :class:`TwinParams`
holds the values in those file units; :meth:`TwinParams.to_c` converts them to
the SI struct of ``csrc/include/eha/plant/twin.h``.  The shipped default
(``ehatrack/data/twin_default.toml``) is the paper's bench (63/30/300 mm
cylinder, 80 bar, 5 ms sampling) with the valve dynamics and delay
calibrated against eq. (10) by ``ehatrack twin calibrate``.
"""

from __future__ import annotations

import ctypes
import math
import tomllib
from dataclasses import asdict, dataclass, fields, replace
from importlib import resources
from pathlib import Path

import tomli_w

from ehatrack.errors import EhatrackError
from ehatrack.fileformat import header, read_header
from ehatrack.readfile import read_text
from ehatrack.schema import REQUIRED, Field, Schema, Table, key_text, nearest, show

__all__ = [
    "TwinParams",
    "CTwinParams",
    "load_params",
    "save_params",
    "default_params",
    "params_from_dict",
    "SCHEMA",
    "TWIN_SCHEMA",
]


@dataclass(frozen=True)
class _Key:
    section: str
    unit: str  # as printed in messages
    to_si: float  # factor from file unit to SI
    c_field: str
    kind: str = "nonneg"  # "pos", "nonneg", "any", "int"
    doc: str = ""
    lo: float | None = None  # plausible range of a real bench, file units
    hi: float | None = None
    reason: str = ""  # why, for the message


#: Every key of the file: name -> (table, unit, SI factor, C field, constraint).
SCHEMA: dict[str, _Key] = {
    # DAQ timing
    "sample_time_s": _Key(
        "timing", "s", 1.0, "ts", "pos", "sample time Ts", lo=1e-05, hi=1.0, reason="DAQ rates of 1 Hz to 100 kHz"
    ),
    "delay_s": _Key(
        "timing",
        "s",
        1.0,
        "tau_d",
        "nonneg",
        "delay from the sample instant to the command reaching the valve",
        lo=0.0,
        hi=1.0,
        reason="at most one sample (checked against sample_time_s)",
    ),
    "substeps": _Key(
        "timing",
        "-",
        1.0,
        "n_sub",
        "int",
        "ROS2 sub-steps per sample",
        lo=1,
        hi=1000,
        reason="the C twin's EHA_TWIN_MAX_SUB",
    ),
    # valve
    "natural_frequency_rad_s": _Key(
        "valve",
        "rad/s",
        1.0,
        "w_v",
        "pos",
        "spool natural frequency",
        lo=10.0,
        hi=10000.0,
        reason="spool bandwidths of real valves lie between about 2 Hz and 1.5 kHz",
    ),
    "damping": _Key(
        "valve",
        "-",
        1.0,
        "zeta_v",
        "pos",
        "spool damping ratio",
        lo=0.05,
        hi=5.0,
        reason="a spool is neither undamped nor a brake",
    ),
    "overlap": _Key(
        "valve",
        "fraction of spool stroke",
        1.0,
        "overlap",
        "nonneg",
        "overlap dead band",
        lo=0.0,
        hi=0.5,
        reason="a valve whose dead band is more than half its stroke does not control",
    ),
    "rated_flow_l_min": _Key(
        "valve",
        "L/min",
        1e-3 / 60.0,
        "q_n",
        "pos",
        "rated flow per control edge at rated_drop_bar",
        lo=0.1,
        hi=2000.0,
        reason="from small servo valves to large proportional valves",
    ),
    "rated_drop_bar": _Key(
        "valve",
        "bar",
        1e5,
        "dp_n",
        "pos",
        "pressure drop of the rating, per edge",
        lo=1.0,
        hi=100.0,
        reason="valves are rated at 5 or 35 bar per edge",
    ),
    "laminar_transition_bar": _Key(
        "valve",
        "bar",
        1e5,
        "dp_tr",
        "pos",
        "below this drop the orifice flow turns linear",
        lo=0.01,
        hi=20.0,
        reason="the laminar core of an orifice spans a few bar",
    ),
    "null_leakage_m3_s_pa": _Key(
        "valve",
        "m^3/(s Pa)",
        1.0,
        "g_v",
        "nonneg",
        "laminar leakage of each edge at null",
        lo=0.0,
        hi=1e-10,
        reason="1e-10 already leaks 60 L/min at 100 bar",
    ),
    # supply
    "supply_bar": _Key(
        "supply",
        "bar",
        1e5,
        "p_s",
        "pos",
        "supply pressure (absolute)",
        lo=2.0,
        hi=700.0,
        reason="industrial hydraulics runs at up to about 700 bar",
    ),
    "tank_bar": _Key(
        "supply",
        "bar",
        1e5,
        "p_t",
        "nonneg",
        "tank pressure (absolute)",
        lo=0.5,
        hi=20.0,
        reason="absolute: a tank is at least near atmospheric and holds little back pressure",
    ),
    # cylinder
    "bore_mm": _Key(
        "cylinder",
        "mm",
        1e-3,
        "",
        "pos",
        "piston diameter",
        lo=5.0,
        hi=1000.0,
        reason="cylinders from 5 mm to 1 m bore",
    ),
    "rod_mm": _Key(
        "cylinder", "mm", 1e-3, "", "pos", "rod diameter", lo=2.0, hi=900.0, reason="rods from 2 mm to 900 mm"
    ),
    "stroke_mm": _Key(
        "cylinder", "mm", 1e-3, "stroke", "pos", "stroke L", lo=1.0, hi=10000.0, reason="strokes from 1 mm to 10 m"
    ),
    "dead_volume_a_cm3": _Key(
        "cylinder",
        "cm^3",
        1e-6,
        "v0_a",
        "pos",
        "piston-side volume at x = 0 incl. line",
        lo=0.1,
        hi=100000.0,
        reason="at least the ports and a short line, at most 100 L",
    ),
    "dead_volume_b_cm3": _Key(
        "cylinder",
        "cm^3",
        1e-6,
        "v0_b",
        "pos",
        "rod-side volume at x = L incl. line",
        lo=0.1,
        hi=100000.0,
        reason="at least the ports and a short line, at most 100 L",
    ),
    "bulk_modulus_mpa": _Key(
        "cylinder",
        "MPa",
        1e6,
        "beta",
        "pos",
        "effective bulk modulus",
        lo=50.0,
        hi=2500.0,
        reason="mineral oil is about 1400-1800 MPa; hoses and air bring the effective value down to some hundreds",
    ),
    "internal_leakage_m3_s_pa": _Key(
        "cylinder",
        "m^3/(s Pa)",
        1.0,
        "c_in",
        "nonneg",
        "across the piston",
        lo=0.0,
        hi=1e-10,
        reason="1e-10 already leaks 60 L/min across the piston at 100 bar",
    ),
    "external_leakage_m3_s_pa": _Key(
        "cylinder",
        "m^3/(s Pa)",
        1.0,
        "c_ex",
        "nonneg",
        "each chamber to drain",
        lo=0.0,
        hi=1e-10,
        reason="1e-10 already leaks 60 L/min at 100 bar",
    ),
    # load and friction
    "mass_kg": _Key(
        "load", "kg", 1.0, "mass", "pos", "moving mass", lo=0.01, hi=100000.0, reason="from a bare rod to a 100 t press"
    ),
    "coulomb_n": _Key(
        "load", "N", 1.0, "f_c", "nonneg", "Coulomb friction", lo=0.0, hi=1000000.0, reason="at most 1 MN"
    ),
    "static_n": _Key(
        "load",
        "N",
        1.0,
        "f_s",
        "nonneg",
        "static friction (Stribeck peak)",
        lo=0.0,
        hi=1000000.0,
        reason="at most 1 MN",
    ),
    "stribeck_mm_s": _Key(
        "load",
        "mm/s",
        1e-3,
        "v_s",
        "pos",
        "Stribeck velocity",
        lo=0.01,
        hi=1000.0,
        reason="the Stribeck effect lives at low speeds",
    ),
    "smooth_sign_mm_s": _Key(
        "load",
        "mm/s",
        1e-3,
        "v_eps",
        "pos",
        "width of tanh(v/v_eps) for sign(v)",
        lo=1e-05,
        hi=10.0,
        reason="a smooth sign much wider than 10 mm/s is no longer Coulomb friction",
    ),
    "viscous_n_s_m": _Key(
        "load", "N s/m", 1.0, "b_v", "nonneg", "viscous friction", lo=0.0, hi=10000000.0, reason="at most 10 MN s/m"
    ),
    "force_n": _Key(
        "load",
        "N",
        1.0,
        "f_load",
        "any",
        "external load opposing extension",
        lo=-10000000.0,
        hi=10000000.0,
        reason="at most 10 MN (checked against the cylinder's force)",
    ),
    "endstop_stiffness_n_m": _Key(
        "load", "N/m", 1.0, "k_es", "pos", "end-stop spring", lo=1000.0, hi=100000000000.0, reason="end stops are stiff"
    ),
    "endstop_damping_n_s_m": _Key(
        "load", "N s/m", 1.0, "c_es", "nonneg", "end-stop damper", lo=0.0, hi=100000000.0, reason="at most 100 MN s/m"
    ),
    # sensor
    "noise_mm": _Key(
        "sensor",
        "mm rms",
        1.0,
        "noise_std",
        "nonneg",
        "sensor noise",
        lo=0.0,
        hi=10.0,
        reason="position sensors are better than 10 mm rms",
    ),
    "quantisation_mm": _Key(
        "sensor",
        "mm",
        1.0,
        "quant",
        "nonneg",
        "quantisation step (0: none)",
        lo=0.0,
        hi=10.0,
        reason="position sensors resolve better than 10 mm",
    ),
    "seed": _Key("sensor", "-", 1.0, "seed", "int", "noise seed", lo=0, hi=18446744073709551615, reason="64 bits"),
}

_SECTIONS = ("timing", "valve", "supply", "cylinder", "load", "sensor")
#: A parameter file is about 2 kB; anything much larger is not one.
_MAX_FILE_BYTES = 1 << 20
_SECTION_DOCS = {
    "timing": "DAQ sample time, delay, integration sub-steps",
    "valve": "proportional valve: spool dynamics, overlap, rating, leakage",
    "supply": "supply and tank pressures (absolute)",
    "cylinder": "single-rod cylinder: geometry, dead volumes, oil, leakage",
    "load": "moving mass, friction, external load, end stops",
    "sensor": "position sensor noise and quantisation",
}


def _field(name: str, key: _Key) -> Field:
    return Field(
        name,
        "int" if key.kind == "int" else "float",
        key.unit,
        key.doc,
        REQUIRED,
        key.lo,
        key.hi,
        lo_open=key.kind == "pos" and key.lo == 0,
        reason=key.reason,
    )


#: The twin parameter file format (``ehatrack schema twin``): every key required, plausible ranges.
TWIN_SCHEMA = Schema(
    "twin parameters",
    tuple(
        Table(
            sec,
            tuple(_field(n, k) for n, k in SCHEMA.items() if k.section == sec),
            _SECTION_DOCS[sec],
            required=True,
            style="bracket",
        )
        for sec in _SECTIONS
    ),
    doc="The nonlinear twin's bench (TOML, units in every key name, pressures absolute). Every key is required; "
    "each must lie in the range a real bench can have, and the parameters must agree with each other "
    "(rod thinner than bore, supply above tank, delay within a sample, friction and load below the "
    "cylinder's force).",
)
_FIELDS = {f.name: f for t in TWIN_SCHEMA.tables for f in t.fields}


#: The double fields of ``eha_twin_params_t`` after ts, tau_d and n_sub, in order.
_C_DOUBLES = (
    "w_v",
    "zeta_v",
    "overlap",
    "q_n",
    "dp_n",
    "dp_tr",
    "g_v",
    "p_s",
    "p_t",
    "a_a",
    "a_b",
    "stroke",
    "v0_a",
    "v0_b",
    "beta",
    "c_in",
    "c_ex",
    "mass",
    "f_c",
    "f_s",
    "v_s",
    "v_eps",
    "b_v",
    "f_load",
    "k_es",
    "c_es",
    "noise_std",
    "quant",
)


class CTwinParams(ctypes.Structure):
    """Mirror of ``eha_twin_params_t`` (twin.h), SI units."""

    _fields_ = [
        ("ts", ctypes.c_double),
        ("tau_d", ctypes.c_double),
        ("n_sub", ctypes.c_int),
        *((name, ctypes.c_double) for name in _C_DOUBLES),
        ("seed", ctypes.c_uint64),
    ]


@dataclass(frozen=True)
class TwinParams:
    """Bench parameters in the units of the TOML file (see :data:`SCHEMA`).

    Build one with :func:`default_params`, :func:`load_params` or
    :func:`params_from_dict`; change values with :meth:`replace`.  Every
    construction is validated: missing, negative, non-finite or
    inconsistent values raise :class:`~ehatrack.errors.EhatrackError`
    naming the key.
    """

    sample_time_s: float
    delay_s: float
    substeps: int
    natural_frequency_rad_s: float
    damping: float
    overlap: float
    rated_flow_l_min: float
    rated_drop_bar: float
    laminar_transition_bar: float
    null_leakage_m3_s_pa: float
    supply_bar: float
    tank_bar: float
    bore_mm: float
    rod_mm: float
    stroke_mm: float
    dead_volume_a_cm3: float
    dead_volume_b_cm3: float
    bulk_modulus_mpa: float
    internal_leakage_m3_s_pa: float
    external_leakage_m3_s_pa: float
    mass_kg: float
    coulomb_n: float
    static_n: float
    stribeck_mm_s: float
    smooth_sign_mm_s: float
    viscous_n_s_m: float
    force_n: float
    endstop_stiffness_n_m: float
    endstop_damping_n_s_m: float
    noise_mm: float
    quantisation_mm: float
    seed: int

    def __post_init__(self):
        for f in fields(self):
            key = SCHEMA[f.name]
            value = getattr(self, f.name)
            where = f"[{key.section}] {f.name}"
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise EhatrackError(f"twin parameter {where} must be a number, got {show(value)}")
            if key.kind == "int":
                if not (isinstance(value, int) or value.is_integer()):  # NaN and infinities are not integers
                    raise EhatrackError(f"twin parameter {where} must be an integer, got {show(value)}")
                object.__setattr__(self, f.name, int(value))
                value = int(value)
            else:
                try:
                    object.__setattr__(self, f.name, float(value))
                except OverflowError:
                    raise EhatrackError(
                        f"twin parameter {where} is {show(value)}: beyond the range of a double"
                    ) from None
            if not isinstance(value, int) and not math.isfinite(value):
                raise EhatrackError(f"twin parameter {where} must be finite, got {show(value)}")
            if key.kind == "pos" and not value > 0:
                raise EhatrackError(f"twin parameter {where} must be positive ({key.unit}), got {show(value)}")
            if key.kind in ("nonneg", "int") and value < 0:
                raise EhatrackError(f"twin parameter {where} must not be negative ({key.unit}), got {show(value)}")
        self._check_consistency()
        for f in fields(self):  # then the ranges a real bench can have
            try:
                _FIELDS[f.name].check(getattr(self, f.name), f"[{SCHEMA[f.name].section}] {f.name}")
            except EhatrackError as exc:
                raise EhatrackError(f"twin parameter {str(exc).replace('admissible', 'plausible')}") from None
        self._check_derived()

    def _check_consistency(self):
        def bad(msg):
            raise EhatrackError(f"twin parameters are inconsistent: {msg}")

        if self.rod_mm >= self.bore_mm:
            bad(f"[cylinder] rod_mm ({self.rod_mm}) must be smaller than bore_mm ({self.bore_mm})")
        if self.supply_bar <= self.tank_bar:
            bad(f"[supply] supply_bar ({self.supply_bar}) must exceed tank_bar ({self.tank_bar})")
        if self.delay_s > self.sample_time_s:
            bad(f"[timing] delay_s ({self.delay_s}) must not exceed sample_time_s ({self.sample_time_s})")
        if not 1 <= self.substeps <= 1000:
            bad(f"[timing] substeps must be between 1 and 1000, got {self.substeps}")
        if self.overlap >= 1.0:
            bad(f"[valve] overlap must be below 1 (a fraction of the spool stroke), got {self.overlap}")
        if self.static_n < self.coulomb_n:
            bad(f"[load] static_n ({self.static_n}) must be at least coulomb_n ({self.coulomb_n})")
        if self.seed >= 2**64:
            bad("[sensor] seed must fit in 64 bits")

    def _check_derived(self):
        """Rules on derived quantities (forces, volumes): only once every value is in its range."""

        def bad(msg):
            raise EhatrackError(f"twin parameters are inconsistent: {msg}")

        # forces: the cylinder must be able to move the load against friction
        stall = (self.supply_bar - self.tank_bar) * 1e5 * self.area_b_m2
        for name in ("coulomb_n", "static_n"):
            if getattr(self, name) >= stall:
                bad(
                    f"[load] {name} ({getattr(self, name):g} N) is at least the force the cylinder can make "
                    f"retracting ({stall:.4g} N from supply_bar, tank_bar and the annulus): the piston could not move"
                )
        if abs(self.force_n) + self.static_n >= (self.supply_bar - self.tank_bar) * 1e5 * self.area_a_m2:
            bad(
                f"[load] force_n ({self.force_n:g} N) plus static_n exceeds the cylinder's force "
                f"({(self.supply_bar - self.tank_bar) * 1e5 * self.area_a_m2:.4g} N): the piston could not move"
            )
        if self.dead_volume_a_cm3 * 1e-6 < 1e-3 * self.area_a_m2 * self.stroke_mm * 1e-3:
            bad(
                "[cylinder] dead_volume_a_cm3 is below 0.1 % of the swept volume: real ports and lines hold more "
                "(and the chamber stiffness would be unbounded at the end of the stroke)"
            )
        if self.dead_volume_b_cm3 * 1e-6 < 1e-3 * self.area_b_m2 * self.stroke_mm * 1e-3:
            bad("[cylinder] dead_volume_b_cm3 is below 0.1 % of the swept volume: real ports and lines hold more")

    # --- derived quantities (SI) -----------------------------------------
    @property
    def area_a_m2(self) -> float:
        """Piston area A_A, m^2."""
        return math.pi / 4.0 * (self.bore_mm * 1e-3) ** 2

    @property
    def area_b_m2(self) -> float:
        """Annulus area A_B, m^2."""
        return self.area_a_m2 - math.pi / 4.0 * (self.rod_mm * 1e-3) ** 2

    def hydraulic_frequency(self, y_mm: float) -> float:
        """Undamped hydraulic natural frequency at piston position ``y_mm``, rad/s.

        ``sqrt(beta (A_A^2/V_A + A_B^2/V_B) / m)`` with the chamber volumes at
        ``y_mm`` (Merritt's single-rod formula).
        """
        x = y_mm * 1e-3
        va = self.dead_volume_a_cm3 * 1e-6 + self.area_a_m2 * x
        vb = self.dead_volume_b_cm3 * 1e-6 + self.area_b_m2 * (self.stroke_mm * 1e-3 - x)
        beta = self.bulk_modulus_mpa * 1e6
        return math.sqrt(beta * (self.area_a_m2**2 / va + self.area_b_m2**2 / vb) / self.mass_kg)

    def replace(self, **changes) -> TwinParams:
        """A validated copy with some values changed (file units)."""
        unknown = sorted(set(changes) - set(SCHEMA), key=str)
        if unknown:
            near = nearest(unknown[0], SCHEMA)
            hint = f" (did you mean {near}?)" if near else ""
            raise EhatrackError(f"unknown twin parameter(s): {', '.join(key_text(k) for k in unknown)}{hint}")
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """Nested ``{table: {key: value}}`` as written to TOML."""
        out: dict = {s: {} for s in _SECTIONS}
        for name, value in asdict(self).items():
            out[SCHEMA[name].section][name] = value
        return out

    def to_c(self) -> CTwinParams:
        """The SI struct the C twin takes."""
        c = CTwinParams()
        for name, value in asdict(self).items():
            key = SCHEMA[name]
            if key.c_field:
                setattr(c, key.c_field, value if key.kind == "int" else value * key.to_si)
        c.a_a = self.area_a_m2
        c.a_b = self.area_b_m2
        return c


def params_from_dict(data: dict, source: str = "twin parameters") -> TwinParams:
    """Validate a nested ``{table: {key: value}}`` mapping into :class:`TwinParams`.

    Raises
    ------
    EhatrackError
        Naming the first missing, unknown, misplaced or invalid key.
    """
    if not isinstance(data, dict):
        raise EhatrackError(f"{source}: expected tables {', '.join(_SECTIONS)}")
    flat = {}
    for section, table in data.items():
        if section not in _SECTIONS:
            if section in SCHEMA and not isinstance(table, dict):
                raise EhatrackError(f"{source}: key {section} belongs in [{SCHEMA[section].section}]")
            near = nearest(section, _SECTIONS)
            hint = f"did you mean [{near}]?" if near else f"expected {', '.join(_SECTIONS)}"
            raise EhatrackError(f"{source}: unknown table [{key_text(section)}] ({hint})")
        if not isinstance(table, dict):
            raise EhatrackError(f"{source}: [{section}] must be a table, got {show(table)}")
        for key, value in table.items():
            if key not in SCHEMA:
                near = nearest(key, SCHEMA)
                if near and SCHEMA[near].section != section:
                    hint = f" (did you mean {near}, in [{SCHEMA[near].section}]?)"
                else:
                    hint = f" (did you mean {near}?)" if near else ""
                raise EhatrackError(f"{source}: unknown key [{section}] {key_text(key)}{hint}")
            if SCHEMA[key].section != section:
                raise EhatrackError(f"{source}: key {key} belongs in [{SCHEMA[key].section}], not [{section}]")
            flat[key] = value
    missing = [k for k in SCHEMA if k not in flat]
    if missing:
        k = missing[0]
        raise EhatrackError(
            f"{source}: missing key [{SCHEMA[k].section}] {k} ({SCHEMA[k].unit}: {SCHEMA[k].doc})"
            + (f" and {len(missing) - 1} more" if len(missing) > 1 else "")
        )
    try:
        return TwinParams(**flat)
    except EhatrackError as exc:
        raise EhatrackError(f"{source}: {exc}") from None


def load_params(path) -> TwinParams:
    """Read and validate a twin parameter file (TOML).

    Parameters
    ----------
    path : str or Path
        The file.

    Raises
    ------
    EhatrackError
        If the file is missing, not a regular file (a FIFO, a device), larger
        than 1 MiB, not TOML, or any value is missing or invalid.
    """
    path = Path(path)
    text = read_text(path, "twin parameter", _MAX_FILE_BYTES)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise EhatrackError(f"{path}: not a valid TOML file ({exc})") from None
    _, body = read_header(data, "twin", str(path))
    return params_from_dict(body, str(path))


_HEADER = """\
# ehatrack nonlinear twin parameters.  Units are part of every key name;
# pressures are absolute.  Equations: csrc/include/eha/plant/twin.h.
"""


def save_params(params: TwinParams, path, comment: str = "") -> Path:
    """Write ``params`` as a TOML file (with a comment header) and return the path."""
    path = Path(path)
    head = _HEADER + "".join(f"# {line}\n" for line in comment.splitlines())
    path.write_text(head + "\n" + tomli_w.dumps({**header("twin"), **params.to_dict()}), encoding="utf-8")
    return path


def default_params() -> TwinParams:
    """The shipped, calibrated bench parameters (``data/twin_default.toml``)."""
    ref = resources.files("ehatrack") / "data" / "twin_default.toml"
    with resources.as_file(ref) as p:
        return load_params(p)
