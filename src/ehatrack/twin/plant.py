"""The C twin as a plant the closed-loop runner drives (:class:`TwinPlant`).

All physics is C (``csrc/src/plant/twin.c``); this module only declares the C
functions' argument types and moves numbers across.
"""

from __future__ import annotations

import ctypes
from functools import lru_cache

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.runtime import binding
from ehatrack.twin.params import CTwinParams, TwinParams, default_params

__all__ = ["TwinPlant", "NSTATE", "STATE_NAMES"]

#: Continuous states of the twin (SI): spool position (normalised), spool
#: velocity (1/s), piston position (m), velocity (m/s), p_A, p_B (Pa).
STATE_NAMES = ("x_s", "v_s", "x", "v", "p_a", "p_b")
NSTATE = len(STATE_NAMES)

_dbl_p = ctypes.POINTER(ctypes.c_double)


@lru_cache(maxsize=1)
def _lib() -> ctypes.CDLL:
    so = binding.lib()
    vp = ctypes.c_void_p
    so.eha_sizeof_twin.restype = ctypes.c_size_t
    so.eha_sizeof_twin_params.restype = ctypes.c_size_t
    so.eha_twin_init.argtypes = [vp, ctypes.POINTER(CTwinParams)]
    so.eha_twin_init.restype = ctypes.c_int
    so.eha_twin_reset.argtypes = [vp, ctypes.c_double]
    so.eha_twin_reset.restype = None
    so.eha_twin_measure.argtypes = [vp]
    so.eha_twin_measure.restype = ctypes.c_double
    so.eha_twin_position.argtypes = [vp]
    so.eha_twin_position.restype = ctypes.c_double
    so.eha_twin_step.argtypes = [vp, ctypes.c_double]
    so.eha_twin_step.restype = None
    so.eha_twin_get_state.argtypes = [vp, _dbl_p]
    so.eha_twin_get_state.restype = None
    so.eha_twin_set_state.argtypes = [vp, _dbl_p]
    so.eha_twin_set_state.restype = ctypes.c_int
    so.eha_twin_rhs.argtypes = [vp, _dbl_p, ctypes.c_double, _dbl_p, _dbl_p]
    so.eha_twin_rhs.restype = None
    so.eha_twin_interface.argtypes = [vp]
    so.eha_twin_interface.restype = binding.CPlantInterface
    if so.eha_sizeof_twin_params() != ctypes.sizeof(CTwinParams):
        raise EhatrackError("the C runtime does not match this ehatrack version (twin parameter layout); reinstall")
    return so


class TwinPlant(binding.Plant):
    """Nonlinear twin of the bench, run in C.

    Parameters
    ----------
    params : TwinParams, optional
        Bench parameters (file units); the calibrated default if omitted.
    seed : int, optional
        Sensor-noise seed, overriding ``params.seed``.

    Notes
    -----
    ``measure()`` returns the sensor reading (mm) of the present sample and
    must be called once per sample; ``step(u)`` holds ``u`` (V, clamped to
    +-10 V) over one sample of ``params.sample_time_s``.
    """

    def __init__(self, params: TwinParams | None = None, seed: int | None = None):
        params = default_params() if params is None else params
        if not isinstance(params, TwinParams):
            raise EhatrackError(f"TwinPlant needs TwinParams, got {type(params).__name__}")
        if seed is not None:
            params = params.replace(seed=int(seed))
        self.params = params
        so = _lib()
        self._buf = binding.instance_buffer(so.eha_sizeof_twin())
        self._c_params = params.to_c()
        binding.check_status(so.eha_twin_init(self._buf, ctypes.byref(self._c_params)), "twin parameters")
        self._so = so
        self._y0 = 0.5 * params.stroke_mm
        self.reset(self._y0)

    kind = "twin"

    @property
    def ts(self) -> float:
        """Sample time, s."""
        return self.params.sample_time_s

    def describe(self) -> dict:
        """Plain description for reports and JSON (parameters in file units)."""
        p = self.params
        return {
            "kind": self.kind,
            "description": (
                f"nonlinear twin: {p.bore_mm:g}/{p.rod_mm:g}/{p.stroke_mm:g} mm cylinder, "
                f"{p.supply_bar:g} bar, {p.mass_kg:g} kg, valve {p.rated_flow_l_min:g} L/min, "
                f"Ts {p.sample_time_s * 1e3:g} ms"
            ),
            "params": p.to_dict(),
        }

    # --- binding.Plant ---------------------------------------------------
    def c_runner(self):
        """The C runner of the twin and the instance it steps (``binding.run_loop``)."""
        return self._so.eha_run_twin, self._buf

    def interface(self) -> binding.CPlantInterface:
        """The ``eha_plant_t`` view for the C runner."""
        return self._so.eha_twin_interface(self._buf)

    def reset(self, y0: float | None = None) -> None:
        """Piston at rest at ``y0`` mm (mid-stroke if None), pressures balanced."""
        y0 = 0.5 * self.params.stroke_mm if y0 is None else float(y0)
        if not np.isfinite(y0):
            raise EhatrackError(f"twin reset position must be finite, got {y0!r}")
        self._so.eha_twin_reset(self._buf, y0)

    # measure() / position() / step(u) for single samples come from binding.Plant,
    # through the same C callbacks the runner calls.

    @property
    def state(self) -> np.ndarray:
        """``[x_s, v_s, x, v, p_A, p_B, u_prev]`` (SI; V), a copy."""
        out = (ctypes.c_double * (NSTATE + 1))()
        self._so.eha_twin_get_state(self._buf, out)
        return np.array(out)

    @state.setter
    def state(self, x) -> None:
        x = np.asarray(x, dtype=float)
        if x.shape != (NSTATE + 1,):
            raise EhatrackError(f"twin state must have {NSTATE + 1} entries, got shape {x.shape}")
        binding.check_status(self._so.eha_twin_set_state(self._buf, binding.as_c_array(x)), "twin state")

    def rhs(self, y, u_applied: float, jacobian: bool = False):
        """Right-hand side ``f(y, u)`` of the twin's ODE (C), and optionally its Jacobian.

        Parameters
        ----------
        y : array_like, shape (6,)
            Continuous state (SI).
        u_applied : float
            Command acting on the valve, V.
        jacobian : bool
            Also return the 6 x 6 Jacobian.
        """
        yc = binding.as_c_array(np.asarray(y, dtype=float))
        dy = (ctypes.c_double * NSTATE)()
        if jacobian:
            jac = (ctypes.c_double * (NSTATE * NSTATE))()
            self._so.eha_twin_rhs(self._buf, yc, float(u_applied), dy, jac)
            return np.array(dy), np.array(jac).reshape(NSTATE, NSTATE)
        self._so.eha_twin_rhs(self._buf, yc, float(u_applied), dy, None)
        return np.array(dy)

    def run_open_loop(self, u, y0: float | None = None) -> dict:
        """Apply a command sequence from rest at ``y0``; returns per-sample signals.

        Returns
        -------
        dict
            ``y`` (measured, mm), ``y_true`` (mm), ``p_a``, ``p_b`` (Pa) at each
            sample instant before the command of that sample is applied.
        """
        u = np.asarray(u, dtype=float).ravel()
        self.reset(y0)
        n = u.size
        y = np.empty(n)
        yt = np.empty(n)
        pa = np.empty(n)
        pb = np.empty(n)
        st = (ctypes.c_double * (NSTATE + 1))()
        so, buf = self._so, self._buf
        for k in range(n):
            so.eha_twin_get_state(buf, st)
            pa[k], pb[k] = st[4], st[5]
            yt[k] = so.eha_twin_position(buf)
            y[k] = so.eha_twin_measure(buf)
            so.eha_twin_step(buf, u[k])
        return {"y": y, "y_true": yt, "p_a": pa, "p_b": pb}
