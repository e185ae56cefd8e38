"""Benchmark: the 40,000-sample DSMC-2DOF loop (Kalman observer + ZPETC + sign switching +
saturation) on eq. (10), the C runner against the peers a control engineer would pick.

Peers, all in the same run, each timed like the C runner (same repetitions, interleaved rounds,
min / median / max of wall time; see ``timing.py``):

- python-control ``interconnect`` + ``input_output_response``: plant (LTI) and the full law as an
  ``nlsys`` (a Python callback per sample) -- the only python-control way to keep the switching;
- a numba ``@njit`` loop of the full law (observer, feedforward, switching, saturation) and the
  plant: what one writes for speed in Python;
- with the **switching off** (the linear part of the loop: observer + ZPETC + state feedback, no
  saturation reached), the closed loop as one LTI system: ``scipy.signal.dlsim`` and
  ``control.forced_response`` on its state space, ``scipy.signal.lfilter`` on its transfer
  functions (reference -> position and -> command).  They cannot switch or saturate, so they are
  checked against the C runner's own run of the same spec with ``k_sw = 0``.

BLAS is pinned to one thread (threadpoolctl): these are small problems and a second thread on a
shared two-core machine only adds noise.  Run: ``.venv/bin/python benchmarks/bench_core.py
[--repeats N]`` (needs the ``bench`` extra: numba, threadpoolctl).
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses

import control
import numpy as np
import scipy.signal
from threadpoolctl import threadpool_limits

from ehatrack.design.api import paper_designs
from ehatrack.experiment.trajectory import paper_trajectory
from ehatrack.model.discrete import paper_model
from ehatrack.runtime import binding
from ehatrack.runtime.controller import Controller
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.study.reproduce import reproduce
from timing import Side, interleaved, line, ratio_line

TARGET_S = 1.2e-3


def ahead(spec, ref):
    """r(k + preview), held at the last sample: what the runner hands the controller."""
    p = int(spec.preview)
    return np.concatenate([ref[p:], np.full(p, ref[-1])])


def c_runner(spec, model, ref):
    """The C runner through the binding, controller and plant reset first (as ``simulate`` does)."""
    plant = LinearPlant(model)
    ctl = Controller(spec)

    def run():
        plant.reset(0.0)
        ctl.reset(0.0, ref[0])
        return binding.run_loop(ctl.handle, plant, ref)

    return run


def c_run_call(spec, model, ref):
    """The bare ``eha_run`` call on log arrays allocated once (what a batch caller reusing its
    buffers pays; ``run_loop`` also allocates and first-touches seven fresh 40,000-sample logs)."""
    so = binding.lib()
    plant = LinearPlant(model)
    ctl = Controller(spec)
    dbl = ctypes.POINTER(ctypes.c_double)
    logs = {name: np.empty(ref.size) for name, _ in binding.CLog._fields_}
    clog = binding.CLog(**{k: v.ctypes.data_as(dbl) for k, v in logs.items()})
    iface = plant.interface()
    ref_c = np.ascontiguousarray(ref, dtype=float)
    ref_p = ref_c.ctypes.data_as(dbl)

    def run():
        plant.reset(0.0)
        ctl.reset(0.0, ref[0])
        binding.check_status(so.eha_run(ctl.handle, ctypes.byref(iface), ref_p, ref.size, ctypes.byref(clog)), "run")
        return logs

    return run


def _ff_ss(spec):
    # b(z^-1)/a(z^-1) in powers of z: pad the shorter polynomial with trailing zeros
    nb = max(spec.ff_b.size, spec.ff_a.size)
    pad = lambda p: np.concatenate([p, np.zeros(nb - p.size)])  # noqa: E731
    return control.ss(control.tf(pad(spec.ff_b), pad(spec.ff_a), spec.ts))


def python_control_loop(spec, model, ref):
    """The same loop as python-control systems: plant (LTI) + controller (nlsys), interconnected."""
    ts = spec.ts
    phi, gamma, psi = model.canonical()
    n = model.order
    plant = control.ss(phi, gamma[:, None], psi[None, :], 0, ts, inputs="u", outputs="y", name="plant")
    ff = _ff_ss(spec)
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
    ra = ahead(spec, ref)
    t = np.arange(ref.size) * ts
    return lambda: control.input_output_response(loop, t, ra).outputs


def numba_loop(spec, model, ref):
    """A numba-compiled loop of the full law and the plant (compiled in the warm-up round)."""
    from numba import njit

    @njit(cache=False)
    def loop(phi, gamma, psi, m, k, c, k_sw, phi_cl, b, a, preview, u_lo, u_hi, ref):
        n, nb, na, n_ref = phi.shape[0], b.size, a.size, ref.size
        x = np.zeros(n)  # plant
        xhat = np.zeros(n)
        xd = np.zeros(n)
        u_prev = 0.0
        nr = max(nb, preview + 1)
        rh = np.full(nr, ref[0])
        vh = np.full(max(na - 1, 1), ref[0] * b.sum() / a.sum())
        xbar = np.zeros(n)
        xn = np.zeros(n)
        y_out = np.empty(n_ref)
        u_out = np.empty(n_ref)
        for kk in range(n_ref):
            y = 0.0
            for i in range(n):
                y += psi[i] * x[i]
            # feedforward with preview
            for i in range(nr - 1, 0, -1):
                rh[i] = rh[i - 1]
            rh[0] = ref[min(kk + preview, n_ref - 1)]
            acc = 0.0
            for i in range(nb):
                acc += b[i] * rh[i]
            for j in range(1, na):
                acc -= a[j] * vh[j - 1]
            v = acc / a[0]
            for j in range(na - 2, 0, -1):
                vh[j] = vh[j - 1]
            vh[0] = v
            # current observer
            for i in range(n):
                s_ = 0.0
                for j in range(n):
                    s_ += phi[i, j] * xhat[j]
                xbar[i] = s_ + gamma[i] * u_prev
            innov = y
            for i in range(n):
                innov -= psi[i] * xbar[i]
            for i in range(n):
                xhat[i] = xbar[i] + m[i] * innov
            # sliding variable on the error to the nominal desired state, switching, saturation
            s = 0.0
            kx = 0.0
            for i in range(n):
                s += c[i] * (xhat[i] - xd[i])
                kx += k[i] * xhat[i]
            u = v - kx - k_sw * ((s > 0.0) - (s < 0.0))
            u = min(max(u, u_lo), u_hi)
            for i in range(n):
                s_ = 0.0
                for j in range(n):
                    s_ += phi_cl[i, j] * xd[j]
                xn[i] = s_ + gamma[i] * v
            xd[:] = xn
            u_prev = u
            # plant
            for i in range(n):
                s_ = 0.0
                for j in range(n):
                    s_ += phi[i, j] * x[j]
                xn[i] = s_ + gamma[i] * u
            x[:] = xn
            y_out[kk] = y
            u_out[kk] = u
        return y_out, u_out

    phi, gamma, psi = model.canonical()
    args = (
        phi,
        gamma,
        psi,
        spec.observer_gain,
        spec.k,
        spec.c,
        float(spec.k_sw),
        phi - np.outer(gamma, spec.k),
        spec.ff_b,
        spec.ff_a,
        int(spec.preview),
        spec.limits.u_min,
        spec.limits.u_max,
        ref,
    )
    return lambda: loop(*args)


def closed_loop_lti(spec, model):
    """The loop with the switching off as one LTI system: reference r(k+P) -> (y, u).

    States: plant x, the observer's x_hat(k-1) and u(k-1), the feedforward's states.
    """
    phi, gamma, psi = model.canonical()
    n = model.order
    ff = _ff_ss(spec)
    af, bf, cf, df = (np.asarray(x) for x in (ff.A, ff.B, ff.C, ff.D))
    nf = af.shape[0]
    m, k = spec.observer_gain, spec.k
    lm = np.eye(n) - np.outer(m, psi)  # x_hat = lm (phi x_hat(k-1) + gamma u(k-1)) + m psi x
    # u = v - k x_hat, as a row over [x, x_hat(k-1), u(k-1), xf] plus d_u * ra
    u_row = np.concatenate([-(k @ np.outer(m, psi)), -(k @ lm @ phi), [-(k @ lm @ gamma)], cf[0]])
    d_u = df[0, 0]
    nx = 2 * n + 1 + nf
    a = np.zeros((nx, nx))
    b = np.zeros(nx)
    a[:n, :n] = phi
    a[:n] += np.outer(gamma, u_row)
    b[:n] = gamma * d_u
    a[n : 2 * n, :n] = np.outer(m, psi)
    a[n : 2 * n, n : 2 * n] = lm @ phi
    a[n : 2 * n, 2 * n] = lm @ gamma
    a[2 * n] = u_row
    b[2 * n] = d_u
    a[2 * n + 1 :, 2 * n + 1 :] = af
    b[2 * n + 1 :] = bf[:, 0]
    c = np.zeros((2, nx))
    c[0, :n] = psi
    c[1] = u_row
    d = np.array([[0.0], [d_u]])
    return a, b[:, None], c, d


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="timed repetitions of every side (default 3)")
    args = ap.parse_args()
    model = paper_model()
    spec = paper_designs()["DSMC"]
    ref = paper_trajectory(model.ts).r
    n = ref.size
    ra = ahead(spec, ref)
    t = np.arange(n) * spec.ts

    a, b, c, d = closed_loop_lti(spec, model)
    cl_ss = control.ss(a, b, c, d, spec.ts)
    (num_y, den), (num_u, _) = (scipy.signal.ss2tf(a, b, c[i : i + 1], d[i : i + 1]) for i in range(2))
    linear_spec = dataclasses.replace(spec, k_sw=0.0, switching="none")

    with threadpool_limits(limits=1):
        c_side = Side("C runner (run_loop: eha_run + 7 new log arrays)", c_runner(spec, model, ref))
        call_side = Side("C eha_run call (log arrays reused)", c_run_call(spec, model, ref))
        sides = [
            c_side,
            call_side,
            Side("numba @njit loop (full law)", numba_loop(spec, model, ref)),
            Side("python-control interconnect (full law)", python_control_loop(spec, model, ref)),
            Side("C runner, switching off", c_runner(linear_spec, model, ref)),
            Side(
                "scipy.signal.dlsim (closed loop, no switching)", lambda: scipy.signal.dlsim((a, b, c, d, spec.ts), ra)
            ),
            Side("control.forced_response (same)", lambda: control.forced_response(cl_ss, t, ra).outputs),
            Side(
                "scipy.signal.lfilter (closed-loop tf, y and u)",
                lambda: (scipy.signal.lfilter(num_y[0], den, ra), scipy.signal.lfilter(num_u[0], den, ra)),
            ),
        ]
        interleaved(sides, args.repeats)
        rep = Side("reproduce() (design + 5 runs on the twin, no figures)", lambda: reproduce(progress=False))
        interleaved([rep], args.repeats, warmup=False)

    by = {s.name: s for s in sides}
    log = c_side.result
    lin = by["C runner, switching off"].result
    y_nb, u_nb = by["numba @njit loop (full law)"].result
    y_pc, u_pc = by["python-control interconnect (full law)"].result
    _, y_ds, _ = by["scipy.signal.dlsim (closed loop, no switching)"].result
    y_fr = by["control.forced_response (same)"].result
    y_lf, u_lf = by["scipy.signal.lfilter (closed-loop tf, y and u)"].result

    print(f"DSMC-2DOF + Kalman observer + ZPETC, {n} samples on eq. (10); {args.repeats} interleaved repetitions")
    print(
        "(min / median / max CPU time of the process; BLAS pinned to 1 thread; "
        f"target for the C runner <= {TARGET_S * 1e3:g} ms)"
    )
    for s in sides:
        print(line(s, per=n, per_unit="sample"))
    for s in (c_side, call_side):
        med = s.stats[1]
        print(
            f"  target {TARGET_S * 1e3:g} ms, {s.name}: "
            f"{'met' if med <= TARGET_S else 'MISSED'} (median {med * 1e3:.3f} ms)"
        )
    print("ratio peer / C runner (per round, min - max; full law against the full-law C run,")
    print("no-switching peers against the C runner's no-switching run):")
    for s in sides[2:4]:
        print(ratio_line(s, c_side, f"{s.name.split(' (')[0]} / run_loop"))
        print(ratio_line(s, call_side, f"{s.name.split(' (')[0]} / eha_run call"))
    lin_side = by["C runner, switching off"]
    for s in sides[5:]:
        print(ratio_line(s, lin_side))
    print("agreement:")
    print(
        f"  numba vs C (full law): max |dy| {np.max(np.abs(y_nb - log.y_true)):.2e} mm, "
        f"u equal to 1e-9 V on {np.mean(np.abs(u_nb - log.u) < 1e-9) * 100:.2f} % of samples"
    )
    print(
        f"  python-control vs C (full law): max |dy| {np.max(np.abs(y_pc - log.y_true)):.2e} mm, "
        f"u equal to 1e-6 V on {np.mean(np.abs(u_pc - log.u) < 1e-6) * 100:.2f} % of samples"
    )
    sat = np.mean(np.abs(lin.u) >= spec.limits.u_max)
    print(f"  no switching (C run saturated on {sat * 100:.2f} % of samples, so the loop is linear):")
    for name, y_, u_ in (
        ("dlsim", y_ds[:, 0], y_ds[:, 1]),
        ("forced_response", y_fr[0], y_fr[1]),
        ("lfilter", y_lf, u_lf),
    ):
        print(
            f"    {name:<16s} vs C: max |dy| {np.max(np.abs(y_ - lin.y_true)):.2e} mm, "
            f"max |du| {np.max(np.abs(u_ - lin.u)):.2e} V"
        )
    print(line(rep))


if __name__ == "__main__":
    main()
