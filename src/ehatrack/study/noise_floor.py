"""The noise floor of a linear loop: what sensor noise costs in true position, against disturbance rejection.

A state-feedback loop with a Kalman current estimator passes the sensor noise to the
true position through ``n -> y_true``, and rejects an input disturbance (the valve
overlap the compensation does not know, a load) through ``d -> y``.  Both are linear
closed-loop responses of the spec's design model with its observer and law, computed
here by recursion of the closed-loop equations (not through the C runtime):

    x(k+1)  = Phi x(k) + Gamma (u(k) + d(k)),   y(k) = Psi x(k) + n(k)
    xbar(k) = Phi_a xhat(k-1) + Gamma_a u(k-1),  xhat(k) = xbar + M (y(k) - Psi_a xbar)
    u(k)    = -K_a xhat(k)

* the true-position RMS from white sensor noise of std sigma is ``sigma ||h_n||_2``
  (``h_n`` the impulse response of ``n -> Psi x``);
* the largest true error after an input step ``D`` (V) is ``D max_k |s_d(k)|``.

Sweeping the Kalman disturbance noise (the estimator's bandwidth) with the sensor noise
set to the real sigma (the ideal Kalman filter for that disturbance model) gives the
frontier no linear loop of this structure crosses: the bandwidth that keeps the
disturbance step within a max-error goal fixes the noise floor in the holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehatrack.design.api import DesignParams, design
from ehatrack.model.disturbance import augment_disturbance
from ehatrack.spec.controller_spec import ControllerSpec

__all__ = ["LoopNoise", "loop_noise", "noise_frontier", "schedule_floor", "still_estimate_rms"]


@dataclass(frozen=True)
class LoopNoise:
    """Linear figures of one loop.

    Attributes
    ----------
    noise_gain : float
        ``||n -> y_true||_2``: true-position RMS per mm of white sensor noise.
    step_peak : float
        Largest ``|y|`` after a 1 V input disturbance step, mm/V.
    step_settle_s : float
        Time until the step response stays within 2 % of its peak, s.
    """

    noise_gain: float
    step_peak: float
    step_settle_s: float


def _closed_loop(spec: ControllerSpec):
    assert spec.model is not None, "a state-feedback spec has its design model"
    phi, gamma, psi = spec.model.canonical()
    pa, ga, qa = augment_disturbance(phi, gamma, psi) if spec.disturbance else (phi, gamma, psi)
    k = np.append(spec.k, 1.0) if spec.disturbance else np.asarray(spec.k)
    return phi, gamma, psi, pa, ga, qa, k, np.asarray(spec.observer_gain)


def loop_noise(spec: ControllerSpec, samples: int = 20000) -> LoopNoise:
    """Noise gain and disturbance-step peak of a state-feedback spec's linear loop.

    Parameters
    ----------
    spec : ControllerSpec
        A state-feedback spec (kind = 'state'); its design model is the plant.  Switching
        is left out (the linear part of the law).
    samples : int
        Length of the responses (the loop must settle within it).
    """
    phi, gamma, psi, pa, ga, qa, k, m = _closed_loop(spec)
    n, na = phi.shape[0], pa.shape[0]

    def response(noise: np.ndarray, dist: np.ndarray) -> np.ndarray:
        x, xh, u = np.zeros(n), np.zeros(na), 0.0
        out = np.empty(noise.size)
        for i in range(noise.size):
            out[i] = psi @ x
            xbar = pa @ xh + ga * u
            xh = xbar + m * (out[i] + noise[i] - qa @ xbar)
            u = -k @ xh
            x = phi @ x + gamma * (u + dist[i])
        return out

    imp = np.zeros(samples)
    imp[0] = 1.0
    h = response(imp, np.zeros(samples))
    s = response(np.zeros(samples), np.ones(samples))
    peak = float(np.max(np.abs(s)))
    outside = np.nonzero(np.abs(s) > 0.02 * peak)[0]
    settle = float((outside[-1] + 1) * spec.ts) if outside.size else 0.0
    return LoopNoise(float(np.sqrt(np.sum(h**2))), peak, settle)


def noise_frontier(
    sigmas=(0.01, 0.02, 0.03),
    disturbance_noises=None,
    params: DesignParams | None = None,
    controller: str = "lqr",
    model=None,
) -> list[dict]:
    """The ideal-Kalman frontier: for each sensor noise sigma and estimator bandwidth.

    Parameters
    ----------
    sigmas : sequence of float
        Sensor noise std, mm; the Kalman filter is designed with the true value.
    disturbance_noises : sequence of float, optional
        Random-walk step of the estimated input disturbance, V/sample: the estimator's
        bandwidth (13 values from 1e-4 to 0.1 if None).
    params : DesignParams, optional
        The rest of the design (LQR weights ...; the paper's by default).
    controller : {"lqr", "dsmc"}
        The law (its linear part).
    model : DiscreteModel, optional
        Design model and plant (eq. 10 by default).

    Returns
    -------
    list of dict
        ``sigma``, ``disturbance_noise``, ``noise_rms`` (mm, true position, = sigma x
        noise gain), ``step_peak`` (mm per V of input step), ``step_settle_s``.
    """
    base = params or DesignParams()
    if disturbance_noises is None:
        disturbance_noises = np.geomspace(1e-4, 0.1, 13)
    rows = []
    for sigma in sigmas:
        for q in disturbance_noises:
            p = DesignParams(**{**base.__dict__, "sensor_noise": float(sigma), "disturbance_noise": float(q)})
            ln = loop_noise(design(model, controller, p))
            rows.append(
                {
                    "sigma": float(sigma),
                    "disturbance_noise": float(q),
                    "noise_rms": float(sigma) * ln.noise_gain,
                    "step_peak": ln.step_peak,
                    "step_settle_s": ln.step_settle_s,
                }
            )
    return rows


def still_estimate_rms(sigma: float, seconds: float, ts: float = 0.005) -> float:
    """RMS over a hold of the best estimate of a piston known to stand still, mm.

    The ideal estimator of a constant from white noise of std ``sigma`` is the mean of the
    samples so far: its error after k samples has std ``sigma / sqrt(k)``.  Over a hold of
    ``seconds`` the RMS of that error is ``sigma sqrt(H_N / N)`` (``H_N`` the harmonic number):
    what no loop beats in a hold, even one that never moves the piston.
    """
    n = max(1, round(seconds / ts))
    k = np.arange(1, n + 1)
    return float(sigma * np.sqrt(np.mean(1.0 / k)))


def schedule_floor(spec: ControllerSpec, sigma: float, hold_s: float = 20.0) -> dict:
    """Linear noise figures of a scheduled spec's move and hold designs, beside the ideal hold.

    Parameters
    ----------
    spec : ControllerSpec
        A state-feedback spec with a ``[schedule]`` (its move design is the spec's own gains).
    sigma : float
        Sensor noise std, mm.
    hold_s : float
        Length of a hold, s (for :func:`still_estimate_rms`).

    Returns
    -------
    dict
        ``move_noise_rms`` and ``hold_noise_rms`` (true-position RMS from the sensor noise of
        each design held for good, mm), ``move_step_peak``/``hold_step_peak`` (mm per V of an
        input step) and ``ideal_hold_rms`` (mm).
    """
    from dataclasses import replace

    from ehatrack.spec.controller_spec import Schedule, Valve

    if not spec.schedule.active:
        raise ValueError("schedule_floor needs a spec with a [schedule]")
    # the linear loops only: the feedforward does not enter the noise (custom: not checked against K)
    move = replace(spec, schedule=Schedule(), valve=Valve(), ff_method="custom")
    hold = replace(move, k=np.asarray(spec.schedule.hold_k), observer_gain=np.asarray(spec.schedule.hold_gain))
    lm, lh = loop_noise(move), loop_noise(hold)
    return {
        "sigma": float(sigma),
        "move_noise_rms": float(sigma) * lm.noise_gain,
        "hold_noise_rms": float(sigma) * lh.noise_gain,
        "move_step_peak": lm.step_peak,
        "hold_step_peak": lh.step_peak,
        "ideal_hold_rms": still_estimate_rms(sigma, hold_s, spec.ts),
    }
