"""``ehatrack identify``: a discrete model from data (CSV/.mat) or from the twin.

Examples::

    ehatrack identify data.csv --method oe --orders 3,3,1 --out ident/
    ehatrack identify data.csv --method bj --orders 3,2,2,3,1 --validation 0.3
    ehatrack identify data.csv --method n4sid --orders auto --weighting cva
    ehatrack identify data.csv --method armax --orders 3,3,1 --start n4sid
    ehatrack identify data.csv --input valve --output pos --json
    ehatrack identify data.csv --method arx --select aic --na 1:5 --nb 1:5
    ehatrack identify --from-twin --out twin_ident/
    ehatrack reproduce --model ident/model.toml
"""

from __future__ import annotations

import sys
from pathlib import Path

from ehatrack.cli.common import bounded_float, column_separator, dumps, output_folder, parse_floats, sample_count, seed
from ehatrack.errors import EhatrackError

METHODS = ("armax", "arx", "oe", "bj", "n4sid")
#: Fewest samples of a twin experiment: 10 s at 5 ms, one period of the excitation's lowest frequency (0.1 Hz).
MIN_TWIN_SAMPLES = 2000
#: Defaults of the twin experiment's options (None on the parser, so that giving one without --from-twin is seen).
TWIN_DEFAULTS = {"kp": 1.0, "samples": 40000, "excitation": "prbs", "amplitude": 2.0, "r0": 150.0, "seed": 0}


def register(sub) -> None:
    p = sub.add_parser(
        "identify",
        help="identify a discrete model (ARX, OE, ARMAX, BJ, N4SID) from data or the twin",
        description="Estimate y = q^-nk B/A u from input/output data (CSV with a header row, or "
        "MATLAB .mat) or from a closed-loop experiment on the digital twin, judge it for control "
        "design (held-out fit, frequency response against the data's, residual tests, a verdict), "
        "and write the model (TOML/JSON, for `ehatrack reproduce --model`) and a report.",
    )
    p.add_argument("data", nargs="?", type=Path, help="CSV or .mat file (columns t,u,y by default)")
    p.add_argument(
        "--from-twin",
        action="store_true",
        help="run a closed-loop P-control experiment on the digital twin and identify it",
    )
    p.add_argument(
        "--method",
        choices=METHODS,
        default="armax",
        help="model structure (default armax: consistent in open and closed loop)",
    )
    p.add_argument(
        "--orders",
        default=None,
        help="na,nb,nk (ARMAX also na,nb,nc,nk; OE nf,nb,nk; BJ nb,nc,nd,nf,nk; N4SID the state order N or "
        "auto); default 3,3,1 (BJ 3,3,3,3,1, N4SID auto)",
    )
    p.add_argument(
        "--weighting",
        choices=("cva", "moesp", "n4sid"),
        default="cva",
        help="N4SID weighting of the projection (default cva)",
    )
    p.add_argument("--horizon", type=int, help="N4SID past and future horizon, samples (default from the order)")
    p.add_argument(
        "--start",
        choices=("n4sid",),
        help="start the prediction-error search (oe, armax, bj) from a subspace estimate of the same order",
    )
    p.add_argument("--select", choices=("aic", "fpe"), help="choose the orders by this criterion over --na/--nb/--nk")
    p.add_argument("--na", default="1:5", help="range of na for --select (default 1:5)")
    p.add_argument("--nb", default="1:5", help="range of nb for --select (default 1:5)")
    p.add_argument("--nk", default="1", help="range of nk for --select (default 1)")
    p.add_argument("--input", default="u", help="input column (default u)")
    p.add_argument("--output", default="y", help="output column (default y)")
    p.add_argument("--time", default="t", help="time column, s (default t)")
    p.add_argument("--ts", type=float, help="sample time, s, if the data have no time column")
    p.add_argument("--delimiter", default=",", help="CSV column separator, e.g. ';' or a tab (default ,)")
    p.add_argument("--decimal", default=".", choices=(".", ","), help="CSV decimal separator (default .)")
    p.add_argument(
        "--detrend",
        choices=("constant", "linear", "none"),
        default="constant",
        help="remove means (default), lines, or nothing",
    )
    p.add_argument(
        "--validation", type=float, help="fraction kept at the end for validation (default 0; 0.3 with --from-twin)"
    )
    p.add_argument(
        "--closed-loop",
        action="store_true",
        help="the data come from a closed loop (relaxes the input check; a column r is used as instrument "
        "of the frequency response)",
    )
    p.add_argument(
        "--cl-method",
        choices=("direct", "two-stage", "indirect", "compare"),
        default="direct",
        help="closed-loop route (with --closed-loop or --from-twin): direct PEM from u to y (default), two-stage "
        "(u = S r, then OE), indirect (r -> y through the known controller), or compare all three with guidance",
    )
    p.add_argument(
        "--controller",
        type=Path,
        help="the loop's controller as a PID spec file (for --cl-method indirect/compare on a data file)",
    )
    p.add_argument(
        "--frf",
        choices=("welch", "spa", "none"),
        default="welch",
        help="non-parametric frequency response that judges the model (default welch; spa = Blackman-Tukey)",
    )
    p.add_argument(
        "--band",
        default=None,
        help="control band of the verdict, Hz, as LOW,HIGH (default 0.5,30: the paper's loops cross over at 21-25 Hz)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("out/identify"),
        metavar="DIR",
        help="folder for the model file, report.html and report.md, figures and the JSON (default out/identify)",
    )
    p.add_argument("--format", choices=("toml", "json"), default="toml", help="model file format")
    p.add_argument("--json", action="store_true", help="print one JSON document to stdout (no progress)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    t = p.add_argument_group("twin experiment (--from-twin)")
    t.add_argument("--kp", type=float, default=None, help="P gain, V/mm, above 0 (default 1.0)")
    t.add_argument(
        "--samples",
        type=int,
        default=None,
        help=f"samples of 5 ms, at least {MIN_TWIN_SAMPLES} (default 40000 = 200 s)",
    )
    t.add_argument(
        "--excitation", choices=("prbs", "multisine"), default=None, help="reference excitation signal (default prbs)"
    )
    t.add_argument(
        "--amplitude",
        type=float,
        default=None,
        help="reference excitation, mm, above 0 and at most half the stroke (default 2)",
    )
    t.add_argument(
        "--r0",
        type=float,
        default=None,
        help="operating point, mm, with r0 +- amplitude inside the stroke (default 150)",
    )
    t.add_argument("--seed", type=int, default=None, help="excitation and noise seed, 0 to 2**64-1 (default 0)")
    t.add_argument("--params", type=Path, help="twin parameter file (default parameters otherwise)")
    p.set_defaults(func=run)


def _pid_kp_max() -> float:
    """The largest gain a P spec admits (the spec schema's ``pid.kp`` range), V/mm."""
    from ehatrack.spec.schema import SPEC_SCHEMA

    hi = next(f.hi for f in SPEC_SCHEMA.table("pid").fields if f.name == "kp")
    assert hi is not None  # the schema bounds every gain
    return float(hi)


def _twin_experiment(args, progress: bool):
    from ehatrack.study.ident_experiment import run_closed_loop_experiment

    # every option is checked under its own name before anything runs
    kp = bounded_float(args.kp, "--kp", 0.0, _pid_kp_max(), "V/mm", lo_open=True)
    n = sample_count(args.samples, "--samples", MIN_TWIN_SAMPLES)
    noise_seed = seed(args.seed)
    try:
        from ehatrack.twin import TwinPlant, default_params, load_params
    except ImportError as exc:
        raise EhatrackError(f"the digital twin is not available ({exc})") from None
    params = load_params(args.params) if args.params else default_params()
    amplitude = bounded_float(args.amplitude, "--amplitude", 0.0, params.stroke_mm / 2, "mm", lo_open=True)
    r0 = bounded_float(args.r0, "--r0", 0.0, params.stroke_mm, "mm")
    if not amplitude < r0 < params.stroke_mm - amplitude:
        raise EhatrackError(
            f"--r0 {r0:g} mm +- --amplitude {amplitude:g} mm leaves the twin's stroke [0, {params.stroke_mm:g}] mm"
        )
    plant = TwinPlant(params, seed=noise_seed)
    from ehatrack.reporting.progress import Progress

    with Progress(n, "twin experiment", enabled=progress, unit="sample") as bar:
        bar.update(0, f"P control kp = {kp:g} V/mm, {args.excitation} of {amplitude:g} mm about {r0:g} mm")
        exp = run_closed_loop_experiment(
            plant, kp=kp, n=n, r0=r0, kind=args.excitation, amplitude=amplitude, seed=noise_seed
        )
        bar.update(n, "logged")
    return exp


def _band(text):
    if text is None:
        return None
    vals = parse_floats(text, "--band")
    if len(vals) != 2 or not 0 < vals[0] < vals[1]:
        raise EhatrackError(f"--band is LOW,HIGH in Hz with 0 < LOW < HIGH, got {text!r}")
    return tuple(vals)


def _run_log_samples(path: Path) -> int | None:
    """The rows of a real-time run's log (``ehatrack run``, ``eharun``) that are loop samples before
    any fault, or None when ``path`` is not such a log.

    The log's last row is the final safe write (``y`` NaN), and rows from a latched fault on are
    the way to the safe state, not the controller's loop: neither is data to identify from.  A
    lost reading (``y`` NaN) among the samples is refused, not filled in.
    """
    import numpy as np

    from ehatrack.readfile import open_text
    from ehatrack.realtime.report import LOG_COLUMNS, loop_rows, read_log

    if path.suffix.lower() != ".csv":
        return None
    try:
        with open_text(path, "data", 1 << 16) as f:
            header = tuple(f.readline().strip().split(","))
    except (EhatrackError, UnicodeDecodeError):
        return None  # the data loader says what is wrong with it
    if header != LOG_COLUMNS:
        return None
    try:
        log = read_log(path)
    except ValueError:
        return None
    run = loop_rows(log) & (log["fault"] == 0)
    n = int(run.size if run.all() else np.argmin(run))
    lost = ~(np.isfinite(log["y"][:n]) & np.isfinite(log["u"][:n]))
    if lost.any():
        raise EhatrackError(
            f"{path}: {int(lost.sum())} of the run's {n} readings were lost (y is NaN in those rows): "
            "identification needs every sample; identify a run that lost none (--io sim:twin, or a HIL run "
            "on a quieter machine)"
        )
    return n


def run(args) -> int:
    from ehatrack.ident.data import load_data
    from ehatrack.ident.validation import CONTROL_BAND_HZ
    from ehatrack.ident.workflow import identify_data, identify_experiment
    from ehatrack.model.discrete import paper_model

    if args.from_twin == (args.data is not None):
        raise EhatrackError("give either a data file or --from-twin (one of them)")
    output_folder(args.out)
    twin_only = [f"--{k}" for k in (*TWIN_DEFAULTS, "params") if getattr(args, k) is not None]
    if args.data is not None and twin_only:
        raise EhatrackError(f"{', '.join(twin_only)}: options of the twin experiment, for --from-twin only")
    for k, v in TWIN_DEFAULTS.items():
        if getattr(args, k) is None:
            setattr(args, k, v)
    if args.validation is not None and not 0.0 <= args.validation < 1.0:
        raise EhatrackError(f"--validation must be in [0, 1), got {args.validation}")
    orders = args.orders or {"bj": "3,3,3,3,1", "n4sid": "auto"}.get(args.method, "3,3,1")
    est_kw = {"start": args.start}
    if args.method == "n4sid":
        est_kw = {"weighting": args.weighting, "horizon": args.horizon}
    elif args.start:
        est_kw.update(weighting=args.weighting, horizon=args.horizon)
    band = _band(args.band) or CONTROL_BAND_HZ
    progress = not (args.json or args.quiet)
    reference = None
    if args.from_twin:
        if args.select:
            raise EhatrackError("--select is for data files; give --orders with --from-twin")
        from ehatrack.ident.estimate import parse_subspace_order
        from ehatrack.ident.orders import parse_orders

        # a clear error before the experiment runs
        if args.method == "n4sid":
            parse_subspace_order(orders)
        else:
            parse_orders(orders, args.method)
        exp = _twin_experiment(args, progress)
        val = 0.3 if args.validation is None else args.validation
        ident = identify_experiment(
            exp,
            args.method,
            orders,
            validation=val,
            frf=args.frf,
            band_hz=band,
            estimator_kw=est_kw,
            cl_method=args.cl_method,
            progress=progress,
        )
        reference = paper_model()
    else:
        controller = None
        if args.controller is not None:
            from ehatrack.spec.files import load_spec
            from ehatrack.study.ident_experiment import controller_tf

            controller = controller_tf(load_spec(args.controller))
        rows = {}
        samples = _run_log_samples(args.data)
        if samples is not None:
            rows = {"max_rows": samples}
            if not args.quiet:
                print(
                    f"ehatrack identify: note: {args.data} is a real-time run's log: identifying its first "
                    f"{samples} samples (the loop's, before any fault; not the safe write that ends it)",
                    file=sys.stderr,
                )
        data = load_data(
            args.data,
            input=args.input,
            output=args.output,
            time=args.time,
            ts=args.ts,
            delimiter=column_separator(args.delimiter),
            decimal=args.decimal,
            **rows,
        )
        ident = identify_data(
            data,
            args.method,
            orders,
            validation=args.validation or 0.0,
            detrend_kind=args.detrend,
            closed_loop=args.closed_loop,
            select=args.select,
            ranges={"na": args.na, "nb": args.nb, "nk": args.nk},
            frf=args.frf,
            band_hz=band,
            estimator_kw=est_kw,
            cl_method=args.cl_method,
            controller=controller,
            progress=progress,
        )
        ident.extra["data"]["file"] = args.data.name
    paths = ident.write(args.out, fmt=args.format, reference=reference, progress=progress)
    if args.json:
        print(dumps(ident.document()))
    else:
        print(ident.summary())
    print(f"wrote {paths['model']} and {paths['html']} (the markdown report and figures beside it)", file=sys.stderr)
    return 0
