"""The hardware-in-the-loop plant server (C, ``csrc/src/rt/hil.c``) from Python.

Free-running by default: the twin advances on its own real-time clock in
1 ms sub-steps, holds the last command it received (zero-order hold) and
answers a READ with the position of its latest sample and that sample's time
stamp, so a late, lost or jittery controller has its physical effect.
``lockstep=True`` keeps the plant in step with the controller (one sample per
WRITE) for bit-exact comparisons with the batch runner.

The protocol (v3, ``csrc/include/eha/rt/proto.h``, docs/realtime.md "HIL protocol v3"):
a session belongs to whoever holds its random token, commands carry a seq
within a window above the last one applied (duplicated or stale WRITEs never
step the plant twice), an optional shared key authenticates every datagram,
malformed or forged datagrams are counted and dropped, start positions are
checked against the stroke.  Like a valve amplifier, the server has its own
watchdog: an owner silent for ``owner_timeout`` gets the valve set to
``safe_command`` (counted in ``stats["owner_timeouts"]``), as does a CLOSE.
"""

from __future__ import annotations

import ctypes
import threading

from ehatrack.errors import EhatrackError
from ehatrack.realtime import rtlib
from ehatrack.runtime import binding

__all__ = ["PlantServer"]


class PlantServer:
    """Serve a runtime plant on UDP (protocol v3).

    Parameters
    ----------
    plant : TwinPlant or LinearPlant
        The plant.  Free-running, a twin is re-built to step ``substep``
        seconds at a time (same parameters, seed and sensor); a linear plant
        steps one sample at a time.
    host : str
        Address to bind (loopback by default).
    port : int
        UDP port, 0 picks a free one (see :attr:`port`).
    lockstep : bool
        One plant sample per WRITE instead of the real-time clock.
    substep : float
        Free-running twin step, s (1 ms by default; must divide the sample time).
    priority : int
        SCHED_FIFO priority of the server thread where permitted (0: normal).
    owner_timeout : float
        A session whose client stays silent this long (s) ends, and the valve
        goes to ``safe_command``.
    safe_command : float
        What the server applies when a session ends (V; the valve's null).
    key : bytes, optional
        Shared key: every datagram must carry its HMAC-SHA-256 (empty: none).
    """

    def __init__(
        self,
        plant,
        host: str = "127.0.0.1",
        port: int = 0,
        lockstep: bool = False,
        substep: float = 0.001,
        priority: int = 0,
        owner_timeout: float = 2.0,
        safe_command: float = 0.0,
        key: bytes = b"",
    ):
        so = rtlib.lib()
        self._so = so
        if not 0 <= int(port) <= 65535:
            raise EhatrackError(f"--port must be in 0..65535, got {port}")
        self.lockstep = bool(lockstep)
        ts = float(plant.ts)
        kind = getattr(plant, "kind", "linear")
        if kind == "twin":
            stroke = float(plant.params.stroke_mm)
        else:
            from ehatrack.twin import default_params

            stroke = float(default_params().stroke_mm)
        if self.lockstep or kind != "twin":
            served, step, sub = plant, ts, 1
        else:
            sub = round(ts / substep)
            if sub < 1 or abs(sub * substep - ts) > 1e-9 * ts:
                raise EhatrackError(f"the sub-step {substep} s must divide the sample time {ts} s")
            p = plant.params
            fine = p.replace(
                sample_time_s=ts / sub, substeps=max(1, round(p.substeps / sub)), delay_s=min(p.delay_s, ts / sub)
            )
            from ehatrack.twin import TwinPlant

            served, step = TwinPlant(fine), ts / sub
        self.plant, self.served = plant, served
        self.ts, self.substep, self.sub, self.stroke = ts, step, sub, stroke
        reset: object
        if kind == "twin":
            reset = so.eha_twin_reset
        else:
            # a Python reset (runs once per session, not per sample)
            reset = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_double)(lambda _self, y0: served.reset(y0))
        self._reset = reset
        self._buf = binding.instance_buffer(so.eha_sizeof_hil())
        code = so.eha_hil_init(
            self._buf, host.encode(), int(port), served.interface(), ctypes.cast(reset, ctypes.c_void_p), step, sub,
            stroke, int(self.lockstep),
        )  # fmt: skip
        if code != 0:
            raise EhatrackError(
                so.eha_hil_error(self._buf).decode(errors="replace") or f"cannot serve on {host}:{port}"
            )
        if so.eha_hil_configure(self._buf, float(owner_timeout), int(priority), float(safe_command)) != 0 or (
            so.eha_hil_set_key(self._buf, bytes(key), len(key)) != 0
        ):
            so.eha_hil_close(self._buf)
            raise EhatrackError(so.eha_hil_error(self._buf).decode(errors="replace"))
        self.owner_timeout, self.safe_command, self.keyed = float(owner_timeout), float(safe_command), bool(key)
        self.host, self.port = host, int(so.eha_hil_port(self._buf))
        self._thread: threading.Thread | None = None
        self._closed = False
        self.error = ""

    @property
    def stats(self) -> dict:
        """Counters: requests, malformed, refused, duplicates, resets, sessions, samples, substeps,
        overruns, forged, unauthenticated, bad_seq, owner_timeouts, safe_acks; lateness_max_us and
        last_timeout_s (the plant's time of the last owner timeout)."""
        s = self._so.eha_hil_stats(self._buf).contents
        return {field[0]: getattr(s, field[0]) for field in rtlib.HilStats._fields_}

    @property
    def sched(self) -> str:
        """What the serving thread obtained, in words (valid once it has served): SCHED_FIFO or
        not, and whether it held the CPU-latency request (/dev/cpu_dma_latency at 0 us)."""
        s = self._so.eha_hil_sched(self._buf).contents
        fifo = f"SCHED_FIFO {s.priority}" if s.fifo else "normal scheduling"
        lat = "held" if s.cpu_latency else "could not hold (not root?)"
        note = s.note.decode(errors="replace")
        return f"{fifo}, {lat} the CPU-latency request" + (f" ({note})" if note else "")

    @property
    def samples(self) -> int:
        """The plant's present sample index."""
        return int(self._so.eha_hil_sample(self._buf))

    @property
    def command(self) -> float:
        """The command the valve holds, V (the last one received, or the safe command after a session)."""
        return float(self._so.eha_hil_command(self._buf))

    def start(self) -> PlantServer:
        """Serve on a background thread."""

        def body():
            if self._so.eha_hil_serve(self._buf) != 0:
                self.error = self._so.eha_hil_error(self._buf).decode(errors="replace")

        self._thread = threading.Thread(target=body, name="ehatrack-hil", daemon=True)
        self._thread.start()
        return self

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the server thread to end (True) or the timeout (False)."""
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def request_stop(self) -> None:
        """Ask the server to stop (safe from a signal handler)."""
        self._so.eha_hil_request_stop(self._buf)

    def stop(self) -> None:
        """Stop serving and close the socket."""
        self.request_stop()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if not self._closed:
            self._closed = True
            self._so.eha_hil_close(self._buf)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
