"""The rig's own settings for a run: safety and timing that are not part of a controller.

A ControllerSpec says how to control; the rig file says what the bench can
take and how the loop behaves when something goes wrong.  TOML, every table
optional, unknown keys are errors::

    [plant]
    stroke_mm = 300.0          # the cylinder's stroke (default: the twin's)
    stroke_margin_mm = 5.0     # stroke guard [margin, stroke - margin] for specs without one
    range_margin_mm = 20.0     # plausible sensor range [-margin, stroke + margin]
    rate_max_mm_s = 1400.0     # plausible speed (default: 1.5 x the valve's no-load reach)
    start_tolerance_mm = 5.0   # the plant must rest this close to the reference's start

    [watchdog]
    samples = 4                # consecutive lost / late readings ridden out on the observer
    read_timeout_ms = 2.0      # a reading is due this long after the sample instant

    [safe]
    command_v = 0.0            # the valve's null (default: the spec's limits.u_fault)
    ramp_v_s = 0.0             # 0: step to the safe command; > 0: ramp at this rate

    [frozen]
    time_s = 0.5               # sensor frozen: no movement for this long ...
    tol_mm = 0.01              # ... beyond this ...
    command_v = 1.0            # ... while the mean command is beyond this (0 s: off)

    [scheduling]
    priority = 80              # SCHED_FIFO priority where permitted (0: normal scheduling)
    lock_memory = true

    [comedi]                   # the DAQ channels of comedi:DEVICE (defaults shown)
    ai_subdevice = 0           # also ai_channel, ai_range, ai_aref (0)
    ao_subdevice = 1           # also ao_channel, ao_range, ao_aref (0)
    mm_per_volt = 1.0          # position = mm_offset + mm_per_volt * AI volts
    mm_offset = 0.0
    estop_subdevice = -1       # a digital input as e-stop (-1: none), estop_channel, estop_active

    [inject]                   # commissioning: prove the safety chain trips
    freeze_at_s = -1.0         # the sensor freezes from this time (s; < 0: off)
    glitch_at_s = -1.0         # one reading jumps by glitch_mm at this time
    glitch_mm = 0.0
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from ehatrack.errors import EhatrackError
from ehatrack.readfile import read_text

__all__ = ["RigConfig", "load_rig", "rig_from_dict", "valve_reach_mm_s"]

_TABLES = {
    "plant": {
        "stroke_mm": "stroke_mm",
        "stroke_margin_mm": "stroke_margin_mm",
        "range_margin_mm": "range_margin_mm",
        "rate_max_mm_s": "rate_max_mm_s",
        "start_tolerance_mm": "start_tolerance_mm",
    },
    "watchdog": {"samples": "watchdog_samples", "read_timeout_ms": "read_timeout_ms"},
    "safe": {"command_v": "safe_command_v", "ramp_v_s": "safe_ramp_v_s"},
    "frozen": {"time_s": "frozen_time_s", "tol_mm": "frozen_tol_mm", "command_v": "frozen_command_v"},
    "scheduling": {"priority": "priority", "lock_memory": "lock_memory"},
    "inject": {
        "freeze_at_s": "inject_freeze_at_s",
        "glitch_at_s": "inject_glitch_at_s",
        "glitch_mm": "inject_glitch_mm",
    },
}

_COMEDI_KEYS = (
    "ai_subdevice",
    "ai_channel",
    "ai_range",
    "ai_aref",
    "ao_subdevice",
    "ao_channel",
    "ao_range",
    "ao_aref",
    "mm_per_volt",
    "mm_offset",
    "estop_subdevice",
    "estop_channel",
    "estop_active",
)


@dataclass(frozen=True)
class RigConfig:
    """Rig settings of a real-time run (see the module docstring for the file).

    Attributes
    ----------
    stroke_mm : float or None
        Cylinder stroke, mm; None: take it from the plant (the twin's parameters).
    stroke_margin_mm : float
        Stroke guard margin, mm, used when the spec carries no guard.
    range_margin_mm : float
        Plausible sensor range beyond the stroke, mm.
    rate_max_mm_s : float or None
        Plausible speed, mm/s; None: 1.5 times the valve's no-load reach.
    start_tolerance_mm : float
        Largest distance between the plant at rest and the reference's start, mm.
    watchdog_samples : int
        Consecutive lost, late or stale readings ridden out on the observer's prediction.
    read_timeout_ms : float
        A reading is due this long after its sample instant, ms (below the sample time).
    safe_command_v : float or None
        Safe valve command, V; None: the spec's ``limits.u_fault``.
    safe_ramp_v_s : float
        Ramp rate to the safe command, V/s; 0 steps to it.
    frozen_time_s, frozen_tol_mm, frozen_command_v : float
        Frozen-sensor check: a reading that stays within ``frozen_tol_mm`` for
        ``frozen_time_s`` while the mean command is beyond ``frozen_command_v``
        (0 s disables it).
    priority : int
        SCHED_FIFO priority where permitted (0: normal scheduling).
    lock_memory : bool
        Lock the process's memory (mlockall) where permitted.
    comedi : dict
        Channels and scaling of a Comedi DAQ (keys of ``eha_comedi_config_t``).
    inject_freeze_at_s, inject_glitch_at_s, inject_glitch_mm : float
        Commissioning fault injection: a sensor that freezes from, or glitches
        at, a time (s; negative: off).
    """

    stroke_mm: float | None = None
    stroke_margin_mm: float = 5.0
    range_margin_mm: float = 20.0
    rate_max_mm_s: float | None = None
    start_tolerance_mm: float = 5.0
    watchdog_samples: int = 4
    read_timeout_ms: float = 2.0
    safe_command_v: float | None = None
    safe_ramp_v_s: float = 0.0
    frozen_time_s: float = 0.5
    frozen_tol_mm: float = 0.01
    frozen_command_v: float = 1.0
    priority: int = 80
    lock_memory: bool = True
    comedi: dict = field(default_factory=dict)
    inject_freeze_at_s: float = -1.0
    inject_glitch_at_s: float = -1.0
    inject_glitch_mm: float = 0.0

    def __post_init__(self):
        def finite(name, lo=None, strict=False, optional=False):
            v = getattr(self, name)
            if v is None and optional:
                return
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise EhatrackError(f"rig: {name} must be a finite number, got {v!r}")
            if lo is not None and (v <= lo if strict else v < lo):
                raise EhatrackError(f"rig: {name} must be {'>' if strict else '>='} {lo}, got {v!r}")

        finite("stroke_mm", 0.0, strict=True, optional=True)
        for name in ("stroke_margin_mm", "range_margin_mm", "start_tolerance_mm", "safe_ramp_v_s", "frozen_time_s"):
            finite(name, 0.0)
        finite("frozen_tol_mm", 0.0)
        finite("frozen_command_v", 0.0, strict=True)
        finite("rate_max_mm_s", 0.0, strict=True, optional=True)
        finite("read_timeout_ms", 0.0, strict=True)
        finite("safe_command_v", optional=True)
        for name in ("inject_freeze_at_s", "inject_glitch_at_s", "inject_glitch_mm"):
            finite(name)
        for name in ("watchdog_samples", "priority"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int):
                raise EhatrackError(f"rig: {name} must be an integer, got {v!r}")
        if self.watchdog_samples < 0:
            raise EhatrackError("rig: watchdog samples must be >= 0")
        if not 0 <= self.priority <= 99:
            raise EhatrackError(f"rig: scheduling priority must be in 0..99, got {self.priority}")
        if not isinstance(self.lock_memory, bool):
            raise EhatrackError("rig: scheduling lock_memory must be true or false")
        unknown = set(self.comedi) - set(_COMEDI_KEYS)
        if unknown:
            raise EhatrackError(f"rig: unknown key(s) in [comedi]: {', '.join(sorted(unknown))}")
        for k, v in self.comedi.items():
            want = float if k.startswith("mm_") else int
            if isinstance(v, bool) or not isinstance(v, (int, float)) or (want is int and not isinstance(v, int)):
                raise EhatrackError(f"rig: comedi.{k} must be {'a number' if want is float else 'an integer'}")
            if want is float and not math.isfinite(v):
                raise EhatrackError(f"rig: comedi.{k} must be finite")
        if "mm_per_volt" in self.comedi and self.comedi["mm_per_volt"] == 0:
            raise EhatrackError("rig: comedi.mm_per_volt must not be 0")

    def to_dict(self) -> dict:
        """The settings as plain values (for the run's JSON)."""
        return asdict(self)


def rig_from_dict(d: dict, source: str = "rig") -> RigConfig:
    """A :class:`RigConfig` from the nested tables of a rig file."""
    if not isinstance(d, dict):
        raise EhatrackError(f"{source}: a rig file must be a table")
    kw: dict = {}
    for table, value in d.items():
        if table == "comedi":
            if not isinstance(value, dict):
                raise EhatrackError(f"{source}: [comedi] must be a table")
            kw["comedi"] = dict(value)
            continue
        keys = _TABLES.get(table)
        if keys is None:
            raise EhatrackError(f"{source}: unknown table [{table}] (tables: {', '.join([*_TABLES, 'comedi'])})")
        if not isinstance(value, dict):
            raise EhatrackError(f"{source}: [{table}] must be a table")
        for key, v in value.items():
            if key not in keys:
                raise EhatrackError(f"{source}: unknown key {table}.{key} (keys: {', '.join(keys)})")
            name = keys[key]
            kind = {f.name: f.type for f in fields(RigConfig)}[name]
            if "float" in str(kind) and isinstance(v, int) and not isinstance(v, bool):
                v = float(v)
            kw[name] = v
    try:
        return RigConfig(**kw)
    except EhatrackError as exc:
        raise EhatrackError(f"{source}: {exc}") from None


def load_rig(path) -> RigConfig:
    """Read a rig file (TOML)."""
    path = Path(path)
    text = read_text(path, "rig", 1 << 20)
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise EhatrackError(f"{path}: not valid TOML: {exc}") from None
    return rig_from_dict(d, str(path))


def valve_reach_mm_s(params) -> float:
    """The fastest the valve can move the piston, mm/s (no load, fully open).

    Full opening, the whole supply-to-tank drop across one metering edge:
    ``Q = Q_N sqrt((p_S - p_T) / dp_N)``, divided by the smaller area.

    Parameters
    ----------
    params : ehatrack.twin.TwinParams
        Bench parameters (file units).
    """
    q = params.rated_flow_l_min * 1e-3 / 60.0 * math.sqrt((params.supply_bar - params.tank_bar) / params.rated_drop_bar)
    rod_area = math.pi / 4 * ((params.bore_mm * 1e-3) ** 2 - (params.rod_mm * 1e-3) ** 2)
    return q / rod_area * 1e3
