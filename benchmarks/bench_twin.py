"""Benchmark: 200 s DSMC-2DOF closed loop on the nonlinear twin, C runner vs python-control.

C: ``simulate(DSMC, TwinPlant, paper trajectory)`` -- controller, twin (ROS2,
5 sub-steps per 5 ms sample) and runner all in C.

python-control: the same twin equations (the C right-hand side) as an
``nlsys`` simulated by ``input_output_response`` with its default solver
(RK45), driven by the command sequence the C closed loop produced (held
over each sample, delayed by tau_d).  python-control cannot close a loop
around a discrete controller and a continuous plant, so the replay is the
"same run".  RK45 on the stiff friction and pressure dynamics is slow, so
it runs over a window of WINDOW_S seconds and its time is scaled to 200 s
(stated in the output).  Accuracy: max position difference between the two
over the window.
"""

import time

import control
import numpy as np

from ehatrack.design.api import paper_designs
from ehatrack.experiment.trajectory import paper_trajectory
from ehatrack.runtime.simulate import simulate
from ehatrack.twin import TwinPlant, default_params

WINDOW_S = 0.5
T0_S = 20.0  # window start inside the run (the piston is moving there)


def c_run(spec, ref):
    best = np.inf
    for _ in range(3):
        plant = TwinPlant()
        t0 = time.perf_counter()
        res = simulate(spec, plant, ref, y0=ref[0])
        best = min(best, time.perf_counter() - t0)
    return res, best


def pc_window(res, params, k0, n):
    """Replay u(k0..k0+n) on the nlsys from the C twin's state at k0."""
    plant = TwinPlant(params)
    ts, tau = params.sample_time_s, params.delay_s
    # state at sample k0: rerun the C twin open loop on the recorded commands
    plant.reset(res.y_true[0])
    for k in range(k0):
        plant.measure()
        plant.step(res.u[k])
    x0 = plant.state[:6]
    u = np.clip(np.asarray(res.u, dtype=float), -10, 10)

    def applied(t):
        k = k0 + int(np.floor((t - tau) / ts + 1e-12))
        return u[max(k, 0)] if k >= k0 else u[k0 - 1]

    def updfcn(t, x, _u, _params):
        return plant.rhs(x, applied(t))

    sys_ = control.nlsys(updfcn, lambda t, x, u_, p: x[2:3] * 1000.0, states=6, inputs=1, outputs=1, name="twin")
    t = np.arange(n + 1) * ts
    t0 = time.perf_counter()
    resp = control.input_output_response(sys_, t, np.zeros_like(t), X0=x0)
    wall = time.perf_counter() - t0
    return resp.outputs, wall


def main():
    params = default_params()
    traj = paper_trajectory(params.sample_time_s)
    spec = paper_designs()["DSMC"]
    res, t_c = c_run(spec, traj.r)
    ts = params.sample_time_s
    n_total = traj.r.size
    k0, n = int(T0_S / ts), int(WINDOW_S / ts)
    y_pc, t_win = pc_window(res, params, k0, n)
    diff = np.max(np.abs(y_pc - res.y_true[k0 : k0 + n + 1]))
    t_pc = t_win * n_total / n
    print(
        f"C runner, 200 s DSMC-2DOF closed loop on the twin: {t_c * 1e3:.1f} ms "
        f"({t_c / n_total * 1e6:.2f} us per sample), target <= 100 ms"
    )
    print(
        f"python-control nlsys + input_output_response (RK45): {t_win:.2f} s for {WINDOW_S} s "
        f"-> {t_pc:.0f} s for 200 s (scaled)"
    )
    print(f"speed-up: {t_pc / t_c:.0f}x (target >= 500x)")
    print(
        f"accuracy: max |y_C - y_python-control| over the window = {diff * 1e3:.2f} um "
        f"(RK45 rtol 1e-3 vs ROS2 5 x 1 ms); ROS2 vs Radau rtol 1e-9: see tests/test_twin_integration.py"
    )


if __name__ == "__main__":
    main()
