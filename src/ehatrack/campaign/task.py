"""What a worker does: run a batch of runs through the C runtime.

This module is all a worker needs (a Dask worker or a local process imports
it from the installed package; nothing is read from the submitting
machine's disk).  A batch carries the specs it uses as plain dictionaries
and the runs; the :class:`RunContext` — trajectories, nominal plant, metric
settings — is sent once per campaign (a Dask scatter, or a process pool's
initializer).  Each run builds its plant with
:func:`ehatrack.experiment.plant_config.build_plant` and runs
:func:`ehatrack.runtime.simulate.simulate`, or, for runs that share a
controller shape, the batched runner (:func:`ehatrack.runtime.batch.simulate_batch`:
the same numbers); a run that raises is returned with its error and the others go on.
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass
from typing import Any

__all__ = ["RunContext", "run_batch", "plant_config", "set_context", "run_batch_with_context"]


@dataclass(frozen=True)
class RunContext:
    """What every run of a campaign shares.

    Attributes
    ----------
    kind : {"twin", "linear"}
        Plant kind.
    nominal : dict
        Nominal plant parameters (file units).
    linear_model : DiscreteModel or None
        Model of a linear plant.
    trajectories : dict
        Name -> Trajectory.
    metrics : tuple of str
        Metric names.
    rmse_window : tuple or None
        RMSE window, s.
    key : str
        Digest of all the above: executors deliver a context once per key
        (a tuning's rounds share one).
    """

    kind: str
    nominal: dict
    linear_model: Any
    trajectories: dict
    metrics: tuple
    rmse_window: tuple | None
    key: str = ""


def plant_config(ctx: RunContext, plant: dict, seed: int):
    """The :class:`~ehatrack.experiment.plant_config.PlantConfig` of one run.

    Parameters
    ----------
    ctx : RunContext
        Nominal plant.
    plant : dict
        The run's varied parameters (file units).
    seed : int
        Sensor-noise seed.
    """
    from ehatrack.experiment.plant_config import PlantConfig

    values = {**ctx.nominal, **plant}
    if ctx.kind == "linear":
        from ehatrack.model.discrete import DiscreteModel

        m = ctx.linear_model
        gain = values["gain"]
        model = m if gain == 1.0 else DiscreteModel(m.num * gain, m.den, m.ts, f"{m.name} x{gain:g}")
        return PlantConfig(
            kind="linear",
            model=model,
            deadband=values["deadband"],
            noise_std=values["noise_std"],
            quant=values["quant"],
            seed=seed,
        )
    values.pop("seed", None)
    return PlantConfig(kind="twin", overrides=values, seed=seed)


_SPECS: dict = {}  # spec hash -> ControllerSpec, per worker process
_CONTEXT: list = []  # the context a process pool's initializer set


def _spec(key: str, d: dict):
    spec = _SPECS.get(key)
    if spec is None:
        from ehatrack.spec.controller_spec import ControllerSpec

        if len(_SPECS) > 256:
            _SPECS.clear()
        spec = _SPECS[key] = ControllerSpec.from_dict(d, "campaign spec")
    return spec


def _one(ctx: RunContext, spec, run) -> dict:
    from ehatrack.campaign.metrics import compute_metrics
    from ehatrack.experiment.plant_config import build_plant
    from ehatrack.runtime.simulate import simulate

    traj = ctx.trajectories[run.trajectory]
    if spec.learning_trials > 0:
        from ehatrack.runtime.simulate import simulate_learning

        # the same bench repeats the trajectory; each trial has its own sensor noise
        def plants(j: int):
            return build_plant(plant_config(ctx, run.plant, (run.seed + 0x9E3779B1 * j) % 2**63))

        res = simulate_learning(spec, plants, traj.r, y0=traj.r[0])[-1]
    else:
        res = simulate(spec, build_plant(plant_config(ctx, run.plant, run.seed)), traj.r, y0=traj.r[0])
    return compute_metrics(res, traj, ctx.metrics, ctx.rmse_window)


#: the signals campaign metrics read (``experiment.metrics.tracking_metrics``)
_METRIC_SIGNALS = ("y_meas", "y_true", "u", "u_raw", "r")


def _error_text(exc: Exception) -> str:
    return str(exc) if isinstance(exc, (RuntimeError, ValueError)) else f"{type(exc).__name__}: {exc}"


def _failed(ctx: RunContext, run, exc: Exception) -> dict:
    row: dict = {"run_id": run.run_id, **{m: float("nan") for m in ctx.metrics}}
    row["error"] = _error_text(exc)
    return row


def _serial_row(ctx: RunContext, specs: dict, run) -> dict:
    t0 = time.perf_counter()
    row: dict = {"run_id": run.run_id}
    try:
        entry = specs[run.controller]
        if isinstance(entry, str):
            raise RuntimeError(entry)
        metrics = _one(ctx, _spec(*entry), run)
        row.update(metrics, error=None)
    except Exception as exc:  # a failing run is a result, not the end of the campaign
        row = _failed(ctx, run, exc)
    row["wall_s"] = time.perf_counter() - t0
    return row


def _batched_rows(ctx: RunContext, specs: dict, group: list) -> list[dict]:
    """Runs sharing a controller shape and trajectory through the batched runner (one lane each);
    metrics and errors exactly those of the serial path, ``wall_s`` the group's time per run."""
    from ehatrack.campaign.metrics import compute_metrics
    from ehatrack.experiment.plant_config import build_plant
    from ehatrack.runtime.batch import simulate_batch

    t0 = time.perf_counter()
    traj = ctx.trajectories[group[0].trajectory]
    rows: list = [None] * len(group)
    lane_runs, lane_specs, plants = [], [], []
    for i, run in enumerate(group):
        try:
            plants.append(build_plant(plant_config(ctx, run.plant, run.seed)))
        except Exception as exc:
            rows[i] = _failed(ctx, run, exc)
            continue
        lane_runs.append(i)
        lane_specs.append(_spec(*specs[run.controller]))
    results = simulate_batch(lane_specs, plants, traj.r, y0=traj.r[0], signals=_METRIC_SIGNALS) if plants else []
    for i, res in zip(lane_runs, results, strict=True):
        run = group[i]
        try:
            if isinstance(res, Exception):
                raise RuntimeError(str(res))
            rows[i] = {"run_id": run.run_id, **compute_metrics(res, traj, ctx.metrics, ctx.rmse_window), "error": None}
        except Exception as exc:
            rows[i] = _failed(ctx, run, exc)
    per_run = (time.perf_counter() - t0) / len(group)
    for row in rows:
        row["wall_s"] = per_run
    return rows


def run_batch(ctx: RunContext, specs: dict, runs: list, batched: bool = True) -> list[dict]:
    """Run every run of a batch; never raises for a failing run.

    Runs whose controllers share a shape (kind, order, switching, feedforward lengths; the
    numbers may differ, as between tuning trials) and a trajectory go through the batched
    runner together (:mod:`ehatrack.runtime.batch`), the others one by one; the metrics are
    the same to the bit either way.

    Parameters
    ----------
    ctx : RunContext
        Shared settings.
    specs : dict
        Controller name -> ``(spec hash, spec dict)``, or the design error (str).
    runs : list of Run
        The runs.
    batched : bool
        Use the batched runner where runs can share it.

    Returns
    -------
    list of dict
        Per run: ``run_id``, the metrics, ``error`` (None if it ran),
        ``wall_s`` (s; for batched runs the group's time per run) and ``worker`` (host:pid).
    """
    from ehatrack.runtime.batch import shape_key

    worker = f"{socket.gethostname()}:{os.getpid()}"
    rows: list = [None] * len(runs)
    groups: dict = {}
    for i, run in enumerate(runs):
        entry = specs.get(run.controller)
        if not batched or not isinstance(entry, tuple) or ctx.kind not in ("linear", "twin"):
            rows[i] = _serial_row(ctx, specs, run)
            continue
        try:
            shape = shape_key(_spec(*entry))
        except Exception:
            shape = None  # the serial path gives the spec's error as the run's
        if shape is None:
            rows[i] = _serial_row(ctx, specs, run)
            continue
        groups.setdefault((shape, run.trajectory), []).append(i)
    for idx in groups.values():
        if len(idx) == 1:
            rows[idx[0]] = _serial_row(ctx, specs, runs[idx[0]])
            continue
        for i, row in zip(idx, _batched_rows(ctx, specs, [runs[i] for i in idx]), strict=True):
            rows[i] = row
    for row in rows:
        row["worker"] = worker
    return rows


def set_context(ctx: RunContext) -> None:
    """Process-pool initializer: keep ``ctx`` for :func:`run_batch_with_context`."""
    _CONTEXT[:] = [ctx]


def run_batch_with_context(specs: dict, runs: list) -> list[dict]:
    """:func:`run_batch` with the context :func:`set_context` stored in this process."""
    return run_batch(_CONTEXT[0], specs, runs)
