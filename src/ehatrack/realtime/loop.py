"""The Python real-time loop (``ehatrack realtime``): for prototyping a new I/O in Python.

The loop is paced by the wall clock (sleep, then a short spin to the
deadline).  Each sample: read the position, ``u = Controller.step(y, r(k+P))``
(the same C code the batch runner uses), write the command.  The I/O is a
:class:`PlantIO`: :class:`UdpPlantIO` talks to the HIL server (protocol v3,
``ehatrack hil``), :class:`LocalPlantIO` drives an in-process runtime plant,
and a DAQ in Python (:mod:`ehatrack.realtime.nidaq`) implements the same
methods.  Python on a desktop OS is soft real time and has none of the C
loop's fail-safe behaviour: on a rig, use ``ehatrack run`` (the C loop).
"""

from __future__ import annotations

import contextlib
import gc
import hashlib
import hmac
import math
import secrets
import socket
import struct
import time
from dataclasses import dataclass

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.runtime.controller import Controller
from ehatrack.spec.controller_spec import ControllerSpec

__all__ = [
    "PlantIO",
    "LocalPlantIO",
    "UdpPlantIO",
    "RealtimeResult",
    "run_realtime",
    "PACKET",
    "SIZE",
    "encode",
    "decode",
]

#: Protocol v3 datagram body (csrc/include/eha/rt/proto.h): magic, version, type, token,
#: status, reserved, seq, plant sample, value, plant time; little-endian, 56 bytes, then its
#: 32-byte HMAC-SHA-256 under the shared key (zeros without one): 88 bytes.
PACKET = struct.Struct("<4sHHQIIQQdd")
MAC_SIZE = 32
SIZE = PACKET.size + MAC_SIZE
MAGIC, VERSION, REPLY = b"EHA3", 3, 0x80
OPEN, READ, WRITE, RESET, CLOSE, SAFE = 1, 2, 3, 4, 5, 6
OK, BUSY, BAD_VALUE, NO_SESSION, EXPIRED, BAD_SEQ = 0, 1, 2, 3, 4, 5
STATUS_NAMES = ("ok", "busy", "bad value", "no session", "expired", "bad seq")


def _mac(body: bytes, key: bytes) -> bytes:
    return hmac.new(key, body, hashlib.sha256).digest() if key else bytes(MAC_SIZE)


def encode(
    kind: int,
    token: int = 0,
    seq: int = 0,
    value: float = 0.0,
    status: int = 0,
    sample: int = 0,
    time_s: float = 0.0,
    key: bytes = b"",
) -> bytes:
    """One protocol v3 datagram.

    Parameters
    ----------
    kind : int
        Message type (OPEN, READ, WRITE, RESET, CLOSE, SAFE; ``| REPLY`` for a reply).
    token, seq, status, sample : int
        Session token, seq (OPEN: a nonce; READ: the sample index; commands: their
        number), reply status, the plant's sample index.
    value : float
        Position (mm) or command (V).
    time_s : float
        The plant's time stamp, s.
    key : bytes
        Shared key the datagram is authenticated with (empty: none).
    """
    body = PACKET.pack(MAGIC, VERSION, kind, token, status, 0, seq, sample, value, time_s)
    return body + _mac(body, key)


def decode(data: bytes, key: bytes = b"") -> tuple | None:
    """``(type, token, status, seq, sample, value, time)``, or None for a malformed datagram
    (or, with a key, one whose MAC is not the key's)."""
    if len(data) != SIZE:
        return None
    body = data[: PACKET.size]
    if key and not hmac.compare_digest(_mac(body, key), data[PACKET.size :]):
        return None
    magic, version, kind, token, status, reserved, seq, sample, value, t = PACKET.unpack(body)
    if magic != MAGIC or version != VERSION or reserved:
        return None
    return kind, token, status, seq, sample, value, t


class PlantIO:
    """What a real-time loop needs from the outside world."""

    def start(self, y0: float) -> float:
        """Prepare at rest at ``y0`` (mm) and return the plant's position (mm)."""
        raise NotImplementedError

    def read(self, k: int) -> float:
        """The position of sample ``k``, mm."""
        raise NotImplementedError

    def write(self, k: int, u: float) -> None:
        """The command of sample ``k``, V."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the I/O."""


class LocalPlantIO(PlantIO):
    """An in-process runtime plant (linear or twin), stepped in real time."""

    def __init__(self, plant):
        self.plant = plant

    def start(self, y0: float) -> float:
        self.plant.reset(y0)
        return self.plant.position()

    def read(self, k: int) -> float:
        return self.plant.measure()

    def write(self, k: int, u: float) -> None:
        self.plant.step(u)


class UdpPlantIO(PlantIO):
    """The HIL plant over UDP, protocol v3 (see :mod:`ehatrack.realtime.hil`).

    Every reply is checked as the C driver checks it (``io_udp.h``): the
    session's token, status OK, a finite time stamp that never runs backwards;
    anything else is an error with its cause.

    Parameters
    ----------
    host, port : str, int
        Address of the plant server.
    timeout : float
        Reply timeout, s; a lost reply is an error (this prototyping loop
        has no watchdog: the C loop of ``ehatrack run`` rides out lost samples).
    key : bytes
        The server's shared key, if it has one.
    """

    def __init__(self, host: str, port: int, timeout: float = 0.5, key: bytes = b""):
        self.addr = (host, int(port))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(timeout)
        self.token = 0
        self.key = bytes(key)
        self.cmd_seq = 0
        self.plant_time = -math.inf

    def _where(self) -> str:
        return f"{self.addr[0]}:{self.addr[1]}"

    def _ask(self, kind: int, seq: int, value: float) -> tuple:
        self.sock.sendto(encode(kind, self.token, seq, value, key=self.key), self.addr)
        while True:
            try:
                data, _ = self.sock.recvfrom(128)
            except TimeoutError:
                raise EhatrackError(f"no reply from the plant at {self._where()} (sample {seq})") from None
            except OSError as exc:
                raise EhatrackError(f"plant at {self._where()}: {exc}") from None
            msg = decode(data, self.key)
            if msg is not None and msg[0] == kind | REPLY and msg[3] == seq:  # replies of earlier samples are dropped
                return msg

    def _check(self, msg: tuple, what: str) -> tuple:
        _kind, token, status, _seq, _sample, _value, t = msg
        if token != self.token:
            raise EhatrackError(f"the reply of {self._where()} to {what} carries another session's token")
        if status != OK:
            name = STATUS_NAMES[status] if status < len(STATUS_NAMES) else f"unknown status {status}"
            raise EhatrackError(f"the HIL plant at {self._where()} refused {what}: {name}")
        if not math.isfinite(t) or t < self.plant_time:
            raise EhatrackError(f"the HIL plant at {self._where()} sent a time stamp {t!r} after {self.plant_time!r}")
        self.plant_time = t
        return msg

    def start(self, y0: float) -> float:
        msg = self._ask(OPEN, secrets.randbits(64), float(y0))
        if msg[2] == BUSY:
            raise EhatrackError(f"the HIL plant at {self._where()} is in use by another client")
        if msg[2] != OK or msg[1] == 0:
            raise EhatrackError(f"the HIL plant at {self._where()} refused the start position {y0} mm")
        self.token, self.cmd_seq, self.plant_time = msg[1], 0, msg[6]
        return msg[5]

    def read(self, k: int) -> float:
        return self._check(self._ask(READ, k, 0.0), f"READ {k}")[5]

    def write(self, k: int, u: float) -> None:
        self.cmd_seq = k + 1  # commands count from 1
        self.sock.sendto(encode(WRITE, self.token, self.cmd_seq, float(u), key=self.key), self.addr)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.cmd_seq += 1
            self.sock.sendto(encode(CLOSE, self.token, self.cmd_seq, key=self.key), self.addr)
        self.sock.close()


@dataclass
class RealtimeResult:
    """Log of a real-time run.

    Attributes
    ----------
    time, r, y, u : ndarray
        Sample instants (s, nominal), reference, measured position (mm), command (V).
    compute_us : ndarray
        Controller step time, µs (as the C loop's ``compute_us``).
    lateness_us : ndarray
        How late each sample started after its deadline, µs.
    overruns : int
        Samples that started more than one period late.
    io_us : ndarray
        Read + write time, µs (as the C loop's ``io_us``).
    """

    time: np.ndarray
    r: np.ndarray
    y: np.ndarray
    u: np.ndarray
    compute_us: np.ndarray
    lateness_us: np.ndarray
    overruns: int
    io_us: np.ndarray

    def timing(self) -> dict:
        """Summary of loop timing, µs."""
        return {
            "compute_mean_us": float(np.mean(self.compute_us)),
            "compute_max_us": float(np.max(self.compute_us)),
            "io_mean_us": float(np.mean(self.io_us)),
            "io_max_us": float(np.max(self.io_us)),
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
        Called with the sample index and the overruns so far, about once a second.
    """
    ref = np.array(ref, dtype=float).ravel()
    if ref.size == 0 or not np.all(np.isfinite(ref)):
        raise EhatrackError("the reference must be a non-empty array of finite positions (mm)")
    n, ts, p = ref.size, spec.ts, int(spec.preview)
    y0 = float(ref[0] if y0 is None else y0)
    ctl = Controller(spec)
    y_log, u_log = np.empty(n), np.empty(n)
    compute, late, io_time = np.empty(n), np.empty(n), np.empty(n)
    io.start(y0)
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
            y = io.read(k)
            t_read = time.perf_counter()
            u = ctl.step(y, ref[min(k + p, n - 1)])
            t_step = time.perf_counter()
            io.write(k, u)
            t_write = time.perf_counter()
            y_log[k], u_log[k] = y, u
            compute[k] = (t_step - t_read) * 1e6
            io_time[k] = ((t_read - start) + (t_write - t_step)) * 1e6
            if progress and k % every == 0:
                progress(k, overruns)
    finally:
        if gc_was_enabled:
            gc.enable()
        io.close()
    return RealtimeResult(np.arange(n) * ts, ref.copy(), y_log, u_log, compute, late, int(overruns), io_time)
