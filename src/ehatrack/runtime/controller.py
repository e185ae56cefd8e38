"""A C controller instance built from a :class:`~ehatrack.spec.controller_spec.ControllerSpec`.

Used step by step in real time (:meth:`Controller.step`) and by the batch
runner (:func:`ehatrack.runtime.simulate.simulate`); both run the same C code.
"""

from __future__ import annotations

import ctypes

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.runtime import binding
from ehatrack.spec.controller_spec import ControllerSpec

__all__ = ["Controller"]


class Controller:
    """One ``eha_controller_t``.

    Parameters
    ----------
    spec : ControllerSpec
        The controller to run.

    Examples
    --------
    >>> ctl = Controller(spec)            # doctest: +SKIP
    >>> ctl.reset(y0=0.0, r0=0.0)         # doctest: +SKIP
    >>> u = ctl.step(y_measured, r_ahead) # every Ts; r_ahead = r(k + preview)  # doctest: +SKIP
    """

    def __init__(self, spec: ControllerSpec):
        so = binding.lib()
        self.spec = spec
        self.preview = int(spec.preview)
        self._cfg = binding.ControllerConfig.from_numbers(spec.config_numbers())
        self._buf = binding.instance_buffer(so.eha_sizeof_controller())
        binding.check_status(so.eha_controller_init(self._buf, ctypes.byref(self._cfg)), f"controller {spec.name!r}")

    @property
    def handle(self):
        """The C instance (for the runner)."""
        return self._buf

    def reset(self, y0: float, r0: float) -> None:
        """Start at rest at measured position ``y0`` (mm) with reference history ``r0`` (mm)."""
        binding.lib().eha_controller_reset(self._buf, float(y0), float(r0))

    def step(self, y: float, r_preview: float) -> float:
        """Apply one sample: measured ``y(k)`` and ``r(k + preview)`` (mm) -> ``u(k)`` (V)."""
        return binding.lib().eha_controller_step(self._buf, float(y), float(r_preview))

    def attach_learning(self, samples: int) -> None:
        """Give the controller's ILC (``spec.ilc``) storage for trials of ``samples`` samples.

        The storage (two arrays, what was learned and the present trial's error) belongs to
        this object and lives as long as it; a reset starts a trial and keeps what was learned.
        """
        if self.spec.ilc.gain <= 0:
            raise EhatrackError(f"controller {self.spec.name!r} has no iterative learning (ilc.gain = 0)")
        samples = int(samples)
        if samples < 1:
            raise EhatrackError(f"a learning trial needs at least one sample, got {samples}")
        self._ilc_corr = np.zeros(samples)
        self._ilc_err = np.zeros(samples)
        dp = ctypes.POINTER(ctypes.c_double)
        code = binding.lib().eha_controller_attach_ilc(
            self._buf, self._ilc_corr.ctypes.data_as(dp), self._ilc_err.ctypes.data_as(dp), samples
        )
        binding.check_status(code, f"controller {self.spec.name!r}: learning storage")

    def learn(self) -> None:
        """Between trials: learn from the trial since the last reset."""
        if getattr(self, "_ilc_corr", None) is None:
            raise EhatrackError("no learning storage: call attach_learning first")
        binding.check_status(binding.lib().eha_controller_learn(self._buf), "learning update")

    def forget(self) -> None:
        """Forget what the valve's inverse learned (``spec.valve``): back to its initial guess."""
        if not self.spec.valve.active:
            raise EhatrackError(f"controller {self.spec.name!r} has no valve inverse ([valve]) to forget")
        binding.check_status(binding.lib().eha_controller_forget(self._buf), "forget")

    @property
    def valve_state(self) -> dict:
        """What the valve's inverse has learned: ``edge`` (V), ``side`` (-1, 0, +1), ``gain_up``, ``gain_down``.

        Read through the C library's own accessor of the instance.
        """
        if not self.spec.valve.active:
            raise EhatrackError(f"controller {self.spec.name!r} has no valve inverse ([valve])")
        out = (ctypes.c_double * 4)()
        binding.check_status(binding.lib().eha_controller_valve_state(self._buf, out), "valve state")
        return {"edge": out[0], "side": int(out[1]), "gain_up": out[2], "gain_down": out[3]}

    @property
    def learned(self) -> np.ndarray:
        """The learned feedforward correction dv(k), V (a copy)."""
        corr = getattr(self, "_ilc_corr", None)
        return np.zeros(0) if corr is None else corr.copy()
