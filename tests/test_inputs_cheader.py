"""Generated C is safe by construction: names sanitised, symbols checked, the header compiles pedantically."""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ehatrack.cli import main
from ehatrack.design.api import design_all
from ehatrack.errors import EhatrackError
from ehatrack.spec.cheader import C_KEYWORDS, check_symbol, spec_to_c_header
from ehatrack.spec.files import save_spec


def _budget(share: float) -> int:
    """Examples for a test: ``share`` of the profile's budget (100 in `make test`, 1000 in CI)."""
    return max(5, int(settings.default.max_examples * share))


ROOT = Path(__file__).resolve().parents[1]
INCLUDE = ROOT / "csrc" / "include"
SPECS = design_all()
GCC = shutil.which("gcc")
needs_gcc = pytest.mark.skipif(GCC is None, reason="needs gcc to compile the generated header")
_FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fsyntax-only"]


def _compiles(tmp: Path, header: str, symbol: str, std: str = "-std=c99") -> subprocess.CompletedProcess:
    (tmp / "gen.h").write_text(header)
    (tmp / "use.c").write_text(
        f'#include "gen.h"\nint main(void) {{ return {symbol}.kind + {symbol}_PREVIEW + (int){symbol}_TS; }}\n'
    )
    flags = [std, *_FLAGS[1:]]
    return subprocess.run(
        [GCC, *flags, "-I", str(INCLUDE), "-I", str(tmp), str(tmp / "use.c")],
        capture_output=True,
        text=True,
    )


@needs_gcc
def test_a_name_that_closes_the_comment_stays_inside_it(tmp_path):
    spec = replace(SPECS["DSMC"], name="x */ int evil; /* ??/")
    text = spec_to_c_header(spec)
    first = text.splitlines()[0]
    assert first.startswith("/*") and first.endswith("*/") and first.count("*/") == 1
    assert "??" not in text  # no trigraph can splice the comment either
    proc = _compiles(tmp_path, text, "EHA_CONFIG_X_INT_EVIL")
    assert proc.returncode == 0, proc.stderr


@needs_gcc
@settings(max_examples=_budget(0.2), deadline=None)
@given(st.text(min_size=1, max_size=64).filter(lambda s: s.isprintable()))
def test_any_spec_name_gives_a_header_that_compiles(tmp_path_factory, name):
    spec = replace(SPECS["LQR"], name=name)
    text = spec_to_c_header(spec)
    symbol = re.search(r"eha_controller_config_t (\w+) =", text).group(1)
    proc = _compiles(tmp_path_factory.mktemp("h"), text, symbol)
    assert proc.returncode == 0, proc.stderr
    assert text.isascii()


@pytest.mark.parametrize(
    "symbol,why",
    [
        ("int", "keyword"),
        ("_Bool", "keyword"),
        ("bool", "keyword"),
        ("_config", "underscore"),
        ("9lives", "not a C identifier"),
        ("a-b", "not a C identifier"),
        ("café", "not a C identifier"),
        ("", "not a C identifier"),
        ("x" * 64, "64 characters"),
        ("sin", "C library"),
        ("M_PI", "C library"),
        ("INFINITY", "C library"),
        ("size_t", "C library"),
        ("my_t", "POSIX"),
        ("linux", "C library"),
        ("EHA_OK", "runtime's own"),
        ("eha_controller_init", "runtime's own"),
        ("x" * 60, "macro"),
    ],
)
def test_bad_symbols_are_refused(symbol, why):
    with pytest.raises(EhatrackError, match=why):
        check_symbol(symbol)


@needs_gcc
@pytest.mark.parametrize("symbol", ["dsmc_config", "EHA_CONFIG_BENCH_2", "Ctl", "x" * 55])
def test_good_symbols_compile(tmp_path, symbol):
    proc = _compiles(tmp_path, spec_to_c_header(SPECS["DSMC"], symbol), symbol)
    assert proc.returncode == 0, proc.stderr


@needs_gcc
@pytest.mark.slow
def test_every_name_the_headers_define_is_refused_or_compiles(tmp_path):
    # the identifiers gcc sees after the header's includes, in C99 and in the default GNU mode
    src = tmp_path / "inc.c"
    src.write_text('#include <math.h>\n#include "eha/control/controller.h"\n')
    names: set[str] = set()
    for std in ("-std=c99", "-std=gnu11"):
        macros = subprocess.run([GCC, std, "-I", str(INCLUDE), "-E", "-dM", str(src)], capture_output=True, text=True)
        names |= {line.split()[1].split("(")[0] for line in macros.stdout.splitlines() if line.startswith("#define")}
        code = subprocess.run([GCC, std, "-I", str(INCLUDE), "-E", "-P", str(src)], capture_output=True, text=True)
        names |= set(re.findall(r"\b[A-Za-z_]\w*\b", code.stdout))
    unsafe = []
    for name in sorted(names):
        try:
            check_symbol(name)
        except EhatrackError:
            continue
        for std in ("-std=c99", "-std=gnu11"):
            if _compiles(tmp_path, spec_to_c_header(SPECS["PID"], name), name, std).returncode != 0:
                unsafe.append(name)
                break
    assert not unsafe, f"accepted as symbols but do not compile: {unsafe}"


def test_keywords_cover_c99():
    assert {"restrict", "inline", "_Complex", "volatile", "register"} <= C_KEYWORDS


def test_export_cli_refuses_bad_output_and_symbols(tmp_path, capsys):
    spec = save_spec(SPECS["DSMC"], tmp_path / "dsmc.toml")
    cases = [
        (["-o", str(tmp_path / "x.h"), "--symbol", "int"], "is a C keyword"),
        (["-o", str(tmp_path)], "is a folder"),
        (["-o", str(tmp_path / "x.txt")], "must end in .h, .toml, .json"),
        (["-o", str(tmp_path / "nope" / "x.h")], "does not exist"),
        (["-o", str(tmp_path / "x.json"), "--symbol", "ok_name"], "goes with a .h output"),
    ]
    for extra, fragment in cases:
        assert main(["export", str(spec), *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert fragment in err and err.count("\n") == 0, err
    assert main(["export", str(spec), "-o", str(tmp_path / "ok.h"), "--symbol", "bench_dsmc"]) == 0
    assert "eha_controller_config_t bench_dsmc =" in (tmp_path / "ok.h").read_text()
