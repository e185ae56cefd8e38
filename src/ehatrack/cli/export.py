"""``ehatrack export``: a spec file as a C header (or re-saved TOML/JSON), or as a firmware project."""

from __future__ import annotations

from pathlib import Path

from ehatrack.cli.common import output_file
from ehatrack.errors import EhatrackError

_OUTPUTS = (".h", ".toml", ".json")


def register(sub) -> None:
    p = sub.add_parser(
        "export",
        help="write a controller spec as a C header, or as a firmware project for a target",
        description="Convert a ControllerSpec (TOML/JSON) into a C99 header defining an "
        "eha_controller_config_t, or into the other spec format; with --target, into a firmware "
        "project folder that builds with make (the chain's sources, main.c with the timer loop, the "
        "board's hooks, start-up code, linker script, Makefile).  The spec is checked (schema, "
        "stability, and with --target what the target can run) on the way.",
    )
    p.add_argument("spec", type=Path, help="spec file (.toml or .json)")
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        help="output file: .h, .toml or .json; with --target, the project folder (new or empty)",
    )
    p.add_argument(
        "--symbol",
        help="C name of the constant (default EHA_CONFIG_<NAME>); a C identifier, not a keyword "
        "or a name <math.h> or the runtime already uses",
    )
    p.add_argument(
        "--target",
        metavar="TARGET",
        help="write a firmware project for this target: cortex-m4 (a Cortex-M4F, built with arm-none-eabi-gcc)",
    )
    p.add_argument(
        "--real",
        metavar="float|double",
        help="with --target: the chain's arithmetic (default float, the M4F's FPU; double: software, "
        "the host's numbers bit for bit)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="with --target: write into a folder that is not empty, replacing the export's own files "
        "(those in its MANIFEST); board.mk and your other files are kept",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    from ehatrack.spec.files import load_spec

    if args.target is None:
        if args.real is not None or args.force:
            raise EhatrackError("--real and --force go with --target (a firmware project)")
        return _header_or_spec(args, load_spec)
    if args.symbol is not None:
        raise EhatrackError(
            "--symbol names the C constant of a .h output; a firmware project names it CONTROLLER_CONFIG"
        )
    if args.output.suffix.lower() in _OUTPUTS:
        raise EhatrackError(
            f"with --target, -o/--output is the project folder; {args.output.name} names a {args.output.suffix} file"
        )
    from ehatrack.deploy.firmware import export_firmware

    spec = load_spec(args.spec)
    done = export_firmware(spec, args.output, target=args.target, real=args.real or "float", force=args.force)
    replaced = f", {len(done.replaced)} of them replaced" if done.replaced else ""
    print(
        f"wrote {len(done.files)} files to {done.folder}{replaced}: firmware of {spec.name!r} for {args.target} "
        f"(state order {done.order}, {done.real}); build it with: make -C {done.folder}"
    )
    return 0


def _header_or_spec(args, load_spec) -> int:
    from ehatrack.spec.cheader import check_symbol, spec_to_c_header
    from ehatrack.spec.files import save_spec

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
