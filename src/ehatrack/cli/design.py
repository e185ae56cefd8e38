"""``ehatrack design dsmc|lqr|pid``: one controller from options, saved as a spec."""

from __future__ import annotations

import sys
from pathlib import Path

from ehatrack.cli.common import bounded_float, dumps, finite_float, output_file, parse_floats


def register(sub) -> None:
    p = sub.add_parser(
        "design",
        help="design one controller and write its ControllerSpec",
        description="Design a DSMC-2DOF, LQR-2DOF or PID controller on a model "
        "(eq. 10 unless --model) and write the spec (TOML/JSON).",
    )
    kinds = p.add_subparsers(dest="kind", metavar="KIND", required=True)

    def common(q):
        q.add_argument("--model", type=Path, help="design model file (from `ehatrack identify`)")
        q.add_argument("--ts", type=float, help="sample time, s (must match the model's)")
        q.add_argument("-o", "--output", type=Path, help="spec file to write (.toml or .json)")
        q.add_argument("--name", help="controller name")
        q.add_argument("--u-limit", type=float, default=10.0, help="command limit +-V (default 10)")

    def state(q):
        q.add_argument(
            "--observer",
            choices=("kalman", "deadbeat"),
            default="kalman",
            help="state estimator: steady-state Kalman (default) or deadbeat",
        )
        q.add_argument("--input-noise", type=float, default=0.05, help="Kalman input noise, V")
        q.add_argument("--sensor-noise", type=float, default=0.05, help="Kalman sensor noise, mm")
        q.add_argument(
            "--zero-radius", type=float, default=1.0, help="ZPETC: zeros with |z| >= this are not inverted (default 1)"
        )
        q.add_argument(
            "--feedforward",
            choices=("zpetc", "zmetc", "npz-ignore", "inverse"),
            default="zpetc",
            help="feedforward design (default zpetc, the paper's)",
        )

    d = kinds.add_parser("dsmc", help="discrete sliding mode control + ZPETC")
    common(d)
    state(d)
    d.add_argument("--c", help="sliding surface c1,c2,...; default: from the LQR poles (paper's way)")
    d.add_argument("--q", type=float, help="reaching-law rate q, 1/s (with --c)")
    d.add_argument("--rho", type=float, default=200.0, help="switching amplitude rho_sw (default 200)")
    d.add_argument("--sliding-poles", help="choose C from these n-1 sliding poles (with --q)")
    d.add_argument("--r", type=float, default=27.8, help="LQR R used when C comes from the LQR")
    d.add_argument(
        "--switching",
        choices=("sign", "boundary", "power"),
        default="sign",
        help="sign (the paper), boundary layer, or power-rate reaching law",
    )
    d.add_argument("--boundary", type=float, help="boundary-layer width (units of s), with --switching boundary")
    d.add_argument("--exponent", type=float, help="power-rate exponent in (0, 1), with --switching power (default 0.5)")

    lq = kinds.add_parser("lqr", help="discrete LQR + ZPETC")
    common(lq)
    state(lq)
    lq.add_argument("--r", type=float, default=27.8, help="input weight R (default 27.8)")
    lq.add_argument("--q-diag", help="diagonal of Q, comma-separated (default identity)")

    pi = kinds.add_parser("pid", help="PID (paper's gains, given gains, or Ziegler-Nichols)")
    common(pi)
    pi.add_argument("--kp", type=float, help="proportional gain, V/mm (with --ki, --kd: given gains)")
    pi.add_argument("--ki", type=float, help="per-sample integral gain (with --kp; default 0)")
    pi.add_argument("--kd", type=float, help="per-sample derivative gain (with --kp; default 0)")
    pi.add_argument("--alpha", type=float, help="derivative filter pole [0, 1) (with --kp; default 0)")
    pi.add_argument(
        "--zn",
        choices=("classic", "pessen", "some-overshoot", "no-overshoot"),
        help="Ziegler-Nichols rule from the model's ultimate gain",
    )
    p.set_defaults(func=run)


def _params(args):
    """The API's DesignParams from the options (parsing only; the rules live in ehatrack.design)."""
    from ehatrack.design.api import DesignParams
    from ehatrack.design.pid import PIDGains
    from ehatrack.errors import EhatrackError
    from ehatrack.spec.controller_spec import Limits

    u_limit = bounded_float(args.u_limit, "--u-limit", 0.0, 10.0, "V", lo_open=True)
    kw: dict = {"limits": Limits(-u_limit, u_limit)}
    if args.kind in ("dsmc", "lqr"):
        kw.update(
            observer=args.observer,
            input_noise=args.input_noise,
            sensor_noise=args.sensor_noise,
            feedforward=args.feedforward,
            zero_radius=args.zero_radius,
            lqr_r=args.r,
        )
    if args.kind == "lqr" and args.q_diag is not None:
        kw["lqr_q"] = parse_floats(args.q_diag, "--q-diag")
    if args.kind == "dsmc":
        if args.c and args.sliding_poles:
            raise EhatrackError("give either --c or --sliding-poles, not both")
        if (args.c or args.sliding_poles) and args.q is None:
            raise EhatrackError("--c and --sliding-poles need --q")
        if args.q is not None and not (args.c or args.sliding_poles):
            raise EhatrackError("--q goes with --c or --sliding-poles (otherwise q comes from the LQR)")
        if args.c:
            kw.update(dsmc_surface="table", dsmc_c=tuple(parse_floats(args.c, "--c")), dsmc_q=args.q)
        elif args.sliding_poles:
            kw.update(
                dsmc_surface="poles",
                dsmc_sliding_poles=tuple(parse_floats(args.sliding_poles, "--sliding-poles")),
                dsmc_q=args.q,
            )
        if args.boundary is not None and args.switching != "boundary":
            raise EhatrackError(
                f"--boundary is the layer width of --switching boundary (switching is {args.switching})"
            )
        if args.exponent is not None and args.switching != "power":
            raise EhatrackError(f"--exponent is the power of --switching power (switching is {args.switching})")
        kw.update(
            dsmc_rho=args.rho,
            switching=args.switching,
            boundary=0.0 if args.boundary is None else args.boundary,
            exponent=0.5 if args.exponent is None else args.exponent,
        )
    if args.kind == "pid":
        if args.zn and args.kp is not None:
            raise EhatrackError("give either --zn or --kp/--ki/--kd, not both")
        extra = [f"--{n}" for n in ("ki", "kd", "alpha") if getattr(args, n) is not None]
        if extra and args.kp is None:
            raise EhatrackError(
                f"{', '.join(extra)} go{'es' * (len(extra) == 1)} with --kp (given gains); "
                "without --kp the gains are Table I's or --zn's"
            )
        if args.zn:
            kw["pid"] = args.zn
        elif args.kp is not None:
            gains = [0.0 if getattr(args, n) is None else getattr(args, n) for n in ("ki", "kd", "alpha")]
            for name, value in zip(("--kp", "--ki", "--kd", "--alpha"), (args.kp, *gains), strict=True):
                finite_float(value, name)
            kw.update(pid="given", pid_gains=PIDGains(args.kp, *gains))
    try:
        return DesignParams(**kw)
    except EhatrackError as exc:
        raise _with_options(exc) from None


def _with_options(exc: Exception) -> Exception:
    """The library's message with each design parameter named by the option the user typed."""
    msg = str(exc)
    for name, option in _OPTIONS.items():
        msg = msg.replace(f"design.{name}", option)
    return type(exc)(msg)


#: DesignParams field -> the option that sets it.
_OPTIONS = {
    "lqr_r": "--r",
    "lqr_q": "--q-diag",
    "dsmc_c": "--c",
    "dsmc_q": "--q",
    "dsmc_sliding_poles": "--sliding-poles",
    "dsmc_rho": "--rho",
    "switching": "--switching",
    "boundary": "--boundary",
    "exponent": "--exponent",
    "zero_radius": "--zero-radius",
    "input_noise": "--input-noise",
    "sensor_noise": "--sensor-noise",
}


def _summary(spec) -> str:
    """One line that says what was designed."""
    import numpy as np

    if spec.kind == "pid":
        return (
            f"{spec.name}: Kp {spec.kp:.5g}, Ki {spec.ki:.5g}, Kd {spec.kd:.5g}, alpha {spec.alpha:.3g} "
            f"({spec.info.get('tuning', 'given')})"
        )
    poles = np.array([complex(*p) if isinstance(p, (list, tuple)) else p for p in spec.info["closed_loop_poles"]])
    ff = {"zpetc": "ZPETC", "zmetc": "ZMETC", "npz-ignore": "NPZ-ignore", "inverse": "direct inverse"}
    return (
        f"{spec.name}: K = {np.array2string(spec.k, precision=5)}, K_sw = {spec.k_sw:.5g} V, "
        f"closed-loop poles {np.array2string(poles, precision=4)}, {ff.get(spec.ff_method, spec.ff_method)} "
        f"preview {spec.preview}, gain compensation {spec.info['zpetc']['gain_compensation']:.6g}"
    )


def run(args) -> int:
    from ehatrack.design.api import design
    from ehatrack.errors import EhatrackError
    from ehatrack.ident.modelio import load_model
    from ehatrack.model.discrete import paper_model
    from ehatrack.spec.files import save_spec
    from ehatrack.spec.vocabulary import MAX_ORDER

    if args.output is not None:
        output_file(args.output, (".toml", ".json"), "-o/--output")
    model = load_model(args.model, MAX_ORDER) if args.model else paper_model()
    if args.ts is not None:
        finite_float(args.ts, "--ts", "s")
    if args.ts is not None and abs(args.ts - model.ts) > 1e-12:
        raise EhatrackError(
            f"--ts {args.ts} s does not match the model's sample time {model.ts} s "
            "(identify or discretise the model at the sample time you want)"
        )
    try:
        spec = design(model, args.kind, _params(args), args.name)
    except EhatrackError as exc:
        raise _with_options(exc) from None
    print(_summary(spec), file=sys.stderr)
    if args.output:
        save_spec(spec, args.output)
        print(f"wrote {args.output}", file=sys.stderr)
    else:
        print(dumps(spec.to_dict()))
    return 0
