"""``ehatrack export SPEC --target cortex-m4 -o DIR``: the firmware project, built and run.

* the folder holds the chain's sources (the cross build's one list, so new blocks come along),
  the spec's header, main.c, the board's hooks, start-up code, linker script and a Makefile;
* a spec the target cannot run and a folder that is not empty (without --force) are refused
  with one line, and nothing is written; --force replaces the export's own files only;
* ``make`` builds it with arm-none-eabi-gcc, without a warning, the chain under 8 KiB;
* the image runs on QEMU's mps2-an386, SysTick-driven, with board hooks that close the loop
  through eq. (10) as the bench's linear plant (``firmware_sim_board.c``, named in ``board.mk``
  as a user names their own board): over the paper's 40,000 samples the commands equal the
  host's ``simulate()`` bit for bit with ``REAL=double`` and within 1e-3 V in float.

The build and the run skip, with the reason, where the cross toolchain or QEMU is missing
(``make test`` installs them as root on Debian).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from ehatrack.cli import main as cli_main
from ehatrack.deploy import cortex_m, csources, firmware
from ehatrack.design.api import paper_designs
from ehatrack.errors import EhatrackError
from ehatrack.experiment.trajectory import paper_trajectory
from ehatrack.model.discrete import paper_model
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.runtime.simulate import simulate
from ehatrack.spec.controller_spec import ControllerSpec, Learning
from ehatrack.spec.files import load_spec, save_spec

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TOOLS, WHY = cortex_m.find_tools()
needs_toolchain = pytest.mark.skipif(TOOLS is None, reason=WHY)
needs_qemu = pytest.mark.skipif(
    TOOLS is None or TOOLS.qemu is None,
    reason=WHY or f"qemu-system-arm with the {cortex_m.QEMU_MACHINE} board is not installed",
)
#: Float32 against double over the paper trajectory (measured 3.2e-4 V; tests/test_cortex_m.py).
FLOAT_BOUND_U_V = 1e-3
#: Where the emulated board's hooks and what they need come from (csrc/targets/cortex-m).
SIM_FILES = ("firmware_sim_board.c", "semihost.c", "semihost.h", "bench.h")
SIM_BOARD_MK = (
    "BOARD_SRCS += sim/firmware_sim_board.c sim/semihost.c sim/src/plant/linear.c sim/src/common/rng.c\n"
    "BOARD_CFLAGS += -Isim -Isim/include -Isim/src\n"
)


def _plant() -> LinearPlant:
    return LinearPlant(paper_model(), deadband=0.1, noise_std=0.05, seed=1)


@pytest.fixture(scope="module")
def specs():
    """The paper's three designs and the tuned bench controller (examples/best_spec.toml: LQR with
    a disturbance state, order 4, and the valve overlap compensation, a block of its own)."""
    return {**paper_designs(), "BEST": load_spec(EXAMPLES / "best_spec.toml")}


def _cli(*argv) -> int:
    try:
        return cli_main(list(map(str, argv)))
    except SystemExit as exc:  # argparse
        return int(exc.code)


# --- what the folder holds -------------------------------------------------------------------


def test_project_holds_the_chain_main_board_startup_and_makefile(specs, tmp_path):
    done = firmware.export_firmware(specs["DSMC"], tmp_path / "fw")
    files = set(done.files)
    chain = csources.files([csources.CHAIN])
    assert {f"eha/{p}" for p in chain} <= files
    for p in ("app/main.c", "app/board.h", "app/board_weak.c", "app/controller_config.h", "Makefile", "README.md"):
        assert p in files
    assert {"target/startup.c", "target/startup.h", "target/mps2_an386.ld", "spec.toml", "MANIFEST"} <= files
    on_disk = {p.relative_to(done.folder).as_posix() for p in done.folder.rglob("*") if p.is_file()}
    assert on_disk == files
    assert (done.folder / "MANIFEST").read_text().split() == sorted(files)
    make = (done.folder / "Makefile").read_text()
    for p in chain:
        if p.endswith(".c"):
            assert f"eha/{p}" in make  # every source of the list is built, a new block included
    assert "ORDER ?= 3" in make and "REAL ?= float" in make and "-include board.mk" in make
    for flag in (*cortex_m.ARCH_FLAGS, *cortex_m.C_FLAGS, *cortex_m.LINK_FLAGS):
        assert flag in make
    header = (done.folder / "app/controller_config.h").read_text()
    assert "static const eha_controller_config_t CONTROLLER_CONFIG" in header
    assert done.order == 3 and done.real == "float" and done.replaced == ()


def test_orders_follow_the_spec(specs, tmp_path):
    assert firmware.export_firmware(specs["PID"], tmp_path / "pid").order == 0
    assert firmware.check_runnable(specs["LQR"]) == 3
    assert firmware.check_runnable(specs["BEST"]) == 4  # 3 states and the disturbance
    assert "ORDER ?= 4" in firmware.project_files(specs["BEST"])[0]["Makefile"].decode()


def test_not_empty_folder_is_refused_and_left_alone(specs, tmp_path):
    d = tmp_path / "mine"
    d.mkdir()
    (d / "main.c").write_text("my firmware\n")
    with pytest.raises(EhatrackError, match=r"is not empty \(main.c\).*--force"):
        firmware.export_firmware(specs["DSMC"], d)
    assert [p.name for p in d.iterdir()] == ["main.c"]
    assert (d / "main.c").read_text() == "my firmware\n"


def test_force_replaces_the_exports_own_files_only(specs, tmp_path):
    d = tmp_path / "fw"
    firmware.export_firmware(specs["DSMC"], d)
    (d / "board.mk").write_text("BOARD_SRCS += board/mine.c\n")
    (d / "board").mkdir()
    (d / "board/mine.c").write_text("/* mine */\n")
    (d / "app/controller_config.h").write_text("stale\n")
    outside = tmp_path / "outside.txt"
    outside.write_text("keep\n")
    (d / "README.md").unlink()
    (d / "README.md").symlink_to(outside)  # replaced by a file, never written through
    done = firmware.export_firmware(specs["LQR"], d, force=True)
    assert "app/controller_config.h" in done.replaced and "README.md" in done.replaced
    assert "LQR" in (d / "app/controller_config.h").read_text()
    assert (d / "board.mk").read_text() == "BOARD_SRCS += board/mine.c\n"
    assert (d / "board/mine.c").read_text() == "/* mine */\n"
    assert outside.read_text() == "keep\n" and not (d / "README.md").is_symlink()


def test_things_in_the_way_are_refused(specs, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(EhatrackError, match="is not a folder"):
        firmware.export_firmware(specs["DSMC"], f)
    d = tmp_path / "fw"
    d.mkdir()
    (d / "app").write_text("a file where the folder goes")
    with pytest.raises(EhatrackError, match="in the way"):
        firmware.export_firmware(specs["DSMC"], d, force=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "fw2").mkdir()
    (tmp_path / "fw2" / "eha").symlink_to(elsewhere)  # would write outside the folder
    with pytest.raises(EhatrackError, match="in the way"):
        firmware.export_firmware(specs["DSMC"], tmp_path / "fw2", force=True)
    assert list(elsewhere.iterdir()) == []


def test_a_spec_the_target_cannot_run_is_refused(specs):
    learning = dataclasses.replace(specs["BEST"], ilc=Learning(gain=0.5))
    with pytest.raises(EhatrackError, match="iterative learning needs a trial's record in memory"):
        firmware.check_runnable(learning)
    tiny = ControllerSpec.pid(kp=1.8, ki=1e-46)
    with pytest.raises(EhatrackError, match=r"ki = 1e-46 rounds to 0 in the target's float.*--real double"):
        firmware.check_runnable(tiny)
    assert firmware.check_runnable(tiny, "double") == 0  # binary64 holds it
    slow = ControllerSpec.pid(kp=1.8, ts=1.0)
    with pytest.raises(EhatrackError, match=r"Ts = 1.0 s is 2.5e\+07 ticks of the 25 MHz core clock; SysTick counts"):
        firmware.check_runnable(slow)
    with pytest.raises(EhatrackError, match="unknown target 'cortex-m7'"):
        firmware.export_firmware(slow, "unused", target="cortex-m7")


def test_cli_writes_the_project_and_refuses_in_one_line(specs, tmp_path, capsys):
    spec = tmp_path / "dsmc.toml"
    save_spec(specs["DSMC"], spec)
    d = tmp_path / "fw"
    assert _cli("export", spec, "--target", "cortex-m4", "-o", d) == 0
    out = capsys.readouterr().out
    assert f"wrote {len(firmware.project_files(specs['DSMC'])[0])} files to {d}" in out and "make -C" in out
    assert _cli("export", spec, "--target", "cortex-m4", "-o", d) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is not empty" in err and "Traceback" not in err
    assert _cli("export", spec, "--target", "cortex-m4", "-o", d, "--force") == 0
    n_files = len(firmware.project_files(specs["DSMC"])[0])
    assert f"{n_files} of them replaced" in capsys.readouterr().out
    # a model of order 9, beyond the runtime's compiled limit: refused as the spec is read
    doc = tomllib.loads(spec.read_text())
    doc["model"]["den"], doc["model"]["num"] = [1.0] + [0.0] * 8 + [-0.1], [1.0]
    big = tmp_path / "big.toml"
    big.write_text(tomli_w.dumps(doc))
    assert _cli("export", big, "--target", "cortex-m4", "-o", tmp_path / "big") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the runtime's limit" in err, err
    assert not (tmp_path / "big").exists()
    for argv, message in (
        (("--target", "cortex-m4", "-o", tmp_path / "x.h"), "is the project folder"),
        (("--target", "cortex-m4", "-o", tmp_path / "y", "--symbol", "S"), "CONTROLLER_CONFIG"),
        (("-o", tmp_path / "z.h", "--force"), "go with --target"),
        (("--target", "cortex-m4", "-o", tmp_path / "w", "--real", "half"), "float, double"),
    ):
        assert _cli("export", spec, *argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err


# --- built with the cross toolchain ----------------------------------------------------------


def _make(folder: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "MAKEFLAGS": ""}
    proc = subprocess.run(["make", "-C", str(folder), *args], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "warning" not in (proc.stdout + proc.stderr).lower(), proc.stderr[-3000:]
    return proc


@pytest.fixture(scope="module")
def dsmc_built(specs, tmp_path_factory):
    if TOOLS is None:
        pytest.skip(WHY)
    d = tmp_path_factory.mktemp("fw") / "dsmc"
    firmware.export_firmware(specs["DSMC"], d)
    _make(d)
    return d


@needs_toolchain
def test_project_builds_and_the_chain_is_under_8_kib(dsmc_built):
    d = dsmc_built
    assert (d / "build/firmware.elf").is_file() and (d / "build/firmware.bin").stat().st_size > 0
    sizes = firmware.object_sizes(d / "build/firmware.map", Path("build"))
    chain = {k: v for k, v in sizes.items() if k.startswith("eha/")}
    assert "eha/src/control/controller.c" in chain and "eha/src/control/sfb.c" in chain
    # blocks the spec does not use are left out (EHA_WITH_COMPENSATION=0, EHA_WITH_ILC=0)
    assert "eha/src/control/compensation.c" not in chain and "eha/src/control/ilc.c" not in chain
    assert all(v["data"] == 0 and v["bss"] == 0 for v in chain.values())  # instances are the caller's
    assert 2000 < sum(v["text"] for v in chain.values()) < 8192
    symbols = cortex_m.symbol_sizes(cortex_m.BenchBuild(d / "build/firmware.elf", d, "cortex-m4", "float", ()))
    assert 0 < symbols["eha_controller_step"] < 4096  # one order's body, not four (4,900 B before the compensation)


@needs_toolchain
def test_other_configurations_build(specs, tmp_path):
    d = tmp_path / "pid"
    firmware.export_firmware(specs["PID"], d)
    _make(d)
    sizes = firmware.object_sizes(d / "build/firmware.map", Path("build"))
    assert "eha/src/control/observer.c" not in sizes  # order 0: no state-feedback path linked
    best = tmp_path / "best"
    firmware.export_firmware(specs["BEST"], best)
    _make(best)
    assert "eha/src/control/compensation.c" in firmware.object_sizes(best / "build/firmware.map", Path("build"))
    _make(d, "REAL=double", "BUILD=build-double")
    assert (d / "build-double/firmware.elf").is_file()


# --- run on the emulated board ---------------------------------------------------------------


def _with_sim_board(folder: Path, ref: np.ndarray, variant: str = "") -> None:
    """Name the emulated board's hooks in board.mk, as a user names their own board (``variant``:
    more BOARD_CFLAGS, e.g. ``-DSIM_SLOW_SAMPLE=5``)."""
    sim = folder / "sim"
    csources.copy_tree([csources.LINEAR_PLANT], sim)
    for name in SIM_FILES:
        shutil.copyfile(csources.csrc_dir() / cortex_m.TARGET_DIR / name, sim / name)
    (sim / "sim_plant.h").write_text("\n".join(cortex_m.plant_setup_lines(_plant())), encoding="ascii")
    (folder / "board.mk").write_text(SIM_BOARD_MK + (f"BOARD_CFLAGS += {variant}\n" if variant else ""))
    (folder / "ref.bin").write_bytes(np.ascontiguousarray(ref, dtype="<f8").tobytes())


def _run(folder: Path, build: str = "build", timeout: float = 900) -> subprocess.CompletedProcess:
    assert TOOLS is not None
    cmd = cortex_m.qemu_command(TOOLS, folder / build / "firmware.elf", timer_driven=True)
    return subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=timeout)


def _bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype="<f8").view("<u8")


@pytest.fixture(scope="module")
def ref():
    return paper_trajectory().r


@needs_qemu
@pytest.mark.slow
@pytest.mark.parametrize("name", ["DSMC", "PID", "BEST"])
def test_double_image_on_the_emulated_board_is_the_host_run_bit_for_bit(name, specs, ref, tmp_path):
    d = tmp_path / name
    firmware.export_firmware(specs[name], d, real="double")
    _with_sim_board(d, ref)
    _make(d)
    proc = _run(d)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f"samples={ref.size} overruns=0 fault=0" in proc.stderr
    run = np.fromfile(d / "run.bin", dtype="<f8").reshape(3, ref.size)
    host = simulate(specs[name], _plant(), ref)
    assert np.array_equal(_bits(run[0]), _bits(host.u)), "u differs"
    assert np.array_equal(_bits(run[1]), _bits(host.y)), "measured y differs"
    assert np.array_equal(_bits(run[2]), _bits(host.y_true)), "true y differs"


@needs_qemu
@pytest.mark.slow
def test_float_image_on_the_emulated_board_tracks_the_host_run(specs, ref, tmp_path):
    d = tmp_path / "dsmc"
    firmware.export_firmware(specs["DSMC"], d)
    _with_sim_board(d, ref)
    _make(d)
    proc = _run(d)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f"samples={ref.size} overruns=0" in proc.stderr
    u = np.fromfile(d / "run.bin", dtype="<f8")[: ref.size]
    host = simulate(specs["DSMC"], _plant(), ref)
    assert np.max(np.abs(u - host.u)) <= FLOAT_BOUND_U_V
    assert not np.array_equal(u, host.u)  # binary32 is really there


@needs_qemu
@pytest.mark.parametrize(
    "name, make_arg",
    [
        ("DSMC", "ORDER=2"),  # a build for order 2 handed an order-3 configuration
        ("BEST", "COMPENSATION=0"),  # a build without the compensation handed a spec that uses it
    ],
)
def test_a_configuration_the_build_cannot_run_stops_at_the_safe_command(name, make_arg, specs, ref, tmp_path):
    d = tmp_path / name
    firmware.export_firmware(specs[name], d)
    _with_sim_board(d, ref[:10])
    _make(d, make_arg)
    proc = _run(d, timeout=120)
    assert proc.returncode == 10 + 1, proc.stderr[-2000:]  # board_halt(FIRMWARE_HALT_INIT)
    u_fault_uv = round(specs[name].limits.u_fault * 1e6)
    assert f"command {u_fault_uv} uV written before start (exception 0)" in proc.stderr
    assert "halted with code 1 (init status -1) after 0 samples" in proc.stderr


@needs_qemu
def test_a_sample_that_outlasts_ts_is_counted_as_an_overrun(specs, ref, tmp_path):
    d = tmp_path / "dsmc"
    firmware.export_firmware(specs["DSMC"], d)
    _with_sim_board(d, ref[:50], "-DSIM_SLOW_SAMPLE=5")  # sample 5 waits for the next tick
    _make(d)
    proc = _run(d, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "samples=50 overruns=1 fault=0" in proc.stderr  # and the loop went on


@needs_qemu
def test_a_fault_in_the_loop_writes_the_safe_command_and_halts(specs, ref, tmp_path):
    d = tmp_path / "dsmc"
    firmware.export_firmware(specs["DSMC"], d)
    _with_sim_board(d, ref[:50], "-DSIM_FAULT_SAMPLE=5")  # an undefined instruction in sample 5
    _make(d)
    proc = _run(d, timeout=120)
    assert proc.returncode == 10 + 99, proc.stderr[-2000:]  # board_halt(EHA_EXIT_FAULT)
    u_fault_uv = round(specs["DSMC"].limits.u_fault * 1e6)
    assert f"command {u_fault_uv} uV written during the run (exception 3)" in proc.stderr  # HardFault
    assert "halted with code 99 (init status 0) after 5 samples" in proc.stderr


@needs_qemu
@pytest.mark.parametrize("real", ["float", "double"])
def test_default_board_hooks_scale_as_documented(real, tmp_path):
    assert TOOLS is not None
    root = csources.csrc_dir()
    tdir = root / cortex_m.TARGET_DIR
    srcs = [tdir / "board_weak_check.c", tdir / "firmware/board_weak.c", tdir / "startup.c", tdir / "semihost.c"]
    flags = [*cortex_m.ARCH_FLAGS, *cortex_m.C_FLAGS, *(cortex_m.FLOAT_FLAGS if real == "float" else ())]
    incs = [f"-I{tdir / 'firmware'}", f"-I{tdir}", f"-I{root / 'include'}"]
    elf = tmp_path / "check.elf"
    link = [*cortex_m.LINK_FLAGS, f"-T{tdir / 'mps2_an386.ld'}"]
    cmd = [TOOLS.gcc, *flags, *incs, *map(str, srcs), *link, "-lm", "-o", str(elf)]
    build = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert build.returncode == 0, build.stderr[-3000:]
    proc = subprocess.run(cortex_m.qemu_command(TOOLS, elf), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "all hold" in proc.stderr, proc.stderr[-2000:]
