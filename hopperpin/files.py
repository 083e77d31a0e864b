"""Reading and writing files safely: regular files only, atomic replacement, JSON.

Every file hopperpin writes (results, CSV, figures, the HTML replay, the
summary, the MJCF) goes through :func:`atomic_write`, so an interrupted or
failed write never leaves a half-written file, and never replaces anything
but a regular file: a folder, a FIFO, a device or a socket at the path is
refused before anything is written (so ``--out /dev/null`` cannot replace the
system's ``/dev/null``). Every file hopperpin reads by a path the user gave
(configurations, sweep specs, results) is opened by :func:`open_regular`,
which refuses the same kinds before reading (a FIFO with no writer would
block the reader for ever). The errors name the path the user gave, never a
temporary file. :func:`json_default` lets numpy scalars and arrays and paths
into :func:`json.dumps`.
"""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import stat
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

#: The longest file name most file systems take [bytes] (``NAME_MAX``).
NAME_MAX = 255
#: The most bytes of the target's name a temporary file's name keeps.
_TEMP_STEM_BYTES = 100


class NotRegularFileError(OSError):
    """A path names a FIFO, a device or a socket where a regular file belongs.

    ``filename`` is the path, ``strerror`` says what it is (``is a FIFO (named pipe),
    not a regular file``).
    """


def file_kind(mode: int) -> str:
    """What a file of this ``st_mode`` is, for a message: ``a folder``, ``a FIFO (named
    pipe)``, ``a character device``, ``a block device``, ``a socket``, ``a regular file``."""
    for test, name in (
        (stat.S_ISREG, "a regular file"),
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def _refusal(path: str | os.PathLike[str], mode: int) -> OSError:
    """The error for a path of ``st_mode`` that is not a regular file (IsADirectoryError for
    a folder, NotRegularFileError for the others), naming ``path``."""
    if stat.S_ISDIR(mode):
        return IsADirectoryError(errno.EISDIR, "is a folder, not a file", os.fspath(path))
    return NotRegularFileError(
        errno.EINVAL, f"is {file_kind(mode)}, not a regular file", os.fspath(path)
    )


def check_regular(path: str | os.PathLike[str]) -> bool:
    """Refuse ``path`` if it exists and is not a regular file (a symbolic link is followed).

    Returns:
        True if ``path`` is a regular file, False if nothing is there.

    Raises:
        IsADirectoryError: It is a folder.
        NotRegularFileError: It is a FIFO, a device or a socket.
    """
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return False
    except NotADirectoryError:  # a parent is a file: nothing can be at the path
        return False
    if not stat.S_ISREG(mode):
        raise _refusal(path, mode)
    return True


def open_regular(path: str | os.PathLike[str]) -> BinaryIO:
    """Open ``path`` for reading in binary, refusing anything but a regular file.

    The path is checked before it is opened, and the opened file again (opened
    without blocking, so that a FIFO swapped in meanwhile cannot hang the reader).

    Raises:
        FileNotFoundError: Nothing is at ``path``.
        IsADirectoryError, NotRegularFileError: As :func:`check_regular`.
        OSError: It cannot be read (``filename`` is ``path``).
    """
    if not check_regular(path):
        raise FileNotFoundError(errno.ENOENT, "no such file", os.fspath(path))
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    fd = os.open(path, flags)
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise _refusal(path, mode)
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_regular(path: str | os.PathLike[str]) -> bytes:
    """The bytes of a regular file (:func:`open_regular`'s refusals)."""
    with open_regular(path) as handle:
        return handle.read()


def _named(exc: OSError, path: str | os.PathLike[str]) -> OSError:
    """``exc`` (about a temporary file or a parent) as the same kind of error naming ``path``."""
    return type(exc)(exc.errno, exc.strerror or str(exc), os.fspath(path))


def _temp_prefix(target: Path) -> str:
    """``.<name>.``, the name cut to keep the temporary name within ``NAME_MAX`` bytes."""
    stem = target.name.encode("utf-8", "surrogateescape")[:_TEMP_STEM_BYTES]
    return "." + stem.decode("utf-8", "ignore") + "."


@contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "wb") -> Iterator[Any]:
    """Open a temporary file beside ``path``; rename it over ``path`` only on success.

    A failed or interrupted write (any exception inside the ``with`` block)
    leaves no partial file and no temporary file behind, and an existing
    ``path`` untouched. The new file gets the permissions a plain ``open``
    would give it (``0o666`` less the umask; an existing file's own mode).
    Text modes write UTF-8 with no newline translation. The temporary file
    is ``.<name>.XXXXXXXX.tmp`` in the same folder, its name cut so that it
    stays within 255 bytes however long ``path``'s name is.

    Raises:
        IsADirectoryError, NotRegularFileError: ``path`` is a folder, a FIFO, a device
            or a socket (:func:`check_regular`), before anything is written.
        OSError: The file cannot be written; ``filename`` is ``path`` (or the parent
            that is not a folder), never the temporary file.
    """
    target = Path(path)
    check_regular(target)
    if len(target.name.encode("utf-8", "surrogateescape")) > NAME_MAX:
        raise OSError(errno.ENAMETOOLONG, "file name too long", os.fspath(path))
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError as exc:  # a parent that is a file
        raise NotADirectoryError(errno.ENOTDIR, "not a folder", exc.filename) from exc
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=_temp_prefix(target), suffix=".tmp")
    except OSError as exc:
        raise _named(exc, path) from exc
    try:
        text = {} if "b" in mode else {"newline": "", "encoding": "utf-8"}
        with os.fdopen(fd, mode, **text) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        check_regular(target)  # not swapped for a folder, a device or a FIFO meanwhile
        try:
            os.chmod(tmp, _new_file_mode(target))
            os.replace(tmp, target)
        except OSError as exc:
            raise _named(exc, path) from exc
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _new_file_mode(target: Path) -> int:
    """Permission bits for a file written at ``target`` (mkstemp makes it 0o600)."""
    try:
        return target.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def json_default(obj: Any) -> Any:
    """Let numpy scalars and arrays, and paths, into JSON (``json.dumps(..., default=...)``)."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"meta holds {type(obj).__name__} {obj!r}, which is not JSON-able")


@contextlib.contextmanager
def sigint_deferred(
    second_stops: bool = False, notice: Callable[[], None] | None = None
) -> Iterator[None]:
    """Hold a Ctrl-C (SIGINT) until the block ends, then raise KeyboardInterrupt.

    With ``second_stops``, a second Ctrl-C while the block runs raises at once: for
    work worth finishing (a file being written) that the user may still cut short;
    ``notice`` is called at the first (to say so). Outside the main thread (where no
    signal arrives) the block just runs.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[Any] = []

    def hold(signum: int, frame: Any) -> None:
        received.append(signum)
        if second_stops and len(received) > 1:
            raise KeyboardInterrupt
        if notice is not None:
            notice()

    previous = signal.signal(signal.SIGINT, hold)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if received:
        raise KeyboardInterrupt
