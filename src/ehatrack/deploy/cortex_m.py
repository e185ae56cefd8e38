"""The controller chain on an Arm Cortex-M4F, built with ``arm-none-eabi-gcc`` and run under QEMU.

The toolchain settings are defined here once: the firmware export
(:mod:`~ehatrack.deploy.firmware`) writes them into its Makefile, the emulated bench builds
with them.  The bench (``csrc/targets/cortex-m/bench_main.c``) runs controllers in closed loop
with the linear plant on QEMU's ``mps2-an386`` board (Cortex-M4 with FPv4-SP), exchanging files
with the host through semihosting; the same program built with the host's compiler gives the
host side of a float32 comparison.  Instructions per step are counted by a QEMU TCG plugin
(``qemu_insn_count.c``) between two marker calls around each step.

Floating point: ``-ffp-contract=off`` everywhere, so that no compiler fuses a multiply and an
add (the M4F has ``vfma.f32``; x86-64 compilers may use FMA when allowed): the arithmetic is
then the C source's, operation by operation, in IEEE binary64 (software routines on the
M4F, correctly rounded) or binary32 (the FPU), on either machine.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ehatrack.deploy import csources
from ehatrack.errors import EhatrackError
from ehatrack.spec.cheader import spec_to_c_header

__all__ = [
    "ARCH_FLAGS",
    "C_FLAGS",
    "FLOAT_FLAGS",
    "LINK_FLAGS",
    "TARGET_DIR",
    "QEMU_MACHINE",
    "Tools",
    "find_tools",
    "BenchBuild",
    "BenchRun",
    "build_bench",
    "run_bench",
    "linked_sizes",
    "map_sizes",
    "stack_usage",
    "symbol_sizes",
    "bench_setup_header",
    "plant_setup_lines",
    "qemu_command",
]

#: Cortex-M4 with its single-precision FPU, hard-float calling convention.
ARCH_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
#: C99, the runtime's warnings as errors, no contraction, one section per function (so the
#: linker keeps only what is called), stack use per function (``.su`` files).
C_FLAGS = (
    "-std=c99",
    "-O2",
    "-ffp-contract=off",
    "-ffunction-sections",
    "-fdata-sections",
    "-fstack-usage",
    "-Wall",
    "-Wextra",
    "-Wpedantic",
    "-Wshadow",
    "-Wconversion",
    "-Wno-sign-conversion",
    "-Werror",
)
#: The chain in single precision; any hidden double arithmetic in it is an error.
FLOAT_FLAGS = ("-DEHA_REAL_FLOAT", "-Wdouble-promotion")
#: Own start-up code, newlib-nano with no OS below it, unused sections dropped.
LINK_FLAGS = ("-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs", "-Wl,--gc-sections")
#: Start-up code, linker script and semihosting of the emulated board (in ``csrc/``).
TARGET_DIR = "targets/cortex-m"
TARGET_FILES = (
    f"{TARGET_DIR}/startup.c",
    f"{TARGET_DIR}/startup.h",
    f"{TARGET_DIR}/mps2_an386.ld",
)
BENCH_FILES = (
    f"{TARGET_DIR}/bench.h",
    f"{TARGET_DIR}/bench_main.c",
    f"{TARGET_DIR}/bench_io_semihost.c",
    f"{TARGET_DIR}/bench_io_stdio.c",
    f"{TARGET_DIR}/semihost.c",
    f"{TARGET_DIR}/semihost.h",
    f"{TARGET_DIR}/qemu_insn_count.c",
)
#: QEMU's board: Arm MPS2 with the AN386 image, a Cortex-M4 with FPv4-SP at 25 MHz.
QEMU_MACHINE = "mps2-an386"
#: What the project's set-up installs (Debian package names).
DEBIAN_PACKAGES = ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi", "qemu-system-arm")

#: Empty marker pairs the bench runs before each controller's timed steps (bench_main.c).
_EMPTY_PAIRS = 16


@dataclass(frozen=True)
class Tools:
    """Paths of the cross toolchain and the emulator."""

    gcc: str
    size: str
    nm: str
    qemu: str | None
    host_cc: str | None


def find_tools() -> tuple[Tools | None, str]:
    """The tools on ``PATH``; ``(None, reason)`` when the cross compiler is missing.

    QEMU and a host C compiler may be missing (``Tools.qemu``/``host_cc`` None): a build still
    works, an emulated run does not.
    """
    gcc = shutil.which("arm-none-eabi-gcc")
    if gcc is None:
        return None, "arm-none-eabi-gcc is not installed (Debian: apt-get install " + " ".join(DEBIAN_PACKAGES) + ")"
    probe = subprocess.run(
        [gcc, *ARCH_FLAGS, "--specs=nano.specs", "-print-file-name=libc_nano.a"], capture_output=True, text=True
    )
    if probe.returncode != 0 or not Path(probe.stdout.strip()).is_file():
        return None, "arm-none-eabi-gcc has no newlib-nano for the Cortex-M4F (apt-get install libnewlib-arm-none-eabi)"
    bindir = Path(gcc).parent
    size = shutil.which("arm-none-eabi-size") or str(bindir / "arm-none-eabi-size")
    nm = shutil.which("arm-none-eabi-nm") or str(bindir / "arm-none-eabi-nm")
    qemu = shutil.which("qemu-system-arm")
    if qemu is not None:
        machines = subprocess.run([qemu, "-machine", "help"], capture_output=True, text=True).stdout
        if QEMU_MACHINE not in machines:
            qemu = None
    host_cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    return Tools(gcc, size, nm, qemu, host_cc), ""


def _run(cmd: list[str], cwd: Path, what: str, timeout: float = 600.0) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise EhatrackError(f"{what} failed ({proc.returncode}): {(proc.stderr or proc.stdout).strip()[:2000]}")
    return proc


def _c_array(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in np.ravel(values)) + "}"


def plant_setup_lines(plant) -> list[str]:
    """C lines defining ``static const bench_plant_t BENCH_PLANT`` (``bench.h``): the linear plant's numbers.

    Parameters
    ----------
    plant : ehatrack.runtime.linear_plant.LinearPlant
        The plant the bench (or the firmware test's board) closes the loop with.
    """
    phi, gamma, psi = plant.model.canonical()
    x_eq, _ = plant.model.equilibrium()
    return [
        "static const bench_plant_t BENCH_PLANT = {",
        f"    .n = {plant.model.order},",
        f"    .phi = {_c_array(phi)},",
        f"    .gamma = {_c_array(gamma)},",
        f"    .psi = {_c_array(psi)},",
        f"    .x_eq = {_c_array(x_eq)},",
        f"    .u_min = {plant.u_limits[0]!r}, .u_max = {plant.u_limits[1]!r},",
        f"    .deadband = {plant.deadband!r}, .noise_std = {plant.noise_std!r}, .quant = {plant.quant!r},",
        f"    .seed = {int(plant.seed)}u,",
        "};",
        "",
    ]


def bench_setup_header(specs: dict, plant) -> str:
    """``bench_setup.h``: the controllers (their exported headers) and the linear plant's numbers.

    Parameters
    ----------
    specs : dict
        Name (a C identifier, the output file's stem) -> ControllerSpec.
    plant : ehatrack.runtime.linear_plant.LinearPlant
        The plant the bench closes the loop with.
    """
    lines = ["/* Generated by ehatrack.deploy.cortex_m for the emulated bench. */", "#include <math.h>", ""]
    lines += [f'#include "config_{name}.h"' for name in specs]
    rows = ", ".join(f'{{"{name}", &EHA_CONFIG_{name}}}' for name in specs)
    lines += [
        "",
        f"static const bench_controller_t BENCH_CONTROLLERS[] = {{{rows}}};",
        f"#define BENCH_N_CONTROLLERS {len(specs)}",
    ]
    return "\n".join(lines + plant_setup_lines(plant))


@dataclass
class BenchBuild:
    """A built bench: the program, where it was built, and for what."""

    program: Path
    workdir: Path
    target: str  # "cortex-m4" or "host"
    real: str  # "double" or "float"
    names: tuple[str, ...]
    objects: dict[str, Path] = field(default_factory=dict)  # csrc path -> object file
    map_file: Path | None = None


@dataclass
class BenchRun:
    """What a bench run gave, per controller: ``u``, ``y`` (measured), ``y_true``; the
    instructions of each timed step (target only, the markers' own cost subtracted); the
    program's output lines."""

    u: dict[str, np.ndarray]
    y: dict[str, np.ndarray]
    y_true: dict[str, np.ndarray]
    instructions: dict[str, np.ndarray]
    marker_overhead: int | None
    lines: list[str]
    step_stack_bytes: dict[str, int]


def build_bench(
    specs: dict,
    plant,
    workdir: Path,
    *,
    real: str = "double",
    target: str = "cortex-m4",
    fixed_order: int | None = None,
    tools: Tools | None = None,
) -> BenchBuild:
    """Compile the bench for ``specs`` and ``plant`` in ``workdir``.

    Parameters
    ----------
    specs : dict
        Name -> ControllerSpec (names are C identifiers).
    plant : LinearPlant
        The bench's plant.
    workdir : Path
        Build folder (created).
    real : {"double", "float"}
        The chain's arithmetic type (``eha_real_t``).
    target : {"cortex-m4", "host"}
        Cross-compile for the emulated board, or compile with the host's C compiler.
    fixed_order : int, optional
        Compile the controller step for this state order alone (``EHA_FIXED_ORDER``, as the
        firmware export does); every spec's order must be it (PID specs run whatever it is).
    tools : Tools, optional
        From :func:`find_tools`.
    """
    if real not in ("double", "float") or target not in ("cortex-m4", "host"):
        raise EhatrackError(f"unknown bench build {target}/{real}")
    if tools is None:
        tools, reason = find_tools()
        if tools is None and target == "cortex-m4":
            raise EhatrackError(reason)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    src = workdir / "csrc"
    csources.copy_tree([csources.CHAIN, csources.LINEAR_PLANT, TARGET_FILES, BENCH_FILES], src)
    gen = workdir / "gen"
    gen.mkdir(exist_ok=True)
    for name, spec in specs.items():
        (gen / f"config_{name}.h").write_text(spec_to_c_header(spec, f"EHA_CONFIG_{name}"), encoding="ascii")
    (gen / "bench_setup.h").write_text(bench_setup_header(specs, plant), encoding="ascii")

    incs = [f"-I{src / 'include'}", f"-I{src / 'src'}", f"-I{src / TARGET_DIR}", f"-I{gen}"]
    chain = [p for p in csources.files([csources.CHAIN]) if p.endswith(".c")]
    plant_src = [p for p in csources.files([csources.LINEAR_PLANT]) if p.endswith(".c")]
    if target == "cortex-m4":
        assert tools is not None
        cc = [tools.gcc, *ARCH_FLAGS]
        bench_src = [
            f"{TARGET_DIR}/bench_main.c",
            f"{TARGET_DIR}/bench_io_semihost.c",
            f"{TARGET_DIR}/semihost.c",
            f"{TARGET_DIR}/startup.c",
        ]
    else:
        host_cc = tools.host_cc if tools else (shutil.which("cc") or shutil.which("gcc"))
        if host_cc is None:
            raise EhatrackError("no host C compiler (cc) for the host bench")
        cc = [host_cc]
        bench_src = [f"{TARGET_DIR}/bench_main.c", f"{TARGET_DIR}/bench_io_stdio.c"]
    real_flags = list(FLOAT_FLAGS) if real == "float" else []
    fixed = [] if fixed_order is None else [f"-DEHA_FIXED_ORDER={int(fixed_order)}"]
    objdir = workdir / "obj"
    objdir.mkdir(exist_ok=True)
    objects: dict[str, Path] = {}
    for rel in chain + plant_src + bench_src:
        obj = objdir / (rel.replace("/", "_").removesuffix(".c") + ".o")
        # -Wdouble-promotion holds the chain to float; the plant and the bench are double on purpose.
        flags = real_flags if rel in chain else real_flags[:1]
        _run([*cc, *C_FLAGS, *fixed, *flags, *incs, "-c", str(src / rel), "-o", str(obj)], workdir, f"compiling {rel}")
        objects[rel] = obj
    program = workdir / ("bench.elf" if target == "cortex-m4" else "bench")
    map_file = None
    if target == "cortex-m4":
        map_file = workdir / "bench.map"
        link = [*cc, *LINK_FLAGS, f"-T{src / TARGET_DIR / 'mps2_an386.ld'}", f"-Wl,-Map={map_file}"]
    else:
        link = list(cc)
    _run([*link, *map(str, objects.values()), "-lm", "-o", str(program)], workdir, "linking the bench")
    return BenchBuild(program, workdir, target, real, tuple(specs), objects, map_file)


def _symbol_address(tools: Tools, elf: Path, name: str) -> int:
    out = subprocess.run([tools.nm, str(elf)], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16) & ~1
    raise EhatrackError(f"{elf.name} has no symbol {name}")


def _plugin(tools: Tools, workdir: Path) -> Path:
    if tools.host_cc is None:
        raise EhatrackError("no host C compiler to build the instruction-counting QEMU plugin")
    so = workdir / "libinsn_count.so"
    src = csources.csrc_dir() / TARGET_DIR / "qemu_insn_count.c"
    _run(
        [tools.host_cc, "-std=c99", "-O2", "-shared", "-fPIC", "-Wall", "-Wextra", "-Werror", str(src), "-o", str(so)],
        workdir,
        "building the QEMU plugin",
    )
    return so


def qemu_command(tools: Tools, program: Path, *, timer_driven: bool = False) -> list[str]:
    """The command that runs ``program`` on QEMU's board, semihosting on (files in QEMU's folder).

    Parameters
    ----------
    tools : Tools
        With ``qemu`` set.
    program : Path
        An ELF image linked for the board (``mps2_an386.ld``).
    timer_driven : bool
        For a program that sleeps between timer interrupts (the firmware export): virtual time
        advances with the instructions executed (1 ns each) and jumps to the next timer event
        while the core sleeps, so a 5 ms sample costs only its instructions and the samples
        stay exactly Ts apart in the guest's time, however loaded the host is.
    """
    if tools.qemu is None:
        raise EhatrackError(f"qemu-system-arm with the {QEMU_MACHINE} board is not installed")
    cmd = [tools.qemu, "-machine", QEMU_MACHINE, "-cpu", "cortex-m4", "-display", "none"]
    cmd += ["-monitor", "none", "-serial", "none", "-semihosting-config", "enable=on,target=native"]
    if timer_driven:
        cmd += ["-icount", "shift=0,align=off,sleep=off"]
    return [*cmd, "-kernel", str(program)]


def run_bench(
    build: BenchBuild, ref, *, tools: Tools | None = None, count_instructions: bool = True, timeout: float = 900.0
) -> BenchRun:
    """Run a built bench over the reference ``ref`` (mm, one per sample); QEMU for the target.

    Raises
    ------
    EhatrackError
        If the program fails, or QEMU is missing for a target build.
    """
    ref = np.ascontiguousarray(np.asarray(ref, dtype="<f8"))
    if tools is None:
        tools, _ = find_tools()
    run_dir = Path(tempfile.mkdtemp(prefix="run-", dir=build.workdir))
    (run_dir / "ref.bin").write_bytes(ref.tobytes())
    counts = run_dir / "counts.bin"
    if build.target == "cortex-m4":
        if tools is None or tools.qemu is None:
            raise EhatrackError(f"qemu-system-arm with the {QEMU_MACHINE} board is not installed")
        cmd = qemu_command(tools, build.program)
        if count_instructions:
            begin = _symbol_address(tools, build.program, "bench_mark_begin")
            end = _symbol_address(tools, build.program, "bench_mark_end")
            plugin = _plugin(tools, build.workdir)
            cmd += ["-plugin", f"{plugin},begin={begin:#x},end={end:#x},out={counts}"]
    else:
        cmd = [str(build.program)]
    proc = subprocess.run(cmd, cwd=run_dir, capture_output=True, text=True, timeout=timeout)
    # QEMU writes the semihosting console to its stderr; the host program prints to stdout.
    text = proc.stdout + proc.stderr
    lines = text.splitlines()
    if proc.returncode != 0:
        raise EhatrackError(
            f"the {build.target} bench failed ({proc.returncode}): {' | '.join(lines[-5:])} {proc.stderr.strip()[:500]}"
        )
    n = ref.size
    u, y, y_true, stack = {}, {}, {}, {}
    for name in build.names:
        data = np.fromfile(run_dir / f"{name}.bin", dtype="<f8")
        if data.size != 3 * n:
            raise EhatrackError(f"{name}.bin holds {data.size} numbers, expected {3 * n}")
        u[name], y[name], y_true[name] = data[:n], data[n : 2 * n], data[2 * n :]
        m = re.search(rf"^{name} .*step_stack_bytes=(-?\d+)", text, re.M)
        stack[name] = int(m.group(1)) if m else -1
    instructions: dict[str, np.ndarray] = {}
    overhead = None
    if build.target == "cortex-m4" and count_instructions:
        deltas = np.fromfile(counts, dtype="<u8").astype(np.int64)
        per = _EMPTY_PAIRS + n
        if deltas.size != per * len(build.names):
            raise EhatrackError(
                f"the instruction counter saw {deltas.size} marker pairs, expected {per * len(build.names)}"
            )
        empty = np.concatenate([deltas[i * per : i * per + _EMPTY_PAIRS] for i in range(len(build.names))])
        if empty.min() != empty.max():
            raise EhatrackError(f"empty marker pairs cost {empty.min()}..{empty.max()} instructions: not a constant")
        overhead = int(empty[0])
        for i, name in enumerate(build.names):
            instructions[name] = deltas[i * per + _EMPTY_PAIRS : (i + 1) * per] - overhead
    shutil.rmtree(run_dir, ignore_errors=True)
    return BenchRun(u, y, y_true, instructions, overhead, lines, stack)


#: An input section line of a GNU ld map: [section] address size object (a file, or an archive's member).
_MAP_INPUT = re.compile(r"^\s+(?:\S+\s+)?0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S+\.o\)?)\s*$")
#: Output sections of mps2_an386.ld by kind: code and constants, initialised, zeroed.
_OUTPUT_KIND = {".text": "text", ".data": "data", ".bss": "bss"}


def map_sizes(map_file: Path) -> dict[str, dict[str, int]]:
    """Bytes each object put into a linked program, after unused functions were dropped.

    Read from the linker's map: each input section kept in an output section of the linker
    script (``.text`` holds code and constants, ``.data`` initialised, ``.bss`` zeroed data).

    Returns
    -------
    dict
        Object as the map names it (a path, or ``lib.a(member.o)``) ->
        ``{"text": ..., "data": ..., "bss": ...}``, for every object that put something in.
    """
    text = Path(map_file).read_text()
    sizes: dict[str, dict[str, int]] = {}
    kind = None
    for line in text[text.index("Linker script and memory map") :].splitlines():
        if line.startswith("."):
            kind = _OUTPUT_KIND.get(line.split()[0])
            continue
        m = _MAP_INPUT.match(line)
        if m and kind is not None and int(m.group(2), 16):
            entry = sizes.setdefault(m.group(3), {"text": 0, "data": 0, "bss": 0})
            entry[kind] += int(m.group(2), 16)
    return sizes


def linked_sizes(build: BenchBuild) -> dict[str, dict[str, int]]:
    """:func:`map_sizes` of a bench build by the csrc path of each of its sources.

    Returns
    -------
    dict
        csrc path (``src/control/sfb.c``, ...) -> ``{"text": ..., "data": ..., "bss": ...}``.
    """
    if build.map_file is None:
        raise EhatrackError("sizes come from a target build's link map")
    linked = map_sizes(build.map_file)
    empty = {"text": 0, "data": 0, "bss": 0}
    return {rel: dict(linked.get(str(obj), empty)) for rel, obj in build.objects.items()}


def stack_usage(build: BenchBuild) -> dict[str, int]:
    """Stack bytes of each function of the chain (``-fstack-usage``): function -> bytes."""
    out: dict[str, int] = {}
    for obj in build.objects.values():
        su = obj.with_suffix(".su")
        if not su.is_file():
            continue
        for line in su.read_text().splitlines():
            parts = line.split("\t")
            if len(parts) >= 2:
                out[parts[0].split(":")[-1]] = int(parts[1])
    return out


def symbol_sizes(build: BenchBuild) -> dict[str, int]:
    """Bytes of each function and object in the linked program (``nm -S``): name -> bytes."""
    tools, reason = find_tools()
    if tools is None:
        raise EhatrackError(reason)
    out = subprocess.run(
        [tools.nm, "-S", "-t", "d", str(build.program)], capture_output=True, text=True, check=True
    ).stdout
    sizes: dict[str, int] = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4:
            sizes[parts[3]] = int(parts[1])
    return sizes
