"""``ehatrack fmu``: the twin or a controller spec as an FMI 2.0 co-simulation FMU."""

from __future__ import annotations

from pathlib import Path

from ehatrack.cli.common import output_file


def register(sub) -> None:
    p = sub.add_parser(
        "fmu",
        help="write the twin or a controller spec as an FMI 2.0 co-simulation FMU",
        description="Build an FMI 2.0 co-simulation FMU from the C runtime's sources (compiled here with the "
        "host's C compiler; Linux x86-64 binary and the sources inside): 'twin' for the nonlinear bench (input u "
        "in V, outputs y/position in mm, pressures in bar; the twin file's keys as parameters), or a spec file "
        "for its controller (inputs y and r_preview in mm, output u in V; one communication step = Ts).",
    )
    p.add_argument("what", help="'twin', or a controller spec file (.toml or .json)")
    p.add_argument("-o", "--output", type=Path, required=True, help="FMU file to write (.fmu)")
    p.add_argument("--params", type=Path, help="twin parameter file (TOML) whose values become the FMU's defaults")
    p.set_defaults(func=run)


def run(args) -> int:
    from ehatrack.deploy.fmu import build_controller_fmu, build_twin_fmu
    from ehatrack.errors import EhatrackError

    out = output_file(args.output, (".fmu",), "-o/--output")
    if args.what == "twin":
        from ehatrack.twin import default_params, load_params

        params = load_params(args.params) if args.params else default_params()
        build_twin_fmu(out, params)
    else:
        if args.params is not None:
            raise EhatrackError("--params sets the twin's parameters: it goes with 'ehatrack fmu twin'")
        from ehatrack.spec.files import load_spec

        build_controller_fmu(load_spec(Path(args.what)), out)
    print(f"wrote {out}")
    return 0
