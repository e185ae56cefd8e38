"""Benchmark: the DSMC-2DOF closed loop on the nonlinear twin, the C runner against closed loops
a scipy user would write: the twin's equations stepped per sample with ``solve_ivp``.

C: ``simulate(DSMC, TwinPlant, paper trajectory)`` -- controller, twin and runner all in C --
over the whole 200 s (target <= 60 ms), and over windows of the run that contain moves.

Peers, over the same windows, from the same state (the C run's controller and twin state at the
window start): per sample, the measured position goes to the same controller (the C one through
``Controller.step``: the peers are about simulating the plant, and this keeps the law identical),
then ``solve_ivp`` integrates the twin's equations (its C right-hand side and Jacobian, so the
peer is *faster* than a numpy transcription would be) over the sample, restarted where the held
command changes (t_k + tau_d): LSODA and Radau, both with the Jacobian.  The sensor is noise-free
and unquantised in the window runs on both sides (the peers have no noise generator to share).

Accuracy of every side: its closed-loop position against Radau (rtol 1e-9) driven by that side's
own commands from the same start state (closed-loop trajectories are not compared with each
other: the switching law turns any difference into a different chattering sequence).

Each side runs the same number of interleaved repetitions; min / median / max of wall time and
per-round ratios (see ``timing.py``).  Run: ``.venv/bin/python benchmarks/bench_twin.py
[--repeats N]`` (needs the ``bench`` extra for threadpoolctl).
"""

from __future__ import annotations

import argparse
import ctypes

import numpy as np
from scipy.integrate import solve_ivp
from threadpoolctl import threadpool_limits

from ehatrack.design.api import paper_designs
from ehatrack.experiment.trajectory import paper_trajectory
from ehatrack.runtime import binding
from ehatrack.runtime.controller import Controller
from ehatrack.runtime.simulate import simulate
from ehatrack.twin import TwinPlant, default_params
from timing import Side, interleaved, line, ratio_line

TARGET_S = 60e-3
#: windows [s) inside moves: the first from rest (0 -> 40 mm), 40 -> 60 mm, the long 100 -> 20 mm
WINDOWS = ((0.0, 1.2), (22.4, 23.6), (89.3, 90.5))
ATOL = np.array([1e-9, 1e-7, 1e-10, 1e-9, 1e-2, 1e-2])  # reference: spool, m, m/s, Pa
PEER_RTOL = 1e-6
PEER_ATOL = ATOL * 1e3


def _segment(plant, y, uc, dt, method, rtol, atol):
    if dt <= 0.0:
        return y
    sol = solve_ivp(
        lambda _t, x: plant.rhs(x, uc),
        (0.0, dt),
        y,
        method=method,
        jac=lambda _t, x: plant.rhs(x, uc, jacobian=True)[1],
        rtol=rtol,
        atol=atol,
    )
    if not sol.success:
        raise RuntimeError(sol.message)
    return sol.y[:, -1]


def replay(plant, x0, u_prev, u, method="Radau", rtol=1e-9, atol=ATOL):
    """Positions (m) at every sample instant of the commands ``u`` held with the DAQ delay."""
    ts, tau = plant.params.sample_time_s, plant.params.delay_s
    y = np.array(x0, dtype=float)
    pos = np.empty(len(u))
    for k, uk in enumerate(u):
        pos[k] = y[2]
        y = _segment(plant, y, u_prev, tau, method, rtol, atol)
        u_prev = float(np.clip(uk, -10.0, 10.0))
        y = _segment(plant, y, u_prev, ts - tau, method, rtol, atol)
    return pos


class Window:
    """A stretch of the C closed loop: controller and twin state at its start, its reference."""

    def __init__(self, spec, params, ref, t0, t1):
        ts = params.sample_time_s
        self.k0, self.k1 = round(t0 / ts), round(t1 / ts)
        self.ref = ref[self.k0 : self.k1].copy()
        self.spec, self.params = spec, params
        plant = TwinPlant(params)
        ctl = Controller(spec)
        plant.reset(ref[0])
        ctl.reset(ref[0], ref[0])
        if self.k0 > 0:
            binding.run_loop(ctl.handle, plant, ref[: self.k0])
        self.ctl_bytes = bytes(ctl.handle)  # plain numbers: a copy is a snapshot
        self.twin_state = plant.state
        self.plant, self.ctl = plant, ctl

    def restore(self):
        ctypes.memmove(self.ctl.handle, self.ctl_bytes, len(self.ctl_bytes))
        self.plant.state = self.twin_state

    def c_run(self):
        self.restore()
        log = binding.run_loop(self.ctl.handle, self.plant, self.ref)
        return log.y_true / 1000.0, log.u

    def peer_run(self, method):
        """The closed loop with the plant integrated by ``solve_ivp`` per sample."""
        self.restore()
        ts, tau = self.params.sample_time_s, self.params.delay_s
        y = self.twin_state[:6].copy()
        u_prev = float(self.twin_state[6])
        n, p = self.ref.size, int(self.spec.preview)
        pos, u_log = np.empty(n), np.empty(n)
        for k in range(n):
            pos[k] = y[2]
            u = self.ctl.step(1000.0 * y[2], self.ref[min(k + p, n - 1)])
            u_log[k] = u
            y = _segment(self.plant, y, u_prev, tau, method, PEER_RTOL, PEER_ATOL)
            u_prev = float(np.clip(u, -10.0, 10.0))
            y = _segment(self.plant, y, u_prev, ts - tau, method, PEER_RTOL, PEER_ATOL)
        return pos, u_log

    def error_um(self, result):
        pos, u = result
        ref_pos = replay(self.plant, self.twin_state[:6], float(self.twin_state[6]), u)
        return float(np.max(np.abs(pos - ref_pos))) * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="timed repetitions of every side (default 3)")
    args = ap.parse_args()
    params = default_params()
    traj = paper_trajectory(params.sample_time_s)
    spec = paper_designs()["DSMC"]
    n_total = traj.r.size
    quiet = params.replace(noise_mm=0.0, quantisation_mm=0.0)

    with threadpool_limits(limits=1):
        plant = TwinPlant(params)
        full = Side("C runner, 200 s (default twin, noisy sensor)", lambda: simulate(spec, plant, traj.r))
        interleaved([full], args.repeats)
        windows = []
        for t0, t1 in WINDOWS:
            w = Window(spec, quiet, traj.r, t0, t1)
            sides = [
                Side("C runner", w.c_run),
                Side(f"solve_ivp LSODA + jac per sample (rtol {PEER_RTOL:g})", lambda w=w: w.peer_run("LSODA")),
                Side(f"solve_ivp Radau + jac per sample (rtol {PEER_RTOL:g})", lambda w=w: w.peer_run("Radau")),
            ]
            interleaved(sides, args.repeats)
            windows.append((w, sides))

    med = full.stats[1]
    print(f"DSMC-2DOF on the twin ({params.substeps} sub-steps per {params.sample_time_s * 1e3:g} ms sample)")
    print(f"{args.repeats} interleaved repetitions per side; min / median / max CPU time; BLAS pinned to 1 thread")
    print(line(full, per=n_total, per_unit="sample"))
    print(f"  target {TARGET_S * 1e3:g} ms: {'met' if med <= TARGET_S else 'MISSED'} (median {med * 1e3:.1f} ms)")
    ratios = {}
    for w, sides in windows:
        r = w.ref
        print(
            f"window {w.k0 * params.sample_time_s:.1f}-{w.k1 * params.sample_time_s:.1f} s "
            f"({w.ref.size} samples, reference {r.min():.0f} -> {r.max():.0f} mm), noise-free sensor:"
        )
        for s in sides:
            print(line(s, per=w.ref.size, per_unit="sample") + f"   error {w.error_um(s.result):7.2f} um")
        for s in sides[1:]:
            print(ratio_line(s, sides[0]))
            rr = np.array(s.times) / np.array(sides[0].times)
            lo_hi = ratios.setdefault(s.name, [np.inf, 0.0])
            lo_hi[0], lo_hi[1] = min(lo_hi[0], rr.min()), max(lo_hi[1], rr.max())
    print("error: max |position - Radau (rtol 1e-9) on that side's own commands| over the window")
    print("ratio over all windows (min - max):")
    for name, (a, b) in ratios.items():
        print(f"  {name:<50s} {a:.4g} - {b:.4g} x")


if __name__ == "__main__":
    main()
