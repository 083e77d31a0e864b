"""Run configurations in TOML files.

A configuration file describes a :class:`~hopperpin.scenarios.RunConfig`: it
names a shipped scenario as its base and overrides some of its fields::

    scenario = "in_place"         # base scenario (default "paper")
    name = "soft_ground"          # stored with the results (default: the file's stem)
    controller_kind = "hopping"   # "hopping", "hold" or "zero"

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
    control_period = 1.0e-3       # [s], or control_decimation = 10
    duration = 5.0                # [s]

    [initial]
    q = [0.0, 0.5, 0.0, 0.5236, -1.0472, 0.5236]  # x, z, beta, theta1, theta2, theta3
    v = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

The tables ``[ground]``, ``[controller]`` and ``[sim]`` take the fields of
:class:`~hopperpin.params.GroundParams`, :class:`~hopperpin.params.ControllerParams`
and :class:`~hopperpin.params.SimParams`; ``[flight_plan]`` those of
:class:`~hopperpin.params.FlightPlan`. Since a TOML key cannot be both
a value and a table, the controller's kind is the top-level ``controller_kind``;
a top-level string ``controller = "hold"`` is accepted for it when the file has
no ``[controller]`` table.

Every field is checked for its type (a number where a number belongs, an
integer accepted for a float, a boolean never taken for a number) and its
range; unknown tables and keys are refused with the closest known name.
Every problem is raised as a :class:`~hopperpin.exceptions.ConfigError` that
names the file, the dotted field and the value, for example::

    configs/x.toml: ground.normal_stiffness = -5.0: must be >= 0.0 [N/m]

:func:`dump_config` writes a RunConfig as a complete TOML file that
:func:`load_config` reads back to an equal RunConfig.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import sys
import warnings
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, get_type_hints

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from .exceptions import ConfigError, ModelError, ParameterError
from .model import COORDINATE_NAMES, HopperModel, load_model
from .params import INTEGRATORS, ControllerParams, FlightPlan, GroundParams, SimParams
from .scenarios import CONTROLLERS, SCENARIOS, InitialState, RunConfig, get_scenario

__all__ = ["StiffnessWarning", "check_step_size", "dump_config", "load_config"]

#: Largest dt * omega accepted without a warning (omega: stiffest contact mode).
MAX_DT_OMEGA = 0.5
#: Largest dt * D / m accepted without a warning (ground damping rate).
MAX_DT_DAMPING_RATE = 1.0
#: Relative tolerance on ``control_period`` being a whole multiple of ``dt``.
CONTROL_PERIOD_RTOL = 1e-9


class StiffnessWarning(UserWarning):
    """The physics step is too large for the stiffest contact mode."""


# --------------------------------------------------------------------------- schema
@dataclass(frozen=True)
class _FieldSpec:
    """What one configuration key may hold."""

    name: str
    kind: str  # "float", "int", "bool" or "str"
    unit: str = ""
    symbol: str = ""
    minimum: float | None = None
    strict: bool = False
    maximum: float | None = None


_KINDS: dict[Any, str] = {float: "float", int: "int", bool: "bool", str: "str"}


def _specs(cls: type) -> dict[str, _FieldSpec]:
    """The configuration keys of a parameter dataclass, from its fields' metadata and types.

    Fields of other types than float, int, bool and str cannot be set from a file.
    """
    hints = get_type_hints(cls)
    out: dict[str, _FieldSpec] = {}
    for f in fields(cls):
        meta = f.metadata
        if meta.get("integer"):
            kind = "int"
        elif "unit" in meta:
            kind = "float"
        elif hints[f.name] in _KINDS:
            kind = _KINDS[hints[f.name]]
        else:
            continue
        spec = _FieldSpec(
            f.name,
            kind,
            unit=meta.get("unit", ""),
            symbol=meta.get("symbol", ""),
            minimum=meta.get("minimum"),
            strict=bool(meta.get("strict", False)),
            maximum=meta.get("maximum"),
        )
        out[f.name] = spec
    return out


#: The parameter tables: table name (the RunConfig attribute) -> dataclass.
_PARAM_TABLES: dict[str, type] = {
    "ground": GroundParams,
    "controller": ControllerParams,
    "flight_plan": FlightPlan,
    "sim": SimParams,
}
_TABLE_SPECS: dict[str, dict[str, _FieldSpec]] = {
    table: _specs(cls) for table, cls in _PARAM_TABLES.items()
}
_CONTROL_PERIOD = _FieldSpec("control_period", "float", unit="s", minimum=0.0, strict=True)
_MODEL_KEYS = ("path",)
_INITIAL_KEYS = ("q", "v")
_TABLES = ("model", *_PARAM_TABLES, "initial")
_TOP_KEYS = ("scenario", "name", "controller_kind")


# --------------------------------------------------------------------------- errors
def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a float"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return f"a {type(value).__name__}"


def _show(value: Any) -> str:
    """A value as it reads in TOML (tables abbreviated)."""
    if isinstance(value, dict):
        return "{...}"
    try:
        text = _literal(value)
    except TypeError:
        text = repr(value)
    return text if len(text) <= 80 else text[:60] + "..." + text[-10:]


def _error(path: str, field: str | None, value: Any, reason: str) -> ConfigError:
    """A ConfigError ``<file>: <field> = <value>: <reason>``."""
    where = f"{path}: " if field is None else f"{path}: {field} = {_show(value)}: "
    return ConfigError(where + reason, path=path, field=field, value=value)


def _suggest(
    word: str, known: tuple[str, ...], *, brackets: bool = False, listing: bool = True
) -> str:
    """``; did you mean X?`` (if a known name is close) and the list of known names."""
    close = difflib.get_close_matches(word, known, n=1)

    def fmt(name: str) -> str:
        return f"[{name}]" if brackets else name

    hint = f"; did you mean {fmt(close[0])}?" if close else ""
    return hint + (f" (known: {', '.join(fmt(k) for k in known)})" if listing else "")


def _from_parameter_error(path: str, table: str, cls: type, exc: ParameterError) -> ConfigError:
    """A dataclass's ParameterError as a ConfigError naming the file and the dotted field."""
    message = str(exc)
    prefix = f"{cls.__name__}.{exc.field} "
    if message.startswith(prefix):
        message = message[len(prefix) :]
    head, sep, _ = message.rpartition(", got ")
    if sep:
        message = head
    field = f"{table}.{exc.field}" if exc.field else table
    return _error(path, field, exc.value, message)


# --------------------------------------------------------------------------- checking
def _check_value(path: str, table: str, spec: _FieldSpec, value: Any) -> Any:
    """Type- (and for the flight plan, range-) check one value; return it converted."""
    field = f"{table}.{spec.name}"
    unit = f" [{spec.unit}]" if spec.unit else ""
    if spec.kind in ("float", "int"):
        wanted = "an integer" if spec.kind == "int" else "a number"
        if spec.kind == "int":
            ok = isinstance(value, int) and not isinstance(value, bool)
        else:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not ok:
            raise _error(path, field, value, f"must be {wanted}{unit}, not {_type_name(value)}")
        if spec.kind == "float":
            try:
                value = float(value)
            except OverflowError:
                raise _error(path, field, value, f"is too large for a float{unit}") from None
            if not math.isfinite(value):
                raise _error(path, field, value, f"must be finite{unit}")
        if spec.minimum is not None and (
            value <= spec.minimum if spec.strict else value < spec.minimum
        ):
            op = ">" if spec.strict else ">="
            raise _error(path, field, value, f"must be {op} {spec.minimum}{unit}")
        if spec.maximum is not None and value > spec.maximum:
            raise _error(path, field, value, f"must be <= {spec.maximum}{unit}")
        return value
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise _error(
                path, field, value, f"must be a boolean (true or false), not {_type_name(value)}"
            )
        return value
    if not isinstance(value, str):
        raise _error(path, field, value, f"must be a string, not {_type_name(value)}")
    return value


def _table(path: str, doc: dict[str, Any], name: str) -> dict[str, Any]:
    value = doc.get(name, {})
    if not isinstance(value, dict):
        raise _error(path, name, value, f"must be a table [{name}], not {_type_name(value)}")
    return value


def _check_keys(path: str, table: str, values: dict[str, Any], known: tuple[str, ...]) -> None:
    for key, value in values.items():
        if key not in known:
            raise _error(
                path, f"{table}.{key}", value, f"unknown key in [{table}]" + _suggest(key, known)
            )


def _param_table(path: str, table: str, base: Any, values: dict[str, Any]) -> Any:
    """The base dataclass with the table's overrides, checked."""
    specs = _TABLE_SPECS[table]
    known = tuple(specs) + (("control_period",) if table == "sim" else ())
    _check_keys(path, table, values, known)
    changes = {
        key: _check_value(path, table, specs[key], value)
        for key, value in values.items()
        if key in specs
    }
    cls = _PARAM_TABLES[table]
    try:
        out = replace(base, **changes)
    except ParameterError as exc:
        raise _from_parameter_error(path, table, cls, exc) from None
    if table == "sim" and "control_period" in values:
        out = _apply_control_period(path, out, values)
    return out


def _apply_control_period(path: str, sim: SimParams, values: dict[str, Any]) -> SimParams:
    """SimParams with the decimation given by ``control_period``, a whole multiple of dt."""
    period = _check_value(path, "sim", _CONTROL_PERIOD, values["control_period"])
    if "control_decimation" in values:
        raise _error(
            path,
            "sim.control_period",
            period,
            "give either sim.control_period or sim.control_decimation, not both",
        )
    ratio = period / sim.dt
    n = round(ratio)
    if n < 1 or abs(period - n * sim.dt) > CONTROL_PERIOD_RTOL * period:
        raise _error(
            path,
            "sim.control_period",
            period,
            f"must be a whole multiple of sim.dt = {sim.dt!r} s (it is {ratio:.6g} times dt)",
        )
    return replace(sim, control_decimation=int(n))


def _vector(path: str, field: str, value: Any) -> tuple[float, ...]:
    units = (
        "[m, m, rad, rad, rad, rad]"
        if field.endswith(".q")
        else "[m/s, m/s, rad/s, rad/s, rad/s, rad/s]"
    )
    shape = f"must be an array of 6 numbers ({', '.join(COORDINATE_NAMES)}) {units}"
    if not isinstance(value, list):
        raise _error(path, field, value, f"{shape}, not {_type_name(value)}")
    if len(value) != 6:
        raise _error(path, field, value, f"{shape}, not {len(value)} values")
    out = []
    for i, x in enumerate(value):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise _error(
                path,
                field,
                value,
                f"{shape}; element {i} ({COORDINATE_NAMES[i]}) is {_type_name(x)}",
            )
        try:
            xf = float(x)
        except OverflowError:
            xf = math.inf
        if not math.isfinite(xf):
            raise _error(
                path, field, value, f"{shape}; element {i} ({COORDINATE_NAMES[i]}) is not finite"
            )
        out.append(xf)
    return tuple(out)


def _initial(path: str, base: InitialState, values: dict[str, Any]) -> InitialState:
    _check_keys(path, "initial", values, _INITIAL_KEYS)
    changes = {key: _vector(path, f"initial.{key}", value) for key, value in values.items()}
    try:
        return replace(base, **changes)
    except ParameterError as exc:
        raise _from_parameter_error(path, "initial", InitialState, exc) from None


def _model_path(path: str, folder: Path, base: str | None, values: dict[str, Any]) -> str | None:
    _check_keys(path, "model", values, _MODEL_KEYS)
    if "path" not in values:
        return base
    value = values["path"]
    if not isinstance(value, str):
        raise _error(
            path, "model.path", value, f"must be a string (a URDF file), not {_type_name(value)}"
        )
    if not value:
        raise _error(path, "model.path", value, "must name a URDF file")
    p = Path(value).expanduser()
    if not p.is_absolute():
        p = (folder / p).resolve()
    return str(p)


def _string_choice(path: str, field: str, value: Any, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str):
        raise _error(path, field, value, f"must be a string, not {_type_name(value)}")
    if value not in choices:
        raise _error(
            path,
            field,
            value,
            "must be one of "
            + ", ".join(map(_string, choices))
            + _suggest(value, choices, listing=False),
        )
    return value


def _read(path: str) -> dict[str, Any]:
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise _error(path, None, None, "no such configuration file") from None
    except IsADirectoryError:
        raise _error(path, None, None, "is a directory, not a configuration file") from None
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


# --------------------------------------------------------------------------- stiffness
def check_step_size(
    cfg: RunConfig,
    hopper: HopperModel | None = None,
    *,
    source: str | None = None,
    stacklevel: int = 1,
) -> None:
    """Warn if ``cfg.sim.dt`` is too large for the stiffest contact mode.

    While a foot point is on the ground, the foot (mass m_foot, the lightest
    body the ground pushes on) sits on the ground's spring and damper: a mode
    of frequency omega = sqrt(K / m_foot) and damping rate D / m_foot, in the
    normal (K_n, D_n) and the tangential (K_t, D_t) direction. Semi-implicit
    Euler is stable for dt * omega < 2; for accuracy the rule is
    dt * omega <= 0.5 and dt * D / m_foot <= 1. The linearly implicit
    integrator treats these modes implicitly, so no warning is given for it.

    Args:
        cfg: The run configuration.
        hopper: Its model (for m_foot); loaded from ``cfg`` if ``None``.
        source: What the message names as the origin (a file), if anything.
        stacklevel: Which frame the warning points at: 1 is the caller of this
            function, 2 its caller, and so on.

    Warns:
        StiffnessWarning: The rule is broken; the message gives the largest
            dt that keeps it.
    """
    if cfg.sim.integrator == "linearly_implicit_euler":
        return
    hopper = hopper or cfg.load_model()
    m = hopper.link_masses["foot"]
    g = cfg.ground
    dt = cfg.sim.dt
    problems = []
    for label, K, D, ks, ds in (
        ("normal", g.normal_stiffness, g.normal_damping, "K_n", "D_n"),
        ("tangential", g.tangential_stiffness, g.tangential_damping, "K_t", "D_t"),
    ):
        omega = math.sqrt(K / m)
        rate = D / m
        largest = min(MAX_DT_OMEGA / omega if omega > 0 else math.inf, MAX_DT_DAMPING_RATE / rate)
        if dt * omega > MAX_DT_OMEGA:
            problems.append(
                (
                    largest,
                    f"{label} contact mode: dt * sqrt({ks} / m_foot) = {dt * omega:.3g} "
                    f"> {MAX_DT_OMEGA}" + (" (unstable above 2)" if dt * omega >= 2.0 else ""),
                )
            )
        if dt * rate > MAX_DT_DAMPING_RATE:
            problems.append(
                (
                    largest,
                    f"{label} ground damping: dt * {ds} / m_foot = {dt * rate:.3g} "
                    f"> {MAX_DT_DAMPING_RATE}",
                )
            )
    if problems:
        advice = min(p[0] for p in problems)
        where = f"{source}: " if source else ""
        warnings.warn(
            f"{where}sim.dt = {dt!r} s is too large for the ground on a "
            f"{m:g} kg foot: "
            + "; ".join(p[1] for p in problems)
            + f". The results may be inaccurate or diverge; use sim.dt <= {advice:.3g} s.",
            StiffnessWarning,
            stacklevel=stacklevel + 1,
        )


# --------------------------------------------------------------------------- public
def load_config(path: str | os.PathLike[str]) -> RunConfig:
    """Read a run configuration from a TOML file.

    The file names a base scenario (top-level ``scenario``, default
    ``"paper"``) and overrides its fields; see the module docstring for the
    format. ``name`` defaults to the file's stem. A relative ``[model] path``
    is resolved against the file's folder; the model is loaded to check it.

    In ``[sim]``, ``control_period`` [s] may be given instead of
    ``control_decimation``; it must be a whole multiple of ``dt`` within a
    relative 1e-9.

    The step is checked against the stiffest contact mode by
    :func:`check_step_size`: with omega = sqrt(K / m_foot) and the damping
    rate D / m_foot of the ground (normal and tangential) on the foot's mass,
    semi-implicit Euler is stable for dt * omega < 2, and for accuracy a
    :class:`StiffnessWarning` is issued when dt * omega > 0.5 or
    dt * D / m_foot > 1.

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
    doc = _read(spath)
    folder = Path(spath).resolve().parent

    # Top level: keys and tables.
    controller_alias = None
    if isinstance(doc.get("controller"), str):
        controller_alias = doc.pop("controller")
    for key, value in doc.items():
        if key in _TABLES or key in _TOP_KEYS:
            continue
        if isinstance(value, dict):
            raise _error(spath, key, value, "unknown table" + _suggest(key, _TABLES, brackets=True))
        raise _error(spath, key, value, "unknown top-level key" + _suggest(key, _TOP_KEYS))

    scenario = _string_choice(spath, "scenario", doc.get("scenario", "paper"), tuple(SCENARIOS))
    base = get_scenario(scenario)

    name = doc.get("name", Path(spath).stem)
    if not isinstance(name, str):
        raise _error(spath, "name", name, f"must be a string, not {_type_name(name)}")

    if controller_alias is not None and "controller_kind" in doc:
        raise _error(
            spath,
            "controller",
            controller_alias,
            "give either controller or controller_kind, not both",
        )
    kind = doc.get("controller_kind", controller_alias)
    kind_field = "controller" if controller_alias is not None else "controller_kind"
    kind = (
        base.controller_kind
        if kind is None
        else _string_choice(spath, kind_field, kind, CONTROLLERS)
    )

    changes: dict[str, Any] = {"name": name, "controller_kind": kind}
    changes["model_path"] = _model_path(spath, folder, base.model_path, _table(spath, doc, "model"))
    for table in _PARAM_TABLES:
        changes[table] = _param_table(spath, table, getattr(base, table), _table(spath, doc, table))
    changes["initial"] = _initial(spath, base.initial, _table(spath, doc, "initial"))
    try:
        cfg = replace(base, **changes)
    except ParameterError as exc:  # pragma: no cover - every field was checked above
        raise _error(spath, exc.field, exc.value, str(exc)) from None

    try:
        hopper = load_model(cfg.model_path)
    except ModelError as exc:
        raise _error(spath, "model.path", cfg.model_path, f"cannot load the model: {exc}") from exc
    check_step_size(cfg, hopper, source=spath, stacklevel=2)
    return cfg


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


def _comment(spec: _FieldSpec) -> str:
    parts = [spec.symbol] if spec.symbol else []
    if spec.unit:
        parts.append(f"[{spec.unit}]")
    if spec.name == "integrator":
        parts.append("one of: " + ", ".join(INTEGRATORS))
    return f"  # {' '.join(parts)}" if parts else ""


def dump_config(cfg: RunConfig) -> str:
    """Write a RunConfig as a TOML configuration file that :func:`load_config` reads.

    Every field is written, so the file does not depend on a base scenario.
    ``model_path`` is written as an absolute path (a relative one is taken
    relative to the current folder, as :func:`~hopperpin.model.load_model`
    does); ``None`` (the shipped model) is left out.

    Args:
        cfg: The run configuration.

    Returns:
        The TOML text; ``load_config`` of it gives a RunConfig equal to ``cfg``
        (with ``model_path`` absolute).
    """
    lines = [
        "# hopperpin run configuration (read with hopperpin.config.load_config).",
        f"name = {_string(cfg.name)}",
        f"controller_kind = {_string(cfg.controller_kind)}  # one of: {', '.join(CONTROLLERS)}",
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
        for spec in _TABLE_SPECS[table].values():
            value = getattr(obj, spec.name)
            if spec.kind == "float":
                value = float(value)
            lines.append(f"{spec.name} = {_literal(value)}{_comment(spec)}")
    lines += [
        "",
        "[initial]",
        f"# {', '.join(COORDINATE_NAMES)} [m, m, rad, rad, rad, rad]",
        f"q = {_literal(cfg.initial.q)}",
        "# their rates [m/s, m/s, rad/s, rad/s, rad/s, rad/s]",
        f"v = {_literal(cfg.initial.v)}",
    ]
    return "\n".join(lines) + "\n"
