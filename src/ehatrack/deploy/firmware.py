"""A controller spec as a firmware project for a Cortex-M4F: ``ehatrack export SPEC --target cortex-m4 -o DIR``.

The folder holds what a firmware project needs and builds with ``make`` under
``arm-none-eabi-gcc``:

* ``app/controller_config.h``: the spec as ``static const eha_controller_config_t CONTROLLER_CONFIG``;
* ``eha/``: the C sources of the controller chain (:data:`~ehatrack.deploy.csources.CHAIN`,
  the list the emulated bench compiles, so a new control block comes along);
* ``app/main.c``: the loop (SysTick every Ts: read the position, step, write the command)
  and ``app/board.h``/``board_weak.c``: the board's hooks, weak defaults with stated scaling;
* ``target/``: start-up code and linker script of Arm's MPS2 AN386 board (a Cortex-M4F; QEMU
  models it), whose memory map is the only board-specific part;
* ``Makefile`` (the toolchain flags of :mod:`~ehatrack.deploy.cortex_m`, the step compiled for
  the spec's order alone: ``EHA_FIXED_ORDER``), ``README.md``, the spec as ``spec.toml`` and
  ``MANIFEST``, the files the export wrote.

A board of the user's goes into ``board.mk`` and files they name there; the export never
writes those, and refuses a folder that is not empty unless told to replace its own files.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ehatrack import __version__
from ehatrack.deploy import cortex_m, csources
from ehatrack.errors import EhatrackError
from ehatrack.spec import vocabulary
from ehatrack.spec.cheader import spec_to_c_header
from ehatrack.spec.controller_spec import ControllerSpec
from ehatrack.spec.files import spec_text
from ehatrack.spec.numbers import config_numbers

__all__ = [
    "TARGETS",
    "REALS",
    "CONFIG_SYMBOL",
    "CORE_CLOCK_HZ",
    "FirmwareExport",
    "check_runnable",
    "export_firmware",
    "project_files",
    "object_sizes",
]

#: Targets a firmware project can be written for.
TARGETS = ("cortex-m4",)
#: The chain's arithmetic type on the target: float (the M4F's FPU) or double (software).
REALS = ("float", "double")
#: The C name of the spec's configuration in ``app/controller_config.h``.
CONFIG_SYMBOL = "CONTROLLER_CONFIG"
#: Core clock of the board the start-up code is for (MPS2 AN386, and QEMU's model of it), Hz.
CORE_CLOCK_HZ = 25_000_000
#: SysTick's 24-bit reload register counts at most this many core clock ticks per interrupt.
SYSTICK_MAX_TICKS = 1 << 24
#: Where the chain's sources go in the project (their csrc layout kept below it).
CHAIN_DIR = "eha"
#: The project's own files, from ``csrc/``: project path -> csrc path.
_FIRMWARE_DIR = f"{cortex_m.TARGET_DIR}/firmware"
APP_FILES = {
    "app/main.c": f"{_FIRMWARE_DIR}/main.c",
    "app/board.h": f"{_FIRMWARE_DIR}/board.h",
    "app/board_weak.c": f"{_FIRMWARE_DIR}/board_weak.c",
    **{f"target/{Path(p).name}": p for p in cortex_m.TARGET_FILES},
}
#: The user's board settings, included by the Makefile and never written by the export.
BOARD_MK = "board.mk"
MANIFEST = "MANIFEST"
#: Numbers the runtime keeps in double whatever eha_real_t is (controller.h: the rest state).
_DOUBLE_FIELDS = ("x_eq", "u_eq")
_FLOAT_MAX = float(np.finfo(np.float32).max)
_FLOAT_TRUE_MIN = float(np.finfo(np.float32).smallest_subnormal)


@dataclass(frozen=True)
class FirmwareExport:
    """What :func:`export_firmware` wrote.

    Attributes
    ----------
    folder : Path
        The project folder.
    files : tuple of str
        The files written, relative to ``folder`` (also listed in its ``MANIFEST``).
    replaced : tuple of str
        Those of ``files`` that existed before (only with ``force``).
    order : int
        The state order the step is compiled for (``EHA_FIXED_ORDER``; 0 for PID).
    real : str
        ``"float"`` or ``"double"``.
    """

    folder: Path
    files: tuple[str, ...]
    replaced: tuple[str, ...]
    order: int
    real: str


def check_runnable(spec: ControllerSpec, real: str = "float", core_clock_hz: int = CORE_CLOCK_HZ) -> int:
    """The order the target's step is compiled for, once ``spec`` is known to run there.

    Parameters
    ----------
    spec : ControllerSpec
        The controller.
    real : {"float", "double"}
        The chain's arithmetic type on the target.
    core_clock_hz : int
        The clock SysTick counts, Hz.

    Returns
    -------
    int
        The spec's state order n (the observer's, a disturbance state included), 0 for PID.

    Raises
    ------
    EhatrackError
        One line saying what the target cannot run: an order, filter length or preview beyond
        the runtime's compiled limits, iterative learning (it needs a trial in memory and a
        learning step between trials), a number that does not fit binary32 in a float build,
        a sample time SysTick cannot count at the clock.
    """
    if not isinstance(spec, ControllerSpec):
        raise EhatrackError("a firmware export needs a ControllerSpec")
    if real not in REALS:
        raise EhatrackError(f"the chain's arithmetic is one of {', '.join(REALS)}, not {real!r}")
    numbers = config_numbers(spec)
    what = f"spec {spec.name!r}"
    for value, limit, name in (
        (numbers["n"], vocabulary.MAX_ORDER, "state order, EHA_MAX_ORDER"),
        (numbers.get("ff_nb", 0), vocabulary.MAX_FF_COEFS, "feedforward numerator length, EHA_MAX_FF_COEFS"),
        (numbers.get("ff_na", 0), vocabulary.MAX_FF_COEFS, "feedforward denominator length, EHA_MAX_FF_COEFS"),
        (numbers.get("ff_preview", 0), vocabulary.MAX_PREVIEW, "preview, EHA_MAX_PREVIEW"),
    ):
        if value > limit:
            raise EhatrackError(
                f"{what}: {name.split(',')[0]} {value} is beyond the target's compiled limit "
                f"{name.split(', ')[1]} = {limit}"
            )
    if numbers.get("ilc_gain", 0.0) > 0:
        raise EhatrackError(
            f"{what}: iterative learning needs a trial's record in memory and a learning step between "
            "trials, which the firmware loop does not have: export it with ilc.gain = 0"
        )
    if real == "float":
        for key, value in numbers.items():
            if key in _DOUBLE_FIELDS or isinstance(value, int):
                continue
            for i, x in enumerate(np.ravel(value)):
                x = float(x)
                where = f"{what}: {key}[{i}]" if np.ndim(value) else f"{what}: {key}"
                if math.isfinite(x) and abs(x) > _FLOAT_MAX:
                    problem = f"overflows the target's float (binary32, largest {_FLOAT_MAX:.3g})"
                elif x != 0.0 and float(np.float32(x)) == 0.0:
                    problem = f"rounds to 0 in the target's float (binary32, smallest {_FLOAT_TRUE_MIN:.2g})"
                else:
                    continue
                raise EhatrackError(f"{where} = {x!r} {problem}; export it with --real double")
    ticks = spec.ts * core_clock_hz
    if not 2 <= round(ticks) <= SYSTICK_MAX_TICKS:
        raise EhatrackError(
            f"{what}: Ts = {spec.ts!r} s is {ticks:.4g} ticks of the {core_clock_hz / 1e6:g} MHz core clock; "
            f"SysTick counts 2 to {SYSTICK_MAX_TICKS} ({2 / core_clock_hz:.3g} s to "
            f"{SYSTICK_MAX_TICKS / core_clock_hz:.3g} s)"
        )
    return int(numbers["n"])


def _makefile(spec: ControllerSpec, order: int, real: str, chain_sources: list[str]) -> str:
    def words(flags) -> str:
        return " ".join(flags)

    srcs = " \\\n\t".join(chain_sources)
    app = " ".join(p for p in APP_FILES if p.endswith(".c"))
    numbers = config_numbers(spec)
    compensation = int(numbers.get("comp_db", 0.0) != 0.0 or numbers.get("comp_fc", 0.0) != 0.0)
    scheduled = int(spec.schedule.active or spec.valve.active)
    return f"""# Firmware of controller spec '{_plain(spec.name)}' ({spec.kind}, state order {order},
# Ts = {spec.ts!r} s) for an Arm Cortex-M4F, by ehatrack {__version__} (ehatrack export SPEC --target cortex-m4).
#
#   make              $(BUILD)/firmware.elf, .bin and .map with arm-none-eabi-gcc; prints the sizes
#   make REAL=double  the chain in binary64 (software floating point, the host's numbers bit for bit)
#   make clean
#
# Your board: board.mk (included below; the export never writes it) sets BOARD_SRCS (your files,
# e.g. hooks that replace app/board_weak.c's), BOARD_CFLAGS (board.h's macros: clock, converter
# registers and scaling) and LDSCRIPT (your part's memory map).  See README.md.

CROSS ?= arm-none-eabi-
CC = $(CROSS)gcc
OBJCOPY = $(CROSS)objcopy
SIZE = $(CROSS)size
# eha_real_t, the chain's arithmetic: float (the FPU) or double
REAL ?= {real}
# the state order the controller step is compiled for (EHA_FIXED_ORDER; 0: PID): the spec's
ORDER ?= {order}
# the valve overlap / friction compensation compiled in (EHA_WITH_COMPENSATION): 1 if the spec uses
# it; iterative learning never is (EHA_WITH_ILC=0: the loop has no trials)
COMPENSATION ?= {compensation}
# the reference-scheduled gains and the valve's inverse (EHA_WITH_SCHEDULE): 1 if the spec uses them
SCHEDULE ?= {scheduled}
BUILD ?= build
LDSCRIPT ?= target/mps2_an386.ld
BOARD_SRCS ?=
BOARD_CFLAGS ?=
-include {BOARD_MK}

ifeq ($(filter $(REAL),float double),)
$(error REAL is float or double, not '$(REAL)')
endif
ARCH = {words(cortex_m.ARCH_FLAGS)}
# The runtime's own flags: C99, warnings as errors, no fused multiply-add (the C source's
# arithmetic, operation by operation), one section per function (the linker keeps what is called).
CFLAGS = $(ARCH) {words(cortex_m.C_FLAGS)} -MMD -MP
REAL_float = {words(cortex_m.FLOAT_FLAGS[:1])}
REAL_double =
WARN_float = {words(cortex_m.FLOAT_FLAGS[1:])}
WARN_double =
CPPFLAGS = -DEHA_FIXED_ORDER=$(ORDER) -DEHA_WITH_COMPENSATION=$(COMPENSATION) -DEHA_WITH_ILC=0 \\
	-DEHA_WITH_SCHEDULE=$(SCHEDULE) \\
	$(REAL_$(REAL)) -Iapp -Itarget -I{CHAIN_DIR}/include -I{CHAIN_DIR}/src
BOARD_WARN = -Wall -Wextra
LDFLAGS = $(ARCH) {words(cortex_m.LINK_FLAGS)} -T$(LDSCRIPT) -Wl,-Map=$(BUILD)/firmware.map

CHAIN_SRCS = \\
\t{srcs}
APP_SRCS = {app}
CHAIN_OBJS = $(addprefix $(BUILD)/,$(CHAIN_SRCS:.c=.o))
APP_OBJS = $(addprefix $(BUILD)/,$(APP_SRCS:.c=.o))
BOARD_OBJS = $(addprefix $(BUILD)/,$(BOARD_SRCS:.c=.o))
OBJS = $(CHAIN_OBJS) $(APP_OBJS) $(BOARD_OBJS)

# A build folder holds objects of one configuration: changing REAL, ORDER or a flag rebuilds all
# (a float chain linked with a double main.c would read its numbers wrongly).
CONFIG_NOW := $(CC) $(REAL) $(ORDER) $(COMPENSATION) $(SCHEDULE) $(CFLAGS) $(CPPFLAGS) $(BOARD_CFLAGS) $(LDSCRIPT)
ifneq ($(file <$(BUILD)/config.txt),$(CONFIG_NOW))
$(shell mkdir -p $(BUILD))
$(file >$(BUILD)/config.txt,$(CONFIG_NOW))
endif

.PHONY: all clean
all: $(BUILD)/firmware.bin
\t$(SIZE) $(BUILD)/firmware.elf

$(BUILD)/firmware.elf: $(OBJS) $(LDSCRIPT)
\t$(CC) $(LDFLAGS) $(OBJS) -lm -o $@

$(BUILD)/firmware.bin: $(BUILD)/firmware.elf
\t$(OBJCOPY) -O binary $< $@

$(OBJS): $(BUILD)/config.txt
$(CHAIN_OBJS): $(BUILD)/%.o: %.c
\t@mkdir -p $(@D)
\t$(CC) $(CFLAGS) $(WARN_$(REAL)) $(CPPFLAGS) -c $< -o $@
$(APP_OBJS): $(BUILD)/%.o: %.c
\t@mkdir -p $(@D)
\t$(CC) $(CFLAGS) $(WARN_$(REAL)) $(CPPFLAGS) $(BOARD_CFLAGS) -c $< -o $@
$(BOARD_OBJS): $(BUILD)/%.o: %.c
\t@mkdir -p $(@D)
\t$(CC) $(ARCH) -std=c99 -O2 -ffp-contract=off -ffunction-sections -fdata-sections $(BOARD_WARN) -MMD -MP \\
\t  $(CPPFLAGS) $(BOARD_CFLAGS) -c $< -o $@

clean:
\trm -rf $(BUILD)

-include $(OBJS:.o=.d)
"""


def _plain(name: str) -> str:
    """A spec name as it may appear in a Makefile comment or a README (no newlines, no ``$``)."""
    return "".join(c if c.isalnum() or c in " _-.,+()#" else "_" for c in name)[:64]


def _readme(spec: ControllerSpec, order: int, real: str, chain_sources: list[str]) -> str:
    numbers = config_numbers(spec)
    limits = spec.limits
    blocks = ", ".join(Path(p).stem for p in chain_sources)
    return f"""# Firmware: controller '{_plain(spec.name)}' on an Arm Cortex-M4F

Written by ehatrack {__version__} (`ehatrack export SPEC --target cortex-m4`) from `spec.toml`:
a {spec.kind} controller, state order {order}{" (PID: no state feedback)" if order == 0 else ""},
Ts = {spec.ts!r} s, reference preview P = {spec.preview} samples, command {limits.u_min!r} to
{limits.u_max!r} V, safe command {limits.u_fault!r} V.  The chain runs in {real}
({"the M4F's single-precision FPU" if real == "float" else "binary64 in software routines"}).

## Build

    make                  # arm-none-eabi-gcc (Debian/Ubuntu: gcc-arm-none-eabi libnewlib-arm-none-eabi)
    make REAL=double      # the chain in binary64: the host's numbers bit for bit, about 16x slower

gives `build/firmware.elf`, `.bin` (to flash at the start of the code memory) and `.map`.
The controller step is compiled for order {order} alone (`EHA_FIXED_ORDER`, `ORDER` in the
Makefile), with the valve overlap / friction compensation and the reference-scheduled gains with
the valve's learned inverse only where the spec uses them (`EHA_WITH_COMPENSATION`, `COMPENSATION`;
`EHA_WITH_SCHEDULE`, `SCHEDULE`) and without iterative learning; a configuration of another
order, or one asking for a block left out, is refused at start.

## The loop (app/main.c)

    main():    board_init(); eha_controller_init(CONTROLLER_CONFIG) (refused: safe command, halt);
               y_start = board_read_position_mm(); reset at rest at y_start and r(0);
               SysTick every Ts; sleep between samples
    SysTick:   y = board_read_position_mm(); r = board_reference_mm(k + {spec.preview}, y_start);
               u = eha_controller_step(y, r); board_write_command_v(u); k += 1

`u` has been through the chain's safety block (command limits, rate limit, stroke guard).  A
fault exception, a refused configuration or a Ts that SysTick cannot count at the core clock
writes the safe command and calls `board_halt`.  `firmware_status` (board.h) shows a debugger the
samples run, the overruns (samples whose work outlasted Ts) and whether the stroke guard tripped.

## Your board

Put your settings in `board.mk` (the Makefile includes it; the export never writes it) and your
own files beside it:

    BOARD_SRCS += board/my_board.c          # hooks that replace app/board_weak.c's (weak)
    BOARD_CFLAGS += -DBOARD_CORE_CLOCK_HZ=168000000u
    LDSCRIPT = board/my_part.ld             # or edit the MEMORY lines of a copy of target/mps2_an386.ld

The hooks (`app/board.h`): `board_init`, `board_read_position_mm` (mm), `board_reference_mm`
(r(k) in mm; the default holds y_start), `board_write_command_v` (V), `board_halt`.  The
defaults read an ADC register and write a DAC register with linear scaling: position =
`BOARD_ADC_OFFSET_MM + BOARD_ADC_MM_PER_COUNT * counts` (as shipped 300 mm / 4095 counts), DAC
counts = `(u - BOARD_DAC_V_AT_ZERO) / BOARD_DAC_V_PER_COUNT` (as shipped -10 V at 0, 20 V / 4095
counts: a 12-bit DAC and an amplifier), on two memory words unless you name the registers
(`BOARD_ADC_REG`, `BOARD_DAC_REG`; board.h shows an STM32F4's).

`target/` is the start-up code and linker script of Arm's MPS2 AN386 board (Cortex-M4F, 25 MHz,
code at 0, data at 0x20000000), which QEMU models: `qemu-system-arm -machine mps2-an386 -kernel
build/firmware.elf`.  For another Cortex-M4F only the linker script's MEMORY lines and the core
clock change; the vector table uses SysTick only, which every Cortex-M has.

## Sources

`eha/` holds ehatrack's controller chain ({blocks}): C99, no heap, no globals.  `app/controller_config.h`
is the spec's numbers ({numbers["n"]} states, {numbers.get("ff_nb", 0)}/{numbers.get("ff_na", 0)}
feedforward coefficients).  `ehatrack export ... --force` rewrites the files in `MANIFEST` (a
new spec, a newer ehatrack) and leaves `board.mk` and your files alone.

What was tested (ehatrack's `tests/test_firmware_export.py`): a project like this one builds with
`make`; its image runs on QEMU's mps2-an386 with board hooks that close the loop through eq. (10)
as a linear plant, and the commands equal the host's `simulate()` bit for bit with `REAL=double`,
within 1e-3 V in float; an overrun is counted; a fault or a refused configuration ends at the safe
command; the default hooks give the stated scaling.
"""


def project_files(spec: ControllerSpec, real: str = "float") -> tuple[dict[str, bytes], int]:
    """The project's files (path in the folder -> contents) and the step's order.

    Parameters
    ----------
    spec : ControllerSpec
        The controller (checked by :func:`check_runnable`).
    real : {"float", "double"}
        The chain's arithmetic type by default (``make REAL=...`` changes it).
    """
    order = check_runnable(spec, real)
    root = csources.csrc_dir()
    files: dict[str, bytes] = {}
    chain = csources.files([csources.CHAIN])
    for rel in chain:
        files[f"{CHAIN_DIR}/{rel}"] = (root / rel).read_bytes()
    for dest, rel in APP_FILES.items():
        files[dest] = (root / rel).read_bytes()
    chain_sources = [f"{CHAIN_DIR}/{p}" for p in chain if p.endswith(".c")]
    files["app/controller_config.h"] = spec_to_c_header(spec, CONFIG_SYMBOL).encode("ascii")
    files["spec.toml"] = spec_text(spec, ".toml").encode("utf-8")
    files["Makefile"] = _makefile(spec, order, real, chain_sources).encode("utf-8")
    files["README.md"] = _readme(spec, order, real, chain_sources).encode("utf-8")
    names = sorted([*files, MANIFEST])
    files[MANIFEST] = ("".join(f"{n}\n" for n in names)).encode("utf-8")
    return files, order


def _write(path: Path, data: bytes) -> None:
    """Write through a temporary file and a rename: a symlink in the way is replaced, not followed."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def export_firmware(
    spec: ControllerSpec, folder, *, target: str = "cortex-m4", real: str = "float", force: bool = False
) -> FirmwareExport:
    """Write the firmware project of ``spec`` into ``folder``.

    Parameters
    ----------
    spec : ControllerSpec
        The controller.
    folder : str or Path
        The project folder: created if missing; an existing one must be empty unless ``force``.
    target : str
        One of :data:`TARGETS`.
    real : {"float", "double"}
        The chain's arithmetic type by default.
    force : bool
        Write into a folder that is not empty, replacing the files of the project's own names
        (those in ``MANIFEST``); other files (``board.mk``, the user's) are left as they are.

    Raises
    ------
    EhatrackError
        For a target that is not known, a spec it cannot run (:func:`check_runnable`), a folder
        that is a file or not empty (without ``force``), or a project file's place taken by
        something other than a file.  Nothing is written then.
    """
    if target not in TARGETS:
        raise EhatrackError(f"unknown target {target!r}; known: {', '.join(TARGETS)}")
    files, order = project_files(spec, real)
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise EhatrackError(f"{folder} is not a folder: give a folder for the firmware project")
    entries = sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []
    if entries and not force:
        shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
        raise EhatrackError(
            f"{folder} is not empty ({shown}): give an empty or new folder, or --force to replace the "
            f"export's own files there (your board.mk and other files are kept)"
        )
    replaced = []
    for rel in files:
        parts = Path(rel).parts
        for i in range(1, len(parts)):
            p = folder.joinpath(*parts[:i])
            if p.is_symlink() or (p.exists() and not p.is_dir()):
                raise EhatrackError(f"{p} is in the way of the project's folder {'/'.join(parts[:i])}: move it away")
        path = folder / rel
        if path.is_dir() and not path.is_symlink():
            raise EhatrackError(f"{path} is a folder in the way of the project's file {rel}: move it away")
        if path.is_symlink() or path.exists():
            replaced.append(rel)
    for rel, data in files.items():
        path = folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        _write(path, data)
    return FirmwareExport(folder, tuple(sorted(files)), tuple(sorted(replaced)), order, real)


def object_sizes(map_file: Path, build_dir: Path) -> dict[str, dict[str, int]]:
    """Bytes each object put into a built project's image, by source path or library member.

    Parameters
    ----------
    map_file : Path
        ``build/firmware.map``.
    build_dir : Path
        The build folder the map's object paths start with.

    Returns
    -------
    dict
        ``eha/src/control/sfb.c``, ``app/main.c``, ... or ``libm.a(libm_a-ef_pow.o)`` ->
        ``{"text", "data", "bss"}`` bytes.
    """
    out: dict[str, dict[str, int]] = {}
    prefix = Path(build_dir).as_posix().rstrip("/") + "/"
    for obj, sizes in cortex_m.map_sizes(map_file).items():
        if obj.startswith(prefix) and obj.endswith(".o"):
            key = obj[len(prefix) :].removesuffix(".o") + ".c"
        else:
            key = Path(obj).name  # libgcc.a(_arm_addsubdf3.o): the archive and its member
        entry = out.setdefault(key, {"text": 0, "data": 0, "bss": 0})
        for kind, value in sizes.items():
            entry[kind] += value
    return out
