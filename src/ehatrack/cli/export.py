"""``ehatrack export``: a spec file as a C header (or re-saved TOML/JSON)."""

from __future__ import annotations

from pathlib import Path

from ehatrack.errors import EhatrackError


def register(sub) -> None:
    p = sub.add_parser(
        "export",
        help="write a controller spec as a C header for a target",
        description="Convert a ControllerSpec (TOML/JSON) into a C99 header defining an "
        "eha_controller_config_t, or into the other spec format.",
    )
    p.add_argument("spec", type=Path, help="spec file (.toml or .json)")
    p.add_argument("-o", "--output", type=Path, required=True, help="output file: .h, .toml or .json")
    p.add_argument("--symbol", help="C name of the constant (default EHA_CONFIG_<NAME>)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ehatrack.spec.cheader import spec_to_c_header
    from ehatrack.spec.files import load_spec, save_spec

    spec = load_spec(args.spec)
    if args.symbol is not None and not args.symbol.isidentifier():
        raise EhatrackError(f"--symbol must be a C identifier, got {args.symbol!r}")
    if args.output.suffix == ".h":
        args.output.write_text(spec_to_c_header(spec, args.symbol))
    else:
        save_spec(spec, args.output)
    print(f"wrote {args.output}")
    return 0
