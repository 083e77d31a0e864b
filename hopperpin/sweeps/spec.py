"""Sweep specifications: the runs of a sweep, read from a TOML file.

A sweep varies fields of a :class:`~hopperpin.run.scenarios.RunConfig` by their
dotted names (``controller.desired_speed``, ``ground.normal_stiffness``, ...;
:meth:`RunConfig.field_names <hopperpin.run.scenarios.RunConfig.field_names>`) over
a base scenario or configuration file::

    name = "speed_stiffness"     # stored with the table (default: the file's stem)
    scenario = "paper"           # the base: a shipped scenario (default "paper"), or
    # config = "../configs/paper.toml"   # a configuration file, relative to this file
    last_hops = 5                # the hop figures average over the last 5 hops (default 5)
    speed_tolerance = 0.1        # [m/s] "stable": each of them this close to the desired speed
    multipliers = false          # also each run's Floquet multipliers (default false)
    seed = 1                     # random samples only: the same seed, the same samples

    [set]                        # fields every run takes
    sim.duration = 8.0

    [grid]                       # every combination, the first field slowest
    controller.desired_speed = { start = 0.0, stop = 2.0, num = 9 }
    controller.decompression_stiffness = [4500, 5500, 6500, 7500, 8500]
    # ground.normal_stiffness = { start = 1e4, stop = 1e5, num = 5, scale = "log" }

A spec has exactly one of three tables:

* ``[grid]``: each field a list of values or a range ``{ start, stop, num }``
  (``scale = "log"`` spaces it geometrically); the runs are every combination,
  in the order of the fields, the last field fastest;
* ``[list]``: each field a list of values, all of the same length; run k takes
  the k-th value of each;
* ``[random]``: ``samples = N`` and each field ``{ low, high }`` (``scale =
  "log"`` for log-uniform); the samples are drawn from ``seed`` (required) with
  numpy's default generator, one row of uniform numbers per run, one column per
  field in the order given, so the same spec and seed give the same runs.

Dotted keys may be written bare (``sim.duration = 8.0`` inside ``[set]``) or
quoted (``"sim.duration" = 8.0``). An array field (``initial.q``, ``pushes``) can be set
in ``[set]`` but not swept; its elements can, by index from 0, in quoted keys:
``"initial.q[1]"``, ``"ground.profile.steps[0][1]"`` (the first step's height),
``"pushes[0].force[0]"`` (the first push's f_x; the pushes themselves set in ``[set]``).

Every value is checked by :meth:`RunConfig.with_overrides
<hopperpin.run.scenarios.RunConfig.with_overrides>`, the checks of a
configuration file, on every run's combination before any run starts; the
structure of the spec (its tables, ranges, lengths, settings) is checked here and,
for each kind of swept field, in :mod:`hopperpin.sweeps.axes`.
Each problem is a :class:`~hopperpin.exceptions.ConfigError` that names the
spec file, the field and the value, for example::

    sweeps/x.toml: controller.desired_speed = "fast": must be a number [m/s], not a string
    sweeps/x.toml: [grid] controller.desired_speed.num = 0: must be an integer >= 1
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hopperpin.exceptions import (
    ConfigError,
    ParameterError,
    StiffnessWarning,
    did_you_mean,
    type_name,
)
from hopperpin.run.config import load_config, read_toml
from hopperpin.run.fields import array_field
from hopperpin.run.scenarios import RunConfig, get_scenario
from hopperpin.sweeps.axes import Axis, _error, _is_count, _is_finite, _mode_axes

# Axis, with the axis kinds, is the spec's too: the type of SweepSpec.axes.
__all__ = ["MODES", "Axis", "SweepSpec", "load_sweep_spec", "sweep_spec_from_dict"]

#: The ways a spec lays out its runs, one table each.
MODES: tuple[str, ...] = ("grid", "list", "random")

#: Settings of a spec, their defaults and what they take.
_SETTINGS: dict[str, Any] = {"last_hops": 5, "speed_tolerance": 0.1, "multipliers": False}
_TOP_KEYS: tuple[str, ...] = ("name", "scenario", "config", "seed", *_SETTINGS, "set", *MODES)


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: its base configuration, its swept fields and every run's configuration.

    Attributes:
        name: The sweep's name.
        mode: One of :data:`MODES`.
        base: The base configuration with the ``[set]`` fields applied.
        fixed: The ``[set]`` fields, by dotted name.
        axes: The swept fields, in the spec's order.
        runs: Each run's swept values, by dotted name, in run order.
        configs: Each run's configuration (``base`` with its values).
        seed: The random samples' seed (``None`` when not given).
        last_hops: How many of the last hops the speed figures average over.
        speed_tolerance: The "stable" criterion's speed tolerance [m/s].
        multipliers: Whether each run's Floquet multipliers are wanted.
        source: The spec file (or what the spec came from).
    """

    name: str
    mode: str
    base: RunConfig
    fixed: Mapping[str, Any]
    axes: tuple[Axis, ...]
    runs: tuple[Mapping[str, Any], ...]
    configs: tuple[RunConfig, ...]
    seed: int | None = None
    last_hops: int = 5
    speed_tolerance: float = 0.1
    multipliers: bool = False
    source: str = "<spec>"

    def __len__(self) -> int:
        return len(self.runs)

    @property
    def fields(self) -> tuple[str, ...]:
        """The swept fields' dotted names."""
        return tuple(axis.field for axis in self.axes)

    def fingerprint(self, stability: str | None = None) -> str:
        """A digest of everything that decides the table: the base, the runs, the settings
        and the multipliers' function (by name), not the file or where the runs execute.

        A journal of finished runs (:mod:`hopperpin.sweeps.table`) is resumed only by
        a sweep of the same fingerprint.
        """
        from hopperpin import __version__

        document = {
            "format": 1,
            "hopperpin": __version__,
            "base": self.base.to_dict(),
            "runs": [dict(r) for r in self.runs],
            "last_hops": self.last_hops,
            "speed_tolerance": self.speed_tolerance,
            "stability": stability,
        }
        text = json.dumps(document, sort_keys=True, allow_nan=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        """JSON-able description (stored beside the table)."""
        return {
            "name": self.name,
            "mode": self.mode,
            "source": self.source,
            "runs": len(self),
            "seed": self.seed,
            "last_hops": self.last_hops,
            "speed_tolerance": self.speed_tolerance,
            "multipliers": self.multipliers,
            "fixed": dict(self.fixed),
            "axes": [
                {
                    "field": a.field,
                    "scale": a.scale,
                    "low": a.low,
                    "high": a.high,
                    "values": list(a.values) if self.mode == "grid" else None,
                }
                for a in self.axes
            ],
            "base": self.base.to_dict(),
        }


# --------------------------------------------------------------------------- reading
def load_sweep_spec(path: str | os.PathLike[str]) -> SweepSpec:
    """Read a sweep specification from a TOML file (the format: the module docstring).

    ``name`` defaults to the file's stem; a ``config`` path is relative to the
    file's folder.

    Raises:
        ConfigError: The file is missing, unreadable or not TOML, or the spec is
            malformed or sets a bad value; the message names the file, the field
            and the value.

    Warns:
        StiffnessWarning: Some runs' step is too large for their ground (one
            warning per distinct message, see :func:`sweep_spec_from_dict`).
    """
    spath = os.fspath(path)
    doc = read_toml(spath, what="sweep specification")
    doc.setdefault("name", Path(spath).stem)
    return sweep_spec_from_dict(doc, source=spath, folder=Path(spath).resolve().parent)


def sweep_spec_from_dict(
    doc: Mapping[str, Any],
    *,
    source: str = "<spec>",
    folder: str | os.PathLike[str] | None = None,
    base: RunConfig | None = None,
) -> SweepSpec:
    """A sweep specification from a mapping laid out as the TOML file is.

    ``sweep_spec_from_dict({"set": {"sim.duration": 5.0}, "grid":
    {"controller.desired_speed": [0.5, 1.0]}})``.

    Args:
        doc: The spec (the module docstring describes its keys).
        source: What the errors name as the spec's origin.
        folder: The folder a ``config`` path is relative to (default: the current one).
        base: The base configuration when ``doc`` names neither ``scenario`` nor ``config``
            (default: the ``paper`` scenario).

    Raises:
        ConfigError: As :func:`load_sweep_spec`.

    Warns:
        StiffnessWarning: Once per distinct message the runs' configurations raise
            (with the number of runs it concerns).
    """
    if not isinstance(doc, Mapping):
        raise _error(source, None, None, f"a sweep spec is a table, not {type_name(doc)}")
    for key in doc:
        if key not in _TOP_KEYS:
            raise _error(
                source,
                str(key),
                doc[key],
                "unknown top-level key" + did_you_mean(str(key), _TOP_KEYS, what="known"),
            )
    name = doc.get("name", "sweep")
    if not isinstance(name, str) or not name:
        raise _error(source, "name", name, "must be a non-empty string")
    settings = _settings(source, doc)
    seed = doc.get("seed")
    if seed is not None and not _is_count(seed, 0):
        raise _error(source, "seed", seed, "must be an integer >= 0, at most 2**63 - 1")
    base_cfg = _base(source, doc, folder, base)
    fixed = _fields(source, "set", doc.get("set", {}), base_cfg)
    base_cfg = _apply(base_cfg, fixed, source)

    modes = [m for m in MODES if m in doc]
    if len(modes) != 1:
        reason = (
            "nothing to sweep: give one table of [grid], [list] or [random]"
            if not modes
            else f"give one table of [grid], [list] or [random], not {len(modes)}"
        )
        raise _error(source, None, None, reason)
    mode = modes[0]
    table = doc[mode]
    if not isinstance(table, Mapping):
        raise _error(source, mode, table, f"must be a table [{mode}], not {type_name(table)}")
    table = dict(table)
    samples = table.pop("samples", None) if mode == "random" else None
    swept = _fields(source, mode, table, base_cfg)
    if not swept:
        raise _error(source, None, None, f"[{mode}] sweeps no field: give at least one")
    for field in swept:
        _check_sweepable(source, mode, field, swept[field], base_cfg)
        if field in fixed:
            raise _error(
                source, f"[{mode}] {field}", swept[field], "is also set in [set]: give it once"
            )
    axes, runs = _mode_axes(source, mode, swept, samples, seed, base_cfg)

    configs = _configs(base_cfg, runs, source)
    # The values as the configurations store them (an int given for a float is a float).
    runs = [{f: cfg.value_of(f) for f in swept} for cfg in configs]
    if mode == "grid":
        axes = tuple(
            Axis(a.field, tuple(_stored(base_cfg, a.field, v, source) for v in a.values), a.scale)
            for a in axes
        )
    else:
        axes = tuple(
            Axis(a.field, tuple(r[a.field] for r in runs), a.scale, a.low, a.high) for a in axes
        )
    return SweepSpec(
        name=name,
        mode=mode,
        base=base_cfg,
        fixed=fixed,
        axes=axes,
        runs=tuple(runs),
        configs=tuple(configs),
        seed=seed,
        source=source,
        **settings,
    )


def _settings(source: str, doc: Mapping[str, Any]) -> dict[str, Any]:
    out = {key: doc.get(key, default) for key, default in _SETTINGS.items()}
    n = out["last_hops"]
    if not _is_count(n, 1):
        raise _error(source, "last_hops", n, "must be an integer >= 1, at most 2**63 - 1")
    tol = out["speed_tolerance"]
    if not _is_finite(tol) or tol <= 0:
        raise _error(source, "speed_tolerance", tol, "must be a number > 0 [m/s]")
    out["speed_tolerance"] = float(tol)
    if not isinstance(out["multipliers"], bool):
        raise _error(source, "multipliers", out["multipliers"], "must be true or false")
    return out


def _base(source: str, doc: Mapping[str, Any], folder: Any, base: RunConfig | None) -> RunConfig:
    if "scenario" in doc and "config" in doc:
        raise _error(source, "config", doc["config"], "give either scenario or config, not both")
    if "config" in doc:
        path = doc["config"]
        if not isinstance(path, str) or not path:
            raise _error(source, "config", path, "must name a configuration file")
        p = Path(path).expanduser()
        if not p.is_absolute():
            p = Path(folder or ".").resolve() / p
        if not p.exists():
            raise _error(source, "config", path, f"no such configuration file ({p})")
        return load_config(p)
    if "scenario" in doc or base is None:
        try:
            return get_scenario(doc.get("scenario", "paper"))
        except ParameterError as exc:
            raise _error(source, "scenario", exc.value, exc.reason or str(exc)) from None
    return base


def _fields(source: str, table_name: str, table: Any, base: RunConfig) -> dict[str, Any]:
    """A table's fields by dotted name: nested tables are flattened until a field name.

    The ``controller.*`` fields are those of the controller kind the table names, or of
    ``base``'s kind."""
    if not isinstance(table, Mapping):
        raise _error(
            source, table_name, table, f"must be a table [{table_name}], not {type_name(table)}"
        )
    kind = table.get("controller_kind", base.controller_kind)
    try:
        names = set(RunConfig.field_names(kind))
        if kind != base.controller_kind:
            base = base.with_overrides({"controller_kind": kind})
    except ParameterError as exc:
        raise _error(
            source, f"[{table_name}] controller_kind", kind, str(exc.reason or exc)
        ) from None
    out: dict[str, Any] = {}

    def walk(prefix: str, value: Any) -> None:
        # An element of an array field (``pushes[0].force[0]``) is a field too.
        if prefix in names or "[" in prefix or not isinstance(value, Mapping):
            if prefix in out:  # once dotted (a table) and once quoted, say
                reason = "is given twice (as a dotted and as a quoted key?): give it once"
                raise ConfigError(
                    f"{source}: [{table_name}] {prefix} {reason}",
                    path=source,
                    field=prefix,
                    value=value,
                    reason=reason,
                )
            out[prefix] = value
            return
        for key, item in value.items():
            walk(f"{prefix}.{key}", item)

    for key, value in table.items():
        walk(str(key), value)
    for field in out:
        if field in _TOP_KEYS and field not in names:
            raise _error(
                source,
                f"[{table_name}] {field}",
                out[field],
                f"{field} is a top-level key of the spec, not of [{table_name}]: write it "
                "above the first table",
            )
        if field not in names:
            try:
                if "[" in field:  # an element: its index is checked on the base
                    array_field(field)
                    continue
                base.value_of(field)
            except ParameterError as exc:
                raise _error(
                    source, f"[{table_name}] {field}", out[field], str(exc.reason), limit=24
                ) from None
    return out


def _apply(base: RunConfig, overrides: dict[str, Any], source: str) -> RunConfig:
    if not overrides:
        return base
    return base.with_overrides(overrides, source=source)


def _check_sweepable(source: str, mode: str, field: str, value: Any, base: RunConfig) -> None:
    try:
        current = base.value_of(field)
    except ParameterError as exc:
        raise _error(source, f"[{mode}] {field}", value, str(exc.reason), limit=24) from None
    if isinstance(current, tuple):
        raise _error(
            source,
            f"[{mode}] {field}",
            value,
            "is an array field: it can be set in [set] but not swept (a table column holds "
            "one number per run); sweep its elements by index, e.g. initial.q[1]",
        )


def _configs(base: RunConfig, runs: list[dict[str, Any]], source: str) -> list[RunConfig]:
    """Every run's configuration, by :meth:`RunConfig.with_overrides`; its step-size warnings
    once per distinct message, with the count of runs."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", StiffnessWarning)
        configs = [base.with_overrides(run, source=source) for run in runs]
    counts: dict[str, int] = {}
    for w in caught:
        if issubclass(w.category, StiffnessWarning):
            text = str(w.message)
            counts[text] = counts.get(text, 0) + 1
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    for text, n in counts.items():
        suffix = "" if len(runs) == 1 else f" ({n} of {len(runs)} runs)"
        warnings.warn(text + suffix, StiffnessWarning, stacklevel=3)
    return configs


def _stored(base: RunConfig, field: str, value: Any, source: str) -> Any:
    """``value`` as a configuration stores it (an int for a float field is a float)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StiffnessWarning)
        return base.with_overrides({field: value}, source=source).value_of(field)
