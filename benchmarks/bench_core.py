"""Benchmark: the 40,000-step DSMC-2DOF loop (observer + ZPETC + switching) in the
C runner against the same loop built with python-control (``interconnect`` +
``input_output_response``), same run; then the whole three-controller reproduction.

Run: ``.venv/bin/python benchmarks/bench_core.py``.  Prints both times and the ratio.
"""

from __future__ import annotations

import time

import control
import numpy as np

from ehatrack.design.api import paper_designs
from ehatrack.experiment.trajectory import paper_trajectory
from ehatrack.model.discrete import paper_model
from ehatrack.runtime import binding
from ehatrack.runtime.controller import Controller
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.study.reproduce import reproduce


def c_loop(spec, model, ref, repeats=20):
    """Best wall time of the C runner over ``repeats`` runs (controller and plant reset each run)."""
    plant = LinearPlant(model)
    ctl = Controller(spec)
    best, log = np.inf, None
    for _ in range(repeats):
        plant.reset(0.0)
        ctl.reset(0.0, ref[0])
        t0 = time.perf_counter()
        log = binding.run_loop(ctl.handle, plant, ref)
        best = min(best, time.perf_counter() - t0)
    return best, log


def python_control_loop(spec, model, ref):
    """The same loop as python-control systems: plant (LTI) + controller (nlsys), interconnected."""
    ts = spec.ts
    phi, gamma, psi = model.canonical()
    n = model.order
    plant = control.ss(phi, gamma[:, None], psi[None, :], 0, ts, inputs="u", outputs="y", name="plant")
    # b(z^-1)/a(z^-1) in powers of z: pad the shorter polynomial with trailing zeros
    nb = max(spec.ff_b.size, spec.ff_a.size)
    pad = lambda p: np.concatenate([p, np.zeros(nb - p.size)])  # noqa: E731
    ff = control.ss(control.tf(pad(spec.ff_b), pad(spec.ff_a), ts))
    nf = ff.nstates
    m, k, c, k_sw = spec.observer_gain, spec.k, spec.c, spec.k_sw
    phi_cl = phi - np.outer(gamma, k)
    u_lo, u_hi = spec.limits.u_min, spec.limits.u_max

    def law(x, inp):
        xhat_prev, u_prev, xd, xf = x[:n], x[n], x[n + 1 : 2 * n + 1], x[2 * n + 1 :]
        y, ra = inp
        xbar = phi @ xhat_prev + gamma * u_prev
        xhat = xbar + m * (y - psi @ xbar)
        v = (ff.C @ xf + ff.D[:, 0] * ra).item()
        s = c @ (xhat - xd)
        u = np.clip(v - k @ xhat - k_sw * np.sign(s), u_lo, u_hi)
        return xhat, u, v, xd, xf

    def upd(t, x, inp, params):
        xhat, u, v, xd, xf = law(x, inp)
        return np.concatenate([xhat, [u], phi_cl @ xd + gamma * v, ff.A @ xf + ff.B[:, 0] * inp[1]])

    def out(t, x, inp, params):
        return [law(x, inp)[1]]

    ctrl = control.nlsys(upd, out, states=2 * n + 1 + nf, inputs=["y", "ra"], outputs=["u"], dt=ts, name="ctrl")
    loop = control.interconnect(
        [plant, ctrl],
        inplist=["ctrl.ra"],
        outlist=["plant.y", "ctrl.u"],
        connections=[["ctrl.y", "plant.y"], ["plant.u", "ctrl.u"]],
    )
    ra = np.concatenate([ref[spec.preview :], np.full(spec.preview, ref[-1])])
    t = np.arange(ref.size) * ts
    t0 = time.perf_counter()
    resp = control.input_output_response(loop, t, ra)
    return time.perf_counter() - t0, resp.outputs


def main():
    model = paper_model()
    spec = paper_designs()["DSMC"]
    ref = paper_trajectory(model.ts).r
    t_c, log = c_loop(spec, model, ref)
    t_pc, out = python_control_loop(spec, model, ref)
    dy = np.max(np.abs(out[0] - log.y_true))
    agree = np.mean(np.abs(out[1] - log.u) < 1e-6)
    print(f"DSMC-2DOF + Kalman observer, {ref.size} steps, linear plant eq. (10)")
    print(f"  C runner          : {t_c * 1e3:8.3f} ms  (best of 20; {t_c / ref.size * 1e9:.1f} ns/step)")
    print(f"  python-control    : {t_pc * 1e3:8.1f} ms  (interconnect + input_output_response)")
    print(f"  ratio             : {t_pc / t_c:8.0f} x faster")
    print(f"  agreement         : max |y_C - y_pc| = {dy:.2e} mm, u equal (1e-6 V) on {agree * 100:.2f} % of samples")
    t0 = time.perf_counter()
    rep = reproduce(progress=False)
    t_rep = time.perf_counter() - t0
    print(
        f"whole reproduction on the {rep.experiment.plant['kind']} plant (design + {len(rep.specs)} controllers "
        f"x {ref.size} steps + metrics, no figures): {t_rep * 1e3:.0f} ms"
    )


if __name__ == "__main__":
    main()
