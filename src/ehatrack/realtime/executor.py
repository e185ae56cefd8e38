"""The C real-time loop from Python: a driver, a streamed log and the executor on their own thread.

Everything that happens per sample is C (``csrc/src/rt``): this module builds
the driver named by an :class:`IoSpec`, starts ``eha_rt_run`` in a thread
(ctypes releases the GIL for the call) and lets the caller supervise it
(progress, stop, e-stop) and read its statistics when it ends.
"""

from __future__ import annotations

import ctypes
import ipaddress
import threading
from dataclasses import dataclass

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.realtime import rtlib
from ehatrack.runtime import binding
from ehatrack.runtime.controller import Controller
from ehatrack.spec.controller_spec import ControllerSpec

__all__ = ["IoSpec", "parse_io", "CLoop", "LoopStats", "IO_KINDS", "LatencyProbe", "probe_latency"]

#: What ``--io`` accepts.
IO_KINDS = ("udp:HOST:PORT", "sim:twin", "sim:linear", "comedi:DEVICE")


@dataclass(frozen=True)
class IoSpec:
    """Which I/O driver a run uses.

    Attributes
    ----------
    kind : {"udp", "sim", "comedi"}
        UDP to a HIL server, an in-process plant, a Comedi DAQ device.
    host, port : str, int
        HIL server address (udp).
    plant : {"twin", "linear"}
        In-process plant (sim).
    device : str
        Comedi device file, e.g. ``/dev/comedi0`` (comedi).
    """

    kind: str
    host: str = ""
    port: int = 0
    plant: str = ""
    device: str = ""

    def __str__(self) -> str:
        if self.kind == "udp":
            return f"udp:{self.host}:{self.port}"
        if self.kind == "sim":
            return f"sim:{self.plant}"
        return f"comedi:{self.device}"


def parse_io(text: str) -> IoSpec:
    """``udp:HOST:PORT``, ``sim:twin``, ``sim:linear`` or ``comedi:DEVICE``, checked."""
    kind, _, rest = str(text).partition(":")
    if kind == "udp":
        host, _, port = rest.rpartition(":")
        if not host or not port:
            raise EhatrackError(f"--io udp takes udp:HOST:PORT, got {text!r}")
        if not port.isdigit() or not 1 <= int(port) <= 65535:
            raise EhatrackError(f"--io {text}: the port must be an integer in 1..65535")
        if len(host) >= 64:
            raise EhatrackError(f"--io {text}: host name too long")
        try:
            ipaddress.ip_address(host)
        except ValueError:
            if not all(c.isalnum() or c in "-." for c in host):
                raise EhatrackError(f"--io {text}: {host!r} is not a host name or IPv4 address") from None
        return IoSpec("udp", host=host, port=int(port))
    if kind == "sim":
        if rest not in ("twin", "linear"):
            raise EhatrackError(f"--io sim takes sim:twin or sim:linear, got {text!r}")
        return IoSpec("sim", plant=rest)
    if kind == "comedi":
        if not rest or len(rest) >= 64:
            raise EhatrackError(f"--io comedi takes comedi:DEVICE (e.g. comedi:/dev/comedi0), got {text!r}")
        return IoSpec("comedi", device=rest)
    raise EhatrackError(f"--io must be one of {', '.join(IO_KINDS)}, got {text!r}")


@dataclass(frozen=True)
class LatencyProbe:
    """The machine's timer wake-up latency, measured as cyclictest does.

    Attributes
    ----------
    seconds, interval_us : float
        How long it measured (s) and the period of its wake-ups (µs).
    samples : int
        Wake-ups measured.
    p50_us, p99_us, max_us : float
        How late they were, µs (1 µs bins; the maximum exact).
    sched_fifo, cpu_latency : bool
        Whether the probe ran SCHED_FIFO and held ``/dev/cpu_dma_latency``, as the loop will.
    """

    seconds: float
    interval_us: float
    samples: int
    p50_us: float
    p99_us: float
    max_us: float
    sched_fifo: bool
    cpu_latency: bool

    def to_dict(self) -> dict:
        """The ``latency_probe`` block of a run's JSON."""
        return dict(self.__dict__)


def probe_latency(seconds: float = 1.0, interval: float = 0.001, priority: int = 0) -> LatencyProbe:
    """Measure the machine's wake-up latency on a C thread of its own (``eha_rt_probe_latency``).

    Parameters
    ----------
    seconds : float
        How long, s (in (0, 60]).
    interval : float
        Period of the wake-ups, s.
    priority : int
        SCHED_FIFO priority of the probe thread where permitted (0: normal scheduling), as the loop's.
    """
    so = rtlib.lib()
    out = rtlib.Latency()
    if so.eha_rt_probe_latency(float(seconds), float(interval), int(priority), ctypes.byref(out)) != 0:
        raise EhatrackError(f"cannot measure the wake-up latency for {seconds} s every {interval} s")
    return LatencyProbe(
        float(out.seconds), float(out.interval) * 1e6, int(out.samples), float(out.p50_us), float(out.p99_us),
        float(out.max_us), bool(out.fifo), bool(out.cpu_latency),
    )  # fmt: skip


def latency_check(probe: LatencyProbe | None, run_p99_us: float) -> dict:
    """A run's wake-up lateness against the probe's before the start (``eha_rt_latency_check``).

    Parameters
    ----------
    probe : LatencyProbe or None
        The pre-start measurement (None: there was none).
    run_p99_us : float
        The run's lateness p99, µs.

    Returns
    -------
    dict
        The ``latency_check`` block of a run's JSON: ``probe_p99_us``, ``run_p99_us``,
        ``exceeded`` (True when the run's p99 is beyond 1.5 times the probe's, at least
        100 µs; None when either was not measured) and ``note`` (the one-line warning).
    """
    probe_p99 = float(probe.p99_us) if probe is not None and probe.samples else float("nan")
    msg = ctypes.create_string_buffer(512)
    rc = rtlib.lib().eha_rt_latency_check(probe_p99, float(run_p99_us), msg, len(msg))
    return {
        "probe_p99_us": probe_p99,
        "run_p99_us": float(run_p99_us),
        "exceeded": None if rc < 0 else bool(rc),
        "note": msg.value.decode(errors="replace"),
    }


def safe_evidence(confirmed_by: str) -> str:
    """What a confirmed safe command's ``confirmed_by`` is evidence of, as the end of "the safe
    command 0 V was ..." (``eha_io_confirms_words``): "acknowledged by the HIL server", "written
    to the DAQ card (its driver reported success; nothing reads the valve back)", ..."""
    return rtlib.lib().eha_io_confirms_words(confirmed_by.encode()).decode(errors="replace")


@dataclass
class LoopStats:
    """What the C loop measured, in plain numbers.

    Attributes
    ----------
    samples, overruns, lost, stale, skipped, predicted, log_dropped : int
        Samples run; started more than one period late; readings lost or late;
        readings not newer than the previous; readings not taken because the
        loop itself woke after their deadline; samples run on the observer's
        prediction; log records lost to a full ring.
    lateness_p50_us, lateness_p99_us, lateness_max_us : float
        Wake-up lateness, us (1 us resolution).
    compute_mean_us, compute_p99_us, compute_max_us : float
        Controller step time, us.
    io_mean_us, io_max_us : float
        Read + write time, us.
    fault : dict or None
        ``cause``, ``sample``, ``time`` (s), ``y`` (mm) of the latched fault, the
        loop's own ``lateness_ms`` at that sample and the consecutive readings
        ``missed`` up to it.
    safe_confirmed : bool
        The plant side confirmed it holds the safe command (``safe_status``:
        the driver's answer, ``safe_ms`` how long it took, ``confirmed_by``
        what the confirmation is evidence of: ``"server ack"``, ``"server
        watchdog"``, ``"driver write"`` (a DAQ card's write succeeded, nothing
        read back) or ``"in-process plant"``; ``safe_error`` why not).
    ramp_samples, ramp_end : int, str
        Samples of the safe ramp and how it ended.
    stop : str
        ``end``, ``fault``, ``request`` or ``open`` (never started).
    sched_fifo, memory_locked, cpu_latency : bool
        Whether SCHED_FIFO, mlockall and the CPU-latency request were granted;
        ``sched_note`` says why not.
    io_error : str
        The driver's message, if it failed during the run.
    """

    samples: int
    overruns: int
    lost: int
    stale: int
    skipped: int
    predicted: int
    log_dropped: int
    lateness_p50_us: float
    lateness_p99_us: float
    lateness_max_us: float
    compute_mean_us: float
    compute_p99_us: float
    compute_max_us: float
    io_mean_us: float
    io_max_us: float
    fault: dict | None
    stop: str
    sched_fifo: bool
    memory_locked: bool
    sched_note: str
    io_error: str
    cpu_latency: bool = False
    safe_confirmed: bool = False
    safe_status: str = ""
    safe_ms: float = float("nan")
    ramp_samples: int = 0
    ramp_end: str = ""
    confirmed_by: str = ""
    safe_error: str = ""

    def timing(self) -> dict:
        """The ``timing`` block of a run's JSON."""
        keys = (
            "lateness_p50_us",
            "lateness_p99_us",
            "lateness_max_us",
            "compute_mean_us",
            "compute_p99_us",
            "compute_max_us",
            "io_mean_us",
            "io_max_us",
            "overruns",
            "lost",
            "stale",
            "skipped",
            "predicted",
            "samples",
            "sched_fifo",
            "memory_locked",
            "cpu_latency",
        )
        d = {k: getattr(self, k) for k in keys}
        d["sched_note"] = self.sched_note
        return d


class CLoop:
    """One C real-time run: controller, driver, log and loop, started on a thread.

    Parameters
    ----------
    spec : ControllerSpec
        The controller (its limits include the stroke guard the run uses).
    io : IoSpec
        The driver.
    ref : array_like
        Reference r(k), mm (copied).
    config : dict
        Fields of ``eha_rt_config_t`` (``ts`` comes from the spec).
    log_path : str or Path
        The streamed CSV log.
    plant : ehatrack.runtime.binding.Plant, optional
        The in-process plant of ``sim`` (put at rest at ``ref[0]`` here).
    comedi : dict, optional
        Fields of ``eha_comedi_config_t`` for ``comedi``.
    inject : tuple of (int, int, float), optional
        Sensor freeze sample, glitch sample, glitch size (mm); -1 disables.
    key : bytes, optional
        The HIL session's shared key (udp): every datagram authenticated.
    safe_timeout : float
        The longest the udp driver waits for the acknowledgement of the safe command, s.
    """

    def __init__(
        self, spec: ControllerSpec, io: IoSpec, ref, config: dict, log_path, plant=None, comedi=None, inject=None,
        key: bytes = b"", safe_timeout: float = 0.5,
    ):  # fmt: skip
        so = rtlib.lib()
        self._so = so
        self.spec = spec
        self.ref = np.array(ref, dtype=float).ravel()
        if self.ref.size == 0 or not np.all(np.isfinite(self.ref)):
            raise EhatrackError("the reference must be a non-empty array of finite positions (mm)")
        self._ref_c = binding.as_c_array(self.ref)
        self.controller = Controller(spec)
        self.io_spec = io
        self._keep: list = [self.controller]
        self._key, self._safe_timeout = bytes(key), float(safe_timeout)
        iface = self._driver(io, plant, comedi or {})
        if inject is not None and (inject[0] >= 0 or inject[1] >= 0):
            buf = binding.instance_buffer(so.eha_sizeof_io_inject())
            so.eha_io_inject_init(buf, iface, int(inject[0]), int(inject[1]), float(inject[2]))
            self._keep.append(buf)
            iface = so.eha_io_inject_interface(buf)
        self.iface = iface
        self.cfg = rtlib.rt_config({"ts": spec.ts, **config})
        self._log = binding.instance_buffer(so.eha_sizeof_rt_log())
        self.log_path = str(log_path)
        cap = 1 << 16  # 5.5 min of samples at 5 ms: the writer drains every 0.2 s
        if so.eha_rt_log_open(self._log, self.log_path.encode(), cap, 0.2) != 0:
            raise EhatrackError(so.eha_rt_log_error(self._log).decode(errors="replace"))
        self._log_open = True
        self._loop = binding.instance_buffer(so.eha_sizeof_rt_loop())
        code = so.eha_rt_init(
            self._loop, ctypes.byref(self.cfg), self.controller.handle, iface, self._ref_c, self.ref.size, self._log
        )
        if code != 0:
            self._close_log()
            raise EhatrackError(f"invalid real-time settings ({binding._STATUS.get(code, code)}): {config}")
        self._thread: threading.Thread | None = None
        self.stop_code: int | None = None

    @property
    def paced(self) -> bool:
        """True when the driver's plant waits for the loop (in-process): a stall is no fault."""
        return bool(self.iface.paced)

    def _driver(self, io: IoSpec, plant, comedi: dict) -> rtlib.IoInterface:
        so = self._so
        if io.kind == "sim":
            if plant is None:
                raise EhatrackError("sim I/O needs a plant")
            plant.reset(float(self.ref[0]))
            buf = binding.instance_buffer(so.eha_sizeof_io_sim())
            binding.check_status(so.eha_io_sim_init(buf, plant.interface(), None), "sim driver")
            self._keep += [buf, plant]
            return so.eha_io_sim_interface(buf)
        if io.kind == "udp":
            buf = binding.instance_buffer(so.eha_sizeof_io_udp())
            if so.eha_io_udp_init(buf, io.host.encode(), io.port, 1.0) != 0:
                raise EhatrackError(f"--io {io}: bad address")
            if so.eha_io_udp_configure(buf, self._key, len(self._key), self._safe_timeout, 0.02) != 0:
                raise EhatrackError(f"--io {io}: the key or the safe acknowledgement's timeout is out of range")
            self._keep.append(buf)
            return so.eha_io_udp_interface(buf)
        cfg = rtlib.comedi_config(io.device, comedi)
        buf = binding.instance_buffer(so.eha_sizeof_io_comedi())
        code = so.eha_io_comedi_init(buf, ctypes.byref(cfg))
        iface = so.eha_io_comedi_interface(buf)
        if code != 0:
            raise EhatrackError(f"--io {io}: {rtlib.io_error(iface)}")
        self._keep += [buf, cfg]
        return iface

    # --- running ------------------------------------------------------------
    def start(self) -> CLoop:
        """Start the loop on its own thread (it opens the driver first)."""

        def body():
            self.stop_code = self._so.eha_rt_run(self._loop)

        self._thread = threading.Thread(target=body, name="ehatrack-rt", daemon=True)
        self._thread.start()
        return self

    def running(self) -> bool:
        """True while the loop's thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def join(self, timeout: float | None = None) -> bool:
        """Wait for the end (True) or the timeout (False)."""
        if self._thread is None:
            return True
        self._thread.join(timeout)
        if self._thread.is_alive():
            return False
        self._close_log()
        return True

    def request_stop(self) -> None:
        """Ask the loop to end in its safe state (thread- and signal-safe)."""
        self._so.eha_rt_request_stop(self._loop)

    def estop(self) -> None:
        """Latch an e-stop fault."""
        self._so.eha_rt_estop(self._loop)

    def progress(self) -> int:
        """Samples done so far."""
        return int(self._so.eha_rt_progress(self._loop))

    def overruns(self) -> int:
        """Overruns so far (an atomic counter of the loop: cheap, any time)."""
        return int(self._so.eha_rt_overruns(self._loop))

    def _close_log(self) -> None:
        if self._log_open:
            self._log_open = False
            self._so.eha_rt_log_close(self._log)

    def stats(self) -> LoopStats:
        """What the loop measured (after :meth:`join`)."""
        so = self._so
        s = so.eha_rt_stats(self._loop).contents
        n = max(int(s.samples), 1)
        fault = None
        if s.fault.cause:
            fault = {
                "cause": rtlib.FAULT_NAMES[s.fault.cause] if s.fault.cause < len(rtlib.FAULT_NAMES) else "unknown",
                "sample": int(s.fault.sample),
                "time": float(s.fault.time),
                "y": float(s.fault.y) if np.isfinite(s.fault.y) else None,
                "lateness_ms": float(s.fault.lateness_us) / 1e3,
                "missed": int(s.fault.misses),
            }
        samples = int(s.samples)
        return LoopStats(
            samples=samples,
            overruns=int(s.overruns),
            lost=int(s.lost),
            stale=int(s.stale),
            skipped=int(s.skipped),
            predicted=int(s.predicted),
            log_dropped=int(s.log_dropped),
            lateness_p50_us=float(so.eha_rt_lateness_percentile(self._loop, 50.0)) if samples else float("nan"),
            lateness_p99_us=float(so.eha_rt_lateness_percentile(self._loop, 99.0)) if samples else float("nan"),
            lateness_max_us=float(s.lateness_max_us),
            compute_mean_us=float(s.compute_sum_us) / n,
            compute_p99_us=float(so.eha_rt_compute_percentile(self._loop, 99.0)) if samples else float("nan"),
            compute_max_us=float(s.compute_max_us),
            io_mean_us=float(s.io_sum_us) / n,
            io_max_us=float(s.io_max_us),
            fault=fault,
            stop=rtlib.STOP_NAMES[s.stop] if 0 <= s.stop < len(rtlib.STOP_NAMES) else "unknown",
            sched_fifo=bool(s.sched.fifo),
            memory_locked=bool(s.sched.locked),
            sched_note=s.sched.note.decode(errors="replace"),
            io_error=s.io_error.decode(errors="replace"),
            cpu_latency=bool(s.sched.cpu_latency),
            safe_confirmed=bool(s.safe_confirmed),
            safe_status=rtlib.IO_STATUS.get(rtlib.SAFE_LOG_IO + int(s.safe_status), "unknown"),
            safe_ms=float(s.safe_us) / 1e3,
            ramp_samples=int(s.ramp_samples),
            ramp_end=rtlib.RAMP_ENDS[s.ramp_end] if 0 <= s.ramp_end < len(rtlib.RAMP_ENDS) else "unknown",
            confirmed_by=s.confirmed_by.decode(errors="replace"),
            safe_error=s.safe_error.decode(errors="replace"),
        )

    def __del__(self):
        if getattr(self, "_log_open", False) and not self.running():
            self._close_log()
