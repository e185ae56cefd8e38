"""``ehatrack identify``: a discrete model from data (CSV/.mat) or from the twin.

Examples::

    ehatrack identify data.csv --method oe --orders 3,3,1 --out ident/
    ehatrack identify data.csv --input valve --output pos --json
    ehatrack identify data.csv --method arx --select aic --na 1:5 --nb 1:5
    ehatrack identify --from-twin --out twin_ident/
    ehatrack reproduce --model ident/model.toml
"""

from __future__ import annotations

import sys
from pathlib import Path

from ehatrack.cli.common import dumps
from ehatrack.errors import EhatrackError


def register(sub) -> None:
    p = sub.add_parser(
        "identify",
        help="identify a discrete model (ARX, OE, ARMAX) from data or the twin",
        description="Estimate y = q^-nk B/A u from input/output data (CSV with a header row, or "
        "MATLAB .mat) or from a closed-loop experiment on the digital twin, and write "
        "the model (TOML/JSON, for `ehatrack reproduce --model`) and a report.",
    )
    p.add_argument("data", nargs="?", type=Path, help="CSV or .mat file (columns t,u,y by default)")
    p.add_argument(
        "--from-twin",
        action="store_true",
        help="run a closed-loop P-control experiment on the digital twin and identify it",
    )
    p.add_argument(
        "--method",
        choices=("armax", "arx", "oe"),
        default="armax",
        help="model structure (default armax: consistent in open and closed loop)",
    )
    p.add_argument(
        "--orders", default="3,3,1", help="na,nb,nk (ARMAX also na,nb,nc,nk; nc = na otherwise); default 3,3,1"
    )
    p.add_argument("--select", choices=("aic", "fpe"), help="choose the orders by this criterion over --na/--nb/--nk")
    p.add_argument("--na", default="1:5", help="range of na for --select (default 1:5)")
    p.add_argument("--nb", default="1:5", help="range of nb for --select (default 1:5)")
    p.add_argument("--nk", default="1", help="range of nk for --select (default 1)")
    p.add_argument("--input", default="u", help="input column (default u)")
    p.add_argument("--output", default="y", help="output column (default y)")
    p.add_argument("--time", default="t", help="time column, s (default t)")
    p.add_argument("--ts", type=float, help="sample time, s, if the data have no time column")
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
        "--closed-loop", action="store_true", help="the data come from a closed loop (relaxes the input check)"
    )
    p.add_argument("--out", type=Path, help="directory for model, report and figures")
    p.add_argument("--format", choices=("toml", "json"), default="toml", help="model file format")
    p.add_argument("--json", action="store_true", help="print one JSON document to stdout")
    t = p.add_argument_group("twin experiment (--from-twin)")
    t.add_argument("--kp", type=float, default=1.0, help="P gain, V/mm (default 1.0)")
    t.add_argument("--samples", type=int, default=40000, help="samples (default 40000 = 200 s)")
    t.add_argument("--excitation", choices=("prbs", "multisine"), default="prbs")
    t.add_argument("--amplitude", type=float, default=2.0, help="reference excitation, mm (default 2)")
    t.add_argument("--r0", type=float, default=150.0, help="operating point, mm (default 150)")
    t.add_argument("--seed", type=int, default=0, help="excitation and noise seed")
    t.add_argument("--params", type=Path, help="twin parameter file (default parameters otherwise)")
    p.set_defaults(func=run)


def _twin_experiment(args):
    from ehatrack.study.ident_experiment import run_closed_loop_experiment

    try:
        from ehatrack.twin import TwinPlant, default_params, load_params
    except ImportError as exc:
        raise EhatrackError(f"the digital twin is not available ({exc})") from None
    params = load_params(args.params) if args.params else default_params()
    plant = TwinPlant(params, seed=args.seed)
    return run_closed_loop_experiment(
        plant, kp=args.kp, n=args.samples, r0=args.r0, kind=args.excitation, amplitude=args.amplitude, seed=args.seed
    )


def run(args) -> int:
    from ehatrack.ident.closed_loop import identify_closed_loop
    from ehatrack.ident.data import detrend, load_data, split
    from ehatrack.ident.estimate import identify
    from ehatrack.ident.orders import parse_orders
    from ehatrack.ident.quality import evaluate
    from ehatrack.ident.report import result_document, write_report
    from ehatrack.ident.selection import select_orders
    from ehatrack.model.discrete import paper_model

    if args.from_twin == (args.data is not None):
        raise EhatrackError("give either a data file or --from-twin (one of them)")
    if args.validation is not None and not 0.0 <= args.validation < 1.0:
        raise EhatrackError(f"--validation must be in [0, 1), got {args.validation}")
    parse_orders(args.orders, args.method)  # validate early, clear message
    extra, lines, reference = {}, [], None
    if args.from_twin:
        if args.select:
            raise EhatrackError("--select is for data files; give --orders with --from-twin")
        exp = _twin_experiment(args)
        val = 0.3 if args.validation is None else args.validation
        res, vq = identify_closed_loop(exp, args.orders, args.method, validation=val)
        extra = {
            "experiment": {
                "kp": exp.kp,
                "plant": exp.plant,
                "excitation": exp.excitation,
                "method_note": "direct prediction-error method, closed-loop data",
            }
        }
        lines = [
            f"Closed-loop experiment on the digital twin: u = {exp.kp:g} (r - y), reference "
            f"{exp.excitation['r0_mm']:g} mm + {exp.excitation['kind']} of "
            f"{exp.excitation['amplitude_mm']:g} mm, {exp.excitation['n']} samples; identified "
            "by the direct method (ARMAX: consistent with closed-loop data).",
            "",
        ]
        reference = paper_model()
    else:
        data = load_data(args.data, input=args.input, output=args.output, time=args.time, ts=args.ts)
        data = detrend(data, args.detrend)
        val = args.validation or 0.0
        est, vdata = split(data, 1.0 - val) if val else (data, None)
        kw = {"closed_loop": args.closed_loop}
        if args.select:
            sel = select_orders(est, args.method, args.na, args.nb, args.nk, criterion=args.select, **kw)
            res = sel.best
            extra = {"order_selection": {"criterion": sel.criterion, "candidates": sel.table}}
            lines = [f"Orders chosen by {sel.criterion.upper()} among {len(sel.table)} candidates.", ""]
        else:
            res = identify(est, args.method, args.orders, **kw)
        vq = evaluate(res, vdata, label="validation", closed_loop=args.closed_loop) if vdata else None
        extra["data"] = {
            "file": args.data.name,
            "samples": data.n,
            "input": args.input,
            "output": args.output,
            "detrend": args.detrend,
            "validation_fraction": val,
        }
    if args.out:
        paths = write_report(res, args.out, vq, fmt=args.format, reference=reference, extra=extra, extra_lines=lines)
    if args.json:
        print(dumps(result_document(res, vq, extra)))
    else:
        print(res.summary())
        if vq is not None:
            print(vq.summary())
        if args.out:
            print(f"wrote {paths['model']}, {paths['markdown']} and figures in {args.out}", file=sys.stderr)
    return 0
