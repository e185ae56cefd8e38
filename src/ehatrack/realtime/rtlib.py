"""ctypes binding of the C real-time part (``csrc/src/rt``): executor, drivers, HIL server.

Only numbers and handles cross here; the loop, the drivers, the safety checks
and the server are C.  Structs Python fills or reads are mirrored below and
checked against the library's ``sizeof`` at load time; instances of the
others live in buffers sized by the library.
"""

from __future__ import annotations

import ctypes
from functools import lru_cache

from ehatrack.errors import EhatrackError
from ehatrack.runtime import binding, cfields

__all__ = [
    "lib",
    "rt_config",
    "rt_config_fields",
    "rt_config_type",
    "comedi_config",
    "comedi_config_fields",
    "comedi_config_type",
    "RtStats",
    "IoInterface",
    "HilStats",
    "HIST_US",
    "FAULT_NAMES",
    "STOP_NAMES",
    "IO_STATUS",
    "Latency",
    "RAMP_ENDS",
    "SAFE_LOG_IO",
]

#: Width of the C loop's latency histograms, us (1 us bins; the last bin holds the rest).
HIST_US = 20000
#: ``eha_fault_t`` (loop.h), by code.
FAULT_NAMES = ("none", "stroke", "range", "rate", "watchdog", "io", "nonfinite", "estop", "frozen", "stall")
#: ``eha_stop_t`` (loop.h), by code.
STOP_NAMES = ("running", "end", "fault", "request", "open")
#: The log's ``io`` column of the final safe write: this + the driver's ``safe()`` status (log.h).
SAFE_LOG_IO = 10
#: What the log's ``io`` column means: ``eha_io_status_t`` (io.h) of the read, and on the last
#: row the final safe write (``SAFE_LOG_IO`` + the status of the driver's ``safe()``).
IO_STATUS = {
    0: "ok",
    1: "timeout",
    2: "stale",
    3: "estop",
    5: "skipped (the loop woke after the read's deadline)",
    -1: "error",
    SAFE_LOG_IO: "safe write, accepted",
    SAFE_LOG_IO + 4: "safe write, held by the plant side's own watchdog",
    SAFE_LOG_IO + 1: "safe write, not confirmed in time",
    SAFE_LOG_IO - 1: "safe write, refused or failed",
}
#: ``eha_ramp_end_t`` (loop.h), by code.
RAMP_ENDS = (
    "at its rate",
    "cut by a second signal",
    "cut by a failed check",
    "sped up to its time limit",
    "skipped: the fault steps straight to the safe command",
)

_vp = ctypes.c_void_p
_u64 = ctypes.c_uint64
_dbl = ctypes.c_double


def rt_config_fields() -> tuple[cfields.CField, ...]:
    """The fields of ``eha_rt_config_t`` as the library declares them (eha/rt/config.h)."""
    return cfields.fields(binding.lib(), "eha_rt_config_fields")


def comedi_config_fields() -> tuple[cfields.CField, ...]:
    """The fields of ``eha_comedi_config_t`` as the library declares them (eha/rt/io_comedi.h)."""
    return cfields.fields(binding.lib(), "eha_comedi_config_fields")


@lru_cache(maxsize=1)
def rt_config_type() -> type[ctypes.Structure]:
    """Mirror of ``eha_rt_config_t``, generated from its declaration."""
    so = binding.lib()
    so.eha_sizeof_rt_config.restype = ctypes.c_size_t
    return cfields.structure("eha_rt_config_t", rt_config_fields(), so.eha_sizeof_rt_config())


@lru_cache(maxsize=1)
def comedi_config_type() -> type[ctypes.Structure]:
    """Mirror of ``eha_comedi_config_t``, generated from its declaration."""
    so = binding.lib()
    so.eha_sizeof_comedi_config.restype = ctypes.c_size_t
    return cfields.structure("eha_comedi_config_t", comedi_config_fields(), so.eha_sizeof_comedi_config())


def rt_config(values: dict, names=None) -> ctypes.Structure:
    """An ``eha_rt_config_t`` of ``values``, checked by the library (ranges and the rules between fields).

    Parameters
    ----------
    values : dict
        Field name -> value; left out: the declared default.
    names : callable, optional
        Field name -> how a message names it (a rig file's key).

    Raises
    ------
    EhatrackError
        A value of the wrong type, one that does not fit its C type, is outside
        its range, or breaks a rule (``eha_rt_config_check``), in one line.
    """
    cfg = cfields.fill(rt_config_type(), rt_config_fields(), values, names)
    err = ctypes.create_string_buffer(512)
    if lib().eha_rt_config_check(ctypes.byref(cfg), err, len(err)) != 0:
        raise EhatrackError(cfields.c_message(err.value.decode(errors="replace"), names or (lambda n: n)))
    return cfg


def comedi_config(device: str, values: dict, names=None) -> ctypes.Structure:
    """An ``eha_comedi_config_t`` for ``device`` with ``values`` (field name -> value), each checked."""
    return cfields.fill(comedi_config_type(), comedi_config_fields(), {"device": device, **values}, names)


class _Sched(ctypes.Structure):
    _fields_ = [
        ("fifo", ctypes.c_int),
        ("priority", ctypes.c_int),
        ("locked", ctypes.c_int),
        ("cpu_latency", ctypes.c_int),
        ("note", ctypes.c_char * 192),
    ]


class Latency(ctypes.Structure):
    """Mirror of ``eha_rt_latency_t`` (rt/clock.h): a wake-up latency measurement."""

    _fields_ = [
        ("seconds", _dbl),
        ("interval", _dbl),
        ("samples", _u64),
        ("p50_us", _dbl),
        ("p99_us", _dbl),
        ("max_us", _dbl),
        ("fifo", ctypes.c_int),
        ("cpu_latency", ctypes.c_int),
    ]


class _Fault(ctypes.Structure):
    _fields_ = [
        ("cause", ctypes.c_int),
        ("sample", _u64),
        ("time", _dbl),
        ("y", _dbl),
        ("lateness_us", _dbl),
        ("misses", ctypes.c_int),
    ]


class RtStats(ctypes.Structure):
    """Mirror of ``eha_rt_stats_t`` (rt/loop.h)."""

    _fields_ = [
        ("samples", _u64),
        ("overruns", _u64),
        ("lost", _u64),
        ("stale", _u64),
        ("predicted", _u64),
        ("skipped", _u64),
        ("log_dropped", _u64),
        ("ramp_samples", _u64),
        ("ramp_end", ctypes.c_int),
        ("safe_status", ctypes.c_int),
        ("safe_confirmed", ctypes.c_int),
        ("safe_us", _dbl),
        ("lateness_max_us", _dbl),
        ("compute_max_us", _dbl),
        ("io_max_us", _dbl),
        ("compute_sum_us", _dbl),
        ("io_sum_us", _dbl),
        ("u_last", _dbl),
        ("fault", _Fault),
        ("stop", ctypes.c_int),
        ("sched", _Sched),
        ("late_hist", ctypes.c_uint32 * (HIST_US + 1)),
        ("compute_hist", ctypes.c_uint32 * (HIST_US + 1)),
        ("io_error", ctypes.c_char * 160),
        ("safe_error", ctypes.c_char * 160),
        ("confirmed_by", ctypes.c_char * 32),
    ]


class IoInterface(ctypes.Structure):
    """Mirror of ``eha_io_t`` (rt/io.h): an instance, its six operations, what its confirmed
    ``safe()`` means (``confirms``) and whether it paces the plant itself (``paced``)."""

    _fields_ = [
        *((name, _vp) for name in ("self", "open", "read", "write", "safe", "close", "error")),
        ("confirms", ctypes.c_char_p),
        ("paced", ctypes.c_int),
    ]


class HilStats(ctypes.Structure):
    """Mirror of ``eha_hil_stats_t`` (rt/hil.h)."""

    _fields_ = [
        *(
            (name, _u64)
            for name in (
                "requests",
                "malformed",
                "refused",
                "duplicates",
                "resets",
                "sessions",
                "samples",
                "substeps",
                "overruns",
                "forged",
                "unauthenticated",
                "bad_seq",
                "owner_timeouts",
                "safe_acks",
                "replayed",
            )
        ),
        ("lateness_max_us", _dbl),
        ("last_timeout_s", _dbl),
    ]


def _declare(so, name, restype, *argtypes):
    fn = getattr(so, name)
    fn.restype = restype
    fn.argtypes = list(argtypes)


@lru_cache(maxsize=1)
def lib() -> ctypes.CDLL:
    """The runtime library with the real-time functions declared and their structs checked."""
    so = binding.lib()
    sz = ctypes.c_size_t
    for name in (
        "rt_loop",
        "rt_config",
        "rt_stats",
        "rt_log",
        "io",
        "io_sim",
        "io_udp",
        "io_comedi",
        "io_inject",
        "comedi_config",
        "hil",
        "hil_stats",
        "rt_latency",
    ):
        _declare(so, f"eha_sizeof_{name}", sz)
    rt_cfg, cm_cfg = rt_config_type(), comedi_config_type()  # checked against the library as they are built
    for struct, name in (
        (RtStats, "rt_stats"),
        (IoInterface, "io"),
        (HilStats, "hil_stats"),
        (Latency, "rt_latency"),
    ):
        if getattr(so, f"eha_sizeof_{name}")() != ctypes.sizeof(struct):
            raise EhatrackError(f"the C runtime does not match this ehatrack version ({name} layout); reinstall")
    cstr = ctypes.c_char_p
    _declare(so, "eha_rt_init", ctypes.c_int, _vp, ctypes.POINTER(rt_cfg), _vp, IoInterface, _vp, _u64, _vp)
    _declare(so, "eha_rt_run", ctypes.c_int, _vp)
    _declare(so, "eha_rt_request_stop", None, _vp)
    _declare(so, "eha_rt_estop", None, _vp)
    _declare(so, "eha_rt_progress", _u64, _vp)
    _declare(so, "eha_rt_overruns", _u64, _vp)
    _declare(so, "eha_rt_stats", ctypes.POINTER(RtStats), _vp)
    _declare(so, "eha_rt_lateness_percentile", _dbl, _vp, _dbl)
    _declare(so, "eha_rt_compute_percentile", _dbl, _vp, _dbl)
    _declare(so, "eha_rt_log_open", ctypes.c_int, _vp, cstr, sz, _dbl)
    _declare(so, "eha_rt_log_close", ctypes.c_int, _vp)
    _declare(so, "eha_rt_log_error", cstr, _vp)
    _declare(so, "eha_key_read", ctypes.c_int, cstr, ctypes.c_char_p, ctypes.POINTER(sz), ctypes.c_char_p, sz)
    _declare(so, "eha_io_udp_loopback", ctypes.c_int, cstr)
    _declare(so, "eha_rt_desktop_settings", None, _dbl, _dbl, ctypes.POINTER(rt_cfg))
    _declare(so, "eha_rt_stall_limit", _dbl, ctypes.POINTER(rt_cfg))
    _declare(so, "eha_rt_latency_check", ctypes.c_int, _dbl, _dbl, ctypes.c_char_p, sz)
    _declare(so, "eha_io_confirms_words", cstr, cstr)
    _declare(so, "eha_io_sim_init", ctypes.c_int, _vp, binding.CPlantInterface, _vp)
    _declare(so, "eha_io_sim_interface", IoInterface, _vp)
    _declare(so, "eha_io_udp_init", ctypes.c_int, _vp, cstr, ctypes.c_int, _dbl)
    _declare(so, "eha_io_udp_configure", ctypes.c_int, _vp, ctypes.c_char_p, sz, _dbl, _dbl)
    _declare(so, "eha_io_udp_interface", IoInterface, _vp)
    _declare(so, "eha_rt_probe_latency", ctypes.c_int, _dbl, _dbl, ctypes.c_int, ctypes.POINTER(Latency))
    _declare(so, "eha_hmac_sha256", None, ctypes.c_char_p, sz, ctypes.c_char_p, sz, ctypes.c_char_p)
    _declare(so, "eha_sha256", None, ctypes.c_char_p, sz, ctypes.c_char_p)
    _declare(so, "eha_io_comedi_available", ctypes.c_int)
    _declare(so, "eha_rt_config_check", ctypes.c_int, ctypes.POINTER(rt_cfg), ctypes.c_char_p, sz)
    _declare(so, "eha_comedi_config_default", None, ctypes.POINTER(cm_cfg), cstr)
    _declare(so, "eha_io_comedi_init", ctypes.c_int, _vp, ctypes.POINTER(cm_cfg))
    _declare(so, "eha_io_comedi_interface", IoInterface, _vp)
    _declare(so, "eha_io_inject_init", None, _vp, IoInterface, ctypes.c_int64, ctypes.c_int64, _dbl)
    _declare(so, "eha_io_inject_interface", IoInterface, _vp)
    _declare(
        so, "eha_hil_init", ctypes.c_int, _vp, cstr, ctypes.c_int, binding.CPlantInterface, _vp, _dbl, ctypes.c_int,
        _dbl, ctypes.c_int,
    )  # fmt: skip
    _declare(so, "eha_hil_configure", ctypes.c_int, _vp, _dbl, ctypes.c_int, _dbl)
    _declare(so, "eha_hil_set_key", ctypes.c_int, _vp, ctypes.c_char_p, sz)
    _declare(so, "eha_hil_serve", ctypes.c_int, _vp)
    _declare(so, "eha_hil_request_stop", None, _vp)
    _declare(so, "eha_hil_close", None, _vp)
    _declare(so, "eha_hil_port", ctypes.c_int, _vp)
    _declare(so, "eha_hil_stats", ctypes.POINTER(HilStats), _vp)
    _declare(so, "eha_hil_sched", ctypes.POINTER(_Sched), _vp)
    _declare(so, "eha_hil_error", cstr, _vp)
    _declare(so, "eha_hil_sample", _u64, _vp)
    _declare(so, "eha_hil_command", _dbl, _vp)
    return so


def io_error(io: IoInterface) -> str:
    """The driver's last error message."""
    fn = ctypes.CFUNCTYPE(ctypes.c_char_p, ctypes.c_void_p)(io.error)
    msg = fn(io.self)
    return msg.decode(errors="replace") if msg else ""
