"""Closed-loop simulation through the C runner."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.runtime import binding
from ehatrack.runtime.controller import Controller
from ehatrack.spec.controller_spec import ControllerSpec

__all__ = ["SimulationResult", "simulate", "simulate_learning", "check_reference"]


@dataclass
class SimulationResult:
    """Signals of one closed-loop run, one value per sample.

    Attributes
    ----------
    time : ndarray
        Sample instants, s.
    r : ndarray
        Reference r(k), mm.
    y : ndarray
        Measured position (sensor), mm.
    y_true : ndarray
        True position, mm.
    u : ndarray
        Applied command, V.
    u_raw : ndarray
        Command before the safety block, V.
    v : ndarray
        Feedforward output, V.
    s : ndarray
        Sliding variable (0 for PID).
    name : str
        Controller name.
    """

    time: np.ndarray
    r: np.ndarray
    y: np.ndarray
    y_true: np.ndarray
    u: np.ndarray
    u_raw: np.ndarray
    v: np.ndarray
    s: np.ndarray
    name: str = ""

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``r - y`` on the measured position, mm."""
        return self.r - self.y

    def to_pandas(self):
        """The signals as a ``pandas.DataFrame``, one row per sample, indexed by time (s).

        Columns ``r``, ``y``, ``y_true``, ``u``, ``u_raw``, ``v``, ``s`` and ``error`` (units as
        the attributes); ``attrs["name"]`` is the controller's name.
        """
        import pandas as pd

        frame = pd.DataFrame(
            {name: getattr(self, name) for name in ("r", "y", "y_true", "u", "u_raw", "v", "s", "error")},
            index=pd.Index(self.time, name="time"),
        )
        frame.attrs["name"] = self.name
        return frame


def check_reference(ref) -> np.ndarray:
    """``ref`` as a flat float array; EhatrackError if it is empty or not finite."""
    ref = np.array(ref, dtype=float).ravel()
    if ref.size == 0:
        raise EhatrackError("the reference is empty")
    if not np.all(np.isfinite(ref)):
        raise EhatrackError("the reference contains NaN or infinite samples")
    return ref


def simulate(
    spec: ControllerSpec, plant: binding.Plant, ref, y0: float | None = None, controller: Controller | None = None
) -> SimulationResult:
    """Run ``spec`` against ``plant`` over the reference samples ``ref``.

    Parameters
    ----------
    spec : ControllerSpec
        Controller to run (built into a C instance).
    plant : ehatrack.runtime.binding.Plant
        A plant of the C runtime (:class:`~ehatrack.runtime.linear_plant.LinearPlant`,
        :class:`~ehatrack.twin.TwinPlant`).
    ref : array_like
        Reference r(k), mm, one per sample at ``spec.ts``; the runner feeds
        the controller ``r(k + preview)`` (held at the last value at the end).
    y0 : float, optional
        Initial position, mm, at rest; ``ref[0]`` if omitted.
    controller : Controller, optional
        The C instance to run (built from ``spec`` if None); it is reset first, so a
        controller that learns keeps what it learned.

    Returns
    -------
    SimulationResult
    """
    ref = check_reference(ref)
    plant_ts = getattr(plant, "ts", spec.ts)
    if abs(plant_ts - spec.ts) > 1e-12:
        raise EhatrackError(f"the controller runs at Ts = {spec.ts} s but the plant at {plant_ts} s")
    y0 = float(ref[0] if y0 is None else y0)
    plant.reset(y0)
    ctl = Controller(spec) if controller is None else controller
    ctl.reset(y0, ref[0])
    log = binding.run_loop(ctl.handle, plant, ref)
    time = np.arange(ref.size) * spec.ts
    return SimulationResult(time, log.r, log.y_meas, log.y_true, log.u, log.u_raw, log.v, log.s, spec.name)


def simulate_learning(
    spec: ControllerSpec, plants, ref, trials: int | None = None, y0: float | None = None
) -> list[SimulationResult]:
    """Repeat the trajectory ``ref`` with one controller that learns across the trials.

    The iterative learning (``spec.ilc``) learns between the trials; the valve's inverse
    (``spec.valve``) learns during them and keeps it across.

    Parameters
    ----------
    spec : ControllerSpec
        A controller that learns (``spec.ilc.gain > 0`` or a ``[valve]``).
    plants : callable
        ``plants(j)`` returns the plant of trial ``j`` (0, 1, ...): the same bench, each
        trial with its own sensor-noise sequence (a rig's noise does not repeat).
    ref : array_like
        Reference, mm, one sample per Ts.
    trials : int, optional
        Learning trials before the last run (``spec.learning_trials`` if None).
    y0 : float, optional
        Initial position of every trial, mm.

    Returns
    -------
    list of SimulationResult
        ``trials + 1`` runs: the first without learned correction, the last the one that
        counts; between two runs the controller learned from the first of them.
    """
    trials = spec.learning_trials if trials is None else int(trials)
    if trials < 0:
        raise EhatrackError(f"trials must be >= 0, got {trials}")
    if not (spec.ilc.gain > 0 or spec.valve.active):
        raise EhatrackError(f"controller {spec.name!r} does not learn (no [ilc] gain, no [valve])")
    ref = np.array(ref, dtype=float).ravel()
    ctl = Controller(spec)
    ilc = spec.ilc.gain > 0
    if ilc:
        ctl.attach_learning(ref.size)
    out = []
    for j in range(trials + 1):
        if j and ilc:
            ctl.learn()
        out.append(simulate(spec, plants(j), ref, y0, controller=ctl))
    return out
