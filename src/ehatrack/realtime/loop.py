"""Real-time execution: the C controller stepped once per sample against live I/O.

The loop is paced by the wall clock (sleep, then a short spin to the
deadline).  Each sample: read the position, ``u = Controller.step(y, r(k+P))``
(the same C code the batch runner uses), write the command.  The I/O is a
:class:`PlantIO`: :class:`UdpPlantIO` talks to a hardware-in-the-loop plant
(``ehatrack hil``), :class:`LocalPlantIO` drives an in-process runtime plant;
a DAQ driver implements the same three methods.
"""

from __future__ import annotations

import gc
import socket
import struct
import time
from dataclasses import dataclass

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.runtime.controller import Controller
from ehatrack.spec.controller_spec import ControllerSpec

__all__ = ["PlantIO", "LocalPlantIO", "UdpPlantIO", "RealtimeResult", "run_realtime", "PACKET"]

#: UDP packet, both directions: sequence number (uint64) and a value
#: (command in V to the plant, position in mm back), little-endian.
PACKET = struct.Struct("<Qd")
#: A reset request carries this sequence number and the rest position (mm).
RESET_SEQ = 2**64 - 1


class PlantIO:
    """What a real-time loop needs from the outside world."""

    def start(self, y0: float) -> float:
        """Prepare at rest at ``y0`` (mm) and return the first reading (mm)."""
        raise NotImplementedError

    def exchange(self, k: int, u: float) -> float:
        """Apply command ``u`` (V) of sample ``k`` and return the reading of sample ``k + 1`` (mm)."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the I/O."""


class LocalPlantIO(PlantIO):
    """An in-process runtime plant (linear or twin), stepped in real time."""

    def __init__(self, plant):
        self.plant = plant

    def start(self, y0: float) -> float:
        self.plant.reset(y0)
        return self.plant.measure()

    def exchange(self, k: int, u: float) -> float:
        self.plant.step(u)
        return self.plant.measure()


class UdpPlantIO(PlantIO):
    """A hardware-in-the-loop plant over UDP (see :mod:`ehatrack.realtime.hil`).

    Parameters
    ----------
    host, port : str, int
        Address of the plant server.
    timeout : float
        Reply timeout, s; a lost reply is an error (the loop stops safely).
    """

    def __init__(self, host: str, port: int, timeout: float = 0.5):
        self.addr = (host, int(port))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(timeout)

    def _ask(self, seq: int, value: float) -> float:
        self.sock.sendto(PACKET.pack(seq, value), self.addr)
        while True:
            try:
                data, _ = self.sock.recvfrom(64)
            except TimeoutError:
                raise EhatrackError(
                    f"no reply from the plant at {self.addr[0]}:{self.addr[1]} "
                    f"(sample {seq if seq != RESET_SEQ else 'reset'})"
                ) from None
            except OSError as exc:
                raise EhatrackError(f"plant at {self.addr[0]}:{self.addr[1]}: {exc}") from None
            if len(data) != PACKET.size:
                continue
            rseq, y = PACKET.unpack(data)
            if rseq == seq:  # stale replies of earlier samples are dropped
                return y

    def start(self, y0: float) -> float:
        return self._ask(RESET_SEQ, float(y0))

    def exchange(self, k: int, u: float) -> float:
        return self._ask(k, float(u))

    def close(self) -> None:
        self.sock.close()


@dataclass
class RealtimeResult:
    """Log of a real-time run.

    Attributes
    ----------
    time, r, y, u : ndarray
        Sample instants (s, nominal), reference, measured position (mm), command (V).
    compute_us : ndarray
        Time from the sample instant to the command sent, µs (read + controller + write).
    lateness_us : ndarray
        How late each sample started after its deadline, µs.
    overruns : int
        Samples that started more than one period late.
    """

    time: np.ndarray
    r: np.ndarray
    y: np.ndarray
    u: np.ndarray
    compute_us: np.ndarray
    lateness_us: np.ndarray
    overruns: int

    def timing(self) -> dict:
        """Summary of loop timing, µs."""
        return {
            "compute_mean_us": float(np.mean(self.compute_us)),
            "compute_max_us": float(np.max(self.compute_us)),
            "lateness_p99_us": float(np.percentile(self.lateness_us, 99)),
            "lateness_max_us": float(np.max(self.lateness_us)),
            "overruns": int(self.overruns),
        }


def _wait_until(deadline: float) -> None:
    # sleep most of the way, spin the last 0.3 ms: sleep granularity is coarse
    while True:
        left = deadline - time.perf_counter()
        if left <= 0:
            return
        if left > 3e-4:
            time.sleep(left - 3e-4)


def run_realtime(
    spec: ControllerSpec, io: PlantIO, ref, y0: float | None = None, pace: bool = True, progress=None
) -> RealtimeResult:
    """Run ``spec`` in real time against ``io`` over the reference ``ref`` (mm, one per sample).

    Parameters
    ----------
    spec : ControllerSpec
        The controller (built into a C instance).
    io : PlantIO
        Plant I/O.
    ref : array_like
        Reference r(k), mm; the controller receives r(k + preview).
    y0 : float, optional
        Rest position to start from, mm (``ref[0]`` by default).
    pace : bool
        Hold each sample to the wall clock (False: as fast as the I/O answers).
    progress : callable, optional
        Called with the sample index about once a second.
    """
    ref = np.array(ref, dtype=float).ravel()
    if ref.size == 0 or not np.all(np.isfinite(ref)):
        raise EhatrackError("the reference must be a non-empty array of finite positions (mm)")
    n, ts, p = ref.size, spec.ts, int(spec.preview)
    y0 = float(ref[0] if y0 is None else y0)
    ctl = Controller(spec)
    y_log, u_log = np.empty(n), np.empty(n)
    compute, late = np.empty(n), np.empty(n)
    y = io.start(y0)
    ctl.reset(y0, ref[0])
    t0 = time.perf_counter()
    overruns = 0
    every = max(1, round(1.0 / ts))
    gc_was_enabled = gc.isenabled()
    gc.disable()  # a collection inside the loop would cost a deadline
    try:
        for k in range(n):
            deadline = t0 + k * ts
            if pace:
                _wait_until(deadline)
            start = time.perf_counter()
            late[k] = (start - deadline) * 1e6 if pace else 0.0
            overruns += late[k] > ts * 1e6
            u = ctl.step(y, ref[min(k + p, n - 1)])
            y_log[k], u_log[k] = y, u
            y = io.exchange(k, u)
            compute[k] = (time.perf_counter() - start) * 1e6
            if progress and k % every == 0:
                progress(k)
    finally:
        if gc_was_enabled:
            gc.enable()
        io.close()
    return RealtimeResult(np.arange(n) * ts, ref.copy(), y_log, u_log, compute, late, int(overruns))
