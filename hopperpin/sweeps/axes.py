"""The swept fields of a sweep spec (:mod:`hopperpin.sweeps.spec`): what a field of its
``[grid]``, ``[list]`` or ``[random]`` table becomes, an :class:`Axis` of values, with the
checks of each kind (a range's keys, a list's lengths, random bounds and their seed), and
the runs the axes lay out.

Each problem is a :class:`~hopperpin.exceptions.ConfigError` in the words of the spec's
reader, naming the spec file, the field and the value.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hopperpin.exceptions import (
    ConfigError,
    counted,
    did_you_mean,
    format_name,
    format_value,
    type_name,
)
from hopperpin.params import INT_MAX
from hopperpin.run.scenarios import RunConfig

__all__ = ["MAX_RUNS", "SCALES", "Axis"]

#: How a range or a random field is spaced.
SCALES: tuple[str, ...] = ("linear", "log")
#: The most runs a spec may make (each takes a RunConfig in memory before any runs).
MAX_RUNS = 100_000

_RANGE_KEYS = ("start", "stop", "num", "scale")
_RANDOM_KEYS = ("low", "high", "scale")


@dataclass(frozen=True)
class Axis:
    """One swept field.

    Attributes:
        field: Its dotted name.
        values: Its values, one per grid point (``grid``), per run (``list``,
            ``random``).
        scale: ``"linear"`` or ``"log"`` for a range or random samples, ``"list"``
            for values given one by one.
        low, high: The bounds of random samples (``None`` otherwise).
    """

    field: str
    values: tuple[Any, ...]
    scale: str = "list"
    low: float | None = None
    high: float | None = None


# --------------------------------------------------------------------------- errors
def _error(
    source: str, where: str | None, value: Any, reason: str, *, limit: int = 50
) -> ConfigError:
    """``<file>: <where> = <value>: <reason>`` (or ``<file>: <reason>``), as config.py says it;
    the value cut to ``limit`` characters."""
    if where is None:
        return ConfigError(f"{source}: {reason}", path=source, reason=reason)
    message = f"{source}: {format_name(where, 60)} = {format_value(value, limit)}: {reason}"
    field = where.rpartition("] ")[2]
    return ConfigError(message, path=source, field=field, value=value, reason=reason)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_finite(value: Any) -> bool:
    """A number (not a boolean) that is a finite float (an integer of 400 digits is not)."""
    try:
        return _is_number(value) and math.isfinite(value)
    except OverflowError:
        return False


def _is_count(value: Any, lowest: int) -> bool:
    """An integer (not a boolean) from ``lowest`` to a 64-bit integer's largest."""
    return isinstance(value, int) and not isinstance(value, bool) and lowest <= value <= INT_MAX


# --------------------------------------------------------------------------- the kinds
def _check_count(source: str, count: int, what: str) -> None:
    if count > MAX_RUNS:
        raise _error(
            source,
            None,
            None,
            f"{what} {count:,} runs, more than the {MAX_RUNS:,} a sweep may make",
        )


def _scalar_values(source: str, where: str, values: list[Any]) -> tuple[Any, ...]:
    if not values:
        raise _error(source, where, values, "must hold at least one value")
    for v in values:
        if isinstance(v, (Mapping, list)):
            raise _error(
                source,
                where,
                values,
                f"each value must be a number, a boolean or a string, not {type_name(v)}",
            )
    return tuple(values)


def _grid_axis(source: str, field: str, value: Any) -> Axis:
    where = f"[grid] {field}"
    if isinstance(value, list):
        return Axis(field, _scalar_values(source, where, value))
    if not isinstance(value, Mapping):
        raise _error(
            source,
            where,
            value,
            "must be a list of values or a range { start, stop, num }; a value every run "
            "takes belongs in [set]",
        )
    for key in value:
        if key not in _RANGE_KEYS:
            raise _error(
                source,
                f"{where}.{key}",
                value[key],
                "unknown key of a range" + did_you_mean(str(key), _RANGE_KEYS, what="keys"),
            )
    for key in ("start", "stop", "num"):
        if key not in value:
            raise _error(
                source, where, value, f"a range needs start, stop and num; {key} is missing"
            )
    start, stop, num = value["start"], value["stop"], value["num"]
    scale = value.get("scale", "linear")
    for key, x in (("start", start), ("stop", stop)):
        if not _is_finite(x):
            raise _error(source, f"{where}.{key}", x, "must be a finite number")
    if not _is_count(num, 1):
        raise _error(source, f"{where}.num", num, "must be an integer >= 1")
    _check_count(source, num, f"{where}.num asks for")
    if scale not in SCALES:
        raise _error(source, f"{where}.scale", scale, "must be one of " + ", ".join(SCALES))
    if scale == "log":
        if start <= 0 or stop <= 0:
            raise _error(source, where, value, "a log range needs start > 0 and stop > 0")
        points = np.geomspace(float(start), float(stop), num)
    else:
        points = np.linspace(float(start), float(stop), num)
    return Axis(field, tuple(float(x) for x in points), scale)


def _list_axis(source: str, field: str, value: Any) -> Axis:
    where = f"[list] {field}"
    if not isinstance(value, list):
        raise _error(
            source,
            where,
            value,
            "must be a list of values, one per run; a value every run takes belongs in [set]",
        )
    return Axis(field, _scalar_values(source, where, value))


def _random_bounds(
    source: str, field: str, value: Any, base: RunConfig
) -> tuple[str, float, float, str]:
    where = f"[random] {field}"
    if not isinstance(value, Mapping):
        raise _error(
            source, where, value, 'must be a table { low, high } (scale = "log" for log-uniform)'
        )
    for key in value:
        if key not in _RANDOM_KEYS:
            raise _error(
                source,
                f"{where}.{key}",
                value[key],
                "unknown key of a random field" + did_you_mean(str(key), _RANDOM_KEYS, what="keys"),
            )
    for key in ("low", "high"):
        if key not in value:
            raise _error(
                source, where, value, f"random samples need low and high; {key} is missing"
            )
        x = value[key]
        if not _is_finite(x):
            raise _error(source, f"{where}.{key}", x, "must be a finite number")
    low, high = float(value["low"]), float(value["high"])
    scale = value.get("scale", "linear")
    if scale not in SCALES:
        raise _error(source, f"{where}.scale", scale, "must be one of " + ", ".join(SCALES))
    if not low < high:
        raise _error(source, f"{where}.high", value["high"], f"must be > low = {value['low']!r}")
    if scale == "log" and low <= 0:
        raise _error(source, f"{where}.low", value["low"], "log-uniform samples need low > 0")
    # The field's own checks on both bounds; a field with a range then takes every sample.
    for x in (low, high):
        base.with_overrides({field: x}, source=source)
    return field, low, high, scale


def _random_axes(
    bounds: list[tuple[str, float, float, str]], samples: int, seed: int
) -> tuple[Axis, ...]:
    """The samples: a (samples, fields) block of uniform numbers from the seed, mapped onto
    each field's bounds, linearly or log-uniformly (kept inside the bounds)."""
    u = np.random.default_rng(seed).random((samples, len(bounds)))
    axes = []
    for j, (field, low, high, scale) in enumerate(bounds):
        if scale == "log":
            x = np.exp(math.log(low) + u[:, j] * (math.log(high) - math.log(low)))
        else:
            x = low + u[:, j] * (high - low)
        x = np.clip(x, low, high)
        axes.append(Axis(field, tuple(float(v) for v in x), scale, low, high))
    return tuple(axes)


def _product(axes: tuple[Axis, ...]) -> itertools.product:
    return itertools.product(*(a.values for a in axes))


def _mode_axes(
    source: str,
    mode: str,
    swept: dict[str, Any],
    samples: Any,
    seed: int | None,
    base_cfg: RunConfig,
) -> tuple[tuple[Axis, ...], list[dict[str, Any]]]:
    """The axes of the ``swept`` fields of a ``mode`` table, and each run's values by field,
    in run order (``samples`` and ``seed``: those of a ``[random]`` table)."""
    if mode == "grid":
        axes = tuple(_grid_axis(source, f, v) for f, v in swept.items())
        count = math.prod(len(a.values) for a in axes)
        _check_count(source, count, "the grid has")
        runs = [dict(zip(swept, combo, strict=True)) for combo in _product(axes)]
    elif mode == "list":
        axes = tuple(_list_axis(source, f, v) for f, v in swept.items())
        first = axes[0]
        for axis in axes[1:]:
            if len(axis.values) != len(first.values):
                raise _error(
                    source,
                    f"[list] {axis.field}",
                    list(axis.values),
                    f"has {counted(len(axis.values), 'value')}, but {first.field} has "
                    f"{len(first.values)}: give every field one value per run",
                )
        _check_count(source, len(first.values), "the list has")
        runs = [{a.field: a.values[k] for a in axes} for k in range(len(first.values))]
    else:
        if seed is None:
            raise _error(
                source, None, None, "random samples need a seed: add seed = <an integer >= 0>"
            )
        if samples is None:
            raise _error(
                source, None, None, "[random] needs samples = N, the number of runs to draw"
            )
        if not _is_count(samples, 1):
            raise _error(source, "[random] samples", samples, "must be an integer >= 1")
        _check_count(source, samples, "[random] samples asks for")
        bounds = [_random_bounds(source, f, v, base_cfg) for f, v in swept.items()]
        axes = _random_axes(bounds, samples, seed)
        runs = [{a.field: a.values[k] for a in axes} for k in range(samples)]
    return axes, runs
