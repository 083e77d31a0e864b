"""How much memory a request would take, and how much there is: checked before allocating.

A size that comes from a user's numbers (a duration over a step, a frame
rate) can ask for more memory than the machine has; numpy then fails deep
inside with a traceback. :func:`check_fits` refuses such a request first, with
a :class:`~hopperpin.exceptions.ParameterError` that names the field and the
size it would need.
"""

from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path
from typing import Any

from hopperpin.exceptions import ParameterError, format_value


def available_memory() -> int | None:
    """Bytes of memory this process can still take, or ``None`` if it cannot be told.

    The smaller of the system's available memory (``MemAvailable`` of
    ``/proc/meminfo``, else the physical memory) and what a cgroup limit
    leaves (``memory.max - memory.current``).
    """
    found: list[int] = []
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                found.append(int(line.split()[1]) * 1024)
                break
    except (OSError, ValueError, IndexError):
        pass
    if not found:
        with contextlib.suppress(ValueError, OSError, AttributeError):
            found.append(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        used = Path("/sys/fs/cgroup/memory.current").read_text().strip()
        if limit != "max":
            found.append(max(0, int(limit) - int(used)))
    except (OSError, ValueError):
        pass
    return min(found) if found else None


def format_bytes(n: float) -> str:
    """``n`` bytes as ``12 kB``, ``3.4 GB``, ... (powers of 1000)."""
    if not math.isfinite(n):
        return "unboundedly many bytes"
    for unit in ("bytes", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.3g} {unit}"
        n /= 1000
    raise AssertionError("unreachable")  # pragma: no cover


def check_fits(nbytes: float, *, field: str, value: Any, what: str) -> None:
    """Refuse a request of ``nbytes`` bytes that does not fit in the memory available.

    Args:
        nbytes: What the request would take (may be ``inf``).
        field: The field or option whose value asks for it (``--fps``, ``sim.duration``).
        value: That value.
        what: What would be allocated, for the message (``"20000001 frames"``).

    Raises:
        ParameterError: ``field = value: <what> would need about <size> of memory,
            more than the <size> available``, with ``field`` and ``value`` set.
    """
    free = available_memory()
    if math.isfinite(nbytes) and (free is None or nbytes <= free):
        return
    have = "" if free is None else f", more than the {format_bytes(free)} available"
    reason = f"{what} would need about {format_bytes(nbytes)} of memory{have}"
    raise ParameterError(
        f"{field} = {format_value(value)}: {reason}", field=field, value=value, reason=reason
    )
