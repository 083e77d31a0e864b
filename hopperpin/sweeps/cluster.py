"""Reaching a Dask scheduler: what answers at an address, asked before a client is made.

Dask's client, given an address where no scheduler listens, can wait for ever (a
server that accepts the connection and never answers, such as the dashboard's
HTTP port) or report nonsense (another server's first bytes read as the length
of a message: "Unable to allocate 3.07 EiB"), and it reports a refused port as
a time-out. :func:`check_scheduler` asks first, within a time limit, and says
in one line what it found:

* the connection was refused (nothing listens at that port);
* no connection within the time limit (a wrong host, or a firewall);
* a server answered, but not as a Dask scheduler (another server, or a Dask
  worker);
* the host name is unknown.

Only then does the sweep open its client.
"""

from __future__ import annotations

import asyncio
import socket
import threading
import time
from typing import Any

from hopperpin.exceptions import ParameterError

__all__ = ["DEFAULT_PORT", "check_scheduler"]

#: A Dask scheduler's port when the address gives none.
DEFAULT_PORT = 8786


def _refuse(address: str, reason: str) -> ParameterError:
    return ParameterError(
        f"scheduler = {address!r}: {reason}", field="scheduler", value=address, reason=reason
    )


def check_scheduler(address: str, timeout: float) -> None:
    """Return if a Dask scheduler answers at ``address`` within ``timeout`` seconds.

    Raises:
        ParameterError: It does not, with the reason (``field`` is ``"scheduler"``).
    """
    from distributed.comm import parse_address, parse_host_port

    start = time.monotonic()
    try:
        scheme, location = parse_address(address)
    except ValueError as exc:
        raise _refuse(address, " ".join(str(exc).split())) from None
    if scheme in ("tcp", "tls", "ws", "wss"):
        try:
            host, port = parse_host_port(location, default_port=DEFAULT_PORT)
        except ValueError as exc:
            raise _refuse(address, " ".join(str(exc).split())) from None
        _check_port(address, host, int(port), timeout)
    left = max(0.5, timeout - (time.monotonic() - start))
    reply = _identity(address, left)
    kind = str(reply.get("type", "")) if isinstance(reply, dict) else ""
    if "Scheduler" in kind:
        return
    if kind in ("Worker", "Nanny"):
        raise _refuse(
            address,
            f"a Dask {kind.lower()} answers there, not the scheduler: give the scheduler's address",
        )
    raise _refuse(
        address,
        "does not answer as a Dask scheduler (another server listens there; a scheduler's "
        f"port is {DEFAULT_PORT} by default, its dashboard's 8787)",
    )


def _check_port(address: str, host: str, port: int, timeout: float) -> None:
    """Refuse an address whose TCP port cannot be connected to, saying how it failed."""
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return
    except socket.gaierror:
        reason = f"unknown host {host!r}"
    except ConnectionRefusedError:
        reason = (
            f"connection refused: nothing listens at port {port} of {host} "
            "(is the scheduler started?)"
        )
    except TimeoutError:
        reason = f"timed out: no connection within {timeout:g} s (a wrong host, or a firewall?)"
    except OSError as exc:
        reason = f"cannot connect: {exc.strerror or ' '.join(str(exc).split())}"
    raise _refuse(address, reason)


def _identity(address: str, timeout: float) -> Any:
    """What the server at ``address`` says it is, asked in Dask's protocol; ``None`` when
    it gives no such answer within ``timeout`` seconds.

    Asked in a thread of its own, with its own event loop (the caller's thread may run
    one, as a notebook's does), which is left behind if even the time limits inside fail.
    """
    answer: list[Any] = []

    async def ask() -> Any:
        from distributed.comm import connect

        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    def run() -> None:
        try:
            answer.append(asyncio.run(asyncio.wait_for(ask(), timeout)))
        except BaseException:  # whatever went wrong (MemoryError too), it is no answer
            answer.append(None)

    thread = threading.Thread(target=run, name="hopperpin-scheduler-check", daemon=True)
    thread.start()
    thread.join(timeout + 2.0)
    return answer[0] if answer else None
