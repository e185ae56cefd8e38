"""The shared key of a HIL session (``--key FILE``) and when one is needed.

With a key, every protocol v3 datagram carries its HMAC-SHA-256 (``proto.h``),
so a peer that can read the traffic still cannot forge or alter a command.
Without one, the session's random token holds only against senders that cannot
read the traffic: fine on loopback, not on a shared network.
"""

from __future__ import annotations

import ipaddress
import os
import socket
import stat
from pathlib import Path

from ehatrack.errors import EhatrackError

__all__ = ["load_key", "is_loopback", "KEY_MIN", "KEY_MAX"]

#: Shortest key accepted, bytes (128 bits); longest (the C runtime's EHA_KEY_MAX).
KEY_MIN, KEY_MAX = 16, 256


def load_key(path) -> bytes:
    """The key in ``path``: its bytes, without one trailing newline (``KEY_MIN``..``KEY_MAX`` bytes).

    Only a regular file is read (a FIFO or a device would block or never end),
    and at most ``KEY_MAX + 2`` bytes of it.
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except OSError as exc:
        raise EhatrackError(f"--key {path}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise EhatrackError(f"--key {path}: not a regular file")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))  # never blocks on a swapped-in FIFO
        with os.fdopen(fd, "rb") as f:
            data = f.read(KEY_MAX + 2)
    except OSError as exc:
        raise EhatrackError(f"--key {path}: {exc.strerror or exc}") from None
    if data.endswith(b"\n"):
        data = data[:-1]
        if data.endswith(b"\r"):
            data = data[:-1]
    if not KEY_MIN <= len(data) <= KEY_MAX:
        raise EhatrackError(
            f"--key {path}: a key of {len(data)} bytes; give {KEY_MIN} to {KEY_MAX} random bytes "
            "(e.g. `head -c 32 /dev/urandom | base64 > hil.key`)"
        )
    return data


def is_loopback(host: str) -> bool:
    """True when ``host`` names this machine only (127.0.0.0/8, ::1, or a name resolving there)."""
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(host, None, socket.AF_INET)
    except OSError:
        return False
    return bool(infos) and all(ipaddress.ip_address(i[4][0]).is_loopback for i in infos)
