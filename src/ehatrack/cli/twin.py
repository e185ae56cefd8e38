"""``ehatrack twin calibrate|fit|check``: the nonlinear bench twin."""

from __future__ import annotations

import sys
from pathlib import Path

from ehatrack.cli.common import column_separator, dumps

#: ``twin params --bench``: the shipped parameter files.
BENCH_FILES = {"default": "twin_default.toml", "paper": "twin_paper_bench.toml"}
#: The paper-bench fit's default free parameters (ehatrack.study.paper_bench.DEFAULT_FREE, not imported at start-up).
_PAPER_FREE = "overlap, friction, load, noise, null leakage, valve dynamics and flow, delay, mass"


def register(sub) -> None:
    p = sub.add_parser(
        "twin",
        help="nonlinear digital twin: calibrate against eq. (10), fit to measured records, check a parameter file",
        description="The nonlinear digital twin of the bench (valve, cylinder, friction, sensor, DAQ timing) run in C.",
    )
    cmds = p.add_subparsers(dest="twin_command", metavar="ACTION", required=True)

    c = cmds.add_parser(
        "calibrate",
        help="fit valve dynamics, delay and flow gain to eq. (10)",
        description="Fit the spool natural frequency and damping, the DAQ delay and the "
        "rated flow so that the twin's small-signal response at mid-stroke, "
        "sampled at 5 ms, matches eq. (10) over 0.5-20 Hz (target 1 dB, 5 deg).",
    )
    c.add_argument("--params", type=Path, help="starting parameter file (default: the shipped bench)")
    c.add_argument(
        "--out",
        type=Path,
        default=Path("out"),
        help="directory for the figure and the calibrated parameter file (default: out)",
    )
    c.add_argument("--json", action="store_true", help="print one JSON document instead of text")
    c.add_argument("--no-fit", action="store_true", help="only compare the given parameters")
    c.set_defaults(func=run)

    f = cmds.add_parser(
        "fit",
        help="fit the twin's physical parameters to measured records (nonlinear least squares on twin runs)",
        description="Estimate the free twin parameters (valve natural frequency and damping, rated flow, overlap, "
        "friction, leakage, delay) from the rig's measured records: closed-loop records (with a column r and "
        "the loop's controller given) are re-run in the same loop on the twin, open-loop ones replay the logged "
        "command. Reports estimates with standard deviations, correlations, fits on held-out records, and writes "
        "the fitted parameter file.",
    )
    f.add_argument("data", type=Path, nargs="+", help="CSV or .mat records (columns t,u,y and r for closed loop)")
    f.add_argument("--validation", type=Path, nargs="*", default=[], help="held-out records, judged but not fitted")
    f.add_argument(
        "--free",
        default=None,
        help="comma-separated parameters to fit (default natural_frequency_rad_s,damping,rated_flow_l_min,"
        "overlap,delay_s); also coulomb_n, viscous_n_s_m, internal_leakage_m3_s_pa, bulk_modulus_mpa, mass_kg",
    )
    loop = f.add_mutually_exclusive_group()
    loop.add_argument("--controller", type=Path, help="PID spec file of the loop the closed-loop records ran in")
    loop.add_argument("--kp", type=float, help="the loop was u = kp (r - y), V/mm")
    f.add_argument("--params", type=Path, help="start and fixed parameters (default: the shipped bench)")
    f.add_argument("--input", default="u", help="command column (default u)")
    f.add_argument("--output", default="y", help="position column, mm (default y)")
    f.add_argument("--time", default="t", help="time column, s (default t)")
    f.add_argument("--delimiter", default=",", help="CSV column separator, e.g. ';' or a tab (default ,)")
    f.add_argument("--decimal", default=".", choices=(".", ","), help="CSV decimal separator (default .)")
    f.add_argument("--max-runs", type=int, default=1000, help="twin simulations allowed (default 1000)")
    f.add_argument("--out", type=Path, default=Path("out"), help="directory for the report (default: out)")
    f.add_argument("--json", action="store_true", help="print one JSON document instead of text")
    f.add_argument("--quiet", action="store_true", help="no progress")
    f.set_defaults(func=run)

    k = cmds.add_parser("check", help="validate a parameter file and print derived quantities")
    k.add_argument("params", type=Path, help="parameter file (TOML)")
    k.add_argument("--json", action="store_true", help="print JSON")
    k.set_defaults(func=run)

    d = cmds.add_parser(
        "params",
        help="print a shipped twin parameter file, or write it (-o FILE) to edit",
        description="The twin's shipped parameter files: the default (the paper's 63/30/300 mm bench at 80 bar, "
        "calibrated against eq. (10); SI units, one commented key per line) or, with --bench paper, the bench "
        "reconstructed from the paper's Tables II and III (`ehatrack twin paper-bench`). Edit a copy and pass it "
        "to `twin calibrate --params`, `hil --twin-params` or an experiment's [plant] twin_params.",
    )
    d.add_argument("-o", "--output", type=Path, help="write the file here instead of printing it")
    d.add_argument("--force", action="store_true", help="overwrite --output if it exists")
    d.add_argument(
        "--bench",
        choices=tuple(BENCH_FILES),
        default="default",
        help="which bench: default (calibrated against eq. (10)) or paper (reconstructed from Tables II-III)",
    )
    d.set_defaults(func=run_params)

    b = cmds.add_parser(
        "paper-bench",
        help="fit the twin to the paper's Tables II and III (the paper's bench, reconstructed)",
        description="Fit the twin's uncertain parameters (overlap, friction, load, sensor noise, valve leakage "
        "and dynamics, delay, mass), within plausible ranges, so that the paper's three controllers (designed on "
        "eq. (10) with its pole at 1, on eq. (10) as printed, or on --model) give the paper's steady-state "
        "errors (Table II) and RMSEs (Table III) on its 200 s trajectory, the bench's small-signal response "
        "staying close to eq. (10). Writes the reconstructed twin file, a report with every entry paper "
        "against twin, and a figure. The defaults are the settings of the shipped bench (`twin params --bench "
        "paper`): the same command writes the same file. A study: about half an hour of CPU.",
    )
    design = b.add_mutually_exclusive_group()
    design.add_argument(
        "--design",
        choices=("integrating", "eq10"),
        default="integrating",
        help="design the controllers on eq. (10) with its pole at 1.0018 put at 1 (integrating, default: what an "
        "integrating bench explains) or on eq. (10) as printed (eq10, Table I's)",
    )
    design.add_argument("--model", type=Path, help="design the controllers on this model file (TOML/JSON) instead")
    b.add_argument("--params", type=Path, help="start and fixed parameters (default: the shipped bench)")
    b.add_argument("--free", default=None, help="comma-separated parameters to fit (default: " + _PAPER_FREE + ")")
    b.add_argument("--screen", type=int, default=160, help="Latin-hypercube points screened first (default 160)")
    b.add_argument("--refine", type=int, default=4, help="best screened points the search also starts from (default 4)")
    b.add_argument(
        "--max-evaluations",
        type=int,
        default=1600,
        help="evaluations (three 200 s runs each) of the least-squares searches (default 1600)",
    )
    b.add_argument(
        "--table2-scale",
        type=float,
        default=None,
        help="residual unit of a Table II entry, mm (default: each controller's column RMS)",
    )
    b.add_argument(
        "--table3-scale", type=float, default=0.05, help="residual unit of a Table III entry, fraction (default 0.05)"
    )
    b.add_argument(
        "--no-consistency",
        dest="consistency",
        action="store_false",
        help="let the bench's small-signal response leave eq. (10)'s",
    )
    b.add_argument(
        "--loss",
        choices=("soft_l1", "cauchy", "linear"),
        default="soft_l1",
        help="least-squares loss: soft_l1 (default) grows linearly beyond the goal of 15 percent, so an entry no "
        "bench explains pulls less on the others; cauchy gives way entirely; linear is plain least squares",
    )
    b.add_argument("--seed", type=int, default=0, help="seed of the screen (default 0)")
    b.add_argument("--out", type=Path, default=Path("out/paper_bench"), help="report folder (default out/paper_bench)")
    b.add_argument("--json", action="store_true", help="print one JSON document instead of text")
    b.add_argument("--quiet", action="store_true", help="no progress")
    b.set_defaults(func=run_paper_bench)


def run_params(args) -> int:
    """Print or write a shipped parameter file, byte for byte."""
    import sys
    from importlib import resources

    from ehatrack.errors import EhatrackError

    text = (resources.files("ehatrack") / "data" / BENCH_FILES[args.bench]).read_text()
    if args.output is None:
        sys.stdout.write(text)
        return 0
    if args.output.exists() and not args.force:
        raise EhatrackError(f"{args.output} exists: pass --force to overwrite it")
    args.output.write_text(text)
    what = "the shipped twin parameters" if args.bench == "default" else "the reconstructed paper bench"
    print(f"wrote {args.output} ({what}); check an edited copy with `ehatrack twin check`")
    return 0


def run_paper_bench(args) -> int:
    """Fit the twin to the paper's tables, write the report."""
    from ehatrack.cli.common import bounded_float, bounded_int
    from ehatrack.reporting.progress import Progress
    from ehatrack.study.paper_bench import DEFAULT_FREE, reconstruct
    from ehatrack.study.paper_bench_report import GOAL, SUMMARY_HEADER, summary_rows, write_report
    from ehatrack.twin import default_params, load_params

    free = tuple(s.strip() for s in args.free.split(",") if s.strip()) if args.free else DEFAULT_FREE
    screen = bounded_int(args.screen, "--screen", 0, 10000)
    refine = bounded_int(args.refine, "--refine", 0, 100)
    budget = bounded_int(args.max_evaluations, "--max-evaluations", 10, 100000)
    s2 = None if args.table2_scale is None else bounded_float(args.table2_scale, "--table2-scale", 1e-6, 100.0)
    s3 = bounded_float(args.table3_scale, "--table3-scale", 1e-6, 100.0)
    design = args.design
    if args.model:
        from ehatrack.ident.modelio import load_model
        from ehatrack.spec.vocabulary import MAX_ORDER

        design = load_model(args.model, MAX_ORDER)
    start = load_params(args.params) if args.params else default_params()
    with Progress(screen + budget, "paper bench", enabled=not args.quiet, unit="evaluation") as bar:
        result = reconstruct(
            design,
            free,
            start,
            screen=screen,
            refine=refine,
            max_evaluations=budget,
            consistency=args.consistency,
            table2_scale_mm=s2,
            table3_scale=s3,
            seed=args.seed,
            loss=args.loss,
            progress=lambda n: bar.update(min(n, screen + budget), "screening" if n <= screen else "least squares"),
        )
    sources = {
        "design model file": str(args.model) if args.model else f"none ({args.design})",
        "start parameters": str(args.params) if args.params else "the shipped bench",
    }
    paths = write_report(result, args.out, sources)
    if args.json:
        doc = result.to_dict()
        doc["files"] = {k: str(v) for k, v in paths.items()}
        print(dumps(doc))
        return 0
    from ehatrack.reporting.tables import format_table

    fit = result.table.fit
    print(f"paper bench: {fit.evaluations} evaluations ({fit.message})")
    print(format_table(SUMMARY_HEADER, summary_rows(result.to_dict())))
    t3 = [r for r in result.table.rows() if r["table"] == "Table III"]
    print(
        f"Table III within {100 * GOAL:g} %: "
        + ", ".join(f"{r['key'].split('/')[1]} {'yes' if abs(r['relative_error']) <= GOAL else 'no'}" for r in t3)
    )
    for row in fit.table():
        lo, hi = result.table.bounds[row["name"]]
        note = "  (at a bound)" if row["at_bound"] else ""
        print(f"  {row['name']:26s} {row['value']:12.6g} {row['unit']:12s} in [{lo:.4g}, {hi:.4g}]{note}")
    print(f"report: {paths['html']}; twin file: {paths['params']}")
    return 0


def run(args) -> int:
    from ehatrack.twin import default_params, load_params

    params = load_params(args.params) if args.params else default_params()
    if args.twin_command == "check":
        return _check(params, args)
    if args.twin_command == "fit":
        return _fit(params, args)
    return _calibrate(params, args)


def _fit(params, args) -> int:
    from ehatrack.errors import EhatrackError
    from ehatrack.ident.data import load_data
    from ehatrack.reporting.progress import Progress
    from ehatrack.spec.controller_spec import ControllerSpec
    from ehatrack.twin.fit import DEFAULT_FREE, fit_twin
    from ehatrack.twin.fit_report import write_fit_report

    free = tuple(s.strip() for s in args.free.split(",") if s.strip()) if args.free else DEFAULT_FREE
    if args.max_runs < 10:
        raise EhatrackError(f"--max-runs must be at least 10, got {args.max_runs}")
    controller = None
    if args.controller is not None:
        from ehatrack.spec.files import load_spec

        controller = load_spec(args.controller)
        if controller.kind != "pid":
            raise EhatrackError(
                f"{args.controller}: twin fit re-runs PID/P loops; this spec is a {controller.kind} one"
            )
    elif args.kp is not None:
        if not args.kp > 0:
            raise EhatrackError(f"--kp must be positive, got {args.kp}")
        controller = ControllerSpec.pid(args.kp, ts=params.sample_time_s, name="P")

    def load(path):
        return load_data(
            path,
            input=args.input,
            output=args.output,
            time=args.time,
            delimiter=column_separator(args.delimiter),
            decimal=args.decimal,
        )

    records = [load(p) for p in args.data]
    validation = [load(p) for p in args.validation]
    if controller is None and any("r" in r.extra for r in records):
        print(
            "note: the records carry r but no controller was given (--kp or --controller): replaying u open loop",
            file=sys.stderr,
        )
    with Progress(args.max_runs, "twin fit", enabled=not args.quiet, unit="run") as bar:
        result = fit_twin(
            records,
            params,
            free,
            controller,
            validation,
            progress=lambda n: bar.update(n, f"{n} twin runs"),
            max_evaluations=args.max_runs,
        )
    settings = {
        "records": ", ".join(p.name for p in args.data),
        "held-out records": ", ".join(p.name for p in args.validation) or "none",
        "controller": (
            str(args.controller.name)
            if args.controller
            else (f"P, kp = {args.kp:g} V/mm" if args.kp else "none (open-loop replay)")
        ),
        "start parameters": str(args.params.name) if args.params else "shipped bench",
    }
    paths = write_fit_report(result, args.out, params, controller, settings)
    doc = result.to_dict()
    doc["files"] = {k: str(v) for k, v in paths.items()}
    if args.json:
        print(dumps(doc))
        return 0
    print(f"twin fitted to {len(records)} record(s) in {result.fit.evaluations} twin runs ({result.fit.message})")
    for row in result.fit.table():
        note = "  (at a search bound)" if row["at_bound"] else ""
        print(
            f"  {row['name']:26s} {row['value']:12.6g} +- {row['std']:.3g} {row['unit']}"
            f"   (start {row['initial']:.6g}){note}"
        )

    def pct(v):
        return "diverges" if v is None or v != v else f"{v:.2f} %"

    print(
        "position fit, estimation: "
        + ", ".join(f"{pct(a)} (was {pct(b)})" for a, b in zip(result.fits_after, result.fits_before, strict=True))
    )
    if result.validation:
        print(
            "position fit, held out:   "
            + ", ".join(
                f"{pct(a)} (was {pct(b)})"
                for a, b in zip(result.validation_fits_after, result.validation_fits_before, strict=True)
            )
        )
    print(f"report: {paths['html']}; parameters: {paths['params']}")
    return 0


def _check(params, args) -> int:
    info = {
        "area_a_m2": params.area_a_m2,
        "area_b_m2": params.area_b_m2,
        "hydraulic_frequency_mid_hz": params.hydraulic_frequency(0.5 * params.stroke_mm) / (2 * 3.141592653589793),
        "ok": True,
    }
    if args.json:
        print(dumps(info))
    else:
        print(f"{args.params}: valid")
        print(f"  A_A = {info['area_a_m2']:.4e} m^2, A_B = {info['area_b_m2']:.4e} m^2")
        print(f"  hydraulic natural frequency at mid-stroke: {info['hydraulic_frequency_mid_hz']:.1f} Hz")
    return 0


def _calibrate(params, args) -> int:
    from ehatrack.twin.calibrate import calibrate, compare
    from ehatrack.twin.params import save_params
    from ehatrack.twin.report import bode_figure

    result = compare(params) if args.no_fit else calibrate(params)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig_path = bode_figure(result, out / "bode_twin_vs_eq10.png")
    doc = result.to_dict()
    doc["figure"] = str(fig_path)
    if not args.no_fit:
        toml_path = save_params(
            result.params,
            out / "twin_calibrated.toml",
            comment="calibrated by `ehatrack twin calibrate` against eq. (10)",
        )
        doc["params_file"] = str(toml_path)
    if args.json:
        print(dumps(doc))
        return 0
    lo, hi = doc["band_hz"]
    print(f"twin small-signal response at mid-stroke vs eq. (10), {lo:g}-{hi:g} Hz, Ts = {params.sample_time_s} s")
    if result.fitted:
        print("fitted:")
        for name, value in result.fitted.items():
            print(f"  {name:26s} {value:.6g}   (start {result.initial[name]:.6g})")
    print(f"max gain error  {doc['max_gain_error_db']:.3f} dB   at {doc['worst_gain_at_hz']:.2f} Hz  (target 1 dB)")
    print(f"max phase error {doc['max_phase_error_deg']:.3f} deg  at {doc['worst_phase_at_hz']:.2f} Hz  (target 5 deg)")
    print("within 1 dB and 5 deg over the band: " + ("yes" if doc["within_1db_5deg"] else "no"))
    if not doc["within_1db_5deg"] and doc["within_from_hz"] is not None:
        print(
            f"  within from {doc['within_from_hz']:.2f} Hz up; below, eq. (10)'s unstable pole "
            "(z = 1.0018, a lag no physical cylinder has) dominates the phase error"
        )
    print(f"figure: {fig_path}")
    if "params_file" in doc:
        print(f"parameters: {doc['params_file']}")
    return 0
