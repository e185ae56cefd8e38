"""``ehatrack study dsmc-vs-lqr``: the paper's thesis, DSMC over LQR, answered with paired evidence."""

from __future__ import annotations

import sys
from pathlib import Path

from ehatrack.cli.common import dumps

#: Upper bound of --trials (each trial is --tune-draws runs).
MAX_TRIALS = 10_000


def register(sub) -> None:
    p = sub.add_parser(
        "study",
        help="studies over a campaign's benches: dsmc-vs-lqr (the paper's thesis with paired evidence)",
        description="Studies that answer a question over the random benches of a campaign file.",
    )
    cmds = p.add_subparsers(dest="study_command", metavar="STUDY", required=True)
    d = cmds.add_parser(
        "dsmc-vs-lqr",
        help="DSMC against LQR as the paper designs them, with a disturbance estimate, and each tuned alike",
        description="Compare DSMC with LQR on held-out random benches of a campaign file (its [random.*] "
        "variations, trajectories, [design] and [limits]; its controllers and [tune] are not used): Table I's "
        "pair, reproduce's DSMC+DOB and LQR+DOB, and a DSMC and an LQR family (disturbance estimate, dead-band "
        "compensation; the DSMC with sign switching) each tuned with the same trials, cost and draws. Paired "
        "per draw: median, p95 and worst with bootstrap intervals, the share of draws each wins, the moves and "
        "holds apart, and the control TV. Writes DIR/report.html/.md, dsmc_vs_lqr.json and the figures; the "
        "tunings in DIR/tune-dsmc and DIR/tune-lqr, the comparison runs in DIR/compare.",
    )
    d.add_argument("file", type=Path, metavar="FILE", help="campaign TOML file with random bench variations")
    d.add_argument("--trials", type=int, default=24, metavar="N", help="tuning trials of each family (default 24)")
    d.add_argument("--tune-draws", type=int, default=24, metavar="N", help="benches of each tuning trial (default 24)")
    d.add_argument("--draws", type=int, default=100, metavar="N", help="held-out benches compared (default 100)")
    d.add_argument("--seed", type=int, default=0, help="seed of the tuning sampler and the bootstrap (default 0)")
    d.add_argument(
        "--workers", type=int, metavar="N", help="local worker processes (default: all cores; 0: this process)"
    )
    d.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster: tcp://HOST:PORT or a scheduler file")
    d.add_argument("--resume", action="store_true", help="continue a study stored in DIR (its runs are skipped)")
    d.add_argument(
        "--out",
        type=Path,
        default=Path("out/dsmc-vs-lqr"),
        metavar="DIR",
        help="output folder (default out/dsmc-vs-lqr)",
    )
    d.add_argument("--json", action="store_true", help="print the JSON document instead of the findings")
    d.add_argument("--quiet", action="store_true", help="no progress lines")
    d.set_defaults(func=run)


def run(args) -> int:
    from ehatrack.campaign import make_executor
    from ehatrack.campaign.schema import MAX_DRAWS
    from ehatrack.cli.common import bounded_int
    from ehatrack.errors import EhatrackError
    from ehatrack.study.dsmc_vs_lqr import dsmc_vs_lqr, study_campaign
    from ehatrack.study.dsmc_vs_lqr_report import write_report

    if args.workers is not None and args.workers < 0:
        raise EhatrackError(f"--workers must be >= 0, got {args.workers}")
    bounded_int(args.trials, "--trials", 1, MAX_TRIALS)
    bounded_int(args.tune_draws, "--tune-draws", 1, MAX_DRAWS)
    bounded_int(args.draws, "--draws", 3, MAX_DRAWS)
    bounded_int(args.seed, "--seed", 0, 2**32 - 1)
    study_campaign(args.file)  # every check of the file before any worker starts
    with make_executor(args.scheduler, args.workers) as executor:
        result = dsmc_vs_lqr(
            args.file,
            args.trials,
            args.tune_draws,
            args.draws,
            executor,
            args.out,
            args.resume,
            progress=not args.quiet,
            seed=args.seed,
        )
    doc = result.to_json()
    paths = write_report(result, args.out, doc)
    if args.json:
        print(dumps(doc))
        return 0
    print(result.headline)
    for pair in result.pairs.values():
        print(f"\n{pair['dsmc']} against {pair['lqr']}, {pair['title']} ({pair['draws']} paired draws):")
        for line in pair["findings"]:
            print(f"  - {line}")
    if not args.quiet:
        print(f"wrote {', '.join(str(p) for p in paths.values())} in {result.wall_s:.0f} s", file=sys.stderr)
    return 0
