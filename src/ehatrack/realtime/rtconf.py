"""A run as the plain-text configuration of the standalone real-time program ``eharun``.

``eharun`` (``csrc/apps/eharun.c``) is the C loop of ``ehatrack run`` for a
Linux computer next to the rig, without Python.  It reads ``key = value``
lines: the fields of ``eha_controller_config_t`` (the spec's numbers, stroke
guard included), of ``eha_rt_config_t`` (the rig's safety and timing), the
I/O (``io = udp:HOST:PORT | comedi:DEVICE | sim:twin``), the reference file
(``ref = FILE``, one position in mm per line) and, per driver,
``comedi.<field>`` or ``twin.<field>`` (SI units).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ehatrack.realtime.executor import IoSpec
from ehatrack.spec.controller_spec import ControllerSpec

__all__ = ["write_rt_config"]


def _fmt(v) -> str:
    if isinstance(v, np.ndarray):
        return " ".join(_fmt(float(x)) for x in v)
    if isinstance(v, int):
        return str(v)
    v = float(v)
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(v)


def write_rt_config(
    path, spec: ControllerSpec, config: dict, io: IoSpec, ref, twin_params=None, comedi: dict | None = None
) -> Path:
    """Write ``path`` (the configuration) and ``path.ref.txt`` beside it (the reference).

    Parameters
    ----------
    path : Path
        The configuration file to write.
    spec : ControllerSpec
        The controller, with the stroke guard the run uses.
    config : dict
        Fields of ``eha_rt_config_t`` (as :class:`~ehatrack.realtime.rigrun.RigRun` derives them).
    io : IoSpec
        The driver (``sim:linear`` has no standalone form).
    ref : array_like
        Reference, mm.
    twin_params : TwinParams, optional
        The twin of ``sim:twin``.
    comedi : dict, optional
        Fields of ``eha_comedi_config_t`` for ``comedi``.
    """
    from ehatrack.errors import EhatrackError

    if io.kind == "sim" and io.plant != "twin":
        raise EhatrackError("eharun runs udp, comedi or sim:twin; sim:linear is for `ehatrack run` only")
    path = Path(path)
    ref_path = path.with_name(path.name + ".ref.txt")
    for what, text in (("--io", str(io)), ("the reference's file name", ref_path.name)):
        if any(not c.isprintable() for c in text):  # a line break would become a line of the config
            raise EhatrackError(f"{what} {text!r} holds a line break or control character: eharun reads lines")
    lines = [
        "# ehatrack real-time configuration for eharun (csrc/apps/eharun.c)",
        f"# controller {spec.name!r}; units: mm, V, s",
        f"io = {io}",
        f"ref = {ref_path.name}",
        f"ts = {_fmt(spec.ts)}",
    ]
    for key, value in spec.config_numbers().items():
        lines.append(f"{key} = {_fmt(value)}")
    for key, value in config.items():
        lines.append(f"{key} = {_fmt(value)}")
    if io.kind == "comedi":
        for key, value in (comedi or {}).items():
            lines.append(f"comedi.{key} = {_fmt(value)}")
    if io.kind == "sim":
        c = twin_params.to_c()
        for name, _ in type(c)._fields_:
            value = getattr(c, name)
            lines.append(f"twin.{name} = {value if isinstance(value, int) else _fmt(float(value))}")
    path.write_text("\n".join(lines) + "\n")
    np.savetxt(ref_path, np.asarray(ref, dtype=float), fmt="%.17g")
    return path
