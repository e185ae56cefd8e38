"""``ehatrack schema KIND``: the file format of a spec, config, twin parameter, model, campaign or rig file.

``python -m ehatrack.cli.schema docs/file-formats.md`` writes every format into
one markdown page (a test keeps that page equal to the declarations).
"""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

#: File kind -> (module, attribute) of its :class:`ehatrack.schema.Schema`.
SCHEMAS = {
    "spec": ("ehatrack.spec.schema", "SPEC_SCHEMA"),
    "config": ("ehatrack.experiment.config", "CONFIG_SCHEMA"),
    "twin": ("ehatrack.twin.params", "TWIN_SCHEMA"),
    "model": ("ehatrack.ident.modelio", "MODEL_SCHEMA"),
    "campaign": ("ehatrack.campaign.schema", "CAMPAIGN_SCHEMA"),
    "rig": ("ehatrack.realtime.rig", "rig_schema"),
}

_PAGE_HEAD = """# ehatrack file formats

Generated from the declarations the loaders check files against (`python -m ehatrack.cli.schema
docs/file-formats.md`; `ehatrack schema KIND` prints one, `--json` as a JSON Schema for editors).
Every file is checked key by key on load: an unknown table or key is an error that names the
nearest valid one, booleans and strings are not numbers, every number must lie in its range, and
a key that has no effect with the rest of the file is an error too.
"""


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
    schema = getattr(importlib.import_module(module), attr)
    return schema() if callable(schema) else schema  # the rig's is built from the C library's declaration


def kinds_table() -> str:
    """The file kinds with their format names and versions (:data:`ehatrack.fileformat.KINDS`)."""
    from ehatrack.fileformat import KINDS

    lines = [
        "## File kinds and versions",
        "",
        "A file may start with `format = NAME` and `version = N`; the files ehatrack writes always do. The name "
        "is the file kind's and never changes; every layout a kind has had still loads (a file in an older one, "
        "or under an older name, with a `note:` line; the file itself is not changed). A file without the keys "
        "is of version 1.",
        "",
        "| kind | format | version written | layouts (version: what it holds) | older names read |",
        "|---|---|---|---|---|",
    ]
    for k in KINDS.values():
        layouts = "; ".join(f"{i}: {text}" for i, text in enumerate(k.layouts, 1)).replace("|", "\\|")
        aliases = "; ".join(f"`{a}` ({why})" for a, why in k.aliases.items()) or "-"
        lines.append(f"| {k.what.split(' ', 1)[1]} | `{k.name}` | {k.version} | {layouts} | {aliases} |")
    return "\n".join(lines) + "\n"


def page() -> str:
    """Every file format on one markdown page."""
    parts = [_PAGE_HEAD, kinds_table()]
    for kind in SCHEMAS:
        parts.append(load(kind).markdown())
    return "\n".join(parts).rstrip() + "\n"


def run(args) -> int:
    schema = load(args.kind)
    print(json.dumps(schema.json_schema(), indent=2) if args.json else schema.markdown())
    return 0


if __name__ == "__main__":  # pragma: no cover
    Path(sys.argv[1]).write_text(page())
    print(f"wrote {sys.argv[1]}")
