"""ctypes binding of the C runtime (``csrc/``).

This module only moves numbers across: every run-time step (observer,
feedforward, laws, safety, plants, the closed-loop runner) is C.  Instances
live in ctypes buffers sized by the library itself, so the Python side does
not depend on the layout of the instance structs; the one struct Python fills,
:class:`ControllerConfig`, is checked against the library's ``sizeof``.
"""

from __future__ import annotations

import ctypes
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.spec.vocabulary import MAX_FF_COEFS, MAX_ORDER, MAX_PREVIEW

__all__ = [
    "lib",
    "ControllerConfig",
    "Plant",
    "CPlantInterface",
    "MAX_ORDER",
    "MAX_FF_COEFS",
    "MAX_PREVIEW",
    "check_status",
    "status_text",
    "Log",
    "SIGNALS",
    "log_arrays",
    "run_loop",
]

_STATUS = {
    0: "ok",
    -1: "bad argument (size or NULL)",
    -2: "invalid parameter value",
    -3: "the loop diverged (non-finite signal)",
}

_dbl_p = ctypes.POINTER(ctypes.c_double)


def status_text(code: int) -> str:
    """What a C status code means."""
    return _STATUS.get(code, f"status {code}")


def check_status(code: int, what: str) -> None:
    """Raise :class:`EhatrackError` for a non-zero C status code."""
    if code != 0:
        raise EhatrackError(f"{what}: {status_text(code)}")


class ControllerConfig(ctypes.Structure):
    """Mirror of ``eha_controller_config_t`` (control/controller.h)."""

    _fields_ = [
        ("kind", ctypes.c_int),
        ("n", ctypes.c_int),
        ("phi", ctypes.c_double * (MAX_ORDER * MAX_ORDER)),
        ("gamma", ctypes.c_double * MAX_ORDER),
        ("psi", ctypes.c_double * MAX_ORDER),
        ("obs_gain", ctypes.c_double * MAX_ORDER),
        ("x_eq", ctypes.c_double * MAX_ORDER),
        ("u_eq", ctypes.c_double),
        ("k", ctypes.c_double * MAX_ORDER),
        ("c", ctypes.c_double * MAX_ORDER),
        ("phi_cl", ctypes.c_double * (MAX_ORDER * MAX_ORDER)),
        ("k_sw", ctypes.c_double),
        ("switch_mode", ctypes.c_int),
        ("phi_bl", ctypes.c_double),
        ("ff_nb", ctypes.c_int),
        ("ff_na", ctypes.c_int),
        ("ff_preview", ctypes.c_int),
        ("ff_b", ctypes.c_double * MAX_FF_COEFS),
        ("ff_a", ctypes.c_double * MAX_FF_COEFS),
        ("obs_dist", ctypes.c_int),
        ("comp_db", ctypes.c_double),
        ("comp_db_width", ctypes.c_double),
        ("comp_fc", ctypes.c_double),
        ("comp_v_width", ctypes.c_double),
        ("ilc_gain", ctypes.c_double),
        ("ilc_q", ctypes.c_double),
        ("kp", ctypes.c_double),
        ("ki", ctypes.c_double),
        ("kd", ctypes.c_double),
        ("alpha", ctypes.c_double),
        ("u_min", ctypes.c_double),
        ("u_max", ctypes.c_double),
        ("du_max", ctypes.c_double),
        ("y_min", ctypes.c_double),
        ("y_max", ctypes.c_double),
        ("u_fault", ctypes.c_double),
        ("sched_on", ctypes.c_int),
        ("k_hold", ctypes.c_double * MAX_ORDER),
        ("m_hold", ctypes.c_double * MAX_ORDER),
        ("sched_settle", ctypes.c_int),
        ("sched_ramp", ctypes.c_int),
        ("sched_eps", ctypes.c_double),
        ("valve_on", ctypes.c_int),
        ("valve_edge", ctypes.c_double),
        ("valve_edge_max", ctypes.c_double),
        ("valve_ramp", ctypes.c_int),
        ("valve_tail", ctypes.c_int),
        ("valve_rate_edge", ctypes.c_double),
        ("valve_rate_gain", ctypes.c_double),
        ("valve_margin", ctypes.c_double),
    ]

    @classmethod
    def from_numbers(cls, numbers: dict) -> ControllerConfig:
        """The struct holding ``numbers`` (:func:`ehatrack.spec.numbers.config_numbers`)."""
        cfg = cls()
        for name, value in numbers.items():
            if isinstance(value, np.ndarray):
                target = getattr(cfg, name)
                for i, v in enumerate(value):
                    target[i] = float(v)
            else:
                setattr(cfg, name, value)
        return cfg


class CPlantInterface(ctypes.Structure):
    """Mirror of ``eha_plant_t``: an instance pointer and three callbacks."""

    _fields_ = [
        ("self", ctypes.c_void_p),
        ("measure", ctypes.c_void_p),
        ("position", ctypes.c_void_p),
        ("step", ctypes.c_void_p),
    ]


class CLog(ctypes.Structure):
    """Mirror of ``eha_log_t``."""

    _fields_ = [(name, _dbl_p) for name in ("y_meas", "y_true", "u", "u_raw", "v", "r", "s")]


#: The file name of the runtime library (CMake's ehatrack_python target) on each platform.
LIBRARY_NAME = {"win32": "_eharuntime.dll", "darwin": "_eharuntime.dylib"}.get(sys.platform, "_eharuntime.so")


def _library_path() -> Path:
    # Every entry of the package's path: an editable install puts the built library in the
    # install tree beside a path entry for the sources.
    import ehatrack.runtime

    for folder in ehatrack.runtime.__path__:
        path = Path(folder) / LIBRARY_NAME
        if path.is_file():
            return path
    raise EhatrackError(f"the C runtime ({LIBRARY_NAME}) is not built: reinstall ehatrack (pip install -e .)")


@lru_cache(maxsize=1)
def lib() -> ctypes.CDLL:
    """The loaded runtime library, with argument types declared."""
    so = ctypes.CDLL(str(_library_path()))
    vp = ctypes.c_void_p
    so.eha_version.restype = ctypes.c_char_p
    so.eha_sizeof_controller_config.restype = ctypes.c_size_t
    so.eha_sizeof_controller.restype = ctypes.c_size_t
    so.eha_sizeof_plant_linear.restype = ctypes.c_size_t
    so.eha_controller_init.argtypes = [vp, ctypes.POINTER(ControllerConfig)]
    so.eha_controller_init.restype = ctypes.c_int
    so.eha_controller_reset.argtypes = [vp, ctypes.c_double, ctypes.c_double]
    so.eha_controller_reset.restype = None
    so.eha_controller_step.argtypes = [vp, ctypes.c_double, ctypes.c_double]
    so.eha_controller_step.restype = ctypes.c_double
    so.eha_controller_attach_ilc.argtypes = [vp, _dbl_p, _dbl_p, ctypes.c_size_t]
    so.eha_controller_attach_ilc.restype = ctypes.c_int
    so.eha_controller_learn.argtypes = [vp]
    so.eha_controller_learn.restype = ctypes.c_int
    so.eha_controller_forget.argtypes = [vp]
    so.eha_controller_forget.restype = ctypes.c_int
    so.eha_controller_valve_state.argtypes = [vp, _dbl_p]
    so.eha_controller_valve_state.restype = ctypes.c_int
    so.eha_plant_linear_init.argtypes = [
        vp,
        ctypes.c_int,
        _dbl_p,
        _dbl_p,
        _dbl_p,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_uint64,
    ]
    so.eha_plant_linear_init.restype = ctypes.c_int
    so.eha_plant_linear_reset.argtypes = [vp, _dbl_p]
    so.eha_plant_linear_reset.restype = None
    so.eha_plant_linear_interface.argtypes = [vp]
    so.eha_plant_linear_interface.restype = CPlantInterface
    so.eha_run.argtypes = [vp, ctypes.POINTER(CPlantInterface), _dbl_p, ctypes.c_size_t, ctypes.POINTER(CLog)]
    so.eha_run.restype = ctypes.c_int
    for name in ("eha_run_linear", "eha_run_twin"):
        getattr(so, name).argtypes = [vp, vp, _dbl_p, ctypes.c_size_t, ctypes.POINTER(CLog)]
        getattr(so, name).restype = ctypes.c_int
    if so.eha_sizeof_controller_config() != ctypes.sizeof(ControllerConfig):
        raise EhatrackError("the C runtime does not match this ehatrack version (config layout); reinstall")
    if so.eha_real_bytes() != ctypes.sizeof(ctypes.c_double):
        # a library built with EHA_REAL_FLOAT (for a target) steps in float: this binding passes doubles
        raise EhatrackError("the C runtime was built with EHA_REAL_FLOAT (float steps): rebuild it without")
    for name, value in (("order", MAX_ORDER), ("ff_coefs", MAX_FF_COEFS), ("preview", MAX_PREVIEW)):
        getter = getattr(so, f"eha_max_{name}")
        getter.restype = ctypes.c_int
        if getter() != value:
            raise EhatrackError(
                f"the C runtime's EHA_MAX_{name.upper()} is {getter()}, this ehatrack expects {value}; reinstall"
            )
    return so


def instance_buffer(size: int) -> ctypes.Array:
    """Zeroed, 16-byte aligned storage for one C instance struct."""
    return (ctypes.c_double * ((size + 15) // 8 + 2))()


def as_c_array(x) -> ctypes.Array:
    """A fresh C double array holding a copy of ``x`` (caller data stays untouched)."""
    a = np.ascontiguousarray(x, dtype=float).ravel()
    return (ctypes.c_double * max(a.size, 1))(*a.tolist())


class Plant:
    """Base of plants the C runner can drive.

    Subclasses own a C instance and return its ``eha_plant_t`` view from
    :meth:`interface`; :meth:`reset` puts the plant at rest at a position (mm).
    """

    def interface(self) -> CPlantInterface:  # pragma: no cover - abstract
        raise NotImplementedError

    def reset(self, y0: float) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    # Single samples through the C callbacks of interface(): the same code the runner calls.
    def _callbacks(self):
        cb = getattr(self, "_cb", None)
        if cb is None:
            iface = self.interface()
            getter = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p)
            stepper = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_double)
            cb = (iface.self, getter(iface.measure), getter(iface.position), stepper(iface.step))
            self._cb = cb
        return cb

    def measure(self) -> float:
        """Sensor reading of the present sample, mm (call once per sample)."""
        inst, measure, _, _ = self._callbacks()
        return measure(inst)

    def position(self) -> float:
        """True position, mm."""
        inst, _, position, _ = self._callbacks()
        return position(inst)

    def step(self, u: float) -> None:
        """Hold ``u`` (V) over one sample."""
        inst, _, _, step = self._callbacks()
        step(inst, float(u))


#: The signals of a closed-loop log, in ``eha_log_t``'s order.
SIGNALS = tuple(field[0] for field in CLog._fields_)


@dataclass
class Log:
    """Per-sample signals of one closed-loop run (each of length N; None where not asked for)."""

    y_meas: Any
    y_true: Any
    u: Any
    u_raw: Any
    v: Any
    r: Any
    s: Any


def log_arrays(n: int, signals=SIGNALS) -> tuple[dict, CLog]:
    """Arrays for ``signals`` (one allocation, one row per signal) and the ``eha_log_t`` on them."""
    unknown = set(signals) - set(SIGNALS)
    if unknown:
        raise ValueError(f"unknown log signals {sorted(unknown)}; known: {', '.join(SIGNALS)}")
    names = [name for name in SIGNALS if name in signals]
    block = np.empty((len(names), n))
    arrays = {name: block[i] for i, name in enumerate(names)}
    clog = CLog(**{k: v.ctypes.data_as(_dbl_p) for k, v in arrays.items()})
    return {name: arrays.get(name) for name in SIGNALS}, clog


def run_loop(controller_buf, plant: Plant, ref: np.ndarray, signals=SIGNALS, generic: bool = False) -> Log:
    """Run the C closed-loop runner over ``ref`` (one reference sample per step).

    Parameters
    ----------
    controller_buf : ctypes buffer
        An initialised, reset controller instance.
    plant : Plant
        The plant, reset.  Linear plants and the twin run in their own loops
        (``eha_run_linear``, ``eha_run_twin``: the plant step inlined); any other
        plant through its callbacks (``eha_run``).
    ref : ndarray
        Reference, mm, one sample per step.
    signals : sequence of str
        The signals to log (:data:`SIGNALS`); the others are None in the result
        and cost nothing.
    generic : bool
        Use ``eha_run`` (the callbacks) whatever the plant: the same results, for
        benchmarks and tests.
    """
    so = lib()
    ref_c = np.ascontiguousarray(ref, dtype=float)
    n = ref_c.size
    arrays, clog = log_arrays(n, signals)
    runner = None if generic else getattr(plant, "c_runner", None)
    if runner is not None:
        func, buf = runner()
        code = func(controller_buf, buf, ref_c.ctypes.data_as(_dbl_p), n, ctypes.byref(clog))
    else:
        iface = plant.interface()
        code = so.eha_run(controller_buf, ctypes.byref(iface), ref_c.ctypes.data_as(_dbl_p), n, ctypes.byref(clog))
    check_status(code, "closed-loop run")
    return Log(**arrays)
