"""The rig's own settings for a run: safety and timing that are not part of a controller.

A ControllerSpec says how to control; the rig file says what the bench can
take and how the loop behaves when something goes wrong.  TOML, every table
optional, unknown keys are errors; ``ehatrack schema rig`` prints every key
with its unit, range and default (docs/file-formats.md).  The keys that reach
the C loop (``[watchdog]``, ``[safe]``, ``[frozen]``, ``[scheduling]``,
``[comedi]`` and two of ``[plant]``) are declared once, in the C library
(``csrc/include/eha/rt/config.h``, ``io_comedi.h``): their schema here is
built from that declaration, and ``eharun`` checks its configuration against
the same one.  Example::

    [plant]
    stroke_mm = 300.0          # the cylinder's stroke (default: the twin's)
    range_margin_mm = 20.0     # plausible sensor range [-margin, stroke + margin]

    [watchdog]
    samples = 4                # consecutive lost / late readings ridden out on the observer
    read_timeout_ms = 2.0      # a reading is due this long after the sample instant
    stall_ms = 0.0             # a loop waking later is a stall fault (0: samples + 1 periods; <= 1 s)

    [safe]
    command_v = 0.0            # the valve's null (default: the spec's limits.u_fault)
    ramp_v_s = 0.0             # ramp to it at this rate (0: a step) ...
    ramp_time_s = 2.0          # ... arriving within this (<= 2 s: a faster rate if need be)
    null_band_v = 0.2          # the safe command must lie within +-null_band_v ...
    allow_outside_null_band = false   # ... unless this says the valve's safe state is open

    [comedi]                   # the DAQ channels of comedi:DEVICE
    ai_subdevice = 0
    mm_per_volt = 1.0          # position = mm_offset + mm_per_volt * AI volts
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path

from ehatrack.errors import EhatrackError
from ehatrack.fileformat import read_header
from ehatrack.readfile import read_text
from ehatrack.schema import MAX_DURATION_S, Field, Schema, Table

__all__ = ["RigConfig", "load_rig", "rig_from_dict", "rig_schema", "rig_key", "valve_reach_mm_s", "MAX_RIG_BYTES"]

#: Largest rig file read, bytes.
MAX_RIG_BYTES = 1 << 20

_TABLE_DOCS = {
    "plant": "the bench: stroke, plausible readings, where it must rest at the start",
    "watchdog": "lost or late readings",
    "safe": "the safe valve command written on every way out",
    "frozen": "a sensor that stops moving while the valve is open",
    "scheduling": "real-time scheduling where permitted",
    "comedi": "the DAQ channels and scaling of --io comedi:DEVICE",
    "inject": "commissioning: faults injected to prove the safety chain trips",
}
_MARGIN_WHY = "a margin wider than the stroke would switch the range check off"
#: Keys of the rig file that reach no C field directly (the loader derives C settings from them).
_PY_FIELDS = {
    "plant": (
        Field("stroke_mm", "float", "mm", "the cylinder's stroke", None, 0.0, 1e4, lo_open=True,
              reason="at most 10 m", default_doc="the twin's"),
        Field("stroke_margin_mm", "float", "mm",
              "stroke guard [margin, stroke - margin] for specs without one", 5.0, 0.0, 1000.0),
        Field("range_margin_mm", "float", "mm", "plausible sensor range [-margin, stroke + margin]", 20.0,
              0.0, 1000.0, reason=_MARGIN_WHY),
    ),
    "inject": (
        Field("freeze_at_s", "float", "s", "the sensor freezes from this time (-1: off)", -1.0, -1.0,
              MAX_DURATION_S),
        Field("glitch_at_s", "float", "s", "one reading jumps by glitch_mm at this time (-1: off)", -1.0, -1.0,
              MAX_DURATION_S),
        Field("glitch_mm", "float", "mm", "size of the glitch (any finite size: an absurd one proves the range check)",
              0.0),
    ),
}  # fmt: skip
#: Defaults the loader derives (the C declaration has none for them).
_DERIVED = {
    "rate_max": (None, "1.5 x the valve's no-load reach"),
    "u_safe": (None, "the spec's limits.u_fault"),
}


def _c_fields():
    from ehatrack.realtime import rtlib

    return rtlib.rt_config_fields() + rtlib.comedi_config_fields()


@lru_cache(maxsize=1)
def rig_schema() -> Schema:
    """The rig file's schema: the keys the C library declares (eha/rt/config.h, io_comedi.h) and the loader's own."""
    from ehatrack.runtime.cfields import schema_field

    by_table: dict[str, list[Field]] = {t: list(_PY_FIELDS.get(t, ())) for t in _TABLE_DOCS}
    for f in _c_fields():
        if f.file_key:
            table = f.file_key.split(".", 1)[0]
            by_table[table].append(schema_field(f, *_DERIVED.get(f.name, (None, ""))))
    plant_order = ("stroke_mm", "stroke_margin_mm", "range_margin_mm", "rate_max_mm_s", "start_tolerance_mm")
    by_table["plant"].sort(key=lambda f: plant_order.index(f.name))
    return Schema(
        "rig file",
        tuple(Table(t, tuple(by_table[t]), doc, style="bracket") for t, doc in _TABLE_DOCS.items()),
        doc="The rig's own settings for `ehatrack run --rig FILE` (TOML, every table optional): what the bench "
        "can take and how the C loop behaves when something goes wrong. The ranges of the keys that reach the "
        "C loop are the C library's own declaration (`csrc/include/eha/rt/config.h`), which `eharun` checks "
        "its configuration against too.",
    )


@lru_cache(maxsize=1)
def _keys_of_c() -> dict:
    return {f.name: f.file_key for f in _c_fields() if f.file_key}


def rig_key(c_name: str) -> str:
    """How messages name a C setting: its rig file key (``[watchdog] samples``), or what sets it."""
    key = _keys_of_c().get(c_name)
    if key:
        table, k = key.split(".", 1)
        return f"[{table}] {k}"
    return {
        "ts": "the spec's ts",
        "y_lo": "the plausible range's low end (-[plant] range_margin_mm)",
        "y_hi": "the plausible range's high end (stroke + [plant] range_margin_mm)",
    }.get(c_name, c_name)


#: RigConfig attribute -> (table, key) of the rig file.
_ATTRS = {
    "stroke_mm": ("plant", "stroke_mm"),
    "stroke_margin_mm": ("plant", "stroke_margin_mm"),
    "range_margin_mm": ("plant", "range_margin_mm"),
    "rate_max_mm_s": ("plant", "rate_max_mm_s"),
    "start_tolerance_mm": ("plant", "start_tolerance_mm"),
    "watchdog_samples": ("watchdog", "samples"),
    "read_timeout_ms": ("watchdog", "read_timeout_ms"),
    "stall_ms": ("watchdog", "stall_ms"),
    "safe_command_v": ("safe", "command_v"),
    "safe_ramp_v_s": ("safe", "ramp_v_s"),
    "safe_ramp_time_s": ("safe", "ramp_time_s"),
    "safe_null_band_v": ("safe", "null_band_v"),
    "safe_allow_outside_null_band": ("safe", "allow_outside_null_band"),
    "frozen_time_s": ("frozen", "time_s"),
    "frozen_tol_mm": ("frozen", "tol_mm"),
    "frozen_command_v": ("frozen", "command_v"),
    "priority": ("scheduling", "priority"),
    "lock_memory": ("scheduling", "lock_memory"),
    "inject_freeze_at_s": ("inject", "freeze_at_s"),
    "inject_glitch_at_s": ("inject", "glitch_at_s"),
    "inject_glitch_mm": ("inject", "glitch_mm"),
}


def _default(attr: str):
    table, key = _ATTRS[attr]
    return rig_schema().table(table).by_name[key].default


@dataclass(frozen=True)
class RigConfig:
    """Rig settings of a real-time run; the file's keys, types and ranges: ``ehatrack schema rig``.

    Every value is checked against the rig file's schema when the object is
    made (so ``RigConfig(watchdog_samples=2**32)`` is refused, not wrapped).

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
    stall_ms : float
        A wake-up of the loop later than this is a stall fault, ms (at most 1 s; 0: the
        watchdog's ``samples + 1`` periods).
    safe_command_v : float or None
        Safe valve command, V; None: the spec's ``limits.u_fault``.
    safe_ramp_v_s : float
        Ramp rate to the safe command, V/s; 0 steps to it.
    safe_ramp_time_s : float
        The ramp arrives within this, s (at most 2 s; a slower rate is sped up).
    safe_null_band_v : float
        The valve's null band, V: the safe command must lie within it ...
    safe_allow_outside_null_band : bool
        ... unless this is set (a valve whose safe state is open; a warning says so).
    frozen_time_s, frozen_tol_mm, frozen_command_v : float
        Frozen-sensor check: a reading that stays within ``frozen_tol_mm`` for
        ``frozen_time_s`` while the mean command is beyond ``frozen_command_v``
        (0 s disables it).
    priority : int
        SCHED_FIFO priority where permitted (0: normal scheduling).
    lock_memory : bool
        Lock the process's memory (mlockall) where permitted.
    comedi : dict
        Channels and scaling of a Comedi DAQ (the rig file's ``[comedi]`` keys).
    inject_freeze_at_s, inject_glitch_at_s, inject_glitch_mm : float
        Commissioning fault injection: a sensor that freezes from, or glitches
        at, a time (s; -1: off).
    """

    stroke_mm: float | None = _default("stroke_mm")
    stroke_margin_mm: float = _default("stroke_margin_mm")
    range_margin_mm: float = _default("range_margin_mm")
    rate_max_mm_s: float | None = _default("rate_max_mm_s")
    start_tolerance_mm: float = _default("start_tolerance_mm")
    watchdog_samples: int = _default("watchdog_samples")
    read_timeout_ms: float = _default("read_timeout_ms")
    stall_ms: float = _default("stall_ms")
    safe_command_v: float | None = _default("safe_command_v")
    safe_ramp_v_s: float = _default("safe_ramp_v_s")
    safe_ramp_time_s: float = _default("safe_ramp_time_s")
    safe_null_band_v: float = _default("safe_null_band_v")
    safe_allow_outside_null_band: bool = _default("safe_allow_outside_null_band")
    frozen_time_s: float = _default("frozen_time_s")
    frozen_tol_mm: float = _default("frozen_tol_mm")
    frozen_command_v: float = _default("frozen_command_v")
    priority: int = _default("priority")
    lock_memory: bool = _default("lock_memory")
    comedi: dict = field(default_factory=dict)
    inject_freeze_at_s: float = _default("inject_freeze_at_s")
    inject_glitch_at_s: float = _default("inject_glitch_at_s")
    inject_glitch_mm: float = _default("inject_glitch_mm")

    def __post_init__(self):
        doc: dict = {}
        for attr, (table, key) in _ATTRS.items():
            v = getattr(self, attr)
            if v is not None:
                doc.setdefault(table, {})[key] = v
        if self.comedi:
            doc["comedi"] = dict(self.comedi)
        checked = rig_schema().read(doc, "rig")
        for attr, (table, key) in _ATTRS.items():  # ints written as 2.0, floats written as 2: normalised
            if table in checked and key in checked[table]:
                object.__setattr__(self, attr, checked[table][key])
        if self.comedi.get("mm_per_volt") == 0:
            raise EhatrackError("rig: [comedi] mm_per_volt must not be 0")
        if self.stroke_mm is not None and self.range_margin_mm > self.stroke_mm:
            raise EhatrackError(
                f"rig: [plant] range_margin_mm = {self.range_margin_mm:g} mm is wider than the stroke "
                f"({self.stroke_mm:g} mm): it would switch the range check off"
            )

    def to_dict(self) -> dict:
        """The settings as plain values (for the run's JSON)."""
        return asdict(self)


def rig_from_dict(d: dict, source: str = "rig") -> RigConfig:
    """A :class:`RigConfig` from the nested tables of a rig file (checked by :func:`rig_schema`)."""
    checked = rig_schema().read(d, source)
    kw: dict = {attr: checked[t][k] for attr, (t, k) in _ATTRS.items() if t in checked and k in checked[t]}
    if "comedi" in checked:
        kw["comedi"] = checked["comedi"]
    try:
        return RigConfig(**kw)
    except EhatrackError as exc:
        raise EhatrackError(f"{source}: {str(exc).removeprefix('rig: ')}") from None


def load_rig(path) -> RigConfig:
    """Read a rig file (TOML; a regular file of at most 1 MiB)."""
    path = Path(path)
    text = read_text(path, "rig", MAX_RIG_BYTES)
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise EhatrackError(f"{path}: not valid TOML: {exc}") from None
    _, d = read_header(d, "rig", str(path), also=("experiment",))  # [plant] marks both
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
