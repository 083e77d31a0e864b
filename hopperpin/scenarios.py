"""Named runs: a whole description of a simulation, and the shipped scenarios.

A :class:`RunConfig` holds everything a run needs (model, ground, controller,
simulation settings, initial state); :meth:`RunConfig.run` performs it. The
scenarios are RunConfigs under a name.

Every field of a RunConfig has a dotted name (``sim.duration``,
``ground.normal_stiffness``, ``initial.q``, ``model.path``, ``name``, ...;
:meth:`RunConfig.field_names` lists them), and :meth:`RunConfig.with_overrides`
sets any of them by that name. It is the one way a run is changed: the Python
API, configuration files (TOML, :mod:`hopperpin.config`) and the command
line's options all go through it, so they take the same values and give the
same errors. The schema is the parameter objects' own (their field types and
metadata, :func:`hopperpin.params.validate_fields`).

:func:`check_step_size` warns when the physics step is too large for the
stiffest contact mode; :meth:`RunConfig.with_overrides` runs it whenever an
override changes the step, the integrator, the ground or the model.
"""

from __future__ import annotations

import math
import numbers
import os
import re
import sys
import warnings
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .control.base import Controller
from .control.hopping import HoppingController
from .control.passive import JointHold, ZeroTorque
from .exceptions import (
    ConfigError,
    ModelError,
    ParameterError,
    StiffnessWarning,
    did_you_mean,
    format_name,
    format_value,
    type_name,
)
from .model import COORDINATE_NAMES, HopperModel, load_model
from .params import (
    ControllerParams,
    FlightPlan,
    GroundParams,
    GroundProfile,
    Push,
    SimParams,
    validate_fields,
)
from .results import SimResult
from .sim import simulate

#: The paper's initial configuration (Section IV), as x, z, beta, theta1, theta2, theta3.
PAPER_INITIAL_Q: tuple[float, ...] = (0.0, 0.5, 0.0, math.pi / 6, -math.pi / 3, math.pi / 6)

#: The controllers' period in the shipped scenarios [s], 10 kHz, the rate the paper's
#: results are computed at (see ``SimParams.control_period``).
CONTROL_PERIOD = 1.0e-4

#: Controller kinds a RunConfig can name.
CONTROLLERS: tuple[str, ...] = ("hopping", "hold", "zero")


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


@dataclass(frozen=True)
class RunConfig:
    """Everything a run needs.

    Attributes:
        name: Scenario name, stored with the results.
        controller_kind: ``"hopping"`` (Section III), ``"hold"`` (joints held by
            the PD of eq. (21) at their initial angles) or ``"zero"`` (limp).
        model_path: URDF path; ``None`` for the shipped model.
        pushes: External force pulses on the body (:class:`~hopperpin.params.Push`);
            given as a list of Push or of their fields' mappings (a TOML file's
            ``[[pushes]]`` tables).
    """

    name: str = "paper"
    controller_kind: str = field(default="hopping", metadata={"choices": CONTROLLERS})
    model_path: str | None = None
    ground: GroundParams = field(default_factory=GroundParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    flight_plan: FlightPlan = field(default_factory=FlightPlan)
    sim: SimParams = field(default_factory=lambda: SimParams(control_period=CONTROL_PERIOD))
    initial: InitialState = field(default_factory=InitialState)
    pushes: tuple[Push, ...] = ()

    def __post_init__(self) -> None:
        validate_fields(self)
        object.__setattr__(self, "pushes", as_pushes(self.pushes))
        path = self.model_path
        if path is None:
            return
        if isinstance(path, os.PathLike):
            path = os.fspath(path)
            object.__setattr__(self, "model_path", path)
        if not isinstance(path, str):
            reason = f"must be a string (a URDF file), not {type_name(path)}"
        elif not path:
            reason = "must name a URDF file"
        else:
            return
        raise ParameterError(
            f"RunConfig.model_path = {format_value(path)}: {reason}",
            field="model_path",
            value=path,
            reason=reason,
        )

    def load_model(self) -> HopperModel:
        """The robot model this run uses."""
        return load_model(self.model_path)

    def build_controller(self, hopper: HopperModel) -> Controller:
        """A fresh controller of the configured kind."""
        if self.controller_kind == "hopping":
            return HoppingController(hopper, self.controller, self.flight_plan)
        if self.controller_kind == "hold":
            c = self.controller
            return JointHold(np.array(self.initial.q[3:]), kp=c.flight_kp, kd=c.flight_kd)
        return ZeroTorque()

    def to_dict(self) -> dict[str, Any]:
        """JSON-able description (stored in the results' record)."""
        return asdict(self)

    def run(
        self, hopper: HopperModel | None = None, progress: Callable[[float], None] | None = None
    ) -> SimResult:
        """Perform the run and return its results."""
        hopper = hopper or self.load_model()
        return simulate(
            hopper,
            self.build_controller(hopper),
            np.array(self.initial.q),
            np.array(self.initial.v),
            ground=self.ground,
            sim=self.sim,
            pushes=self.pushes,
            progress=progress,
            info={"scenario": self.name, "config": self.to_dict()},
        )

    def with_changes(self, **changes: Any) -> RunConfig:
        """A copy with some top-level fields replaced (``dataclasses.replace``).

        :meth:`with_overrides` sets single fields by their dotted names, with
        the checks of a configuration file; prefer it.
        """
        return replace(self, **changes)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Every dotted field name :meth:`with_overrides` takes, in the order of the fields.

        ``name``, ``controller_kind``, ``model.path``, then ``ground.*`` (with the
        ground's shape, ``ground.profile.*``), ``controller.*``, ``flight_plan.*``,
        ``sim.*``, ``initial.q``, ``initial.v`` and ``pushes`` (the whole list).
        """
        return tuple(_FIELDS)

    def value_of(self, name: str) -> Any:
        """The value of a field by its dotted name (see :meth:`field_names`).

        ``cfg.value_of("controller.desired_speed")`` is ``cfg.controller.desired_speed``;
        ``cfg.value_of("model.path")`` is ``cfg.model_path``. After
        :meth:`with_overrides` it is the value as stored (an int given for a float
        field reads back as a float).

        An element of an array field is named by its index, from 0: ``initial.q[1]``,
        ``ground.profile.steps[0][1]`` (the first step's height), ``pushes[0].force[0]``.

        Raises:
            ParameterError: ``name`` is not a field (with the closest field name), or an
                index is out of range.
        """
        if isinstance(name, str) and "[" in name:
            base, tokens = _indexed(name)
            return _element(self.value_of(base), tokens, name)
        target = _FIELDS.get(name) if isinstance(name, str) else None
        if target is None:
            reason = _unknown_field(str(name))
            raise ParameterError(f"{name}: {reason}", field=str(name), value=name, reason=reason)
        group, attr = target
        return getattr(self if group is None else _group(self, group), attr)

    def _elements_applied(self, overrides: Mapping[str, Any], source: str | None) -> dict[str, Any]:
        """``overrides`` with each element override (``pushes[0].force[0]``) folded into the
        whole array it changes."""
        out: dict[str, Any] = {}
        wholes: dict[str, Any] = {}
        for name, value in overrides.items():
            if not (isinstance(name, str) and "[" in name):
                out[name] = value
                continue
            try:
                base, tokens = _indexed(name)
                if base in overrides:
                    reason = f"give {base} or its elements, not both"
                    raise ParameterError(f"{name}: {reason}", field=name, reason=reason)
                current = wholes.get(base, self.value_of(base))
                wholes[base] = _with_element(current, tokens, value, name)
                with warnings.catch_warnings():  # the whole run is checked below
                    warnings.simplefilter("ignore", StiffnessWarning)
                    self.with_overrides({base: wholes[base]})  # the array checked whole
            except ParameterError as exc:
                raise _override_error(name, value, exc.reason or str(exc), source) from None
        out.update(wholes)
        return out

    def with_overrides(
        self, overrides: Mapping[str, Any], *, source: str | None = None
    ) -> RunConfig:
        """A copy with fields set by their dotted names.

        ``cfg.with_overrides({"sim.duration": 3, "ground.normal_stiffness": 2e4})``.
        Each value is checked as a configuration file's is, by the parameter
        objects themselves: an int is accepted (and stored as a float) where a
        float belongs, a boolean is never taken for a number, strings and
        booleans must be such, and the ranges are the fields' own. The other
        fields keep their values; in particular ``sim.control_period`` stays in
        seconds when ``sim.dt`` changes, so a ``dt`` it is not a whole multiple
        of is refused. A ``model.path`` is loaded to check it. When the step,
        the integrator, the ground or the model changes, :func:`check_step_size`
        runs on the result.

        An element of an array field is set by its index (see :meth:`value_of`):
        ``{"pushes[0].force[0]": 80.0, "ground.profile.steps[0][1]": 0.05}``; the
        array is then checked whole, as if given whole.

        Args:
            overrides: Dotted field name -> value (see :meth:`field_names`).
            source: Where the overrides come from: a file's path makes every
                error a :class:`~hopperpin.exceptions.ConfigError` naming it.

        Returns:
            The new RunConfig (``self`` is unchanged).

        Raises:
            ParameterError: An unknown name (with the closest known one), a
                value of the wrong type or out of range. ``field`` is the dotted
                name, ``value`` the value, and the message reads
                ``<field> = <value>: <reason>``; a
                :class:`~hopperpin.exceptions.ConfigError` with ``path=source``
                (and the message prefixed by it) when ``source`` is given.

        Warns:
            StiffnessWarning: The new step is too large for the ground on the
                foot's mass (see :func:`check_step_size`).
        """
        if not isinstance(overrides, Mapping):
            raise TypeError(f"overrides must be a mapping of dotted names, not {overrides!r}")
        top: dict[str, Any] = {}
        groups: dict[str, dict[str, Any]] = {}
        overrides = self._elements_applied(overrides, source)
        for name, value in overrides.items():
            target = _FIELDS.get(name) if isinstance(name, str) else None
            if target is None:
                reason = _unknown_field(str(name))
                raise _override_error(str(name), value, reason, source, limit=24)
            group, attr = target
            if group is None:
                top[attr] = value
            else:
                groups.setdefault(group, {})[attr] = value
        if "ground.profile" in groups:
            # The ground's shape is a group within ground: build it first, then the ground.
            changes = groups.pop("ground.profile")
            try:
                profile = replace(self.ground.profile, **changes)
            except ParameterError as exc:
                raise _override_error(
                    f"ground.profile.{exc.field}", exc.value, exc.reason or str(exc), source
                ) from None
            groups.setdefault("ground", {})["profile"] = profile
        for group, changes in groups.items():
            try:
                top[group] = replace(getattr(self, group), **changes)
            except ParameterError as exc:
                if (
                    group == "sim"
                    and exc.field == "control_period"
                    and ("control_period" not in changes)
                ):
                    # The step changed, the controller's rate did not: say so of the step.
                    period = self.sim.control_period
                    raise _override_error(
                        "sim.dt",
                        changes.get("dt", self.sim.dt),
                        f"does not divide sim.control_period = {period!r} s (the "
                        "controller's rate, kept when the step changes); set "
                        "sim.control_period too",
                        source,
                    ) from None
                raise _override_error(
                    f"{group}.{exc.field}", exc.value, exc.reason or str(exc), source
                ) from None
        try:
            cfg = replace(self, **top)
        except ParameterError as exc:
            dotted = "model.path" if exc.field == "model_path" else str(exc.field)
            raise _override_error(dotted, exc.value, exc.reason or str(exc), source) from None
        if any(n in _STEP_INPUTS or str(n).partition(".")[0] in _STEP_INPUTS for n in overrides):
            try:
                hopper = cfg.load_model()
            except ModelError as exc:
                why = str(exc).removeprefix(f"{Path(cfg.model_path or '')}: ")  # named once
                raise _override_error(
                    "model.path", cfg.model_path, f"cannot load the model: {why}", source
                ) from exc
            check_step_size(cfg, hopper, source=source, stacklevel=None)
        return cfg


#: Dotted field name -> (group attribute or None, field attribute).
_FIELDS: dict[str, tuple[str | None, str]] = {
    "name": (None, "name"),
    "controller_kind": (None, "controller_kind"),
    "model.path": (None, "model_path"),
}
for _group, _cls in (
    ("ground", GroundParams),
    ("ground.profile", GroundProfile),
    ("controller", ControllerParams),
    ("flight_plan", FlightPlan),
    ("sim", SimParams),
    ("initial", InitialState),
):
    for _f in fields(_cls):
        if _f.name != "profile":  # ground.profile is a group of its own
            _FIELDS[f"{_group}.{_f.name}"] = (_group, _f.name)
_FIELDS["pushes"] = (None, "pushes")
del _group, _cls, _f

#: An element path after an array field's name: ``[0].force[1]``.
_ELEMENT_PATH = re.compile(r"(?:\[\d+\]|\.[A-Za-z_]\w*)+")
_ELEMENT_TOKEN = re.compile(r"\[(\d+)\]|\.([A-Za-z_]\w*)")


def _group(cfg: RunConfig, group: str) -> Any:
    """The parameter object of a group: ``"ground.profile"`` is ``cfg.ground.profile``."""
    obj: Any = cfg
    for part in group.split("."):
        obj = getattr(obj, part)
    return obj


def _indexed(name: str) -> tuple[str, list[int | str]]:
    """An element's name split into its array field and its path (indices, field names)."""
    base, bracket, rest = name.partition("[")
    path = bracket + rest
    if base not in _FIELDS or not _ELEMENT_PATH.fullmatch(path):
        reason = (
            _unknown_field(base)
            if base not in _FIELDS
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


def _unknown_field(name: str) -> str:
    """Why ``name`` is not a field, with the closest field name."""
    if name in _RENAMED:
        return _RENAMED[name]
    group, dot, _ = name.partition(".")
    in_group = [n for n in _FIELDS if n.startswith(group + ".")]
    if dot and in_group:
        leaves = [n.partition(".")[2] for n in in_group]
        return f"unknown field of {group}" + did_you_mean(
            name, in_group, what=f"fields of {group}", shown=leaves
        )
    if in_group:
        return f"{name} is a group of fields, not one; give one of them, e.g. {in_group[0]}"
    hint = did_you_mean(name, _FIELDS)
    if hint:
        return "unknown field" + hint
    group_of = {n: n.partition(".")[0] for n in _FIELDS}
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


# --------------------------------------------------------------------------- step size
#: Largest dt * omega accepted without a warning (omega, the stiffest contact mode's).
MAX_DT_OMEGA = 0.5
#: Largest dt * D / m accepted without a warning (ground damping rate).
MAX_DT_DAMPING_RATE = 1.0
#: The largest foot pitch rate times the step accepted, by integrator. The rate is
#: (K_d + D_n (d_heel^2 + d_toe^2)) / I_foot, the foot pitching about the ankle against the
#: ankle's damping and the ground's dampers, the stance's fastest mode
#: (docs/convergence.md). Measured on the drop-and-bounce where the foot starts to chatter,
#: 1.6 to 1.75 for semi-implicit Euler and 1.03 to 1.25 for the midpoint step (K_d = 4 to
#: 10); the linearly implicit step treats both dampings implicitly.
MAX_DT_FOOT_PITCH = {"semi_implicit_euler": 1.6, "midpoint": 1.15}


def step_size_warning(cfg: RunConfig, hopper: HopperModel | None = None) -> str | None:
    """The text of :func:`check_step_size`'s warning for ``cfg``, or ``None`` if the step is fine.

    The command line prints it as one line; :func:`check_step_size` issues it as
    a :class:`~hopperpin.exceptions.StiffnessWarning`.
    """
    if cfg.sim.integrator == "linearly_implicit_euler":
        return None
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
    limit = MAX_DT_FOOT_PITCH[cfg.sim.integrator]
    (foot_mass, (cx, cz)), foot_inertia = (
        hopper.link_centres()[0],
        hopper.link_rotational_inertias()[0],
    )
    inertia = foot_inertia + foot_mass * (cx * cx + cz * cz)
    levers = float((hopper.contact_points_in_foot()[:, 0] ** 2).sum())
    pitch_rate = (cfg.controller.flight_kd + g.normal_damping * levers) / inertia
    if dt * pitch_rate > limit:
        problems.append(
            (
                limit / pitch_rate,
                f"foot pitch mode: dt * (K_d + D_n (d_heel^2 + d_toe^2)) / I_foot = "
                f"{dt * pitch_rate:.3g} > {limit} "
                f"(the {cfg.sim.integrator} step's stability limit)",
            )
        )
    if not problems:
        return None
    advice = min(p[0] for p in problems)
    return (
        f"sim.dt = {dt!r} s is too large for the ground on a {m:g} kg foot: "
        + "; ".join(p[1] for p in problems)
        + f". The results may be inaccurate or diverge; use sim.dt <= {advice:.3g} s."
    )


def check_step_size(
    cfg: RunConfig,
    hopper: HopperModel | None = None,
    *,
    source: str | None = None,
    stacklevel: int | None = 1,
) -> None:
    """Warn if ``cfg.sim.dt`` is too large for the stiffest contact mode.

    While a foot point is on the ground, the foot (mass m_foot, the lightest
    body the ground pushes on) sits on the ground's spring and damper: a mode
    of frequency omega = sqrt(K / m_foot) and damping rate D / m_foot, in the
    normal (K_n, D_n) and the tangential (K_t, D_t) direction. Semi-implicit
    Euler is stable for dt * omega < 2; for accuracy the rule is
    dt * omega <= 0.5 and dt * D / m_foot <= 1. The stance's fastest mode is the
    foot pitching about the ankle (inertia I_foot about it) against the ankle's
    damping K_d (``controller.flight_kd``) and the ground dampers at the heel and
    toe: its rate (K_d + D_n (d_heel^2 + d_toe^2)) / I_foot times dt must stay
    under :data:`MAX_DT_FOOT_PITCH` of the integrator. The linearly implicit
    integrator treats these modes implicitly, so no warning is given for it.

    Args:
        cfg: The run configuration.
        hopper: Its model (for m_foot); loaded from ``cfg`` if ``None``.
        source: What the message names as the origin (a file), if anything.
        stacklevel: Which frame the warning points at: 1 is the caller of this
            function, 2 its caller, and so on; ``None``: the first caller
            outside hopperpin.

    Warns:
        StiffnessWarning: The rule is broken; the message gives the largest
            dt that keeps it.
    """
    message = step_size_warning(cfg, hopper)
    if message is None:
        return
    if stacklevel is None:
        stacklevel = _first_outside_package()
    where = f"{source}: " if source else ""
    warnings.warn(where + message, StiffnessWarning, stacklevel=stacklevel + 1)


def _first_outside_package() -> int:
    """The stacklevel, counted from the caller of this function's caller, of the first
    frame outside the hopperpin package."""
    package = os.path.dirname(os.path.abspath(__file__)) + os.sep
    frame = sys._getframe(2)
    level = 1
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(package):
        frame = frame.f_back
        level += 1
    return level


def _paper() -> RunConfig:
    return RunConfig(name="paper")


def _in_place() -> RunConfig:
    return RunConfig(name="in_place", controller=ControllerParams(desired_speed=0.0))


def _drop() -> RunConfig:
    # A passive drop: the joints held stiffly, the sole 2 cm above the ground.
    return RunConfig(
        name="drop",
        controller_kind="hold",
        controller=ControllerParams(flight_kp=1000.0, flight_kd=10.0),
        sim=SimParams(duration=3.0, control_period=CONTROL_PERIOD),
        initial=InitialState(q=(0.0, 0.07, 0.0, math.pi / 6, -math.pi / 3, math.pi / 6)),
    )


def _world(name: str, profile: GroundProfile | None = None, **changes: Any) -> RunConfig:
    # The paper's run on other ground or pushed, every step logged (so that the logged
    # forces account for the momentum step by step).
    sim = SimParams(
        duration=changes.pop("duration", 10.0), log_every=1, control_period=CONTROL_PERIOD
    )
    ground = GroundParams(profile=profile or GroundProfile())
    return RunConfig(name=name, ground=ground, sim=sim, **changes)


def _slope() -> RunConfig:
    return _world(
        "slope",
        GroundProfile(kind="slope", angle=math.radians(4.0), start=1.0),
        controller=ControllerParams(desired_speed=0.5, heights_from_foothold=True),
        duration=12.0,
    )


def _step_up() -> RunConfig:
    return _world("step_up", GroundProfile(kind="steps", steps=((2.5, 0.04),)))


def _step_down() -> RunConfig:
    return _world(
        "step_down",
        GroundProfile(kind="steps", steps=((2.5, -0.04),)),
        controller=ControllerParams(heights_from_foothold=True),
    )


def _rough() -> RunConfig:
    profile = GroundProfile(kind="rough", start=1.0, amplitude=0.02, wavelength=0.2, seed=1)
    return _world("rough", profile)


def _push() -> RunConfig:
    pushes = (
        Push(force=(50.0, 0.0), duration=0.1, phase="flight", hop=6),
        Push(force=(-50.0, 0.0), duration=0.1, phase="compression", hop=12),
        Push(force=(0.0, -100.0), duration=0.05, phase="decompression", hop=18),
    )
    return _world("push", pushes=pushes, duration=12.0)


SCENARIOS: dict[str, Callable[[], RunConfig]] = {
    "paper": _paper,
    "in_place": _in_place,
    "drop": _drop,
    "slope": _slope,
    "step_up": _step_up,
    "step_down": _step_down,
    "rough": _rough,
    "push": _push,
}
"""The shipped scenarios, ``paper`` (Section IV, 1 m/s), ``in_place`` (desired speed 0),
``drop`` (passive: joints held, dropped 2 cm onto the ground), and the paper's run off the
flat floor (docs/terrain.md): ``slope`` (4 degrees up at 0.5 m/s), ``step_up`` and
``step_down`` (4 cm), ``rough`` (+-2 cm) and ``push`` (three pushes)."""


def get_scenario(name: str) -> RunConfig:
    """The RunConfig of a shipped scenario.

    Raises:
        ParameterError: No scenario has that name (``field`` is ``"scenario"``).
    """
    if isinstance(name, str) and name in SCENARIOS:
        return SCENARIOS[name]()
    if isinstance(name, str):
        reason = "unknown scenario" + did_you_mean(name, SCENARIOS) + "; available: "
        reason += ", ".join(SCENARIOS)
    else:
        reason = f"must be a string naming a scenario, not {type_name(name)}"
    raise ParameterError(
        f"scenario = {format_value(name)}: {reason}", field="scenario", value=name, reason=reason
    )
