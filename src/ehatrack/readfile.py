"""Reading a file a user names: only regular files, and never more than a cap.

Every loader (specs, configs, campaigns, rig files, twin parameters, model
files, data files, references) opens what it reads through this module, so a
path that names a FIFO, a device (``/dev/zero``, ``/dev/urandom``, a tty) or a
socket is refused at once with one line saying what the path is, instead of
blocking on an open with no writer or reading without end; and the size cap
is enforced while reading, since ``stat`` says 0 bytes for most special files
and a file can grow after it was checked.

The path is checked with ``stat`` before it is opened (opening some devices
has effects of its own), then opened with ``O_NONBLOCK | O_NOCTTY`` (a FIFO
swapped in between cannot block the open) and checked again on the open
descriptor, which is what is read.
"""

from __future__ import annotations

import io
import os
import stat
from pathlib import Path
from typing import BinaryIO, TextIO

from ehatrack.errors import EhatrackError

__all__ = ["regular_file", "read_bytes", "read_text", "open_binary", "open_text", "MAX_DATA_BYTES"]

#: Largest data file (CSV, .mat) read, bytes: 10 million samples of a few columns fit well within it.
MAX_DATA_BYTES = 1 << 30

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a named pipe (FIFO)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)
_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)


def _not_regular(path: Path, mode: int, what: str) -> EhatrackError:
    kind = next((name for test, name in _KINDS if test(mode)), "a special file")
    return EhatrackError(f"{path}: is {kind}, not a {what} file")


def _cannot(path: Path, what: str, exc: OSError) -> EhatrackError:
    import errno

    if exc.errno in (errno.ENOENT, errno.ENOTDIR):
        return EhatrackError(f"no such {what} file: {path}")
    return EhatrackError(f"cannot read the {what} file {path}: {exc.strerror or exc}")


def regular_file(path, what: str) -> Path:
    """``path`` if it names an existing regular file (symbolic links followed), else one-line EhatrackError.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What the file should be, for messages ("spec", "rig", "data", ...).
    """
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        raise _cannot(path, what, exc) from None
    except ValueError:  # a NUL byte in the name
        raise EhatrackError(f"no such {what} file: {path!r}") from None
    if not stat.S_ISREG(mode):
        raise _not_regular(path, mode, what)
    return path


class _CappedReader(io.RawIOBase):
    """A raw reader over a descriptor that refuses to deliver more than ``cap`` bytes."""

    def __init__(self, fd: int, path: Path, what: str, cap: int):
        self._fd, self._path, self._what, self._cap, self._n = fd, path, what, cap, 0

    def readable(self) -> bool:
        return True

    def readinto(self, buf) -> int:
        n = os.readv(self._fd, [buf])
        self._n += n
        if self._n > self._cap:
            raise EhatrackError(
                f"{self._path}: larger than {self._cap} bytes: too large for a {self._what} file (read stopped there)"
            )
        return n

    def close(self) -> None:
        if not self.closed:
            os.close(self._fd)
        super().close()


def open_binary(path, what: str, max_bytes: int) -> BinaryIO:
    """A binary stream of a regular file that raises EhatrackError once more than ``max_bytes`` are read.

    Parameters
    ----------
    path : str or Path
        The file (see :func:`regular_file` for what is refused).
    what : str
        What the file should be, for messages.
    max_bytes : int
        The cap, bytes.
    """
    path = regular_file(path, what)
    try:
        fd = os.open(path, _FLAGS)
    except OSError as exc:
        raise _cannot(path, what, exc) from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):  # replaced since the stat above
            raise _not_regular(path, mode, what)
    except BaseException:
        os.close(fd)
        raise
    return io.BufferedReader(_CappedReader(fd, path, what, max_bytes))


def open_text(path, what: str, max_bytes: int, encoding: str = "utf-8-sig", newline: str | None = "") -> TextIO:
    """A text stream of a regular file, capped like :func:`open_binary` (a byte-order mark dropped).

    Parameters
    ----------
    path, what, max_bytes
        As for :func:`open_binary`.
    encoding : str
        Text encoding (UTF-8; a byte-order mark is not part of the text).
    newline : str or None
        As for :func:`open` (``""`` for the csv module).
    """
    return io.TextIOWrapper(open_binary(path, what, max_bytes), encoding=encoding, newline=newline)


def read_bytes(path, what: str, max_bytes: int) -> bytes:
    """The whole content of a regular file of at most ``max_bytes`` bytes.

    Parameters
    ----------
    path, what, max_bytes
        As for :func:`open_binary`.

    Raises
    ------
    EhatrackError
        ``"no such <what> file: PATH"``, ``"PATH: is a named pipe (FIFO), not a
        <what> file"`` (a folder, a device, a socket likewise), ``"PATH: larger
        than N bytes ..."`` or ``"cannot read the <what> file PATH: <reason>"``.
    """
    with open_binary(path, what, max_bytes) as f:
        try:
            return f.read()
        except OSError as exc:
            raise _cannot(Path(path), what, exc) from None


def read_text(path, what: str, max_bytes: int) -> str:
    """The content of a regular UTF-8 text file (see :func:`read_bytes`; a byte-order mark is dropped).

    Parameters
    ----------
    path, what, max_bytes
        As for :func:`open_binary`.

    Raises
    ------
    EhatrackError
        As :func:`read_bytes`, and ``"PATH: not a UTF-8 text file (byte N is 0xXX)"``.
    """
    raw = read_bytes(path, what, max_bytes)
    try:
        return raw.decode("utf-8-sig")  # a byte-order mark from Windows editors is not part of the text
    except UnicodeDecodeError as exc:
        raise EhatrackError(
            f"{path}: not a UTF-8 text file (byte {exc.start} is 0x{raw[exc.start]:02x}); not a {what} file"
        ) from None
