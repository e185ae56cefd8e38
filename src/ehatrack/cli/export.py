"""``ehatrack export``: a spec file as a C header (or re-saved TOML/JSON)."""

from __future__ import annotations

from pathlib import Path

from ehatrack.cli.common import output_file
from ehatrack.errors import EhatrackError

_OUTPUTS = (".h", ".toml", ".json")


def register(sub) -> None:
    p = sub.add_parser(
        "export",
        help="write a controller spec as a C header for a target",
        description="Convert a ControllerSpec (TOML/JSON) into a C99 header defining an "
        "eha_controller_config_t, or into the other spec format.  The spec is checked "
        "(schema, stability) on the way.",
    )
    p.add_argument("spec", type=Path, help="spec file (.toml or .json)")
    p.add_argument("-o", "--output", type=Path, required=True, help="output file: .h, .toml or .json")
    p.add_argument(
        "--symbol",
        help="C name of the constant (default EHA_CONFIG_<NAME>); a C identifier, not a keyword "
        "or a name <math.h> or the runtime already uses",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    from ehatrack.spec.cheader import check_symbol, spec_to_c_header
    from ehatrack.spec.files import load_spec, save_spec

    out = output_file(args.output, _OUTPUTS, "-o/--output")
    if args.symbol is not None:
        if out.suffix.lower() != ".h":
            raise EhatrackError("--symbol names the C constant: it goes with a .h output")
        check_symbol(args.symbol)
    spec = load_spec(args.spec)
    if out.suffix.lower() == ".h":
        out.write_text(spec_to_c_header(spec, args.symbol), encoding="ascii")
    else:
        save_spec(spec, out)
    print(f"wrote {out}")
    return 0
