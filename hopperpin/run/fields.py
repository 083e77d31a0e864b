"""The fields of a run by dotted name: the initial state, the pushes, the table of names.

Every field of a :class:`~hopperpin.run.scenarios.RunConfig` has a dotted name
(``sim.duration``, ``ground.profile.angle``, ``controller.desired_speed``,
``initial.q[1]``, ``pushes[0].force[0]``, ...). This module holds the table from the names
to the parameter objects (whose ``controller.*`` fields are those of
the selected controller kind's parameters), the element paths into array fields, the
reasons a name is not a field (with the closest one), and the two value types that are
not parameter dataclasses of :mod:`hopperpin.params`: :class:`InitialState` and the list
of :class:`~hopperpin.params.Push` (:func:`as_pushes`).
"""

from __future__ import annotations

import functools
import math
import numbers
import re
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from hopperpin.exceptions import (
    ConfigError,
    ParameterError,
    did_you_mean,
    format_name,
    format_value,
    type_name,
)
from hopperpin.params import (
    ControllerParams,
    FlightPlan,
    GroundParams,
    GroundProfile,
    Push,
    SimParams,
    validate_fields,
)
from hopperpin.robot.model import COORDINATE_NAMES

#: The paper's initial configuration (Section IV), as x, z, beta, theta1, theta2, theta3.
PAPER_INITIAL_Q: tuple[float, ...] = (0.0, 0.5, 0.0, math.pi / 6, -math.pi / 3, math.pi / 6)

_STATE_UNITS = {
    "q": "[m, m, rad, rad, rad, rad]",
    "v": "[m/s, m/s, rad/s, rad/s, rad/s, rad/s]",
}


@dataclass(frozen=True)
class InitialState:
    """Initial configuration and velocity (paper's order) [m, rad, m/s, rad/s]."""

    q: tuple[float, ...] = PAPER_INITIAL_Q
    v: tuple[float, ...] = (0.0,) * 6

    def __post_init__(self) -> None:
        for name in ("q", "v"):
            object.__setattr__(self, name, self._vector(name, getattr(self, name)))

    def _vector(self, name: str, value: Any) -> tuple[float, ...]:
        shape = (
            f"must be an array of 6 numbers ({', '.join(COORDINATE_NAMES)}) {_STATE_UNITS[name]}"
        )

        def fail(reason: str) -> ParameterError:
            return ParameterError(
                f"InitialState.{name} = {format_value(value)}: {reason}",
                field=name,
                value=value,
                reason=reason,
            )

        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not isinstance(value, (list, tuple)):
            raise fail(f"{shape}, not {type_name(value)}")
        if len(value) != 6:
            raise fail(f"{shape}, not {len(value)} values")
        out = []
        for i, x in enumerate(value):
            if isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Real):
                raise fail(f"element {i} ({COORDINATE_NAMES[i]}) is {type_name(x)}, not a number")
            try:
                xf = float(x)
            except OverflowError:
                xf = math.inf
            if not math.isfinite(xf):
                raise fail(f"element {i} ({COORDINATE_NAMES[i]}) is not finite")
            out.append(xf)
        return tuple(out)


#: Dotted field name -> (group attribute or None, field attribute).
_FIELDS: dict[str, tuple[str | None, str]] = {
    "name": (None, "name"),
    "controller_kind": (None, "controller_kind"),
    "model.path": (None, "model_path"),
}
#: The groups of fields in order; ``controller`` stands for the selected kind's parameters.
_GROUPS: tuple[tuple[str, type | None], ...] = (
    ("ground", GroundParams),
    ("ground.profile", GroundProfile),
    ("controller", None),
    ("flight_plan", FlightPlan),
    ("sim", SimParams),
    ("initial", InitialState),
)


@functools.lru_cache(maxsize=64)
def _field_table(controller_params: type) -> dict[str, tuple[str | None, str]]:
    """Dotted field name -> (group attribute or None, field attribute), with the
    ``controller.*`` fields of the given parameters class."""
    table = dict(_FIELDS)
    for group, cls in _GROUPS:
        for f in fields(controller_params if cls is None else cls):
            if f.name != "profile":  # ground.profile is a group of its own
                table[f"{group}.{f.name}"] = (group, f.name)
    table["pushes"] = (None, "pushes")
    return table


def _replaced(params: Any, changes: Mapping[str, Any]) -> Any:
    """``dataclasses.replace(params, **changes)``, its fields then checked as every
    parameter object's are (a user's dataclass need not check itself)."""
    new = replace(params, **changes)
    validate_fields(new)
    return new


#: An element path after an array field's name: ``[0].force[1]``.
_ELEMENT_PATH = re.compile(r"(?:\[\d+\]|\.[A-Za-z_]\w*)+")
_ELEMENT_TOKEN = re.compile(r"\[(\d+)\]|\.([A-Za-z_]\w*)")


def _group(cfg: Any, group: str) -> Any:
    """The parameter object of a group: ``"ground.profile"`` is ``cfg.ground.profile``."""
    obj: Any = cfg
    for part in group.split("."):
        obj = getattr(obj, part)
    return obj


def _indexed(
    name: str, table: Mapping[str, tuple[str | None, str]] | None = None
) -> tuple[str, list[int | str]]:
    """An element's name split into its array field and its path (indices, field names)."""
    table = _field_table(ControllerParams) if table is None else table
    base, bracket, rest = name.partition("[")
    path = bracket + rest
    if base not in table or not _ELEMENT_PATH.fullmatch(path):
        reason = (
            _unknown_field(base, table)
            if base not in table
            else "an element is named by its indices, from 0, e.g. pushes[0].force[1]"
        )
        raise ParameterError(f"{name}: {reason}", field=name, value=name, reason=reason)
    tokens: list[int | str] = [int(i) if i else attr for i, attr in _ELEMENT_TOKEN.findall(path)]
    return base, tokens


def array_field(name: str) -> str:
    """The array field an element's name indexes: ``pushes[0].force[1]`` -> ``pushes``.

    Raises:
        ParameterError: Not an element of a known field.
    """
    return _indexed(name)[0]


def _step(value: Any, token: int | str, name: str) -> Any:
    """``value[token]`` (an index) or ``value.token`` (a field), or a ParameterError."""
    if isinstance(token, int):
        if not isinstance(value, (tuple, list)):
            reason = f"{type_name(value)} has no elements to index"
        elif token >= len(value):
            reason = f"index {token} is out of range: there are {len(value)} (from 0)"
        else:
            return value[token]
    else:
        if hasattr(value, "__dataclass_fields__") and token in value.__dataclass_fields__:
            return getattr(value, token)
        known = list(getattr(value, "__dataclass_fields__", ()))
        reason = f"has no field {token}" + (did_you_mean(token, known) if known else "")
    raise ParameterError(f"{name}: {reason}", field=name, value=None, reason=reason)


def _element(value: Any, tokens: list[int | str], name: str) -> Any:
    for token in tokens:
        value = _step(value, token, name)
    return value


def _with_element(value: Any, tokens: list[int | str], new: Any, name: str) -> Any:
    """A copy of ``value`` with the element at ``tokens`` replaced by ``new``."""
    if not tokens:
        return new
    token, rest = tokens[0], tokens[1:]
    inner = _with_element(_step(value, token, name), rest, new, name)
    if isinstance(token, int):
        items = list(value)
        items[token] = inner
        return tuple(items)
    return replace(value, **{token: inner})


def as_pushes(value: Any) -> tuple[Push, ...]:
    """``value``, a list of :class:`~hopperpin.params.Push` or of mappings of their fields,
    as a tuple of Push.

    Raises:
        ParameterError: Not a list, an entry that is neither, an unknown key or a bad
            value; ``field`` names the entry and its field, e.g. ``pushes[1].duration``.
    """

    def fail(name: str, bad: Any, reason: str) -> ParameterError:
        return ParameterError(
            f"{name} = {format_value(bad)}: {reason}", field=name, value=bad, reason=reason
        )

    if isinstance(value, (Push, Mapping)) or not isinstance(value, (list, tuple)):
        raise fail("pushes", value, f"must be a list of pushes, not {type_name(value)}")
    known = [f.name for f in fields(Push)]
    out = []
    for i, item in enumerate(value):
        name = f"pushes[{i}]"
        if isinstance(item, Push):
            out.append(item)
            continue
        if not isinstance(item, Mapping):
            raise fail(
                name, item, f"must be a Push or a table of its fields, not {type_name(item)}"
            )
        for key in item:
            if key not in known:
                reason = "unknown field of a push" + did_you_mean(str(key), known, what="fields")
                raise fail(f"{name}.{key}", item[key], reason)
        try:
            out.append(Push(**item))
        except ParameterError as exc:
            raise fail(f"{name}.{exc.field}", exc.value, exc.reason or str(exc)) from None
    return tuple(out)


#: Fields that are gone, and what to give instead.
_RENAMED = {
    "sim.control_decimation": (
        "is no longer a field: give sim.control_period, the control period in seconds "
        "(control_decimation times sim.dt)"
    ),
}

#: Overrides after which the step-size check runs: these groups and fields.
_STEP_INPUTS = frozenset({"ground", "sim.dt", "sim.integrator", "model.path"})


def _unknown_field(name: str, table: Mapping[str, Any] | None = None) -> str:
    """Why ``name`` is not a field, with the closest field name (of ``table``: by default
    the fields with the hopping controller's)."""
    known = _field_table(ControllerParams) if table is None else table
    if name in _RENAMED:
        return _RENAMED[name]
    group, dot, _ = name.partition(".")
    in_group = [n for n in known if n.startswith(group + ".")]
    if dot and in_group:
        leaves = [n.partition(".")[2] for n in in_group]
        return f"unknown field of {group}" + did_you_mean(
            name, in_group, what=f"fields of {group}", shown=leaves
        )
    if in_group:
        return f"{name} is a group of fields, not one; give one of them, e.g. {in_group[0]}"
    hint = did_you_mean(name, known)
    if hint:
        return "unknown field" + hint
    group_of = {n: n.partition(".")[0] for n in known}
    counts = list(group_of.values())
    groups = dict.fromkeys(f"{g}.*" if counts.count(g) > 1 else n for n, g in group_of.items())
    return f"unknown field ({', '.join(groups)})"


def _override_error(
    field: str, value: Any, reason: str, source: str | None, *, limit: int = 50
) -> ParameterError:
    """``<field> = <value>: <reason>``, as a ConfigError naming ``source`` if given; the
    value cut to ``limit`` characters (less for a name that is not a field, whose reason
    lists names)."""
    message = f"{format_name(field)} = {format_value(value, limit)}: {reason}"
    if source is None:
        return ParameterError(message, field=field, value=value, reason=reason)
    return ConfigError(f"{source}: {message}", path=source, field=field, value=value, reason=reason)
