"""The shared key of a HIL session (``--key FILE``) and when one is needed.

With a key, every protocol v3 datagram carries its HMAC-SHA-256 (``proto.h``),
so a peer that can read the traffic still cannot forge or alter a command.
Without one, the session's random token holds only against senders that cannot
read the traffic: fine on loopback, not on a shared network.

The rules are the C library's (``eha_key_read`` and ``eha_io_udp_loopback``,
``csrc/include/eha/rt/auth.h`` and ``io_udp.h``), so that ``ehatrack hil``,
``ehatrack run`` and the standalone ``eharun --key`` read a key file alike.
"""

from __future__ import annotations

import ctypes
import os

from ehatrack.errors import EhatrackError

__all__ = ["load_key", "is_loopback"]

#: Room for the key read (at least the library's EHA_KEY_MAX) and for its messages.
_KEY_BUF, _ERR_BUF = 1024, 2048


def load_key(path, warn=None) -> bytes:
    """The key in ``path``: its bytes without one trailing newline (``eha_key_read``'s rules).

    Only a regular file is read (a FIFO or a device would block or never end),
    and at most a few bytes beyond the longest key; 16 to 256 bytes.

    Parameters
    ----------
    path : str or Path
        The key file.
    warn : callable, optional
        Called with a one-line warning when other users may read the file.

    Raises
    ------
    EhatrackError
        ``"--key: PATH: is a named pipe (FIFO), not a key file"``, ``"--key: no
        such key file: PATH"``, ``"--key: PATH: a key of 6 bytes; give 16 to 256
        ..."`` and the like.
    """
    from ehatrack.realtime import rtlib

    key = ctypes.create_string_buffer(_KEY_BUF)
    err = ctypes.create_string_buffer(_ERR_BUF)
    n = ctypes.c_size_t(0)
    rc = rtlib.lib().eha_key_read(os.fsencode(path), key, ctypes.byref(n), err, len(err))
    msg = err.value.decode(errors="replace")
    if rc < 0:
        raise EhatrackError(f"--key: {msg}")
    if rc > 0 and warn is not None:
        warn(f"--key: {msg}")
    data = key.raw[: n.value]
    ctypes.memset(key, 0, len(key))
    return data


def is_loopback(host: str) -> bool:
    """True when ``host`` names this machine only (every IPv4 address it resolves to in 127.0.0.0/8)."""
    from ehatrack.realtime import rtlib

    return bool(rtlib.lib().eha_io_udp_loopback(str(host).encode()))
