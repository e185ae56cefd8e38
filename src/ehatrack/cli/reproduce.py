"""``ehatrack reproduce``: the paper's Tables I-III and Figures 4-6, recomputed."""

from __future__ import annotations

import sys
from pathlib import Path

from ehatrack.cli.common import dumps


def register(sub) -> None:
    p = sub.add_parser(
        "reproduce",
        help="design the paper's controllers, run the 200 s experiment, report",
        description="Design DSMC-2DOF, LQR-2DOF and PID on eq. (10) (or --model), run the "
        "point-to-point experiment on the plant, print Tables I-III beside the "
        "paper's and write figures and a markdown report.",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="folder for report.md, figures and results.json (default: out; with --json only if given)",
    )
    p.add_argument("--json", action="store_true", help="print every number as one JSON document on stdout")
    p.add_argument("--config", type=Path, help="experiment TOML file (see examples/experiment.toml)")
    p.add_argument("--plant", choices=("linear", "twin"), help="plant to run on (overrides the config)")
    p.add_argument("--model", type=Path, help="design model file from `ehatrack identify` (TOML/JSON)")
    p.add_argument("--seed", type=int, help="sensor-noise seed")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=run)


def run(args) -> int:
    from dataclasses import replace

    from ehatrack.errors import EhatrackError
    from ehatrack.experiment.config import ExperimentConfig, config_from_dict, load_config, load_model_file
    from ehatrack.experiment.trajectory import paper_trajectory
    from ehatrack.study.report import format_tables, write_figures, write_report
    from ehatrack.study.reproduce import reproduce

    cfg: ExperimentConfig = (
        load_config(args.config, args.plant) if args.config else config_from_dict({}, plant_kind=args.plant)
    )
    if args.model:
        model = load_model_file(args.model)
        traj = cfg.trajectory if args.config else paper_trajectory(model.ts)
        cfg = replace(cfg, model=model, trajectory=traj)
    if args.seed is not None:
        if args.seed < 0:
            raise EhatrackError("--seed must be a non-negative integer")
        cfg = replace(cfg, plant=replace(cfg.plant, seed=args.seed))
    rep = reproduce(
        cfg.model, cfg.params, cfg.plant, cfg.trajectory, cfg.specs, cfg.rmse_window, progress=not args.quiet
    )
    doc = rep.to_json()
    out = args.out if args.out is not None else (None if args.json else Path("out"))
    if out is not None:
        figures = write_figures(rep, out)
        report = write_report(rep, out, figures)
        (out / "results.json").write_text(dumps(doc) + "\n")
        if not args.quiet:
            print(f"wrote {report} and {len(figures)} figures", file=sys.stderr)
    if args.json:
        print(dumps(doc))
    else:
        print(format_tables(rep))
    return 0
