"""``ehatrack campaign``: a campaign file run on all cores or a Dask cluster, streamed to Parquet."""

from __future__ import annotations

from pathlib import Path

from ehatrack.cli.common import dumps


def register(sub) -> None:
    p = sub.add_parser(
        "campaign",
        help="run a campaign (controllers x trajectories x plant variations) in parallel",
        description="Run every controller of a campaign file on every plant variation (grids and seeded "
        "random draws) and trajectory, as independent runs of the C runtime on local worker processes "
        "(all cores) or an existing Dask cluster; one Parquet row per run in DIR/runs.parquet, "
        "a report in DIR/report.md and report.html.",
    )
    p.add_argument("file", type=Path, metavar="FILE", help="campaign TOML file (see examples/campaign.toml)")
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="Dask scheduler tcp://HOST:PORT or a scheduler file (default: local)"
    )
    p.add_argument(
        "--workers", type=int, metavar="N", help="local worker processes (default: all cores; 0: this process)"
    )
    p.add_argument("--resume", action="store_true", help="skip the runs already stored in DIR/runs.parquet")
    p.add_argument(
        "--out", type=Path, default=Path("out/campaign"), metavar="DIR", help="output folder (default out/campaign)"
    )
    p.add_argument("--json", action="store_true", help="print a JSON summary (runs, done, failed, skipped, ...)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ehatrack.campaign import load_campaign, make_executor, run_campaign
    from ehatrack.errors import EhatrackError

    if args.workers is not None and args.workers < 0:
        raise EhatrackError(f"--workers must be >= 0, got {args.workers}")
    campaign = load_campaign(args.file)  # every check before any worker starts
    with make_executor(args.scheduler, args.workers) as executor:
        result = run_campaign(campaign, executor, args.out, resume=args.resume, progress=True)
    s = result.summary()
    if args.json:
        print(dumps(s))
    else:
        rate = f"; {s['runs_per_s']:.1f} runs/s on {s['executor']}" if s["done"] else " (nothing left to run)"
        print(
            f"{s['campaign']}: {s['runs']} runs, {s['done']} run now, {s['skipped']} stored before, "
            f"{s['failed']} failed, {s['failed_quality']} failed quality{rate}"
        )
        print(f"wrote {args.out / 'runs.parquet'}, " + ", ".join(str(f) for f in result.files))
    return 0
