"""Benchmark: a 1,000-run campaign on every executor, and a 50 x 100 tuning run.

The campaign: DSMC-2DOF (the paper's design) over the paper's 200 s trajectory on
the nonlinear twin, 1,000 random plant draws (supply pressure, moving mass,
friction, bulk modulus, sensor noise, delay).  It runs, in one invocation of
this script, on

* ``serial``      -- this process, batch after batch (the loop a user writes first);
* ``local 1``     -- one local worker process;
* ``local 2``     -- two local worker processes (the machine's cores);
* ``dask 2``      -- an existing Dask ``LocalCluster`` with 2 worker processes of one
  thread (started before the clock runs, as an existing cluster would be);
* ``dask 2, one task per run`` -- the same cluster fed one task per run, as
  ``client.map(run_one, runs)`` would: the peer a Dask user writes first,
  to show what batching saves.

Printed per executor: wall time, runs/s, the per-run time of the C runs
(min / median / max over the 1,000), and the scheduling overhead per run:
``(wall x workers - sum of run times) / runs``, which charges the executor with
everything that is not a run (worker start, transfers, the Parquet writes,
idle workers at the end), also as a percentage of the median run.  Then the
speed-up from 1 to 2 local workers.  Every number is one campaign of 1,000 runs
(repeating each would take the better part of an hour on two cores).

Tuning: ``ehatrack tune``'s engine on 100 plant draws, 50 trials (5,000 runs),
on two local workers: wall time, runs/s, best cost against the start.

Run: ``python benchmarks/bench_campaign.py [--runs 1000] [--tune-trials 50 --tune-draws 100]``.
"""

from __future__ import annotations

import argparse
import math
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from ehatrack.campaign import campaign_from_dict, make_executor, run_campaign
from ehatrack.campaign.executors import DaskExecutor
from ehatrack.campaign.tune import tune, tune_settings


def campaign_doc(draws: int, batch: int = 0) -> dict:
    return {
        "campaign": {"name": "bench", "seed": 11, "draws": draws, "batch": batch},
        "controllers": {"DSMC": {"design": "dsmc"}},
        "random": {
            "supply_bar": {"dist": "uniform", "low": 60.0, "high": 100.0},
            "mass": {"params": ["mass_kg"], "dist": "uniform", "low": 0.5, "high": 2.0, "relative": True},
            "friction": {
                "params": ["coulomb_n", "static_n", "viscous_n_s_m"],
                "dist": "lognormal",
                "median": 1.0,
                "sigma": 0.3,
                "relative": True,
            },
            "bulk": {"params": ["bulk_modulus_mpa"], "dist": "uniform", "low": 0.5, "high": 1.5, "relative": True},
            "noise_mm": {"dist": "uniform", "low": 0.01, "high": 0.05},
            "delay_s": {"dist": "uniform", "low": 0.0, "high": 0.002},
        },
        "metrics": {"names": ["rmse", "worst_sse", "control_tv"]},
    }


def one(label: str, campaign, executor, workers: int) -> dict:
    out = Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    try:
        t0 = time.perf_counter()
        res = run_campaign(campaign, executor, out, progress=False, report=False)
        wall = time.perf_counter() - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)
    runs = res.frame["wall_s"].to_numpy(float)
    assert res.failed == 0 and runs.size == res.runs
    overhead = (wall * workers - runs.sum()) / runs.size
    row = {
        "label": label,
        "wall": wall,
        "rate": runs.size / wall,
        "min": runs.min(),
        "med": float(np.median(runs)),
        "max": runs.max(),
        "overhead": overhead,
        "overhead_pct": 100 * overhead / float(np.median(runs)),
        "rmse": res.frame["rmse"].to_numpy(float),
    }
    print(
        f"{label:<28} {wall:8.1f} s {row['rate']:8.2f} runs/s   run {row['min'] * 1e3:6.1f} / "
        f"{row['med'] * 1e3:6.1f} / {row['max'] * 1e3:6.1f} ms   "
        f"overhead {overhead * 1e3:7.2f} ms/run ({row['overhead_pct']:5.1f} %)",
        flush=True,
    )
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--tune-trials", type=int, default=50)
    ap.add_argument("--tune-draws", type=int, default=100)
    args = ap.parse_args()
    import distributed

    c = campaign_from_dict(campaign_doc(args.runs))
    print(f"campaign: {args.runs} x 200 s DSMC-2DOF runs on the twin, random plant draws")
    print(f"{'executor':<28} {'wall':>10} {'rate':>14}   run min / median / max         scheduling overhead")
    rows = [one("serial (this process)", c, make_executor(workers=0), 1)]
    for n in (1, 2):
        with make_executor(workers=n) as ex:
            rows.append(one(f"local {n} worker{'s' if n > 1 else ''}", c, ex, n))
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=":0"
        ) as cluster,
        DaskExecutor(cluster.scheduler_address) as ex,
    ):
        rows.append(one("dask LocalCluster 2", c, ex, 2))
        per_run = campaign_from_dict(campaign_doc(args.runs, batch=1))
        rows.append(one("dask 2, one task per run", per_run, ex, 2))
    same = all(np.array_equal(rows[0]["rmse"], r["rmse"]) for r in rows[1:])
    print(f"every executor gives the same {args.runs} RMSE values bit for bit: {same}")
    speedup = rows[1]["wall"] / rows[2]["wall"]
    print(
        f"speed-up from 1 to 2 local workers: {speedup:.2f}x "
        f"(serial / local 2: {rows[0]['wall'] / rows[2]['wall']:.2f}x)"
    )
    print(
        f"targets on 2 cores: {args.runs} runs in <= 60 s: local 2 {rows[2]['wall']:.1f} s, "
        f"dask 2 {rows[3]['wall']:.1f} s; "
        f"speed-up >= 1.8x: {speedup:.2f}x; overhead <= 5 %: local 2 {rows[2]['overhead_pct']:.1f} %, "
        f"dask 2 {rows[3]['overhead_pct']:.1f} % (one task per run: {rows[4]['overhead_pct']:.1f} %)"
    )

    doc = campaign_doc(args.tune_draws)
    doc["controllers"] = {
        "DSMC-BL+DOB": {"design": "dsmc", "switching": "boundary", "boundary": 2.0, "disturbance_noise": 0.01}
    }
    doc["metrics"]["names"] = ["rmse", "worst_sse", "control_tv"]
    tc = campaign_from_dict(doc)
    settings = tune_settings(
        {
            "controller": "DSMC-BL+DOB",
            "trials": args.tune_trials,
            "seed": 3,
            "cost": "max",
            "tv_weight": 1e-4,
            "params": {
                "dsmc_rho": {"low": 20.0, "high": 400.0, "log": True},
                "boundary": {"low": 0.2, "high": 8.0, "log": True},
                "disturbance_noise": {"low": 1e-3, "high": 0.1, "log": True},
            },
        },
        tc,
    )
    out = Path(tempfile.mkdtemp(prefix="bench_tune_"))
    try:
        with make_executor(workers=2) as ex:
            t0 = time.perf_counter()
            res = tune(tc, settings, ex, out, progress=False)
            wall = time.perf_counter() - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)
    start = next(r for r in res.comparison if "(tuned)" not in r["controller"])
    best = next(r for r in res.comparison if "(tuned)" in r["controller"])
    print(
        f"tuning: {args.tune_trials} trials x {args.tune_draws} plant draws = {res.runs} runs on 2 local workers in "
        f"{wall:.1f} s ({res.runs / wall:.2f} runs/s, {wall / args.tune_trials:.2f} s per trial); "
        f"cost {settings.describe()}: start {start['cost']:.4g}, tuned {best['cost']:.4g} "
        f"(max RMSE {start['max rmse']:.4g} -> {best['max rmse']:.4g} mm)"
    )
    if not math.isfinite(best["cost"]):
        raise SystemExit("tuning failed")


if __name__ == "__main__":
    main()
