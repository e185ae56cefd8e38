"""The batched runner: many independent closed loops in lock-step (``run/batch.h``).

Runs that share a controller's shape (kind, order, switching, feedforward lengths and preview)
and a plant kind are stepped side by side in blocks of ``eha_batch_lanes()`` lanes; the C step
kernels are the serial runner's own, vectorised over the lanes (AVX2 where the CPU has it), so
every run's log is bit for bit the one :func:`ehatrack.runtime.binding.run_loop` gives.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.runtime import binding

__all__ = ["ISA", "BatchRun", "lanes", "isa_used", "run_batch_loop", "simulate_batch", "shape_key"]

#: instruction sets of ``eha_batch_run``: what to ask for -> the C enum
ISA = {"auto": 0, "baseline": 1, "avx2": 2}
_PLANT_KIND = {"linear": 0, "twin": 1}
_size_p = ctypes.POINTER(ctypes.c_size_t)
_int_p = ctypes.POINTER(ctypes.c_int)


@lru_cache(maxsize=1)
def _lib() -> ctypes.CDLL:
    so = binding.lib()
    vp = ctypes.c_void_p
    so.eha_sizeof_batch.restype = ctypes.c_size_t
    so.eha_batch_lanes.restype = ctypes.c_int
    so.eha_batch_isa.argtypes = [ctypes.c_int]
    so.eha_batch_isa.restype = ctypes.c_int
    so.eha_batch_init.argtypes = [vp, ctypes.c_int, ctypes.c_int]
    so.eha_batch_init.restype = ctypes.c_int
    for name in ("eha_batch_load_linear", "eha_batch_load_twin"):
        getattr(so, name).argtypes = [vp, vp, vp]
        getattr(so, name).restype = ctypes.c_int
    so.eha_batch_run.argtypes = [
        vp,
        ctypes.POINTER(ctypes.POINTER(ctypes.c_double)),
        _size_p,
        ctypes.POINTER(binding.CLog),
        _size_p,
        _int_p,
    ]
    so.eha_batch_run.restype = ctypes.c_int
    return so


def lanes() -> int:
    """Runs per block of the batched runner."""
    return int(_lib().eha_batch_lanes())


def isa_used(isa: str = "auto") -> str:
    """The instruction set ``isa`` gives on this CPU ("baseline" or "avx2")."""
    got = _lib().eha_batch_isa(ISA[isa])
    if got < 0:
        raise EhatrackError(f"the batched runner has no {isa} path on this machine")
    return {1: "baseline", 2: "avx2"}[got]


def shape_key(spec) -> tuple | None:
    """What runs must share to be batched together: the controller's shape; None for a
    controller the batched runner does not take (iterative learning, overlap/friction
    compensation, the scheduled chain: their state lives outside the lanes)."""
    n = spec.config_numbers()
    if n.get("ilc_gain", 0.0) != 0.0 or n.get("comp_db", 0.0) != 0.0 or n.get("comp_fc", 0.0) != 0.0:
        return None
    if n.get("sched_on", 0) or n.get("valve_on", 0):
        return None
    return (n["kind"], n["n"], n.get("switch_mode"), n["ff_nb"], n["ff_na"], n["ff_preview"])


@dataclass
class BatchRun:
    """One run of a batch: its log (None where the run failed to start) and how it ended."""

    log: binding.Log
    done: int
    status: int

    @property
    def ok(self) -> bool:
        return self.status == 0


def run_batch_loop(controllers, plants, refs, signals=binding.SIGNALS, isa: str = "auto") -> list[BatchRun]:
    """Run every ``(controller, plant, ref)`` triple in lock-step blocks.

    Parameters
    ----------
    controllers : sequence of ctypes buffers
        Initialised, reset controllers (``Controller.handle``), one per run.
    plants : sequence of Plant
        Reset plants, all of one kind (:class:`LinearPlant` or :class:`TwinPlant`).
    refs : sequence of ndarray
        Each run's reference, mm.
    signals : sequence of str
        Signals to log.
    isa : {"auto", "baseline", "avx2"}
        Instruction set of the vector path.

    Returns
    -------
    list of BatchRun
        Per run: its log (the first ``done`` samples are the run's), samples run and C status
        (0, or -3 where the measurement turned non-finite: the serial runner's error).
    """
    so = _lib()
    if not (len(controllers) == len(plants) == len(refs)):
        raise ValueError("one controller, plant and reference per run")
    kinds = {getattr(p, "kind", None) for p in plants}
    if len(kinds) != 1 or not kinds <= set(_PLANT_KIND):
        raise EhatrackError(
            f"the batched runner takes linear or twin plants of one kind, got {sorted(map(str, kinds))}"
        )
    kind = str(kinds.pop())
    loader = so.eha_batch_load_twin if kind == "twin" else so.eha_batch_load_linear
    lane_count = lanes()
    buf = binding.instance_buffer(so.eha_sizeof_batch() + 64)
    block = ctypes.c_void_p((ctypes.addressof(buf) + 63) // 64 * 64)
    refs = [np.ascontiguousarray(r, dtype=float) for r in refs]
    out: list[BatchRun] = []
    for start in range(0, len(plants), lane_count):
        idx = range(start, min(start + lane_count, len(plants)))
        binding.check_status(so.eha_batch_init(block, _PLANT_KIND[kind], ISA[isa]), "batched runner")
        for i in idx:
            code = loader(block, controllers[i], plants[i].c_runner()[1])
            if code != 0:
                raise EhatrackError(
                    "batched runner: the runs of a block must share the controller's shape and plant order"
                )
        m = len(idx)
        ref_p = (ctypes.POINTER(ctypes.c_double) * m)(
            *[refs[i].ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for i in idx]
        )
        n = (ctypes.c_size_t * m)(*[refs[i].size for i in idx])
        logs = [binding.log_arrays(refs[i].size, signals) for i in idx]
        clogs = (binding.CLog * m)(*[c for _, c in logs])
        done = (ctypes.c_size_t * m)()
        status = (ctypes.c_int * m)()
        binding.check_status(so.eha_batch_run(block, ref_p, n, clogs, done, status), "batched runner")
        out.extend(BatchRun(binding.Log(**arrays), int(done[j]), int(status[j])) for j, (arrays, _) in enumerate(logs))
    return out


def simulate_batch(specs, plants, ref, y0=None, signals=binding.SIGNALS, isa: str = "auto"):
    """:func:`ehatrack.runtime.simulate.simulate` for many runs at once.

    Parameters
    ----------
    specs : sequence of ControllerSpec
        One per run, all of one shape (:func:`shape_key`).
    plants : sequence of Plant
        One per run, of one kind.
    ref : ndarray or sequence of ndarray
        The reference every run follows, or one per run, mm.
    y0 : float, optional
        Initial position, mm (each run's ``ref[0]`` if omitted).

    Returns
    -------
    list
        Per run a :class:`~ehatrack.runtime.simulate.SimulationResult`, or the
        :class:`EhatrackError` the serial ``simulate`` would have raised for it.
    """
    from ehatrack.runtime.controller import Controller
    from ehatrack.runtime.simulate import SimulationResult, check_reference

    if isinstance(ref, np.ndarray) and ref.ndim == 1:
        refs = [check_reference(ref)] * len(specs)  # one array: the C lanes share it
    else:
        refs = [check_reference(r) for r in ref]
    ctls = []
    for spec, plant, r in zip(specs, plants, refs, strict=True):
        plant_ts = getattr(plant, "ts", spec.ts)
        if abs(plant_ts - spec.ts) > 1e-12:
            raise EhatrackError(f"the controller runs at Ts = {spec.ts} s but the plant at {plant_ts} s")
        start = float(r[0] if y0 is None else y0)
        plant.reset(start)
        ctl = Controller(spec)
        ctl.reset(start, r[0])
        ctls.append(ctl)
    runs = run_batch_loop([c.handle for c in ctls], plants, refs, signals, isa)
    results: list = []
    for spec, r, run in zip(specs, refs, runs, strict=True):
        if not run.ok:
            results.append(EhatrackError(f"closed-loop run: {binding.status_text(run.status)}"))
            continue
        sig = {name: getattr(run.log, name) for name in binding.SIGNALS}
        time = np.arange(r.size) * spec.ts
        results.append(
            SimulationResult(
                time, sig["r"], sig["y_meas"], sig["y_true"], sig["u"], sig["u_raw"], sig["v"], sig["s"], spec.name
            )
        )
    return results
