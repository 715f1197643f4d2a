"""What a path is before the package opens it, and the lock that marks a file being written.

Every file the package reads or writes is looked at first (``os.stat`` never blocks): a FIFO, a
socket or a device is refused with one line, because opening a FIFO blocks until its other end
opens and a device such as ``/dev/zero`` never ends (only ``/dev/null`` is taken as an output,
where one makes sense). Configuration files (layouts, parameter files) are read with a size
bound, :data:`MAX_CONFIG_BYTES`, before they are parsed.

A file being written (a bag) is held with an exclusive advisory ``flock`` by its writer for as
long as it writes (:func:`hold`); anything that would replace or truncate it asks
:func:`writer_of` first and refuses with the holder's pid. No lock or side file is created: the
lock is on the file itself.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path
from typing import BinaryIO

from .model.errors import SuperhelixError

__all__ = ["MAX_CONFIG_BYTES", "special_kind", "is_null_device", "refuse_special",
           "read_config_text", "open_regular", "hold", "writer_of", "writer_name"]

#: The largest configuration file read (a layout of 64 swimmers is a few kB).
MAX_CONFIG_BYTES = 1 << 20


def special_kind(path: str | os.PathLike) -> str | None:
    """'a FIFO (named pipe)', 'a socket', 'a device' for such a path (followed through links),
    None for a regular file, a directory or a path that does not exist."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return None
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return None


def is_null_device(path: str | os.PathLike) -> bool:
    """Whether ``path`` is ``/dev/null`` (through any link)."""
    try:
        return os.path.samefile(path, os.devnull)
    except (OSError, ValueError):
        return False


def refuse_special(path: str | os.PathLike, what: str, output: bool = False) -> None:
    """Raise SuperhelixError for a FIFO, socket or device at ``path`` (``what`` names the
    option, e.g. ``--config``); as an ``output``, ``/dev/null`` is accepted."""
    kind = special_kind(path)
    if kind is None or (output and is_null_device(path)):
        return
    allowed = "a regular file or /dev/null" if output else "a regular file"
    raise SuperhelixError(f"{what} {path} is {kind}: allowed {allowed} (a pipe would block "
                          "and a device would not end)")


def read_config_text(path: str | os.PathLike, what: str,
                     limit: int = MAX_CONFIG_BYTES) -> str:
    """The UTF-8 text of a configuration file of at most ``limit`` bytes; SuperhelixError for
    anything else (a FIFO, a device, a file too large, unreadable or not UTF-8), in one line.
    The file is opened non-blocking, so a FIFO put in its place after the check cannot block."""
    refuse_special(path, what)
    with open_regular(path, what) as f:
        try:
            size = os.fstat(f.fileno()).st_size
            if size > limit:
                raise SuperhelixError(f"{what} {path} is {size} bytes: allowed at most {limit} "
                                      "bytes")
            data = f.read(limit + 1)
        except OSError as err:
            raise SuperhelixError(f"cannot read {what} {path}: {err.strerror or err}") from None
    if len(data) > limit:
        raise SuperhelixError(f"{what} {path} is more than {limit} bytes: allowed at most "
                              f"{limit} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise SuperhelixError(f"{what} {path} is not UTF-8 text ({err.reason} at byte "
                              f"{err.start})") from None


def open_regular(path: str | os.PathLike, what: str = "bag") -> BinaryIO:
    """``path`` opened for binary reading, refused (SuperhelixError, one line) unless it is a
    regular file when opened: the open itself is non-blocking, so a FIFO put in the place of
    a file after it was looked at cannot block the reader."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise SuperhelixError(f"cannot read {what} {path}: {err.strerror or err}") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise SuperhelixError(f"{what} {path} is not a regular file (now): allowed a regular "
                              "file")
    os.set_blocking(fd, True)
    return os.fdopen(fd, "rb")


def hold(fd: int) -> bool:
    """Take the exclusive advisory lock of the file open as ``fd`` for its writer (released
    when the file is closed); False where the file cannot be locked (not POSIX, or another
    holder). The lock says "being written" to :func:`writer_of`; it stops nobody else."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True


def writer_of(path: str | os.PathLike) -> int | None:
    """The pid of the process holding :func:`hold`'s lock on ``path`` (0 where it cannot be
    told which), or None when no writer holds it (or the file cannot be opened)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None
    if special_kind(path) is not None:
        return None
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError as err:
            if err.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                return None
            return _lock_holder(os.fstat(fd))
        return None  # taken and released with the close: nobody writes it
    finally:
        os.close(fd)


def writer_name(pid: int) -> str:
    """How a message names the writer :func:`writer_of` found: ``pid N``, or ``another
    process`` where its pid could not be read."""
    return f"pid {pid}" if pid else "another process"


def _lock_holder(info: os.stat_result) -> int:
    """The pid holding a FLOCK write lock on the file of ``info``, from ``/proc/locks``
    (Linux); 0 where it cannot be read."""
    dev = f"{os.major(info.st_dev):02x}:{os.minor(info.st_dev):02x}:{info.st_ino}"
    try:
        lines = Path("/proc/locks").read_text().splitlines()
    except OSError:
        return 0
    for line in lines:
        fields = line.split()
        # "1: FLOCK  ADVISORY  WRITE 12345 08:01:1234567 0 EOF" (a blocked waiter has "->")
        if "->" in fields or len(fields) < 6:
            continue
        if fields[1] == "FLOCK" and fields[3] == "WRITE" and fields[5] == dev:
            try:
                return int(fields[4])
            except ValueError:
                return 0
    return 0
