"""``ehatrack variants``: DSMC feedforward / reaching-law / observer variants compared."""

from __future__ import annotations

import sys
from pathlib import Path

from ehatrack.cli.common import dumps


def register(sub) -> None:
    p = sub.add_parser(
        "variants",
        help="compare DSMC feedforwards, reaching laws and observers",
        description="Run DSMC with ZPETC / ZMETC / NPZ-ignore feedforward, sign / boundary-"
        "layer / power-rate switching, with and without the disturbance "
        "estimate, on one plant and trajectory; table and figure sorted by RMSE.",
    )
    p.add_argument("--plant", choices=("twin", "linear"), default="twin", help="plant to run on (default twin)")
    p.add_argument("--config", type=Path, help="experiment TOML (model, design, trajectory, plant)")
    p.add_argument("--transition", type=float, help="quintic transition time of the paper's trajectory, s")
    p.add_argument("--out", type=Path, help="folder for variants.png/.md/.json")
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument(
        "--workers", type=int, metavar="N", help="local worker processes (default: all cores; 0: this process)"
    )
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster: tcp://HOST:PORT or a scheduler file")
    p.set_defaults(func=run)


def run(args) -> int:
    from dataclasses import replace

    from ehatrack.campaign.executors import make_executor
    from ehatrack.errors import EhatrackError
    from ehatrack.experiment.config import config_from_dict, load_config
    from ehatrack.experiment.trajectory import paper_trajectory
    from ehatrack.study.variants import compare_variants, write_variants

    cfg = load_config(args.config, args.plant) if args.config else config_from_dict({}, plant_kind=args.plant)
    traj = cfg.trajectory
    if args.transition is not None:
        if args.config:
            raise EhatrackError("--transition changes the paper's trajectory; set it in the config instead")
        traj = paper_trajectory(cfg.model.ts, transition=args.transition)
    with make_executor(args.scheduler, args.workers) as executor:
        res = compare_variants(
            traj, cfg.plant, cfg.model, replace(cfg.params), progress=not args.quiet, executor=executor
        )
    if args.out:
        files = write_variants(res, args.out)
        (args.out / "variants.json").write_text(dumps({"rows": res.rows}) + "\n")
        if not args.quiet:
            print(f"wrote {', '.join(str(f) for f in files)}", file=sys.stderr)
    print(dumps({"rows": res.rows}) if args.json else res.table())
    for w in res.warnings():
        print(f"warning: {w}" + (f" (--transition {args.transition:g} s)" if args.transition else ""), file=sys.stderr)
    return 0
