"""The C library as a C user gets it: installed by CMake, found by CMake and by pkg-config.

``cmake --install`` puts the library, its headers, ``ehatrackConfig.cmake`` and
``eharuntime.pc`` into a temporary prefix; a small program (``examples/c/track.c``) that
includes a header written by ``ehatrack export`` is built against that prefix once through
``find_package(ehatrack)`` and once through ``pkg-config``, and run over the paper's trajectory:
its log equals the Python runner's on the same spec and model, sample for sample.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ehatrack.design.api import paper_designs
from ehatrack.experiment.trajectory import paper_trajectory
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.runtime.simulate import simulate
from ehatrack.spec.cheader import spec_to_c_header

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "c"

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("cmake") is None or shutil.which("cc") is None, reason="needs cmake and cc"),
]


def _run(cmd, **kw):
    done = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert done.returncode == 0, f"{' '.join(map(str, cmd))}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
    return done


@pytest.fixture(scope="module")
def prefix(tmp_path_factory) -> Path:
    """The C library built and installed into a fresh prefix, as a user does it."""
    tmp = tmp_path_factory.mktemp("c")
    build, prefix = tmp / "build", tmp / "prefix"
    _run(["cmake", "-S", ROOT / "csrc", "-B", build, "-DEHA_BUILD_TESTS=OFF", "-DCMAKE_BUILD_TYPE=Release"])
    _run(["cmake", "--build", build, "-j", "2"])
    _run(["cmake", "--install", build, "--prefix", prefix])
    return prefix


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The paper's DSMC exported as a header, the trajectory as a text file, the Python run."""
    tmp = tmp_path_factory.mktemp("spec")
    spec = paper_designs()["DSMC"]
    (tmp / "dsmc_config.h").write_text(spec_to_c_header(spec, "EHA_CONFIG_DSMC"))
    ref = paper_trajectory(spec.ts).r
    np.savetxt(tmp / "reference.txt", ref, fmt="%.17g")
    res = simulate(spec, LinearPlant(spec.model), ref)
    return tmp, res


def test_the_install_holds_what_a_c_user_needs(prefix):
    lib = next(p for p in ("lib", "lib64") if (prefix / p).is_dir())
    for need in (
        f"{lib}/libeharuntime.a",
        f"{lib}/libeharuntime_rt.a",
        f"{lib}/cmake/ehatrack/ehatrackConfig.cmake",
        f"{lib}/cmake/ehatrack/ehatrackConfigVersion.cmake",
        f"{lib}/pkgconfig/eharuntime.pc",
        f"{lib}/pkgconfig/eharuntime_rt.pc",
        "include/eha/common.h",
        "include/eha/control/controller.h",
        "include/eha/run/runner.h",
        "bin/eharun",
    ):
        assert (prefix / need).is_file(), need
    assert not list(prefix.rglob("internal.h")), "private headers are not installed"
    usage = subprocess.run([prefix / "bin" / "eharun"], capture_output=True, text=True)
    assert usage.returncode == 2 and "eharun" in usage.stderr, usage.stderr


def _check_log(text: str, res) -> None:
    rows = np.array([line.split() for line in text.splitlines()], dtype=float)
    assert rows.shape == (res.y.size, 3)
    assert np.array_equal(rows[:, 0], np.arange(res.y.size))
    # the same C code on the same numbers: equal to the last bit (printed with 17 digits)
    assert np.array_equal(rows[:, 1], res.y), np.max(np.abs(rows[:, 1] - res.y))
    assert np.array_equal(rows[:, 2], res.u), np.max(np.abs(rows[:, 2] - res.u))


def test_find_package_builds_a_program_that_tracks_like_python(prefix, exported, tmp_path):
    spec_dir, res = exported
    build = tmp_path / "b"
    _run(
        [
            "cmake",
            "-S",
            EXAMPLE,
            "-B",
            build,
            f"-DCMAKE_PREFIX_PATH={prefix}",
            f"-DEHA_SPEC_HEADER={spec_dir / 'dsmc_config.h'}",
        ]
    )
    _run(["cmake", "--build", build])
    _check_log(_run([build / "track", spec_dir / "reference.txt"]).stdout, res)


@pytest.mark.skipif(shutil.which("pkg-config") is None, reason="needs pkg-config")
def test_pkg_config_builds_the_same_program(prefix, exported, tmp_path):
    spec_dir, res = exported
    lib = next(p for p in ("lib", "lib64") if (prefix / p).is_dir())
    env = {**os.environ, "PKG_CONFIG_PATH": str(prefix / lib / "pkgconfig")}
    flags = _run(["pkg-config", "--cflags", "--libs", "eharuntime"], env=env).stdout.split()
    assert f"-I{prefix}/{lib}/pkgconfig/../../include" in flags or any("include" in f for f in flags)
    exe = tmp_path / "track"
    _run(
        [
            "cc",
            "-std=c99",
            "-O2",
            "-Wall",
            "-Wextra",
            "-Werror",
            f"-I{spec_dir}",
            '-DEHA_SPEC_HEADER="dsmc_config.h"',
            "-DEHA_SPEC_SYMBOL=EHA_CONFIG_DSMC",
            EXAMPLE / "track.c",
            "-o",
            exe,
            *flags,
        ]
    )
    _check_log(_run([exe, spec_dir / "reference.txt"]).stdout, res)
    assert _run(["pkg-config", "--modversion", "eharuntime"], env=env).stdout.strip() == _version()


def _version() -> str:
    import ehatrack

    return ehatrack.__version__


def test_the_core_builds_without_the_real_time_part(tmp_path):
    """What macOS and Windows get (EHA_RT=OFF): the core library and the Python library without
    POSIX threads, sockets or clocks, and the core's own tests passing."""
    build = tmp_path / "core"
    _run(["cmake", "-S", ROOT / "csrc", "-B", build, "-DEHA_RT=OFF", "-DEHA_PYTHON_MODULE=ON", "-DEHA_WERROR=ON"])
    _run(["cmake", "--build", build, "-j", "2"])
    assert not list(build.glob("libeharuntime_rt*")) and not (build / "eharun").exists()
    symbols = _run(["nm", "-D", "--defined-only", build / "_eharuntime.so"]).stdout
    assert " eha_controller_step" in symbols and " eha_rt_" not in symbols
    assert "pthread" not in _run(["nm", "-D", "--undefined-only", build / "_eharuntime.so"]).stdout
    done = _run(["ctest", "--test-dir", build, "--output-on-failure"])
    assert "tests passed" in done.stdout and "test_rt" not in done.stdout
