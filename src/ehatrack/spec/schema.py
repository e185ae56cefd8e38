"""The controller spec file format, declared once.

:data:`SPEC_SCHEMA` lists every table and key of a spec file with its type,
unit and admissible range; :meth:`ControllerSpec.from_dict` reads through it,
:func:`~ehatrack.spec.files.save_spec` writes through it, and
``ehatrack schema spec`` prints it.  :data:`LIMITS_TABLE` is shared with the
experiment config's ``[limits]``; :data:`LIMIT_RANGES` holds the ranges that
:class:`~ehatrack.spec.controller_spec.Limits` enforces in code too.
"""

from __future__ import annotations

from ehatrack.schema import REQUIRED, Field, Schema, Table
from ehatrack.spec.vocabulary import (
    CONTROLLER_KINDS,
    FEEDFORWARD_METHODS,
    MAX_FF_COEFS,
    MAX_ORDER,
    MAX_PREVIEW,
    OBSERVER_KINDS,
    SWITCHING_MODES,
)

__all__ = ["SPEC_SCHEMA", "LIMITS_TABLE", "LIMIT_RANGES", "MAX_NAME", "TS_RANGE", "SPEC_TABLES_BY_KIND"]

#: Longest controller name, characters.
MAX_NAME = 64
#: Admissible sample times, s: from 1 us to a minute.
TS_RANGE = (1e-6, 60.0)
_VALVE = "the runtime's valve command is +-10 V"

#: The safety limits, shared by spec files and experiment configs.
LIMITS_TABLE = Table(
    "limits",
    (
        Field("u_min", "float", "V", "lowest command", -10.0, -10.0, 10.0, reason=_VALVE),
        Field("u_max", "float", "V", "highest command", 10.0, -10.0, 10.0, reason=_VALVE),
        Field(
            "du_max",
            "float",
            "V/sample",
            "largest command change per sample (0: no rate limit)",
            0.0,
            0.0,
            20.0,
            reason="20 V per sample already spans the whole command range",
        ),
        Field(
            "y_min", "float", "mm", "stroke guard, lower side (left out: off)", None, -1e4, 1e4, reason="at most 10 m"
        ),
        Field(
            "y_max", "float", "mm", "stroke guard, upper side (left out: off)", None, -1e4, 1e4, reason="at most 10 m"
        ),
        Field("u_fault", "float", "V", "command while faulted (within u_min..u_max)", 0.0, -10.0, 10.0, reason=_VALVE),
    ),
    "safety block: command range, rate limit, stroke guard",
)

#: name -> (lo, hi) of every limit (None: unbounded side), as LIMITS_TABLE declares.
LIMIT_RANGES = {f.name: (f.lo, f.hi) for f in LIMITS_TABLE.fields}

_N = MAX_ORDER
SPEC_SCHEMA = Schema(
    "controller spec",
    (
        Table(
            "controller",
            (
                Field(
                    "name", "str", "", "label in reports and the C symbol", "controller", min_len=1, max_len=MAX_NAME
                ),
                Field("kind", "choice", "", "state feedback or PID", REQUIRED, choices=tuple(CONTROLLER_KINDS)),
                Field(
                    "ts",
                    "float",
                    "s",
                    "sample time",
                    REQUIRED,
                    *TS_RANGE,
                    reason="1 us to 1 min",
                ),
            ),
            "what the controller is",
            required=True,
        ),
        Table(
            "model",
            (
                Field(
                    "num",
                    "floats",
                    "mm/V",
                    "design-model numerator, descending powers of z",
                    REQUIRED,
                    min_len=1,
                    max_len=_N + 1,
                ),
                Field(
                    "den",
                    "floats",
                    "-",
                    "design-model denominator, descending powers of z",
                    REQUIRED,
                    min_len=2,
                    max_len=_N + 1,
                    reason=f"model order 1 to {_N}, the runtime's limit",
                ),
            ),
            "design model (required for kind = 'state'; sets the rest command of a PID)",
        ),
        Table(
            "observer",
            (
                Field("kind", "choice", "", "how the gain was designed", "custom", choices=OBSERVER_KINDS),
                Field(
                    "gain",
                    "floats",
                    "-",
                    "current-estimator innovation gain M (n entries, n + 1 with disturbance)",
                    REQUIRED,
                    min_len=1,
                    max_len=_N,
                ),
                Field("disturbance", "bool", "", "also estimate and cancel a constant input disturbance", False),
            ),
            "estimator of the canonical state (kind = 'state')",
        ),
        Table(
            "law",
            (
                Field("k", "floats", "V", "state gain K (n entries)", REQUIRED, min_len=1, max_len=_N),
                Field(
                    "c",
                    "floats",
                    "-",
                    "sliding surface C (n entries)",
                    None,
                    min_len=1,
                    max_len=_N,
                    default_doc="zeros",
                ),
                Field(
                    "k_sw",
                    "float",
                    "V",
                    "switching gain",
                    0.0,
                    0.0,
                    20.0,
                    reason="20 V already spans the whole command range",
                ),
                Field("switching", "choice", "", "switching function", "none", choices=tuple(SWITCHING_MODES)),
                Field(
                    "boundary",
                    "float",
                    "-",
                    "boundary-layer width (switching = 'boundary') or power-rate exponent in (0, 1) ('power')",
                    0.0,
                    0.0,
                    1e6,
                    reason="a wider layer never switches: use switching = 'none'",
                ),
            ),
            "state-feedback law u = v - K x - k_sw sw(C (x - x_d)) (kind = 'state')",
        ),
        Table(
            "feedforward",
            (
                Field("method", "choice", "", "how the filter was designed", "custom", choices=FEEDFORWARD_METHODS),
                Field(
                    "b",
                    "floats",
                    "-",
                    "filter numerator, powers of z^-1",
                    REQUIRED,
                    min_len=1,
                    max_len=MAX_FF_COEFS,
                    reason="the runtime's EHA_MAX_FF_COEFS",
                ),
                Field(
                    "a",
                    "floats",
                    "-",
                    "filter denominator, powers of z^-1 (stable, a[0] != 0)",
                    REQUIRED,
                    min_len=1,
                    max_len=MAX_FF_COEFS,
                    reason="the runtime's EHA_MAX_FF_COEFS",
                ),
                Field(
                    "preview",
                    "int",
                    "samples",
                    "reference preview the filter needs",
                    0,
                    0,
                    MAX_PREVIEW,
                    reason="the runtime's EHA_MAX_PREVIEW",
                ),
            ),
            "filter b/a fed with r(k + preview) (left out: v = r)",
        ),
        Table(
            "compensation",
            (
                Field(
                    "deadband",
                    "float",
                    "V",
                    "valve overlap half-width the command bridges, d_db sat(u_nom / width) (0: off)",
                    0.0,
                    0.0,
                    5.0,
                    reason="an overlap of more than half the command range does not control",
                ),
                Field(
                    "deadband_width",
                    "float",
                    "V",
                    "ramp width of the nominal command over which the overlap offset turns",
                    0.05,
                    0.0,
                    10.0,
                    lo_open=True,
                    reason=_VALVE,
                ),
                Field(
                    "friction",
                    "float",
                    "V",
                    "Coulomb friction offset f_c sat(reference speed / speed_width) (0: off)",
                    0.0,
                    0.0,
                    5.0,
                    reason="an offset of more than half the command range is not friction",
                ),
                Field(
                    "speed_width",
                    "float",
                    "mm/s",
                    "reference speed at which the friction offset is complete",
                    1.0,
                    0.0,
                    1e5,
                    lo_open=True,
                    reason="at most 100 m/s",
                ),
            ),
            "valve overlap and friction compensation added to the law's command (kind = 'state')",
        ),
        Table(
            "ilc",
            (
                Field(
                    "gain",
                    "float",
                    "-",
                    "learning gain gamma of dv <- Q[dv + gamma L e] (0: no learning)",
                    0.0,
                    0.0,
                    2.0,
                    hi_open=True,
                    reason="gamma >= 2 diverges even on the design model",
                ),
                Field(
                    "cutoff_hz",
                    "float",
                    "Hz",
                    "corner of the zero-phase low-pass Q (0: no filter)",
                    0.0,
                    0.0,
                    1e6,
                ),
                Field(
                    "trials",
                    "int",
                    "-",
                    "learning trials a simulation or campaign runs before the run it measures",
                    0,
                    0,
                    1000,
                    reason="at most 1000 repetitions",
                ),
            ),
            "iterative learning control on the feedforward, for a rig that repeats a trajectory (kind = 'state')",
        ),
        Table(
            "schedule",
            (
                Field(
                    "hold_gain",
                    "floats",
                    "-",
                    "hold design's innovation gain M_h (as many entries as observer.gain)",
                    REQUIRED,
                    min_len=1,
                    max_len=_N,
                ),
                Field(
                    "hold_k", "floats", "V", "hold design's state gain K_h (n entries)", REQUIRED, min_len=1, max_len=_N
                ),
                Field(
                    "settle_s",
                    "float",
                    "s",
                    "move gains this long after the previewed reference stops",
                    0.3,
                    0.0,
                    3600.0,
                    reason="at most an hour",
                ),
                Field(
                    "blend_s",
                    "float",
                    "s",
                    "then the gains blend linearly to the hold design over this time (at least one sample)",
                    0.5,
                    0.0,
                    3600.0,
                    lo_open=True,
                    reason="at most an hour",
                ),
                Field(
                    "threshold",
                    "float",
                    "mm/sample",
                    "previewed reference step that counts as motion",
                    1e-9,
                    0.0,
                    1e3,
                    lo_open=True,
                    reason="at most a metre per sample",
                ),
            ),
            "reference-scheduled gains: the [observer] and [law] design in moves, this one in holds "
            "(kind = 'state', switching = 'none')",
        ),
        Table(
            "valve",
            (
                Field(
                    "edge",
                    "float",
                    "V",
                    "initial guess of the valve overlap half-width (learned on line)",
                    REQUIRED,
                    0.0,
                    5.0,
                    reason="an overlap of more than half the command range does not control",
                ),
                Field(
                    "edge_max",
                    "float",
                    "V",
                    "largest overlap the learning may reach (>= edge)",
                    1.0,
                    0.0,
                    5.0,
                    reason="an overlap of more than half the command range does not control",
                ),
                Field(
                    "ramp",
                    "int",
                    "samples",
                    "samples over which the offset crosses the dead band (the feedforward previews this many more)",
                    1,
                    1,
                    MAX_PREVIEW,
                    reason="the runtime's EHA_MAX_PREVIEW",
                ),
                Field(
                    "tail",
                    "int",
                    "samples",
                    "time constant of the tail means the learning reads at the end of a phase",
                    20,
                    1,
                    10**6,
                ),
                Field("rate_edge", "float", "-", "learning rate of the overlap (0: fixed)", 0.5, 0.0, 1.0),
                Field(
                    "rate_gain", "float", "-", "learning rate of the flow gain per direction (0: fixed)", 0.5, 0.0, 1.0
                ),
                Field(
                    "margin",
                    "float",
                    "V",
                    "bias of the learned overlap towards less (an edge set too far out limit-cycles in holds)",
                    0.01,
                    0.0,
                    1.0,
                ),
                Field(
                    "trials",
                    "int",
                    "-",
                    "repetitions a simulation or campaign runs to learn before the run it measures",
                    0,
                    0,
                    1000,
                    reason="at most 1000 repetitions",
                ),
            ),
            "the valve's inverse, learned on line: overlap, hold side, flow gain per direction "
            "(kind = 'state', switching = 'none')",
        ),
        Table(
            "pid",
            (
                Field("kp", "float", "V/mm", "proportional gain", REQUIRED, -1e6, 1e6),
                Field("ki", "float", "V/(mm sample)", "integral gain per sample", 0.0, -1e6, 1e6),
                Field("kd", "float", "V sample/mm", "derivative gain per sample", 0.0, -1e6, 1e6),
                Field("alpha", "float", "-", "derivative filter pole", 0.0, 0.0, 1.0, hi_open=True),
            ),
            "per-sample PID gains (kind = 'pid')",
        ),
        LIMITS_TABLE,
        Table("info", (), "design notes, not used at run time", open=True),
    ),
    doc="A complete controller in plain numbers: what `ehatrack design` writes and `ehatrack export` "
    "turns into C. Checked on load: the closed loop on its own model, the observer error dynamics, the "
    "loop inside a boundary layer and the feedforward filter must be stable, a ZPETC-family filter must "
    "give unit tracking gain at DC on the spec's own loop, every length within the C runtime's limits, "
    "limits ordered, and a key that has no effect (k_sw without switching, boundary with 'sign', a table "
    "of the other controller kind) is an error.",
)

#: The tables each controller kind reads (others are refused, not ignored).
SPEC_TABLES_BY_KIND = {
    "state": (
        "controller",
        "model",
        "observer",
        "law",
        "feedforward",
        "compensation",
        "ilc",
        "schedule",
        "valve",
        "limits",
        "info",
    ),
    "pid": ("controller", "model", "feedforward", "pid", "limits", "info"),
}
