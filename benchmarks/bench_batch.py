"""Benchmark: many plants at once -- the batched C runner against the loops a Python user writes.

N independent runs of the paper's DSMC-2DOF (Kalman observer + ZPETC + sign switching +
saturation) over the 40,000-sample paper trajectory, each on its own plant (eq. (10) with its
gain drawn in [0.8, 1.2]; no noise, so every side does the same arithmetic).  Sides, each timed
the same way (interleaved rounds, CPU time of the process, see ``timing.py``):

- ``C batched``: ``runtime.batch.run_batch_loop`` -- blocks of 8 runs in lock-step, the step
  kernels vectorised over the runs (AVX2 where the CPU has it), and the same on the baseline
  instruction set;
- ``C serial``: the serial runner (``binding.run_loop``) once per run;
- ``numba @njit`` once per run, and ``numba prange`` over the runs (``parallel=True``: it uses
  every core, so its CPU time -- not its wall time -- is what compares per core);
- ``numpy over runs``: the law written on arrays of shape (N, ...), one Python step per sample:
  what vectorising across runs looks like without a compiler.

Then the twin: 16 runs of 4,000 samples, batched against serial (controller and twin vectorised
over the lanes: the twin's one step kernel, plant/twin_kernels.h), and the campaign engine's own worker
(``campaign.task.run_batch``) on 24 twin runs of the full 200 s with and without batching.

Printed: runs per second per core (CPU time), and ratios per round (min - max).
Run: ``.venv/bin/python benchmarks/bench_batch.py [--repeats N] [--runs N]``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from threadpoolctl import threadpool_limits

from ehatrack.design.api import paper_designs
from ehatrack.experiment.trajectory import paper_trajectory
from ehatrack.model.discrete import DiscreteModel, paper_model
from ehatrack.runtime import batch, binding
from ehatrack.runtime.controller import Controller
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.twin import TwinPlant, default_params
from numba_law import law, law_args
from timing import Side, interleaved, ratio_line

SIG = ("y_meas", "y_true", "u")


def gains(n: int) -> np.ndarray:
    return np.random.default_rng(5).uniform(0.8, 1.2, n)


def c_sides(spec, model, ref, g):
    models = [DiscreteModel(model.num * gi, model.den, model.ts) for gi in g]

    def prepared():
        plants = [LinearPlant(m) for m in models]
        ctls = [Controller(spec) for _ in models]
        for p, c in zip(plants, ctls, strict=True):
            p.reset(0.0)
            c.reset(0.0, ref[0])
        return plants, ctls

    def batched(isa):
        def run():
            plants, ctls = prepared()
            return batch.run_batch_loop([c.handle for c in ctls], plants, [ref] * len(plants), SIG, isa)

        return run

    def serial():
        plants, ctls = prepared()
        return [binding.run_loop(c.handle, p, ref, SIG) for p, c in zip(plants, ctls, strict=True)]

    return batched("auto"), batched("baseline"), serial


def numba_sides(spec, model, ref, g):
    from numba import njit, prange

    phi, gamma, psi = model.canonical()
    one = njit(cache=False)(law)

    def over_runs(g, *args):
        ref = args[-1]
        y = np.empty((g.size, ref.size))
        u = np.empty((g.size, ref.size))
        for r in prange(g.size):
            one(phi_, gamma_, psi_, g[r], *args, y[r], u[r])
        return y, u

    phi_, gamma_, psi_ = phi, gamma, psi
    par = njit(parallel=True, cache=False)(over_runs)
    args = law_args(spec, phi, gamma, ref)

    def scalar():
        out = []
        for gi in g:
            y, u = np.empty(ref.size), np.empty(ref.size)
            one(phi, gamma, psi, gi, *args, y, u)
            out.append((y, u))
        return out

    return scalar, lambda: par(g, *args)


def numpy_over_runs(spec, model, ref, g):
    """The law on arrays of shape (N, n): every run advances one sample per Python step."""
    phi, gamma, psi = model.canonical()
    m, k, c, k_sw = spec.observer_gain, spec.k, spec.c, float(spec.k_sw)
    phi_cl = phi - np.outer(gamma, k)
    b, a, p = spec.ff_b, spec.ff_a, int(spec.preview)
    u_lo, u_hi = spec.limits.u_min, spec.limits.u_max
    nr = max(b.size, p + 1)

    def run():
        n_runs, n = g.size, ref.size
        x = np.zeros((n_runs, 3))
        xhat = np.zeros((n_runs, 3))
        xd = np.zeros((n_runs, 3))
        u_prev = np.zeros(n_runs)
        rh = np.full(nr, ref[0])
        vh = np.full(max(a.size - 1, 1), ref[0] * b.sum() / a.sum())
        y_out = np.empty((n_runs, n))
        u_out = np.empty((n_runs, n))
        gp = g[:, None] * psi
        for kk in range(n):
            y = np.sum(gp * x, axis=1)
            rh = np.roll(rh, 1)
            rh[0] = ref[min(kk + p, n - 1)]
            v = (b @ rh[: b.size] - a[1:] @ vh[: a.size - 1]) / a[0]
            vh = np.roll(vh, 1)
            vh[0] = v
            xbar = xhat @ phi.T + np.outer(u_prev, gamma)
            innov = y - xbar @ psi
            xhat = xbar + np.outer(innov, m)
            s = (xhat - xd) @ c
            u = np.clip(v - xhat @ k - k_sw * np.sign(s), u_lo, u_hi)
            xd = xd @ phi_cl.T + v * gamma
            u_prev = u
            x = x @ phi.T + np.outer(u, gamma)
            y_out[:, kk] = y
            u_out[:, kk] = u
        return y_out, u_out

    return run


def per_core_rate(side: Side, runs: int) -> tuple[float, float, float]:
    t = np.array(side.times)
    return runs / t.max(), runs / float(np.median(t)), runs / t.min()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--runs", type=int, default=64, help="linear-plant runs (default 64)")
    args = ap.parse_args()
    model = paper_model()
    spec = paper_designs()["DSMC"]
    ref = paper_trajectory(model.ts).r
    g = gains(args.runs)
    load0 = os.getloadavg()
    print(f"batched runner: {batch.lanes()} lanes per block, vector path {batch.isa_used('auto')}")
    with threadpool_limits(limits=1):
        auto, base, serial = c_sides(spec, model, ref, g)
        nb_scalar, nb_par = numba_sides(spec, model, ref, g)
        sides = [
            Side("C batched (auto: " + batch.isa_used("auto") + ")", auto),
            Side("C batched (baseline ISA)", base),
            Side("C serial runner, once per run", serial),
            Side("numba @njit, once per run", nb_scalar),
            Side("numba prange over runs (all cores)", nb_par),
            Side("numpy over runs (arrays of N)", numpy_over_runs(spec, model, ref, g[: min(args.runs, 64)])),
        ]
        interleaved(sides, args.repeats)
        ours = sides[0]
        # agreement: every batched run equals its serial run bit for bit; numba to rounding
        bat, ser = sides[0].result, sides[2].result
        same = all(
            np.array_equal(b.log.u, s.u) and np.array_equal(b.log.y_meas, s.y_meas)
            for b, s in zip(bat, ser, strict=True)
        )
        y_nb = np.array([y for y, _ in sides[3].result])
        dy = np.max(np.abs(y_nb - np.array([s.y_meas for s in ser])))

        params = default_params()
        tw_ref = ref[:4000]

        def twin_prepared():
            plants = [TwinPlant(params.replace(supply_bar=60.0 + 2.5 * i), seed=i) for i in range(16)]
            ctls = [Controller(spec) for _ in plants]
            for p, c in zip(plants, ctls, strict=True):
                p.reset(tw_ref[0])
                c.reset(tw_ref[0], tw_ref[0])
            return plants, ctls

        def twin_batched():
            plants, ctls = twin_prepared()
            return batch.run_batch_loop([c.handle for c in ctls], plants, [tw_ref] * 16, SIG)

        def twin_serial():
            plants, ctls = twin_prepared()
            return [binding.run_loop(c.handle, p, tw_ref, SIG) for p, c in zip(plants, ctls, strict=True)]

        twin = [Side("C batched, twin", twin_batched), Side("C serial runner, twin", twin_serial)]
        interleaved(twin, args.repeats)

        from bench_campaign import campaign_doc
        from ehatrack.campaign import campaign_from_dict
        from ehatrack.campaign.engine import _context
        from ehatrack.campaign.plan import make_plan
        from ehatrack.campaign.task import run_batch

        plan = make_plan(campaign_from_dict(campaign_doc(24)))
        ctx = _context(plan)
        specs = {n: (plan.spec_hashes[n], s.to_dict()) for n, s in plan.specs.items()}
        eng = [
            Side("campaign worker, batched (24 twin runs of 200 s)", lambda: run_batch(ctx, specs, plan.runs)),
            Side("campaign worker, one run at a time", lambda: run_batch(ctx, specs, plan.runs, batched=False)),
        ]
        interleaved(eng, max(1, args.repeats - 1), warmup=False)
        same_metrics = all(
            np.float64(a["rmse"]).tobytes() == np.float64(b["rmse"]).tobytes()
            for a, b in zip(eng[0].result, eng[1].result, strict=True)
        )
    load1 = os.getloadavg()

    print(
        f"DSMC-2DOF, {args.runs} runs x {ref.size} samples on eq. (10), gains in [0.8, 1.2]; "
        f"{args.repeats} interleaved rounds, CPU time (load average {load0[0]:.1f} -> {load1[0]:.1f} on "
        f"{os.cpu_count()} cores)"
    )
    print(f"  {'side':<44s} {'runs/s per core: min':>22s} {'median':>9s} {'max':>9s}   per run-sample")
    for s in sides:
        lo, med, hi = per_core_rate(s, args.runs if "numpy" not in s.name else min(args.runs, 64))
        print(f"  {s.name:<44s} {lo:22.1f} {med:9.1f} {hi:9.1f}   {1e9 / med / ref.size:8.2f} ns")
    print("ratio peer / C batched (per round, min - max; CPU time for the same runs):")
    for s in sides[1:]:
        if "numpy" in s.name and args.runs > 64:
            continue
        print(ratio_line(s, ours))
    print(f"  batched runs equal the serial runs bit for bit: {same}; numba vs C max |dy| {dy:.2e} mm")
    print(f"twin, 16 runs x {tw_ref.size} samples:")
    for s in twin:
        lo, med, hi = per_core_rate(s, 16)
        print(f"  {s.name:<44s} {lo:22.2f} {med:9.2f} {hi:9.2f}   {1e9 / med / tw_ref.size:8.1f} ns")
    print(ratio_line(twin[1], twin[0]))
    print("campaign worker (campaign.task.run_batch, this process):")
    for s in eng:
        lo, med, hi = per_core_rate(s, 24)
        print(f"  {s.name:<52s} {lo:14.2f} {med:9.2f} {hi:9.2f} runs/s per core")
    print(ratio_line(eng[1], eng[0]))
    print(f"  same RMSE bit for bit: {same_metrics}")
    _ = time


if __name__ == "__main__":
    main()
