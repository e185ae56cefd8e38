"""The C fuzz target of the init functions (csrc/tests/fuzz_init.c), with a budget for CI.

ctest runs it with 20 000 inputs in every `make test` (plain and under
ASan/UBSan); here, with ``--runslow`` (CI), it runs a million seeded random
inputs under the sanitizers, and libFuzzer for a minute where clang has it.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CSRC = ROOT / "csrc"
CORPUS = sorted((CSRC / "tests" / "corpus" / "fuzz_init").iterdir())
SAN = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]


def _build(tmp: Path, cc: str, extra: list[str]) -> Path:
    exe = tmp / "fuzz_init"
    sources = sorted(str(p) for p in (CSRC / "src").rglob("*.c"))
    cmd = [cc, "-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Werror", *extra]
    cmd += ["-I", str(CSRC / "include"), "-I", str(CSRC / "src"), str(CSRC / "tests" / "fuzz_init.c"), *sources]
    subprocess.run([*cmd, "-lm", "-o", str(exe)], check=True, capture_output=True, text=True)
    return exe


def test_the_regression_corpus_is_kept():
    assert len(CORPUS) >= 2 and all(p.stat().st_size > 0 for p in CORPUS)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc to build the fuzz driver")
@pytest.mark.parametrize("seed", [11, 12])
def test_a_million_seeded_inputs_under_the_sanitizers(tmp_path, seed):
    exe = _build(tmp_path, "gcc", SAN)
    proc = subprocess.run([str(exe), "500000", str(seed), *map(str, CORPUS)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "no finding" in proc.stdout and "accepted and stepped" in proc.stdout


def _libfuzzer_clang() -> str | None:
    clang = shutil.which("clang")
    if clang is None:
        return None
    probe = subprocess.run(
        [clang, "-fsanitize=fuzzer", "-x", "c", "-", "-o", "/dev/null"],
        input="#include <stdint.h>\n#include <stddef.h>\nint LLVMFuzzerTestOneInput(const uint8_t *d, size_t n)"
        "{(void)d;(void)n;return 0;}\n",
        capture_output=True,
        text=True,
    )
    return clang if probe.returncode == 0 else None


@pytest.mark.slow
def test_libfuzzer_for_a_minute(tmp_path):
    clang = _libfuzzer_clang()
    if clang is None:
        pytest.skip("clang with libFuzzer is not installed: the seeded random driver runs instead")
    exe = _build(tmp_path, clang, [*SAN, "-fsanitize=fuzzer", "-DEHA_LIBFUZZER"])
    work = tmp_path / "corpus"
    work.mkdir()
    proc = subprocess.run(
        [str(exe), "-max_total_time=60", str(work), str(CSRC / "tests" / "corpus" / "fuzz_init")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
