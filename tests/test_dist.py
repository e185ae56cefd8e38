"""What a user gets from a package index: the sdist, a wheel built from it, a fresh venv.

``make dist`` builds the sdist, then the wheel from the unpacked sdist (so a file the sdist lacks
fails the build), and repairs it with auditwheel.  The wheel is installed into a new virtual
environment outside the repository with its base dependencies only (from PyPI), and run from
another folder: ``ehatrack reproduce --figures none``, the README's first Python snippet, and a
command that needs an extra this install does not have.  Slow (a build and a download of the
base dependencies): CI runs it with ``--runslow``.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import tarfile
import time
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VERSION = re.search(r'#define EHA_VERSION "([0-9.]+)"', (ROOT / "csrc/include/eha/common.h").read_text())[1]

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    done = subprocess.run(
        ["make", "-s", "dist", f"DIST={out}"], cwd=ROOT, capture_output=True, text=True, env=_env_without_venv()
    )
    assert done.returncode == 0, (done.stdout + done.stderr)[-4000:]
    return out


@pytest.fixture(scope="module")
def fresh(dist, tmp_path_factory) -> Path:
    """A new venv outside the repository with the wheel and its base dependencies installed."""
    env_dir = tmp_path_factory.mktemp("venv") / "base"
    venv.create(env_dir, with_pip=True)
    wheel = _one(dist, "*.whl")
    done = subprocess.run(
        [str(env_dir / "bin" / "python"), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", str(wheel)],
        capture_output=True,
        text=True,
        env=_env_without_venv(),
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return env_dir


def _env_without_venv() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME")}
    env["MPLBACKEND"] = "Agg"
    return env


def _one(folder: Path, pattern: str) -> Path:
    found = sorted(folder.glob(pattern))
    assert len(found) == 1, f"{pattern} in {folder}: {[p.name for p in found]}"
    return found[0]


def test_the_sdist_holds_what_the_build_needs(dist):
    sdist = _one(dist, "*.tar.gz")
    assert sdist.name == f"ehatrack-{VERSION}.tar.gz"
    with tarfile.open(sdist) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    for need in (
        "LICENSE",
        "README.md",
        "pyproject.toml",
        "csrc/CMakeLists.txt",
        "csrc/cmake/install.cmake",
        "csrc/include/eha/common.h",
        "csrc/include/eha/control/controller.h",
        "csrc/apps/eharun.c",
        "src/ehatrack/py.typed",
        "src/ehatrack/data/twin_default.toml",
        "examples/experiment.toml",
        "docs/file-formats.md",
        "docs/cli.md",
    ):
        assert need in names, f"the sdist lacks {need}"
    assert not [n for n in names if n.endswith(".so") or n.startswith(("build/", ".venv/"))]


def test_one_py3_none_manylinux_wheel(dist):
    wheel = _one(dist, "*.whl")
    tag = r"py3-none-manylinux_\d+_\d+_x86_64(\.manylinux\w+)*"
    assert re.fullmatch(rf"ehatrack-{re.escape(VERSION)}-{tag}\.whl", wheel.name), wheel.name
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        meta = zf.read(f"ehatrack-{VERSION}.dist-info/METADATA").decode()
    assert {"ehatrack/runtime/_eharuntime.so", "ehatrack/py.typed", "ehatrack/_version.py"} <= names
    # the C sources and headers ship too (ehatrack fmu compiles them; C users find the headers)
    assert {"ehatrack/_csrc/include/eha/common.h", "ehatrack/_csrc/src/common/common.c"} <= names
    assert f"ehatrack-{VERSION}.dist-info/licenses/LICENSE" in names
    assert "Classifier: Programming Language :: C" in meta and "License-Expression: MIT" in meta
    assert "Provides-Extra: campaign" in meta and "Provides-Extra: all" in meta
    print(f"\n{wheel.name}: {wheel.stat().st_size / 1024:.0f} KiB")


def test_the_wheel_runs_in_a_fresh_venv_from_another_folder(fresh, tmp_path):
    py, exe = fresh / "bin" / "python", fresh / "bin" / "ehatrack"
    env = _env_without_venv()
    work = tmp_path / "elsewhere"
    work.mkdir()
    done = subprocess.run(
        [str(exe), "reproduce", "--figures", "none", "--quiet", "--json", "--out", "out"],
        cwd=work,
        capture_output=True,
        text=True,
        env=env,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert (work / "out" / "report.html").is_file() and json.loads((work / "out" / "results.json").read_text())
    where = subprocess.run(
        [str(py), "-c", "import ehatrack.runtime.binding as b; print(b._library_path())"],
        cwd=work,
        capture_output=True,
        text=True,
        env=env,
    )
    assert str(fresh) in where.stdout and str(ROOT) not in where.stdout, where.stdout + where.stderr

    snippet = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)[0]
    done = subprocess.run([str(py), "-c", snippet], cwd=work, capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "DSMC on the twin" in done.stdout


def test_a_command_needing_a_missing_extra_names_it(fresh, tmp_path):
    done = subprocess.run(
        [str(fresh / "bin" / "ehatrack"), "campaign", str(ROOT / "examples" / "campaign.toml"), "--out", "c"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env=_env_without_venv(),
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'ehatrack[campaign]'" in lines[0], done.stderr


def test_the_base_install_is_light(fresh):
    """Size, package count and import times of the base install (printed for the release notes)."""
    py = str(fresh / "bin" / "python")
    listed = subprocess.run(
        [py, "-m", "pip", "list", "--format", "json", "--disable-pip-version-check"], capture_output=True, text=True
    )
    names = {p["name"].lower() for p in json.loads(listed.stdout)} - {"pip", "setuptools"}
    for extra in ("pyarrow", "dask", "distributed", "optuna", "nidaqmx", "h5py"):
        assert extra not in names, f"{extra} is in the base install"
    site = next((fresh / "lib").glob("python3*/site-packages"))
    size = sum(p.stat().st_size for p in site.rglob("*") if p.is_file() and "/pip/" not in str(p))
    times = {}
    for mod in ("ehatrack", "ehatrack.ident", "ehatrack.design", "ehatrack.cli"):
        t0 = time.perf_counter()
        subprocess.run([py, "-c", f"import {mod}"], check=True)
        times[mod] = time.perf_counter() - t0
    print(
        f"\nbase install: {size / 1e6:.0f} MB in {len(names)} packages; import (s, a new interpreter each): "
        + ", ".join(f"{m} {t:.2f}" for m, t in times.items())
    )
    assert size < 500e6, f"the base install grew to {size / 1e6:.0f} MB"
