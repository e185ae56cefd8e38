"""Spec files: a ControllerSpec as TOML or JSON (by file extension), and back."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import tomli_w

from ehatrack.errors import EhatrackError
from ehatrack.spec.controller_spec import ControllerSpec

__all__ = ["load_spec", "save_spec"]


def save_spec(spec: ControllerSpec, path) -> Path:
    """Write ``spec`` as TOML (``.toml``) or JSON (``.json``)."""
    path = Path(path)
    d = spec.to_dict()
    if path.suffix == ".toml":
        path.write_text(tomli_w.dumps(d))
    elif path.suffix == ".json":
        path.write_text(json.dumps(d, indent=2) + "\n")
    else:
        raise EhatrackError(f"spec files are .toml or .json, got {path.name!r}")
    return path


def load_spec(path) -> ControllerSpec:
    """Read and validate a spec written by :func:`save_spec` (or by hand)."""
    path = Path(path)
    if not path.is_file():
        raise EhatrackError(f"no such spec file: {path}")
    text = path.read_text()
    try:
        if path.suffix == ".toml":
            d = tomllib.loads(text)
        elif path.suffix == ".json":
            d = json.loads(text)
        else:
            raise EhatrackError(f"spec files are .toml or .json, got {path.name!r}")
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise EhatrackError(f"{path.name}: not valid {path.suffix[1:].upper()}: {exc}") from None
    return ControllerSpec.from_dict(d, path.name)
