"""``ehatrack robustness``: supply pressure, mass, friction and bulk modulus varied on the twin."""

from __future__ import annotations

import sys
from pathlib import Path

from ehatrack.cli.common import dumps


def register(sub) -> None:
    p = sub.add_parser(
        "robustness",
        help="vary supply pressure, mass, friction, bulk modulus on the twin",
        description="Run DSMC-2DOF, LQR-2DOF and PID (designed on eq. (10) or --model) on "
        "twins with supply pressure 50-100 bar, moving mass x0.5-x3, friction "
        "x0.5-x3 and bulk modulus x0.5-x1.5; tabulate RMSE and worst steady-state "
        "error and plot them.",
    )
    p.add_argument("--out", type=Path, default=None, help="folder for robustness.png/.md/.json (default out)")
    p.add_argument("--json", action="store_true", help="print the rows as one JSON document")
    p.add_argument("--config", type=Path, help="experiment TOML file (design, trajectory, twin_params)")
    p.add_argument("--model", type=Path, help="design model file from `ehatrack identify`")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument(
        "--workers", type=int, metavar="N", help="local worker processes (default: all cores; 0: this process)"
    )
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster: tcp://HOST:PORT or a scheduler file")
    p.set_defaults(func=run)


def run(args) -> int:
    from dataclasses import replace

    from ehatrack.campaign.executors import make_executor
    from ehatrack.design.api import design_all
    from ehatrack.experiment.config import config_from_dict, load_config
    from ehatrack.experiment.trajectory import paper_trajectory
    from ehatrack.ident.modelio import load_model
    from ehatrack.spec.vocabulary import MAX_ORDER
    from ehatrack.study.robustness import robustness_study, write_robustness

    cfg = load_config(args.config, "twin") if args.config else config_from_dict({}, plant_kind="twin")
    if args.model:
        model = load_model(args.model, MAX_ORDER)
        cfg = replace(cfg, model=model, trajectory=cfg.trajectory if args.config else paper_trajectory(model.ts))
    specs = cfg.specs
    if not specs:
        from ehatrack.study.reproduce import extension_designs

        specs = {**design_all(cfg.model, cfg.params), **extension_designs(cfg.model, cfg.params)}
    with make_executor(args.scheduler, args.workers) as executor:
        result = robustness_study(specs, cfg.trajectory, cfg.plant, progress=not args.quiet, executor=executor)
    out = args.out if args.out is not None else (None if args.json else Path("out"))
    if out is not None:
        files = write_robustness(result, out)
        (out / "robustness.json").write_text(dumps(result.to_json()) + "\n")
        if not args.quiet:
            print(f"wrote {', '.join(str(f) for f in files)}", file=sys.stderr)
    print(dumps(result.to_json()) if args.json else result.table())
    return 0
