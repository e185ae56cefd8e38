"""A hardware-in-the-loop plant server on UDP: a runtime plant behind a socket.

Protocol (:data:`ehatrack.realtime.loop.PACKET`): the controller sends
``(k, u(k))``; the server holds ``u`` over one sample of its plant and answers
``(k, y(k+1))``.  ``(RESET_SEQ, y0)`` puts the plant at rest at ``y0`` and
answers the first reading.  The server steps only when asked, so the
controller's clock paces the simulated bench.  Listens on loopback by default.
"""

from __future__ import annotations

import socket
import threading

from ehatrack.errors import EhatrackError
from ehatrack.realtime.loop import PACKET, RESET_SEQ

__all__ = ["PlantServer"]


class PlantServer:
    """Serve one runtime plant on UDP.

    Parameters
    ----------
    plant : ehatrack.runtime.binding.Plant
        The plant (twin or linear).
    host : str
        Address to bind (loopback by default).
    port : int
        UDP port; 0 picks a free one (see :attr:`port`).
    """

    def __init__(self, plant, host: str = "127.0.0.1", port: int = 0):
        self.plant = plant
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, int(port)))
        except OSError as exc:
            self.sock.close()
            raise EhatrackError(f"cannot listen on {host}:{port}: {exc}") from None
        self.sock.settimeout(0.2)
        self.host, self.port = self.sock.getsockname()
        self.samples = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def handle(self, data: bytes) -> bytes | None:
        """Answer one request (None for a malformed packet)."""
        if len(data) != PACKET.size:
            return None
        seq, value = PACKET.unpack(data)
        if seq == RESET_SEQ:
            self.plant.reset(value)
            self.samples = 0
        else:
            self.plant.step(value)
            self.samples += 1
        return PACKET.pack(seq, self.plant.measure())

    def serve_forever(self, max_requests: int | None = None) -> None:
        """Answer requests until :meth:`stop` (or ``max_requests`` answered)."""
        answered = 0
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(64)
            except TimeoutError:
                continue
            except OSError:
                break
            reply = self.handle(data)
            if reply is not None:
                self.sock.sendto(reply, addr)
                answered += 1
                if max_requests is not None and answered >= max_requests:
                    break

    def start(self) -> PlantServer:
        """Serve in a background thread."""
        self._thread = threading.Thread(target=self.serve_forever, daemon=True)
        self._thread.start()
        return self

    def request_stop(self) -> None:
        """Ask :meth:`serve_forever` to return (safe from a signal handler)."""
        self._stop.set()

    def stop(self) -> None:
        """Stop serving and close the socket."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.sock.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
