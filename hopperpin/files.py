"""Writing files safely: atomic replacement, and JSON for numpy values.

Every file hopperpin writes (results, CSV, figures, the HTML replay, the
summary) goes through :func:`atomic_write`, so an interrupted or failed write
never leaves a half-written file. :func:`json_default` lets numpy scalars and
arrays and paths into :func:`json.dumps`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np


@contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "wb") -> Iterator[Any]:
    """Open a temporary file beside ``path``; rename it over ``path`` only on success.

    A failed or interrupted write (any exception inside the ``with`` block)
    leaves no partial file and no temporary file behind, and an existing
    ``path`` untouched. The new file gets the permissions a plain ``open``
    would give it (``0o666`` less the umask; an existing file's own mode).
    Text modes write UTF-8 with no newline translation.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        text = {} if "b" in mode else {"newline": "", "encoding": "utf-8"}
        with os.fdopen(fd, mode, **text) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, _new_file_mode(target))
        os.replace(tmp, target)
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
