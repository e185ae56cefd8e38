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
from ehatrack.spec.iosys import closed_loop_iosys, closed_loop_ss, initial_state
from ehatrack.study.reproduce import reproduce
from numba_law import law, law_args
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
    """The bare ``eha_run_linear`` call on log arrays allocated once (what a batch caller reusing
    its buffers pays; ``run_loop`` also allocates its logs: one block for the signals asked for)."""
    plant = LinearPlant(model)
    ctl = Controller(spec)
    dbl = ctypes.POINTER(ctypes.c_double)
    logs = {name: np.empty(ref.size) for name in binding.SIGNALS}
    clog = binding.CLog(**{k: v.ctypes.data_as(dbl) for k, v in logs.items()})
    func, buf = plant.c_runner()
    ref_c = np.ascontiguousarray(ref, dtype=float)
    ref_p = ref_c.ctypes.data_as(dbl)

    def run():
        plant.reset(0.0)
        ctl.reset(0.0, ref[0])
        binding.check_status(func(ctl.handle, buf, ref_p, ref.size, ctypes.byref(clog)), "run")
        return logs

    return run


def c_generic(spec, model, ref):
    """``eha_run``: the plant behind its callbacks (the runner before the specialised loops)."""
    plant = LinearPlant(model)
    ctl = Controller(spec)

    def run():
        plant.reset(0.0)
        ctl.reset(0.0, ref[0])
        return binding.run_loop(ctl.handle, plant, ref, generic=True)

    return run


def python_control_loop(spec, model, ref):
    """The same loop as python-control systems: the controller as ehatrack's ``nlsys``
    (:func:`ehatrack.spec.iosys.closed_loop_iosys`: a Python callback per sample) on the plant."""
    loop = closed_loop_iosys(spec, model)
    x_eq, _ = model.equilibrium()
    x0 = np.concatenate([x_eq * ref[0], initial_state(spec, ref[0], ref[0])])
    ra = ahead(spec, ref)
    t = np.arange(ref.size) * spec.ts
    return lambda: control.input_output_response(loop, t, ra, X0=x0).outputs[:2]


def numba_loop(spec, model, ref):
    """A numba-compiled loop of the full law and the plant (compiled in the warm-up round)."""
    from numba import njit

    loop = njit(cache=False)(law)
    phi, gamma, psi = model.canonical()
    args = law_args(spec, phi, gamma, ref)

    def run():
        y, u = np.empty(ref.size), np.empty(ref.size)
        loop(phi, gamma, psi, 1.0, *args, y, u)
        return y, u

    return run


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="timed repetitions of every side (default 3)")
    ap.add_argument("--no-reproduce", action="store_true", help="leave out the reproduce() timing")
    args = ap.parse_args()
    model = paper_model()
    spec = paper_designs()["DSMC"]
    ref = paper_trajectory(model.ts).r
    n = ref.size
    ra = ahead(spec, ref)
    t = np.arange(n) * spec.ts

    cl_ss = closed_loop_ss(spec, model)  # r(k + preview) -> (y, u), the switching left out
    a, b, c, d = (np.asarray(m) for m in (cl_ss.A, cl_ss.B, cl_ss.C, cl_ss.D))
    (num_y, den), (num_u, _) = (scipy.signal.ss2tf(a, b, c[i : i + 1], d[i : i + 1]) for i in range(2))
    linear_spec = dataclasses.replace(spec, k_sw=0.0, switching="none")

    with threadpool_limits(limits=1):
        c_side = Side("C runner (run_loop: eha_run_linear, 7 signals)", c_runner(spec, model, ref))
        call_side = Side("C eha_run_linear call (log arrays reused)", c_run_call(spec, model, ref))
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
        generic = Side("C eha_run (plant callbacks, 7 signals)", c_generic(spec, model, ref))
        sides.append(generic)
        interleaved(sides, args.repeats)
        rep = Side("reproduce() (design + 5 runs on the twin, no figures)", lambda: reproduce(progress=False))
        if not args.no_reproduce:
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
        print(ratio_line(s, call_side, f"{s.name.split(' (')[0]} / eha_run_linear call"))
    lin_side = by["C runner, switching off"]
    for s in sides[5:8]:
        print(ratio_line(s, lin_side))
    print("the full-law C runner against lfilter on the linear loop (the goal: at or below its time):")
    lf = by["scipy.signal.lfilter (closed-loop tf, y and u)"]
    print(ratio_line(lf, c_side, "lfilter / run_loop (full law)"))
    print(ratio_line(lf, call_side, "lfilter / eha_run_linear call (full law)"))
    print(ratio_line(generic, c_side, "eha_run (callbacks) / run_loop"))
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
    if not args.no_reproduce:
        print(line(rep))


if __name__ == "__main__":
    main()
