"""Run configurations in TOML files.

A configuration file describes a :class:`~hopperpin.run.scenarios.RunConfig`: it
names a shipped scenario as its base and overrides some of its fields::

    scenario = "in_place"         # base scenario (default "paper")
    name = "soft_ground"          # stored with the results (default: the file's stem)
    controller_kind = "hopping"   # a registered kind: "hopping", "hold", "zero", ...

    [model]
    path = "../urdf/hopper.urdf"  # relative to this file's folder (default: shipped model)

    [ground]
    normal_stiffness = 2.0e4      # K_n [N/m]

    [controller]
    desired_speed = 0.5           # xdot_d [m/s]

    [flight_plan]
    retraction = 0.04             # [m]

    [sim]
    dt = 1.0e-4                   # [s]
    control_period = 1.0e-3       # [s], a whole multiple of dt (default: every step)
    duration = 5.0                # [s]

    [initial]
    q = [0.0, 0.5, 0.0, 0.5236, -1.0472, 0.5236]  # x, z, beta, theta1, theta2, theta3
    v = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

    [ground.profile]              # the ground's shape (default flat; docs/terrain.md)
    kind = "slope"                # "flat", "slope", "steps" or "rough"
    angle = 0.05                  # [rad], uphill in +x
    start = 1.0                   # [m]

    [[pushes]]                    # a push on the body; one table per push
    force = [30.0, 0.0]           # f_x, f_z [N]
    duration = 0.1                # [s]
    phase = "flight"              # timed by a gait phase of a hop (or: start = 2.0 [s])
    hop = 4

The tables ``[ground]``, ``[controller]`` and ``[sim]`` take the fields of
:class:`~hopperpin.params.GroundParams`, :class:`~hopperpin.params.ControllerParams`
and :class:`~hopperpin.params.SimParams`; ``[flight_plan]`` those of
:class:`~hopperpin.params.FlightPlan`, ``[ground.profile]`` those of
:class:`~hopperpin.params.GroundProfile` and each ``[[pushes]]`` those of
:class:`~hopperpin.params.Push`. Since a TOML key cannot be both
a value and a table, the controller's kind is the top-level ``controller_kind``;
a top-level string ``controller = "hold"`` is accepted for it when the file has
no ``[controller]`` table.

Reading a file is: parse the TOML, flatten its tables to dotted names
(``[ground] normal_stiffness`` is ``ground.normal_stiffness``), and apply them
to the base scenario with :meth:`RunConfig.with_overrides
<hopperpin.run.scenarios.RunConfig.with_overrides>`, the same mechanism as the
command line's options and the Python API. The checks are the parameter
objects' own: every field's type (a number where a number belongs, an integer
accepted for a float, a boolean never taken for a number) and range; unknown
tables and keys are refused with the closest known name. Every problem is
raised as a :class:`~hopperpin.exceptions.ConfigError` that names the file, the
dotted field and the value, for example::

    configs/x.toml: ground.normal_stiffness = -5.0: must be >= 0.0 [N/m]

:func:`dump_config` writes a RunConfig as a complete TOML file that
:func:`load_config` reads back to an equal RunConfig.
"""

from __future__ import annotations

import math
import os
import re
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from hopperpin.control.registry import controller_kinds
from hopperpin.exceptions import (
    ConfigError,
    ParameterError,
    did_you_mean,
    format_name,
    format_value,
    type_name,
)
from hopperpin.files import NotRegularFileError, read_regular
from hopperpin.params import field_kinds
from hopperpin.robot.model import COORDINATE_NAMES
from hopperpin.run.scenarios import RunConfig, get_scenario

__all__ = ["dump_config", "load_config", "read_toml"]

#: The tables of a file: the groups of RunConfig's dotted field names.
_TABLES: tuple[str, ...] = tuple(
    dict.fromkeys(n.partition(".")[0] for n in RunConfig.field_names() if "." in n)
)
#: Top-level keys of a file: the base scenario and the undotted fields.
_TOP_KEYS: tuple[str, ...] = (
    "scenario",
    *(n for n in RunConfig.field_names() if "." not in n),
)
#: The parameter tables that dump_config writes field by field.
_PARAM_TABLES: tuple[str, ...] = ("ground", "controller", "flight_plan", "sim")


def _error(path: str, field: str | None, value: Any, reason: str) -> ConfigError:
    """A ConfigError ``<file>: <field> = <value>: <reason>`` (or ``<file>: <reason>``)."""
    where = f"{path}: "
    if field is not None:
        where += f"{format_name(field)} = {format_value(value)}: "
    return ConfigError(where + reason, path=path, field=field, value=value, reason=reason)


# --------------------------------------------------------------------------- reading
def read_toml(path: str, what: str = "configuration file") -> dict[str, Any]:
    """A TOML file's contents; every problem a :class:`~hopperpin.exceptions.ConfigError`
    naming the file (missing, a folder, unreadable, not UTF-8, invalid TOML with its
    line and column, a FIFO, a device or a socket, which is not read). Configuration
    files and sweep specifications are read by it.

    Args:
        path: The file.
        what: What the file is, as the errors name it.
    """
    try:
        raw = read_regular(path)
    except FileNotFoundError:
        raise _error(path, None, None, f"no such {what}") from None
    except IsADirectoryError:
        raise _error(path, None, None, f"is a directory, not a {what}") from None
    except NotRegularFileError as exc:
        raise _error(path, None, None, f"{exc.strerror}; a {what} is read from a file") from None
    except OSError as exc:
        raise _error(path, None, None, f"cannot read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _error(path, None, None, f"not UTF-8 text (byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        where = ""
        found = re.search(r"\s*\(at line (\d+), column (\d+)\)", message)
        if found:
            where = f"line {found.group(1)}, column {found.group(2)}: "
            message = message[: found.start()] + message[found.end() :]
        elif getattr(exc, "lineno", None) is not None:
            where = f"line {exc.lineno}: "
        raise _error(path, None, None, f"{where}invalid TOML: {message}") from None
    except RecursionError:
        raise _error(path, None, None, "invalid TOML: nested too deeply") from None


def _flatten(path: str, doc: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """The file's base scenario and its fields as dotted names.

    Tables are flattened one level (``[ground] x`` is ``ground.x``; a deeper
    table stays a value, which the overrides then refuse). A relative
    ``[model] path`` is resolved against the file's folder.
    """
    doc = dict(doc)
    scenario = doc.pop("scenario", "paper")
    flat: dict[str, Any] = {}
    if isinstance(doc.get("controller"), str):
        alias = doc.pop("controller")
        if "controller_kind" in doc:
            raise _error(
                path, "controller", alias, "give either controller or controller_kind, not both"
            )
        doc["controller_kind"] = alias
    for key, value in doc.items():
        if key in _TABLES:
            if not isinstance(value, dict):
                raise _error(path, key, value, f"must be a table [{key}], not {type_name(value)}")
            for name, item in value.items():
                if key == "ground" and name == "profile":
                    # The ground's shape, [ground.profile], is a table within [ground].
                    if not isinstance(item, dict):
                        raise _error(
                            path,
                            "ground.profile",
                            item,
                            f"must be a table [ground.profile], not {type_name(item)}",
                        )
                    for leaf, x in item.items():
                        flat[f"ground.profile.{leaf}"] = x
                    continue
                flat[f"{key}.{name}"] = item
        elif key in _TOP_KEYS:
            flat[key] = value
        elif isinstance(value, dict):
            tables = [f"[{t}]" for t in _TABLES]
            close = did_you_mean(f"[{key}]", tables, what="known")
            raise _error(path, key, value, "unknown table" + close)
        else:
            raise _error(
                path,
                key,
                value,
                "unknown top-level key" + did_you_mean(key, _TOP_KEYS, what="known"),
            )
    model_path = flat.get("model.path")
    if isinstance(model_path, str) and model_path:
        p = Path(model_path).expanduser()
        if not p.is_absolute():
            p = (Path(path).resolve().parent / p).resolve()
        flat["model.path"] = str(p)
    return scenario, flat


def load_config(path: str | os.PathLike[str]) -> RunConfig:
    """Read a run configuration from a TOML file.

    The file names a base scenario (top-level ``scenario``, default
    ``"paper"``) and overrides its fields; see the module docstring for the
    format. ``name`` defaults to the file's stem. A relative ``[model] path``
    is resolved against the file's folder; the model is loaded to check it.
    The fields are applied by :meth:`RunConfig.with_overrides
    <hopperpin.run.scenarios.RunConfig.with_overrides>`, which also checks the
    step against the stiffest contact mode
    (:func:`~hopperpin.run.step_size.check_step_size`) when the file sets the step,
    the integrator, the ground or the model.

    Args:
        path: The TOML file.

    Returns:
        The run configuration.

    Raises:
        ConfigError: The file is missing, unreadable or not valid TOML (the
            message gives the line), has an unknown table or key, a value of
            the wrong type or out of range, or a model that cannot be loaded
            (``model.path``; the ModelError or FrameNotFound is the cause).
            The error's ``path``, ``field`` (dotted, e.g.
            ``ground.normal_stiffness``) and ``value`` say what is wrong.

    Warns:
        StiffnessWarning: ``sim.dt`` is too large for the ground stiffness or
            damping on the foot's mass.
    """
    spath = os.fspath(path)
    scenario, flat = _flatten(spath, read_toml(spath))
    try:
        base = get_scenario(scenario)
    except ParameterError as exc:
        raise _error(spath, "scenario", scenario, exc.reason or str(exc)) from None
    flat.setdefault("name", Path(spath).stem)
    return base.with_overrides(flat, source=spath)


# --------------------------------------------------------------------------- writing
def _string(s: str) -> str:
    """A TOML basic string."""
    out = ['"']
    for ch in s:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch in "\b\t\n\f\r":
            out.append({"\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _literal(value: Any) -> str:
    """A scalar or array as a TOML literal."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_literal(x) for x in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _comment(meta: Any) -> str:
    parts = [meta["symbol"]] if meta.get("symbol") else []
    if meta.get("unit"):
        parts.append(f"[{meta['unit']}]")
    if meta.get("choices"):
        parts.append("one of: " + ", ".join(meta["choices"]))
    return f"  # {' '.join(parts)}" if parts else ""


def dump_config(cfg: RunConfig) -> str:
    """Write a RunConfig as a TOML configuration file that :func:`load_config` reads.

    Every field is written, so the file does not depend on a base scenario.
    ``model_path`` is written as an absolute path (a relative one is taken
    relative to the current folder, as :func:`~hopperpin.robot.model.load_model`
    does); ``None`` (the shipped model) is left out, as is an optional field
    that is not set (``sim.control_period``), which is written as a comment.

    Args:
        cfg: The run configuration.

    Returns:
        The TOML text; ``load_config`` of it gives a RunConfig equal to ``cfg``
        (with ``model_path`` absolute).
    """
    kinds = ", ".join(controller_kinds())
    lines = [
        "# hopperpin run configuration (read with hopperpin.run.config.load_config).",
        f"name = {_string(cfg.name)}",
        f"controller_kind = {_string(cfg.controller_kind)}  # one of: {kinds}",
        "",
        "[model]",
    ]
    if cfg.model_path is None:
        lines.append('# path = "hopper.urdf"  # URDF, relative to this file; default: shipped')
    else:
        lines.append(f"path = {_string(os.path.abspath(cfg.model_path))}")
    for table in _PARAM_TABLES:
        lines += ["", f"[{table}]"]
        obj = getattr(cfg, table)
        lines += _fields(obj, field_kinds(type(obj)))
        if table == "ground":
            lines += ["", "[ground.profile]  # the ground's shape (docs/terrain.md)"]
            lines += _fields(cfg.ground.profile)
    lines += [
        "",
        "[initial]",
        f"# {', '.join(COORDINATE_NAMES)} [m, m, rad, rad, rad, rad]",
        f"q = {_literal(cfg.initial.q)}",
        "# their rates [m/s, m/s, rad/s, rad/s, rad/s, rad/s]",
        f"v = {_literal(cfg.initial.v)}",
    ]
    if not cfg.pushes:
        lines += [
            "",
            "# Pushes on the body, one [[pushes]] table each, e.g.:",
            "# [[pushes]]",
            "# force = [40.0, 0.0]  # f_x, f_z [N]",
            "# duration = 0.1  # [s]",
            '# phase = "flight"  # or start = 2.0 [s]',
            "# hop = 3",
        ]
    for push in cfg.pushes:
        lines += ["", "[[pushes]]", *_fields(push)]
    return "\n".join(lines) + "\n"


def _fields(obj: Any, written: Any = None) -> list[str]:
    """``name = value`` lines for the fields of ``obj`` (those in ``written``, if given);
    an unset optional field as a comment."""
    lines = []
    for f in fields(obj):
        if written is not None and f.name not in written:
            continue
        value = getattr(obj, f.name)
        if value is None:
            lines.append(f"# {f.name} = (not set){_comment(f.metadata)}")
            continue
        lines.append(f"{f.name} = {_literal(value)}{_comment(f.metadata)}")
    return lines
