"""``ehatrack schema KIND``: the file format of a spec, config, twin parameter or model file."""

from __future__ import annotations

import importlib
import json

#: File kind -> (module, attribute) of its :class:`ehatrack.schema.Schema`.
SCHEMAS = {
    "spec": ("ehatrack.spec.schema", "SPEC_SCHEMA"),
    "config": ("ehatrack.experiment.config", "CONFIG_SCHEMA"),
    "twin": ("ehatrack.twin.params", "TWIN_SCHEMA"),
    "model": ("ehatrack.ident.modelio", "MODEL_SCHEMA"),
}


def register(sub) -> None:
    p = sub.add_parser(
        "schema",
        help="print the format of a file kind (keys, types, units, ranges)",
        description="Print every table and key of a file kind with its type, unit, admissible range "
        "and default: the same declaration the loaders check files against.  --json prints a JSON "
        "Schema that editors can use to check TOML/JSON files as you type.",
    )
    p.add_argument("kind", choices=tuple(SCHEMAS), help="file kind")
    p.add_argument("--json", action="store_true", help="print a JSON Schema (draft 2020-12) instead of markdown")
    p.set_defaults(func=run)


def load(kind: str):
    """The schema of a file kind."""
    module, attr = SCHEMAS[kind]
    return getattr(importlib.import_module(module), attr)


def run(args) -> int:
    schema = load(args.kind)
    print(json.dumps(schema.json_schema(), indent=2) if args.json else schema.markdown())
    return 0
