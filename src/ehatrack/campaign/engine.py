"""The campaign engine: plan, batch, execute, store, summarise.

:func:`run_campaign` designs the controllers (through
:func:`ehatrack.design.api.design`), expands the campaign into runs, skips
those already stored (``resume``), sends the rest in batches to an executor
with a bounded number in flight, writes each finished batch to the Parquet
store and shows progress (runs/s, time left).  It returns the campaign's
rows as a DataFrame with a summary, and writes the report when given a
folder.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ehatrack.campaign.definition import Campaign
from ehatrack.campaign.executors import Executor, SerialExecutor
from ehatrack.campaign.metrics import QUALITY_COLUMN
from ehatrack.campaign.plan import Plan, digest, linear_model, make_plan, trajectory_hash
from ehatrack.campaign.store import RunStore, load_runs
from ehatrack.campaign.task import RunContext
from ehatrack.reporting.progress import Progress

__all__ = ["CampaignResult", "run_campaign", "run_plan", "batch_size", "columns"]

#: Rough cost of one sample of a run (s), to size batches before anything ran.
_SAMPLE_COST_S = {"twin": 2.5e-6, "linear": 0.5e-6}
#: Work per batch the automatic size aims at, s: scheduling costs a few ms per batch.
_BATCH_WORK_S = 2.0


@dataclass
class CampaignResult:
    """A finished (or resumed) campaign.

    Attributes
    ----------
    campaign : Campaign
        What ran.
    frame : pandas.DataFrame
        One row per run of the campaign (stored earlier or now).
    runs, done, failed, skipped : int
        Runs of the campaign; run now; with an error (of all); found stored and not rerun.
    wall_s : float
        Time of this invocation, s.
    executor : str
        Where the runs executed.
    out : Path or None
        Output folder.
    files : list of Path
        Report files written.
    """

    campaign: Campaign
    frame: Any
    runs: int
    done: int
    failed: int
    skipped: int
    wall_s: float
    executor: str
    out: Path | None = None
    files: list = field(default_factory=list)

    @property
    def failed_quality(self) -> int:
        """Runs that ran but did not track: quality status other than ``"ok"`` (oscillating, ...)."""
        from ehatrack.campaign.report import quality_failures

        return int(quality_failures(self.frame).sum())

    @property
    def runs_per_s(self) -> float:
        """Runs done per second of this invocation."""
        return self.done / self.wall_s if self.wall_s > 0 else float("nan")

    def summary(self) -> dict:
        """Plain summary (``ehatrack campaign --json``)."""
        return {
            "campaign": self.campaign.name,
            "runs": self.runs,
            "done": self.done,
            "failed": self.failed,
            "failed_quality": self.failed_quality,
            "skipped": self.skipped,
            "wall_s": self.wall_s,
            "runs_per_s": self.runs_per_s,
            "executor": self.executor,
            "out": None if self.out is None else str(self.out),
            "files": [str(f) for f in self.files],
            "controllers": [c.name for c in self.campaign.controllers],
            "metrics": list(self.campaign.metrics),
        }


def columns(plan: Plan):
    """The pyarrow schema of the campaign's rows."""
    import pyarrow as pa

    c = plan.campaign
    fields = [
        ("run_id", pa.string()),
        ("campaign", pa.string()),
        ("controller", pa.string()),
        ("trajectory", pa.string()),
        ("point", pa.int64()),
        ("draw", pa.int64()),
        ("seed", pa.int64()),
        ("spec_hash", pa.string()),
        ("ehatrack_version", pa.string()),
    ]
    fields += [(f"factor.{f.name}", pa.float64()) for f in (*c.grid, *c.random)]
    fields += [(f"plant.{p}", pa.float64()) for p in c.varied]
    fields += [(f"design.{k}", pa.float64() if t is float else pa.string()) for k, t in plan.design_columns.items()]
    fields += [(m, pa.float64()) for m in c.metrics]
    fields += [(QUALITY_COLUMN, pa.string())]
    fields += [("error", pa.string()), ("wall_s", pa.float64()), ("worker", pa.string())]
    return pa.schema(fields)


def batch_size(campaign: Campaign, n_runs: int, slots: int) -> int:
    """Runs per task: about two seconds of work, and at least four tasks per slot when there are few runs.

    Parameters
    ----------
    campaign : Campaign
        Its ``batch`` wins when set; else its trajectories' length and plant kind estimate a run's cost.
    n_runs : int
        Runs to execute.
    slots : int
        Batches the executor runs at once.
    """
    if campaign.batch:
        return campaign.batch
    samples = max(t.r.size for t in campaign.trajectories.values())
    est = samples * _SAMPLE_COST_S.get(campaign.plant.kind, 2.5e-6)
    cap = max(1, int(_BATCH_WORK_S / max(est, 1e-5)))
    return max(1, min(cap, math.ceil(n_runs / (4 * max(slots, 1)))))


def _context(plan: Plan) -> RunContext:
    c = plan.campaign
    model = linear_model(c.plant) if c.plant.kind == "linear" else None
    key = digest(
        {
            "kind": c.plant.kind,
            "nominal": plan.nominal,
            "model": None if model is None else [model.num, model.den, model.ts],
            "trajectories": {n: trajectory_hash(t) for n, t in c.trajectories.items()},
            "metrics": list(c.metrics),
            "window": c.rmse_window,
        }
    )
    return RunContext(c.plant.kind, plan.nominal, model, dict(c.trajectories), tuple(c.metrics), c.rmse_window, key)


def _static_row(plan: Plan, run, version: str) -> dict:
    c = plan.campaign
    row = {
        "run_id": run.run_id,
        "campaign": c.name,
        "controller": run.controller,
        "trajectory": run.trajectory,
        "point": run.point,
        "draw": run.draw,
        "seed": run.seed,
        "spec_hash": plan.spec_hashes[run.controller],
        "ehatrack_version": version,
    }
    row.update({f"factor.{k}": v for k, v in run.factors.items()})
    row.update({f"plant.{p}": run.plant.get(p) for p in c.varied})
    row.update(plan.design_values(run.controller))
    return row


def _lost_worker(exc: BaseException) -> bool:
    """A batch lost with its worker process (killed, crashed), not failed by its runs."""
    import concurrent.futures.process as cfp

    return isinstance(exc, cfp.BrokenProcessPool) or type(exc).__name__ in ("KilledWorker", "CommClosedError")


def run_plan(
    plan: Plan,
    executor: Executor | None = None,
    store: RunStore | None = None,
    progress: bool = True,
    label: str = "campaign",
) -> tuple[Any, int, int, float]:
    """Execute a plan's runs not yet in ``store``.

    Returns
    -------
    tuple
        ``(frame, done, skipped, wall_s)``: the plan's rows as a DataFrame
        (from the store when there is one), runs executed, runs skipped, time (s).
    """
    import pandas as pd

    from ehatrack import __version__

    t0 = time.perf_counter()
    executor = executor or SerialExecutor()
    schema = columns(plan)
    for note in store.notes if store is not None else ():
        print(f"{label}: {note}", file=sys.stderr)
    stored = store.stored_ids() if store is not None else set()
    todo = [r for r in plan.runs if r.run_id not in stored]
    skipped = len(plan.runs) - len(todo)
    specs = {n: (s if isinstance(s, str) else (plan.spec_hashes[n], s.to_dict())) for n, s in plan.specs.items()}
    size = batch_size(plan.campaign, len(todo), executor.slots)
    batches = [todo[i : i + size] for i in range(0, len(todo), size)]
    by_id = {r.run_id: r for r in todo}
    rows: list[dict] = []
    bar = Progress(len(todo), label, progress and bool(todo), unit="run", interval=10.0)
    done = failed = 0
    if batches:
        executor.start(_context(plan))
    pending: dict = {}
    retried: set[int] = set()
    queue = iter(batches)
    in_flight = 2 * max(executor.slots, 1)

    def fill():
        for batch in queue:
            used = {r.controller for r in batch}
            pending[executor.submit({n: specs[n] for n in used}, batch)] = batch
            if len(pending) >= in_flight:
                return

    try:
        fill()
        while pending:
            for fut in executor.wait(set(pending)):
                batch = pending.pop(fut)
                try:
                    results = fut.result()
                except Exception as exc:  # the batch itself was lost (a worker died)
                    if _lost_worker(exc) and id(batch) not in retried:
                        # once more on a fresh worker: the run is not to blame for a killed process
                        retried.add(id(batch))
                        used = {r.controller for r in batch}
                        pending[executor.submit({n: specs[n] for n in used}, batch)] = batch
                        continue
                    msg = f"worker lost: {type(exc).__name__}: {exc}"
                    results = [
                        {"run_id": r.run_id, "error": msg, **{m: float("nan") for m in plan.campaign.metrics}}
                        for r in batch
                    ]
                new = [{**_static_row(plan, by_id[res["run_id"]], __version__), **res} for res in results]
                if store is not None:
                    store.append(new, schema)
                else:
                    rows.extend(new)
                done += len(new)
                failed += sum(r.get("error") is not None for r in new)
                bar.update(done, f"{failed} failed" if failed else "")  # the bar shows the rate itself
            fill()
    except BaseException:
        executor.cancel(set(pending))
        bar.close()
        if progress and store is not None:
            print(
                f"{label}: {skipped + done} of {len(plan.runs)} runs stored in {store.path}; "
                "the same command with --resume runs the rest",
                file=sys.stderr,
            )
        raise
    bar.close()
    ids = {r.run_id for r in plan.runs}
    frame: pd.DataFrame
    if store is not None:
        store.compact()
        frame = load_runs(store.path)
        frame = frame[frame["run_id"].isin(ids)].reset_index(drop=True)
    else:
        import pyarrow as pa

        frame = pa.Table.from_pylist(rows, schema=schema).to_pandas() if rows else schema.empty_table().to_pandas()
    order = {r.run_id: i for i, r in enumerate(plan.runs)}
    frame = frame.sort_values("run_id", key=lambda s: s.map(order)).reset_index(drop=True)
    return frame, done, skipped, time.perf_counter() - t0


def run_campaign(
    campaign: Campaign,
    executor: Executor | None = None,
    out=None,
    resume: bool = False,
    progress: bool = True,
    report: bool = True,
) -> CampaignResult:
    """Run a campaign.

    Parameters
    ----------
    campaign : Campaign
        What to run.
    executor : Executor, optional
        Where (this process if None; see :func:`ehatrack.campaign.executors.make_executor`).
    out : str or Path, optional
        Folder for ``runs.parquet`` and the report; rows stay in memory if None.
    resume : bool
        Continue the runs stored in ``out``.
    progress : bool
        Progress on stderr.
    report : bool
        Write ``report.md`` / ``report.html`` and figures into ``out``.

    Returns
    -------
    CampaignResult
    """
    plan = make_plan(campaign)
    store = RunStore(out, resume) if out is not None else None  # the folder's one writer until the report is out
    try:
        executor = executor or SerialExecutor()
        frame, done, skipped, wall = run_plan(plan, executor, store, progress, campaign.name)
        failed = int(frame["error"].notna().sum()) if "error" in frame else 0
        result = CampaignResult(
            campaign,
            frame,
            len(plan.runs),
            done,
            failed,
            skipped,
            wall,
            executor.description,
            Path(out) if out else None,
        )
        if out is not None and report:
            from ehatrack.campaign.report import write_report

            result.files = write_report(result, Path(out))
    finally:
        if store is not None:
            store.close()
    return result
