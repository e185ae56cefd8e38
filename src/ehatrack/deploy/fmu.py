"""The twin and a controller as FMI 2.0 co-simulation FMUs, built from the C runtime's sources.

An FMU is a zip: ``modelDescription.xml`` (the variables, named, with units and ranges),
``sources/`` (the C files: the runtime's own, the FMI glue ``csrc/fmu/`` and a generated
header with the variable table and defaults) and ``binaries/linux64/<id>.so``, compiled here
from exactly those sources with the host's C compiler.  The glue is written from the FMI 2.0
specification (``csrc/fmu/fmi2_abi.h``); the standard's headers are not vendored.

* the twin (:func:`build_twin_fmu`): input ``u`` (V); outputs ``y`` (sensor, mm),
  ``position`` (mm), ``velocity`` (mm/s), ``p_a``/``p_b`` (bar), ``spool``; every key of the
  twin parameter file as a parameter in the file's unit and admissible range, and ``y_start``;
  any communication step that is a whole number of samples;
* a controller (:func:`build_controller_fmu`): inputs ``y`` (mm) and ``r_preview``
  (``r(k + P)``, mm); outputs ``u``, ``u_raw``, ``v`` (V), ``r`` (mm), ``s``, ``fault``; the
  limits, switching or PID gains and the start position as parameters; constants ``Ts`` and
  ``preview``; a communication step of Ts.
"""

from __future__ import annotations

import hashlib
import math
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ehatrack import __version__
from ehatrack.deploy import csources
from ehatrack.errors import EhatrackError
from ehatrack.spec.cheader import spec_to_c_header
from ehatrack.spec.numbers import config_numbers

__all__ = ["Variable", "build_twin_fmu", "build_controller_fmu", "twin_variables", "controller_variables"]

_CAUSALITY = {"parameter": 0, "input": 1, "output": 2, "constant": 3}
#: FMI unit definitions of the units the variables use (SI base-unit exponents and factor).
_UNITS = {
    "V": ('kg="1" m="2" s="-3" A="-1"', 1.0),
    "mm": ('m="1"', 1e-3),
    "mm/s": ('m="1" s="-1"', 1e-3),
    "bar": ('kg="1" m="-1" s="-2"', 1e5),
    "MPa": ('kg="1" m="-1" s="-2"', 1e6),
    "s": ('s="1"', 1.0),
    "rad/s": ('rad="1" s="-1"', 1.0),
    "L/min": ('m="3" s="-1"', 1e-3 / 60.0),
    "cm3": ('m="3"', 1e-6),
    "m3/(s Pa)": ('kg="-1" m="4" s="1"', 1.0),
    "kg": ('kg="1"', 1.0),
    "N": ('kg="1" m="1" s="-2"', 1.0),
    "N s/m": ('kg="1" s="-1"', 1.0),
    "N/m": ('kg="1" s="-2"', 1.0),
    "m/s": ('m="1" s="-1"', 1.0),
    "V/mm": ('kg="1" m="1" s="-3" A="-1"', 1e3),
}


@dataclass(frozen=True)
class Variable:
    """One scalar variable of an FMU (its value reference is its position in the list)."""

    name: str
    causality: str  # parameter, input, output, constant
    description: str
    unit: str = ""
    start: float | None = None
    lo: float = -math.inf
    hi: float = math.inf
    integer: bool = False


def _xml_double(x: float) -> str:
    if math.isinf(x):
        return "INF" if x > 0 else "-INF"
    return repr(float(x))


def _c_double(x: float) -> str:
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return repr(float(x))


def _fmi_unit(unit: str) -> str:
    """The unit name as written in the model description ('' for none)."""
    return unit if unit in _UNITS else ""


def twin_variables(params) -> list[Variable]:
    """The twin FMU's variables for the parameters ``params`` (:class:`~ehatrack.twin.TwinParams`)."""
    from dataclasses import asdict

    from ehatrack.twin.params import SCHEMA

    vs = [
        Variable("u", "input", "valve command (clamped to +-10 V by the valve)", "V", 0.0),
        Variable("y", "output", "position sensor reading (noise and quantisation of the twin file)", "mm"),
        Variable("position", "output", "true piston position", "mm"),
        Variable("velocity", "output", "piston velocity", "mm/s"),
        Variable("p_a", "output", "pressure in chamber A (piston side), absolute", "bar"),
        Variable("p_b", "output", "pressure in chamber B (rod side), absolute", "bar"),
        Variable("spool", "output", "spool position, fraction of its stroke"),
    ]
    values = asdict(params)
    for name, key in SCHEMA.items():
        lo = -math.inf if key.lo is None else key.lo
        hi = math.inf if key.hi is None else key.hi
        integer = key.kind == "int"
        if name == "seed":
            hi = min(hi, 2**31 - 1)  # an FMI 2.0 Integer is 32 bits
        vs.append(
            Variable(name, "parameter", key.doc, key.unit if key.unit != "-" else "", values[name], lo, hi, integer)
        )
    vs.append(
        Variable(
            "y_start",
            "parameter",
            "piston position at rest at the start",
            "mm",
            0.5 * params.stroke_mm,
            0.0,
            params.stroke_mm,
        )
    )
    return vs


def controller_variables(spec) -> list[Variable]:
    """The controller FMU's variables for ``spec`` (a :class:`~ehatrack.spec.ControllerSpec`)."""
    numbers = config_numbers(spec)
    vs = [
        Variable("y", "input", "measured position y(k)", "mm", 0.0),
        Variable("r_preview", "input", f"reference {spec.preview} samples ahead, r(k + {spec.preview})", "mm", 0.0),
        Variable("u", "output", "applied valve command u(k), held over the step", "V"),
        Variable("u_raw", "output", "command before the safety block", "V"),
        Variable("v", "output", "feedforward output", "V"),
        Variable("r", "output", "reference r(k) (the preview buffer's present sample)", "mm"),
        Variable("s", "output", "sliding variable (0 for PID)"),
        Variable("fault", "output", "1 once the stroke guard latched (command u_fault)", integer=True),
        Variable("Ts", "constant", "sample time", "s", float(spec.ts)),
        Variable("preview", "constant", "reference preview P, samples", "", float(spec.preview), integer=True),
        Variable("y_start", "parameter", "position the controller starts at rest at", "mm", 0.0),
        Variable("r_start", "parameter", "reference history at the start", "mm", 0.0),
        Variable("u_min", "parameter", "command limit, lower", "V", numbers["u_min"], -1e3, 1e3),
        Variable("u_max", "parameter", "command limit, upper", "V", numbers["u_max"], -1e3, 1e3),
        Variable("du_max", "parameter", "rate limit per sample (0: off)", "V", numbers["du_max"], 0.0, math.inf),
        Variable("y_min", "parameter", "stroke guard, lower", "mm", numbers["y_min"]),
        Variable("y_max", "parameter", "stroke guard, upper", "mm", numbers["y_max"]),
        Variable("u_fault", "parameter", "command after a stroke fault", "V", numbers["u_fault"], -1e3, 1e3),
    ]
    if spec.kind == "pid":
        vs += [
            Variable("kp", "parameter", "proportional gain", "V/mm", numbers["kp"]),
            Variable("ki", "parameter", "integral gain per sample", "V/mm", numbers["ki"]),
            Variable("kd", "parameter", "derivative gain per sample", "V/mm", numbers["kd"]),
            Variable("alpha", "parameter", "derivative filter pole", "", numbers["alpha"], 0.0, 0.999999),
        ]
    elif numbers.get("switch_mode", 0) != 0:
        vs.append(Variable("k_sw", "parameter", "switching gain", "V", numbers["k_sw"], 0.0, 1e3))
    return vs


def model_description(
    identifier: str,
    guid: str,
    description: str,
    variables: list[Variable],
    ts: float,
    sources: list[str],
    variable_step: bool,
) -> str:
    """The ``modelDescription.xml`` text (FMI 2.0, co-simulation)."""
    units = sorted({_fmi_unit(v.unit) for v in variables} - {""})
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(identifier)} guid={quoteattr(guid)}'
        f" description={quoteattr(description)} generationTool={quoteattr('ehatrack ' + __version__)}"
        f' generationDateAndTime="{datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")}"'
        ' variableNamingConvention="flat" numberOfEventIndicators="0">',
        f'  <CoSimulation modelIdentifier="{identifier}" needsExecutionTool="false"'
        f' canHandleVariableCommunicationStepSize="{"true" if variable_step else "false"}"'
        ' canInterpolateInputs="false" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false"'
        ' canNotUseMemoryManagementFunctions="false" canGetAndSetFMUstate="false" canSerializeFMUstate="false"'
        ' providesDirectionalDerivative="false">',
        "    <SourceFiles>",
        *(f"      <File name={quoteattr(s)}/>" for s in sources),
        "    </SourceFiles>",
        "  </CoSimulation>",
        "  <UnitDefinitions>",
    ]
    for u in units:
        base, factor = _UNITS[u]
        fac = "" if factor == 1.0 else f' factor="{factor!r}"'
        out.append(f"    <Unit name={quoteattr(u)}><BaseUnit {base}{fac}/></Unit>")
    out += [
        "  </UnitDefinitions>",
        f'  <DefaultExperiment startTime="0.0" stopTime="{200.0!r}" stepSize="{ts!r}"/>',
        "  <ModelVariables>",
    ]
    for vr, v in enumerate(variables):
        variability = {"parameter": "fixed", "constant": "constant"}.get(v.causality, "discrete")
        if v.causality in ("input", "output") and not v.integer:
            variability = "continuous" if v.causality == "input" else "discrete"
        causality = "local" if v.causality == "constant" else v.causality
        attrs = f' causality="{causality}" variability="{variability}"'
        if v.causality == "output":
            attrs += ' initial="calculated"'
        elif v.causality in ("parameter", "constant"):
            attrs += ' initial="exact"'
        tag = "Integer" if v.integer else "Real"
        inner = []
        if v.unit and _fmi_unit(v.unit) and not v.integer:
            inner.append(f"unit={quoteattr(v.unit)}")
        if v.causality in ("parameter", "input"):
            if math.isfinite(v.lo):
                inner.append(f'min="{int(v.lo) if v.integer else _xml_double(v.lo)}"')
            if math.isfinite(v.hi):
                inner.append(f'max="{int(v.hi) if v.integer else _xml_double(v.hi)}"')
        if v.start is not None:
            inner.append(f'start="{int(v.start) if v.integer else _xml_double(v.start)}"')
        desc = v.description + (f" [{v.unit}]" if v.unit and not _fmi_unit(v.unit) else "")
        out.append(
            f'    <ScalarVariable name={quoteattr(v.name)} valueReference="{vr}" description={quoteattr(desc)}'
            f"{attrs}><{tag} {' '.join(inner)}/></ScalarVariable>"
        )
    outputs = [i + 1 for i, v in enumerate(variables) if v.causality == "output"]
    out += [
        "  </ModelVariables>",
        "  <ModelStructure>",
        "    <Outputs>",
        *(f'      <Unknown index="{i}"/>' for i in outputs),
        "    </Outputs>",
        "    <InitialUnknowns>",
        *(f'      <Unknown index="{i}"/>' for i in outputs),
        "    </InitialUnknowns>",
        "  </ModelStructure>",
        "</fmiModelDescription>",
        "",
    ]
    return "\n".join(out)


def _generated_header(identifier: str, guid: str, variables: list[Variable], extra: str) -> str:
    rows = []
    for v in variables:
        start = 0.0 if v.start is None else float(v.start)
        rows.append(
            f'    {{"{v.name}", "{v.unit}", {_CAUSALITY[v.causality]}, {1 if v.integer else 0}, {_c_double(start)},'
            f" {_c_double(v.lo)}, {_c_double(v.hi)}}},"
        )
    enum = ", ".join(f"VR_{v.name} = {i}" for i, v in enumerate(variables))
    return "\n".join(
        [
            f"/* Generated by ehatrack {__version__} (ehatrack.deploy.fmu): the variable table of {identifier}. */",
            "#ifndef FMU_GENERATED_H",
            "#define FMU_GENERATED_H",
            "#include <math.h>",
            "#include <stddef.h>",
            '#include "fmu_model.h"',
            f'#define FMU_MODEL_IDENTIFIER "{identifier}"',
            f'#define FMU_GUID "{guid}"',
            f"#define FMU_N_VARS {len(variables)}",
            f"enum {{ {enum} }};",
            "static const fmu_var_t FMU_VARS[FMU_N_VARS] = {",
            *rows,
            "};",
            extra,
            "#endif",
            "",
        ]
    )


def _twin_extra(variables: list[Variable]) -> str:
    from ehatrack.twin.params import SCHEMA

    rows = []
    for name, key in SCHEMA.items():
        if not key.c_field:
            continue  # bore and rod: the areas, computed in fmu_twin.c
        kind = "FIELD_U64" if name == "seed" else ("FIELD_INT" if key.kind == "int" else "FIELD_DOUBLE")
        rows.append(f"    {{VR_{name}, offsetof(eha_twin_params_t, {key.c_field}), {key.to_si!r}, {kind}}},")
    return "\n".join(
        [
            '#include "eha/plant/twin.h"',
            "enum { FIELD_DOUBLE, FIELD_INT, FIELD_U64 };",
            "typedef struct { int vr; size_t offset; double to_si; int kind; } fmu_twin_field_t;",
            "static const fmu_twin_field_t FMU_TWIN_FIELDS[] = {",
            *rows,
            "};",
        ]
    )


def _controller_extra(spec, variables: list[Variable]) -> str:
    fields = {"u_min", "u_max", "du_max", "y_min", "y_max", "u_fault", "k_sw", "kp", "ki", "kd", "alpha"}
    rows = [
        f"    {{VR_{v.name}, offsetof(eha_controller_config_t, {v.name})}},"
        for v in variables
        if v.causality == "parameter" and v.name in fields
    ]
    return "\n".join(
        [
            '#include "config.h"',
            f"#define FMU_CONFIG EHA_CONFIG_FMU\n#define FMU_TS {spec.ts!r}",
            "typedef struct { int vr; size_t offset; } fmu_config_field_t;",
            "static const fmu_config_field_t FMU_CONFIG_FIELDS[] = {",
            *rows,
            "};",
        ]
    )


def _flat(rel: str) -> str:
    """Where a csrc file goes in ``sources/``: ``include/eha/x`` -> ``eha/x``, ``src/x`` -> ``x``,
    ``fmu/x`` -> ``x``, so that one include folder (``sources/``) resolves every include."""
    for prefix in ("include/", "src/", "fmu/"):
        if rel.startswith(prefix):
            return rel[len(prefix) :]
    return rel


def _compiler() -> str:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise EhatrackError("building an FMU needs a C compiler (cc or gcc) on PATH")
    return cc


def _build(
    identifier: str,
    description: str,
    variables: list[Variable],
    groups,
    extra: str,
    generated: dict,
    ts: float,
    variable_step: bool,
    out: Path,
) -> Path:
    out = Path(out)
    if out.suffix.lower() != ".fmu":
        raise EhatrackError(f"-o/--output: an FMU file ends in .fmu, got {out.name}")
    body = "".join(generated.values()) + extra + repr([(v.name, v.start, v.lo, v.hi) for v in variables])
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "ehatrack:" + hashlib.sha256(body.encode()).hexdigest())) + "}"
    with tempfile.TemporaryDirectory(prefix="ehatrack-fmu-") as tmp:
        stage = Path(tmp) / "fmu"
        src = stage / "sources"
        root = csources.csrc_dir()
        names = []
        for rel in csources.files([*groups, ("fmu/fmi2_abi.h", "fmu/fmu_model.h", "fmu/fmu_glue.c")]):
            dest = src / _flat(rel)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(root / rel, dest)
            names.append(_flat(rel))
        gen = {"fmu_generated.h": _generated_header(identifier, guid, variables, extra), **generated}
        for name, text in gen.items():
            (src / name).write_text(text, encoding="ascii")
        c_files = sorted(n for n in names if n.endswith(".c"))
        (stage / "modelDescription.xml").write_text(
            model_description(identifier, guid, description, variables, ts, c_files, variable_step), encoding="utf-8"
        )
        bindir = stage / "binaries" / "linux64"
        bindir.mkdir(parents=True)
        cmd = [
            _compiler(),
            "-std=c99",
            "-O2",
            "-shared",
            "-fPIC",
            "-fvisibility=hidden",
            "-ffp-contract=off",
            "-Wall",
            "-Wextra",
            "-Werror",
            f"-I{src}",
            *(str(src / c) for c in c_files),
            "-lm",
            "-o",
            str(bindir / f"{identifier}.so"),
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise EhatrackError(f"compiling the FMU's sources failed: {proc.stderr.strip()[:2000]}")
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp_zip = out.with_name(out.name + ".part")
        with zipfile.ZipFile(tmp_zip, "w", zipfile.ZIP_DEFLATED) as z:
            for p in sorted(stage.rglob("*")):
                if p.is_file():
                    z.write(p, p.relative_to(stage).as_posix())
        tmp_zip.replace(out)
    return out


def build_twin_fmu(out: Path, params=None) -> Path:
    """Write the twin as an FMI 2.0 co-simulation FMU at ``out`` (``.fmu``).

    Parameters
    ----------
    out : Path
        The FMU file.
    params : TwinParams, optional
        The bench parameters that become the FMU's defaults; the shipped calibrated bench if None.

    Returns
    -------
    Path
    """
    from ehatrack.twin.params import default_params

    params = default_params() if params is None else params
    variables = twin_variables(params)
    return _build(
        "ehatrack_twin",
        "ehatrack's nonlinear twin of an electro-hydraulic bench (valve, single-rod cylinder, friction, sensor)",
        variables,
        [
            csources.TWIN_PLANT,
            ("fmu/fmu_twin.c",),
            ("include/eha/common.h", "src/common/common.c", "src/common/internal.h"),
        ],
        _twin_extra(variables),
        {},
        params.sample_time_s,
        True,
        out,
    )


def build_controller_fmu(spec, out: Path) -> Path:
    """Write ``spec`` as an FMI 2.0 co-simulation FMU at ``out`` (``.fmu``).

    Parameters
    ----------
    spec : ControllerSpec
        The controller (its design is compiled in; limits and gains are FMU parameters).
    out : Path
        The FMU file.

    Returns
    -------
    Path
    """
    variables = controller_variables(spec)
    return _build(
        "ehatrack_controller",
        f"ehatrack controller '{spec.name}' ({spec.kind}, Ts = {spec.ts} s): observer, feedforward, law, safety",
        variables,
        [csources.CHAIN, ("fmu/fmu_controller.c",)],
        _controller_extra(spec, variables),
        {"config.h": spec_to_c_header(spec, "EHA_CONFIG_FMU")},
        float(spec.ts),
        False,
        out,
    )
