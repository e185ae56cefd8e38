"""The package's imports run only down the product's flow (ARCHITECTURE.md).

Every ``import`` and ``from ... import`` of every module, at any depth
(lazy imports inside functions included), is checked against the stages a
subpackage may use.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "src" / "ehatrack"

_BASE = {"errors", "jsonutil", "schema", "fileformat", "readfile", "fileio", "extras"}
#: stage -> the stages it may import (besides itself).
ALLOWED = {
    "errors": set(),
    "jsonutil": {"errors"},
    "schema": {"errors"},
    "fileformat": {"errors", "schema"},
    "readfile": {"errors"},
    "fileio": {"errors", "jsonutil", "readfile"},
    "extras": {"errors"},
    "reporting": _BASE,
    "model": _BASE,
    "ident": _BASE | {"model", "reporting"},
    "spec": _BASE | {"model"},
    "design": _BASE | {"model", "spec"},
    "runtime": _BASE | {"model", "spec"},
    "twin": _BASE | {"model", "ident", "spec", "runtime", "reporting"},
    "experiment": _BASE | {"model", "ident", "spec", "design", "runtime", "twin", "reporting"},
    "realtime": _BASE | {"model", "ident", "spec", "design", "runtime", "twin", "experiment", "reporting"},
    "campaign": _BASE | {"model", "ident", "spec", "design", "runtime", "twin", "experiment", "reporting"},
    "study": _BASE | {"model", "ident", "spec", "design", "runtime", "twin", "experiment", "campaign", "reporting"},
    "deploy": _BASE | {"model", "spec", "runtime", "twin", "reporting"},
    "cli": set(),  # the top: anything
}


def _stage(path: Path) -> str:
    rel = path.relative_to(PKG)
    return rel.parts[0].removesuffix(".py") if len(rel.parts) > 1 or rel.name != "__init__.py" else "__init__"


def _imported_stages(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                raise AssertionError(f"{path.relative_to(PKG)}:{node.lineno}: relative import; use ehatrack.<stage>")
            mod = node.module or ""
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("ehatrack."):
                    yield alias.name.split(".")[1], node.lineno
            continue
        else:
            continue
        if mod == "ehatrack":
            for alias in node.names:
                if alias.name != "__version__":
                    yield alias.name, node.lineno
        elif mod.startswith("ehatrack."):
            yield mod.split(".")[1], node.lineno


MODULES = sorted(p for p in PKG.rglob("*.py") if _stage(p) not in ("__init__", "__main__", "cli"))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PKG)))
def test_imports_run_down_the_flow(path):
    stage = _stage(path)
    assert stage in ALLOWED, f"{stage} is not a known stage: add it to ARCHITECTURE.md and this test"
    for used, line in _imported_stages(path):
        if used != stage:
            assert used in ALLOWED[stage], (
                f"{path.relative_to(PKG)}:{line} imports ehatrack.{used}, which {stage} may not use"
            )


def test_every_stage_is_documented():
    text = (PKG.parents[1] / "ARCHITECTURE.md").read_text()
    for stage in ALLOWED:
        if (PKG / stage).is_dir():
            assert f"`{stage}/`" in text, f"ARCHITECTURE.md does not describe {stage}/"
