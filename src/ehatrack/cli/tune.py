"""``ehatrack tune``: design parameters tuned against a robust cost over a campaign's plants."""

from __future__ import annotations

from pathlib import Path

from ehatrack.cli.common import dumps


def register(sub) -> None:
    p = sub.add_parser(
        "tune",
        help="tune design parameters against a campaign's plant variations (Optuna TPE)",
        description="Read a campaign file with a [tune] table (controller, trials, cost, [tune.params] ranges), "
        "tune the controller's design parameters against the cost over every plant and trajectory of the "
        "campaign with Optuna's TPE sampler, evaluating each round of trials as campaign runs on local worker "
        "processes or a Dask cluster; write DIR/best_spec.toml, DIR/tune.md/.html (the best beside the "
        "paper's design and the default extensions on the same plants) and DIR/runs.parquet.",
    )
    p.add_argument("file", type=Path, metavar="FILE", help="campaign TOML file with a [tune] table")
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="Dask scheduler tcp://HOST:PORT or a scheduler file (default: local)"
    )
    p.add_argument(
        "--workers", type=int, metavar="N", help="local worker processes (default: all cores; 0: this process)"
    )
    p.add_argument(
        "--draws",
        type=int,
        metavar="N",
        help="tune on the first N random draws of the campaign (default: all; draw d is the same bench either way)",
    )
    p.add_argument("--resume", action="store_true", help="continue a tuning stored in DIR (its runs are skipped)")
    p.add_argument("--out", type=Path, default=Path("out/tune"), metavar="DIR", help="output folder (default out/tune)")
    p.add_argument("--json", action="store_true", help="print a JSON summary (best, comparison, trials, runs)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ehatrack.campaign import make_executor
    from ehatrack.campaign.tune import load_tune, tune
    from ehatrack.design.api import DesignParams, design, design_all
    from ehatrack.errors import EhatrackError
    from ehatrack.study.reproduce import extension_designs

    if args.workers is not None and args.workers < 0:
        raise EhatrackError(f"--workers must be >= 0, got {args.workers}")
    campaign, settings = load_tune(args.file)  # every check before any worker starts
    if args.draws is not None:
        from dataclasses import replace

        from ehatrack.campaign.schema import MAX_DRAWS
        from ehatrack.cli.common import bounded_int

        campaign = replace(campaign, draws=bounded_int(args.draws, "--draws", 1, MAX_DRAWS))
    entry = next(c for c in campaign.controllers if c.name == settings.controller)
    # the baselines: the paper's designs, the default extensions, and the tuning's starting point
    paper = DesignParams(limits=entry.params.limits)
    baselines = {
        **design_all(campaign.model, paper),
        **extension_designs(campaign.model, paper),
        f"{entry.name} (start)": design(campaign.model, entry.design, entry.params, entry.name),
    }
    with make_executor(args.scheduler, args.workers) as executor:
        result = tune(campaign, settings, executor, args.out, args.resume, progress=True, baselines=baselines)
    s = result.summary()
    if args.json:
        print(dumps(s))
    else:
        best = next(r for r in s["comparison"] if "(tuned)" in r["controller"])
        n = s["refused_designs"]
        refused = f" ({n} designs refused by the design rules, not run)" if n else ""
        print(
            f"{s['controller']}: {s['trials']} trials{refused}, {s['runs']} runs on {s['executor']} "
            f"in {s['wall_s']:.1f} s"
        )
        print(
            "best: "
            + ", ".join(
                f"{p.name} = {s['best'][p.name]:.6g}" if not p.choices else f"{p.name} = {s['best'][p.name]}"
                for p in settings.params
            )
        )
        from ehatrack.reporting.tables import format_table

        cols = [f"{a} {m}" for m in settings.metrics for a in ("max", "mean")]
        rows = [
            [r["controller"], r["cost"], *(r.get(c, float("nan")) for c in cols), r["mean control_tv"]]
            for r in s["comparison"]
        ]
        header = ["controller", "cost", *cols, "mean control_tv"]
        print(format_table(header, rows, title=f"on the same plants; cost = {s['cost']}", digits=4))
        print(f"wrote {', '.join(s['files'])} (best cost {best['cost']:.5g})")
    return 0
