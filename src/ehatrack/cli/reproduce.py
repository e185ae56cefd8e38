"""``ehatrack reproduce``: the paper's Tables I-III and Figures 4-6, recomputed."""

from __future__ import annotations

import sys
from pathlib import Path

from ehatrack.cli.common import dumps, seed

FIGURE_CHOICES = ("all", "paper", "none")  # ehatrack.study.report.FIGURE_SETS, without importing it
DESIGN_MODEL_CHOICES = ("integrating", "as-given")  # ehatrack.study.reproduce.DESIGN_MODELS, without importing it


def register(sub) -> None:
    p = sub.add_parser(
        "reproduce",
        help="design the paper's controllers, run the 200 s experiment, report",
        description="Design DSMC-2DOF, LQR-2DOF and PID on eq. (10) (or --model) as printed and with its "
        "near-unit pole at exactly 1, run the point-to-point experiment on the plant with both, say which "
        "ranking each gives and why, print Tables I-III beside the paper's and write figures, report.html, "
        "report.md and results.json.",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="folder for report.html, report.md, figures and results.json (default: out; with --json only if given)",
    )
    p.add_argument("--json", action="store_true", help="print every number as one JSON document on stdout")
    p.add_argument("--config", type=Path, help="experiment TOML file (see examples/experiment.toml)")
    p.add_argument("--plant", choices=("linear", "twin"), help="plant to run on (overrides the config)")
    p.add_argument("--model", type=Path, help="design model file from `ehatrack identify` (TOML/JSON)")
    p.add_argument(
        "--design-model",
        choices=DESIGN_MODEL_CHOICES,
        default="integrating",
        help="the design model of Tables I-III and the figures: the model with its near-unit pole at exactly 1 "
        "(default; the actuator integrates) or as given (eq. (10) as printed); both are run and ranked",
    )
    p.add_argument("--seed", type=int, help="sensor-noise seed")
    p.add_argument(
        "--figures",
        choices=FIGURE_CHOICES,
        default="all",
        help="figures to draw: all (default), paper (Figs. 4-6 only) or none",
    )
    p.add_argument(
        "--no-identification",
        dest="identification",
        action="store_false",
        help="skip the paper's identification step on the twin (about 4 s of CPU, its figure included): "
        "no Identification section",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def _warm_pyplot() -> None:
    """Import matplotlib while the C simulations run (they release the GIL)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot


def run(args) -> int:
    out = args.out if args.out is not None else (None if args.json else Path("out"))
    import threading
    from dataclasses import replace

    from ehatrack.experiment.config import ExperimentConfig, config_from_dict, load_config
    from ehatrack.experiment.trajectory import paper_trajectory
    from ehatrack.ident.modelio import load_model
    from ehatrack.spec.vocabulary import MAX_ORDER
    from ehatrack.study.reproduce import reproduce

    if args.seed is not None:
        seed(args.seed)
    cfg: ExperimentConfig = (
        load_config(args.config, args.plant) if args.config else config_from_dict({}, plant_kind=args.plant)
    )
    sources = {"config file": str(args.config) if args.config else "none (the paper's settings)"}
    if args.model:
        model = load_model(args.model, MAX_ORDER)
        traj = cfg.trajectory if args.config else paper_trajectory(model.ts)
        cfg = replace(cfg, model=model, trajectory=traj)
        sources["model file"] = str(args.model)
    if args.seed is not None:
        cfg = replace(cfg, plant=replace(cfg.plant, seed=args.seed))
    if not args.quiet:  # after the inputs are read, so that a bad file gives one line, not two
        print(
            f"ehatrack reproduce: designing DSMC-2DOF, LQR-2DOF and PID, then the "
            f"{cfg.trajectory.duration:g} s experiment on the {cfg.plant.kind} plant"
            + (", then the paper's identification step on the twin" if args.identification else "")
            + (f"; report in {out}/" if out is not None else ""),
            file=sys.stderr,
            flush=True,
        )
    warm = None
    if out is not None and args.figures != "none":
        warm = threading.Thread(target=_warm_pyplot, daemon=True)
        warm.start()
    rep = reproduce(
        cfg.model,
        cfg.params,
        cfg.plant,
        cfg.trajectory,
        cfg.specs,
        cfg.rmse_window,
        progress=not args.quiet,
        sources=sources,
        identification=args.identification,
        design_model=args.design_model,
    )
    doc = rep.to_json()
    pending = None
    if out is not None:
        from ehatrack.study.report import start_figures, write_report

        if warm is not None:
            warm.join()
        pending = start_figures(rep, out, args.figures)  # drawn in worker processes meanwhile
        (out / "results.json").write_text(dumps(doc) + "\n")
    if args.json:
        print(dumps(doc))
    else:
        from ehatrack.study.report import format_tables

        print(format_tables(rep), flush=True)
    if out is not None and pending is not None:
        figures = pending.wait()
        html, md = write_report(rep, out, figures)
        if not args.quiet:
            print(
                f"wrote {html} (open it in a browser), {md.name}, results.json and {len(figures)} figures",
                file=sys.stderr,
            )
    return 0
