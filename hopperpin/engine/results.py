"""The results of a run: arrays, status, events, and save/load.

A :class:`SimResult` is what :func:`hopperpin.engine.sim.simulate` returns, in the
spirit of scipy's ``OdeResult``: a status and a message, time series as numpy
arrays, and the phase events. It is saved to ``.npz`` (never pickled) and
exported to CSV; :meth:`SimResult.load` checks the format version and every
array's shape and dtype, and raises :class:`~hopperpin.exceptions.ResultsFormatError` on
anything else.

Samples. Every channel's first axis is the sample: sample 0 is the initial
state at t[0] = t0; sample k is the state after ``k * log_every`` physics steps
(by the run's ``SimParams.integrator``, :mod:`hopperpin.engine.integrators`). The forces,
torques, accelerations and contact modes of a sample are those held over the physics
step that *ends* at t[k] (computed within it: at its mid-step state for the midpoint
scheme, at its start for semi-implicit Euler); at sample 0, where no step has been
taken, they are zero (``tau`` holds the controller's output at t0). The cumulative
channels (``contact_impulse``, ``actuator_work``, ``contact_work``, ``push_work``) sum
over every physics step, logged or not. Hence, with ``log_every = 1``,
``contact_impulse[k] = sum_{j<=k} dt * contact_force[j]``, and the robot's linear
momentum change over any span equals the logged contact and push impulses plus
``m g`` times the span, up to the scheme's error (tests/engine/test_sim.py,
tests/world/test_terrain.py).
"""

from __future__ import annotations

import json
import math
import os
import types
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, BinaryIO, Union, get_args, get_origin, get_type_hints

import numpy as np

from hopperpin import seam
from hopperpin.engine.hops import HOP_DTYPE
from hopperpin.exceptions import ParameterError, ResultsFormatError, format_number
from hopperpin.files import NotRegularFileError, atomic_write, json_default, open_regular
from hopperpin.params import (
    ControllerParams,
    FlightPlan,
    GroundParams,
    GroundProfile,
    Push,
    SimParams,
)
from hopperpin.robot.model import HopperModel, load_model

#: Version of the ``.npz`` layout; bumped whenever a channel changes meaning.
FORMAT_VERSION = 2

#: Run outcomes (declared in :mod:`hopperpin.seam`).
STATUSES: tuple[str, ...] = seam.STATUSES

#: The channels computed from the loop's samples after the run
#: (:mod:`hopperpin.engine.derived`), as name -> (shape after the sample axis, dtype, unit,
#: description).
DERIVED_CHANNELS: dict[str, tuple[tuple[int, ...], str, str, str]] = {
    "hip": ((2,), "f8", "m", "hip position (x, z) at t"),
    "hip_velocity": ((2,), "f8", "m/s", "hip velocity (x, z) at t"),
    "hip_acceleration": ((2,), "f8", "m/s^2", "hip acceleration (x, z) from q, v and a"),
    "ankle": ((2,), "f8", "m", "ankle position (x, z) at t"),
    "com": ((2,), "f8", "m", "centre of mass (x, z) at t"),
    "com_velocity": ((2,), "f8", "m/s", "centre-of-mass velocity (x, z) at t"),
    "contact_points": ((2, 2), "f8", "m", "[heel, toe] x [x, z] world positions of H1, H2 at t"),
    "zmp_cop": (
        (),
        "f8",
        "m",
        "centre of pressure of contact_force, world x (NaN if sum f_z <= 1e-9 N)",
    ),
    "zmp_point_mass": (
        (),
        "f8",
        "m",
        "ZMP of the point-mass model, eq. (22), world x (NaN in the flight phase)",
    ),
    "kinetic_energy": ((), "f8", "J", "kinetic energy T, eq. (14), at t"),
    "potential_energy": ((), "f8", "J", "potential energy V, eq. (15), at t"),
    "ground_energy": ((), "f8", "J", "elastic energy stored in the ground springs"),
}

#: Every logged channel, as name -> (shape after the sample axis, dtype, unit, description):
#: the loop's (:data:`hopperpin.seam.LOOP_CHANNELS`, which both engines record), then the
#: derived ones. "the step" is the physics step that ends at t[k] (see the module
#: docstring).
CHANNELS: dict[str, tuple[tuple[int, ...], str, str, str]] = {
    **{c.name: (c.shape, c.dtype, c.unit, c.description) for c in seam.LOOP_CHANNELS},
    **DERIVED_CHANNELS,
}

#: The first bytes of a zip archive (an ``.npz``; the second one is an empty archive).
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
#: The first bytes of a single ``.npy`` array.
_NPY_MAGIC = b"\x93NUMPY"


def _brief(exc: BaseException, named: bool = False) -> str:
    """An exception's text for a message, in one line and at most about 80 characters (a
    damaged archive's error can quote kilobytes of it)."""
    text = " ".join(str(exc).split())
    text = f"{type(exc).__name__}: {text}" if named else text
    return text if len(text) <= 80 else text[:77] + "..."


def _read_npz(src: Path) -> dict[str, np.ndarray]:
    """Every array of an ``.npz``, refusing pickles, as ResultsFormatError on any failure."""
    try:
        handle = open_regular(src)
    except FileNotFoundError as exc:
        raise ResultsFormatError(f"{src}: no such results file") from exc
    except IsADirectoryError as exc:
        raise ResultsFormatError(f"{src}: a folder, not a hopperpin results file") from exc
    except NotRegularFileError as exc:
        raise ResultsFormatError(f"{src}: {exc.strerror}; results are read from files") from exc
    except OSError as exc:
        raise ResultsFormatError(f"{src}: cannot read: {exc.strerror or exc}") from exc
    with handle:
        return _read_archive(src, handle)


def _read_archive(src: Path, handle: BinaryIO) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` open in ``handle`` (see :func:`_read_npz`)."""
    head = handle.read(6)
    handle.seek(0)
    if head.startswith(_NPY_MAGIC):
        raise ResultsFormatError(f"{src}: a single .npy array, not a .npz results file")
    if not head.startswith(_ZIP_MAGIC):
        what = "an empty file" if not head else "not an .npz archive"
        raise ResultsFormatError(f"{src}: not a hopperpin results file ({what})")
    try:
        npz = np.load(handle, allow_pickle=False)
    except Exception as exc:  # a damaged zip archive, OSError
        raise ResultsFormatError(
            f"{src}: not a readable .npz results file: corrupted, truncated or of another "
            f"kind ({_brief(exc, named=True)})"
        ) from exc
    if not isinstance(npz, np.lib.npyio.NpzFile):
        raise ResultsFormatError(f"{src}: a single .npy array, not a .npz results file")
    contents: dict[str, np.ndarray] = {}
    with npz:
        try:
            names = list(npz.files)
        except Exception as exc:
            raise ResultsFormatError(f"{src}: corrupted .npz archive ({_brief(exc)})") from exc
        for name in names:
            try:
                contents[name] = npz[name]
            except ValueError as exc:
                if "pickle" in str(exc):
                    raise ResultsFormatError(
                        f"{src}: entry {name!r} is an object array, which hopperpin never "
                        f"writes and will not unpickle"
                    ) from exc
                raise ResultsFormatError(
                    f"{src}: entry {name!r} is corrupted or truncated ({_brief(exc)})"
                ) from exc
            except Exception as exc:  # zipfile.BadZipFile, zlib.error, EOFError ...
                raise ResultsFormatError(
                    f"{src}: entry {name!r} is corrupted or truncated ({_brief(exc, named=True)})"
                ) from exc
    return contents


#: Channels that may hold NaN (a centre of pressure with no load, the point-mass ZMP in
#: flight); every other float channel is finite in every sample a run records.
_MAY_BE_NAN = ("zmp_cop", "zmp_point_mass")
#: How many values each integer-coded channel takes, from 0 (``Phase``,
#: ``ContactMode``; tests/cli/test_hostile.py holds them to the enums).
CODES = {"phase": 3, "contact_mode": 3}


def _first(mask: np.ndarray) -> int:
    """The first sample (first axis) where ``mask`` holds anywhere."""
    return int(np.argmax(mask.reshape(mask.shape[0], -1).any(axis=1)))


def _check_values(src: Path, arrays: dict[str, np.ndarray], events: np.ndarray) -> None:
    """Refuse values no run records: a time that is not finite or does not increase
    strictly, a non-finite state, a code out of range, an event of an unknown kind.

    Raises:
        ResultsFormatError: Naming the channel, the sample and the value.
    """
    t = arrays["t"]
    for name, (_, dtype, _, _) in CHANNELS.items():
        arr = arrays[name]
        if dtype == "f8":
            bad = np.isinf(arr) if name in _MAY_BE_NAN else ~np.isfinite(arr)
            what = "infinite" if name in _MAY_BE_NAN else "not finite"
        elif name in CODES:
            bad = (arr < 0) | (arr >= CODES[name])
            what = f"not a code 0 to {CODES[name] - 1}"
        else:
            continue
        if bad.any():
            k = _first(bad)
            value = arr[k][bad[k]].flat[0] if arr.ndim > 1 else arr[k]
            raise ResultsFormatError(
                f"{src}: channel {name!r} is {what} at sample {k} ({format_number(value.item())}); "
                "not results a run records"
            )
    if len(t) > 1:
        steps = np.diff(t)
        if not (steps > 0).all():
            k = int(np.argmax(~(steps > 0)))
            raise ResultsFormatError(
                f"{src}: channel 't' does not increase at sample {k + 1} "
                f"({t[k]:.6g} s, then {t[k + 1]:.6g} s); a run's times increase strictly"
            )
    for key, ok in (
        ("t", np.isfinite(events["t"])),
        ("point", np.isin(events["point"], (0, 1))),
        ("kind", np.isin(events["kind"], (0, 1))),
    ):
        if not ok.all():
            k = int(np.argmax(~ok))
            raise ResultsFormatError(
                f"{src}: event {k} has {key} = {format_number(events[key][k].item())}; "
                "not an event a run records (point and kind are 0 or 1)"
            )


#: Keys of the ``.npz`` that are not channels.
_HEADER_KEYS = ("format_version", "status", "message", "record", "events", "hops")


def _scalar(src: Path, contents: dict[str, np.ndarray], key: str, kind: str) -> Any:
    """A 0-d header entry of the given dtype kind ('i' integer, 'U' text)."""
    if key not in contents:
        raise ResultsFormatError(f"{src}: the header entry {key!r} is missing")
    arr = contents[key]
    if arr.shape != () or arr.dtype.kind != kind:
        raise ResultsFormatError(
            f"{src}: the header entry {key!r} has shape {arr.shape} and dtype {arr.dtype}, "
            f"expected a single {'integer' if kind == 'i' else 'string'}"
        )
    return arr.item()


@dataclass(frozen=True)
class RunRecord:
    """How a run was made: what every reader of a result needs, typed.

    Attributes:
        engine: ``"compiled"`` or ``"reference"``.
        sim: The simulation settings.
        ground: The ground law's parameters and the ground's shape.
        controller: The controller's class name.
        controller_kind: The registered kind it was built as
            (:mod:`hopperpin.control.registry`), if the run came from a configuration.
        controller_params: The hopping controller's parameters (None for the others).
        flight_plan: Its flight plan (None for the others).
        total_mass: The robot's mass [kg].
        gravity: g [m/s^2].
        support: Heel and toe x in the foot frame, from the ankle [m].
        urdf: The robot description the run used.
        steps: Physics steps taken.
        wall_time: Wall-clock time of the run [s] (a batch's: the whole batch's).
        events_located: Controller events located inside a step.
        pushes: The external pushes on the body.
        scenario: The scenario's name, if the run came from one.
        config: The run's configuration (``RunConfig.to_dict()``), if it came from one.
        batch_index, batch_size: The hopper's place in its batch.
        extra: Anything else the caller stored (JSON-able).
    """

    engine: str
    sim: SimParams
    ground: GroundParams
    controller: str
    total_mass: float
    gravity: float
    support: tuple[float, float]
    urdf: str
    steps: int = 0
    wall_time: float = 0.0
    events_located: int = 0
    controller_params: ControllerParams | None = None
    flight_plan: FlightPlan | None = None
    controller_kind: str | None = None
    pushes: tuple[Push, ...] = ()
    scenario: str | None = None
    config: dict[str, Any] | None = None
    batch_index: int = 0
    batch_size: int = 1
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def dt(self) -> float:
        """The physics step [s]."""
        return self.sim.dt

    def load_model(self) -> HopperModel:
        """The robot model the run used, if its URDF is still there, else the shipped one."""
        if self.urdf and Path(self.urdf).is_file():
            return load_model(self.urdf)
        return load_model()

    def to_json(self) -> str:
        """The record as JSON (what :meth:`SimResult.save` stores)."""
        return json.dumps(asdict(self), sort_keys=True, default=json_default)

    @classmethod
    def from_json(cls, text: str, source: str = "") -> RunRecord:
        """The record :meth:`to_json` wrote.

        Raises:
            ResultsFormatError: Not valid JSON, a field missing or of a bad value.
        """
        where = f"{source}: " if source else ""
        try:
            d = json.loads(text)
        except ValueError as exc:
            raise ResultsFormatError(
                f"{where}the run record is not valid JSON ({_brief(exc)})"
            ) from exc
        if not isinstance(d, dict):
            raise ResultsFormatError(f"{where}the run record is not a JSON object")
        try:
            known = {f.name for f in fields(cls)}
            unknown = set(d) - known
            if unknown:
                raise TypeError(f"unknown fields {sorted(unknown)}")
            d["sim"] = SimParams(**d["sim"])
            ground = dict(d["ground"])
            if isinstance(ground.get("profile"), dict):
                ground["profile"] = GroundProfile(**ground["profile"])
            d["ground"] = GroundParams(**ground)
            d["pushes"] = tuple(Push(**p) for p in d.get("pushes", ()))
            for key, kind in (("controller_params", ControllerParams), ("flight_plan", FlightPlan)):
                if d.get(key) is not None:
                    d[key] = kind(**d[key])
            d["support"] = tuple(float(x) for x in d["support"])
            _check_record_kinds(d)
            return cls(**d)
        except (KeyError, TypeError, ValueError, ParameterError) as exc:
            raise ResultsFormatError(
                f"{where}the run record is incomplete or bad ({_brief(exc)})"
            ) from exc


def _check_record_kinds(d: dict[str, Any]) -> None:
    """Refuse a record field of the wrong kind, by the field's annotation (an integer where
    the URDF's path belongs); a float field takes an integer but must be finite.

    Raises:
        TypeError, ValueError: Naming the field.
    """
    names = {str: "a string", int: "an integer", float: "a number", dict: "a table"}
    for key, hint in get_type_hints(RunRecord).items():
        union = get_origin(hint) in (Union, types.UnionType)  # str | None
        kinds = [get_origin(k) or k for k in (get_args(hint) if union else (hint,))]
        value = d.get(key)
        if (
            key not in d
            or not any(k in names for k in kinds)
            or (value is None and type(None) in kinds)
        ):
            continue  # a parameter object (checked by its own class), or an allowed None
        if float in kinds and isinstance(value, (int, float)) and not isinstance(value, bool):
            try:
                d[key] = float(value)
            except OverflowError:
                d[key] = math.inf
            if not math.isfinite(d[key]):
                raise ValueError(f"{key} = {format_number(value)} is not finite")
        elif isinstance(value, bool) or not isinstance(
            value, tuple(k for k in kinds if k in names)
        ):
            raise TypeError(f"{key} must be {' or '.join(names[k] for k in kinds if k in names)}")
    if not all(np.isfinite(d["support"])):
        raise ValueError("support is not finite")


def _channel(name: str) -> property:
    shape, _, unit, description = CHANNELS[name]
    axes = f", shape (N, {', '.join(map(str, shape))})" if shape else ", shape (N,)"
    doc = f"{description} [{unit}]{axes}." if unit else f"{description}{axes}."
    return property(lambda self: self.arrays[name], doc=doc)


@dataclass
class SimResult:
    """What a run produced.

    Every channel of ``CHANNELS`` is an attribute too (``result.q``, ``result.hip``, ...),
    with its unit and shape in its docstring.

    Attributes:
        status: One of ``STATUSES``.
        message: A human-readable account of how the run ended.
        arrays: Every channel of ``CHANNELS``, first axis = sample.
        events: Contact events, a structured array with fields ``t`` [s],
            ``point`` (0 heel, 1 toe) and ``kind`` (0 touchdown, 1 lift-off).
        hops: Every complete hop cycle, recorded from every physics step whatever the
            logging (:data:`hopperpin.engine.hops.HOP_DTYPE`; see :mod:`hopperpin.engine.hops`).
        record: How the run was made (:class:`RunRecord`).
    """

    status: str
    message: str
    arrays: dict[str, np.ndarray]
    record: RunRecord
    events: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=EVENT_DTYPE))
    hops: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=HOP_DTYPE))

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ResultsFormatError(f"unknown status {self.status!r}; expected one of {STATUSES}")

    def __repr__(self) -> str:
        t = self.arrays.get("t")
        span = f", t = {t[0]:g} to {t[-1]:g} s" if t is not None and len(t) else ""
        return (
            f"SimResult(status={self.status!r}, samples={len(self)}{span}, "
            f"hops={len(self.hops)}, engine={self.record.engine!r})"
        )

    @property
    def success(self) -> bool:
        """True if the run completed its duration."""
        return self.status == "completed"

    def __len__(self) -> int:
        return int(self.arrays["t"].shape[0])

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the results to ``path`` (.npz, atomically). Returns the path."""
        target = Path(path)
        clash = [k for k in self.arrays if k in _HEADER_KEYS]
        if clash:
            raise ResultsFormatError(f"arrays may not be named {clash}: those are header keys")
        payload: dict[str, np.ndarray] = {k: np.asarray(v) for k, v in self.arrays.items()}
        payload["events"] = np.asarray(self.events, dtype=EVENT_DTYPE)
        payload["hops"] = np.asarray(self.hops, dtype=HOP_DTYPE)
        payload["format_version"] = np.array(FORMAT_VERSION, dtype=np.int64)
        payload["status"] = np.array(self.status)
        payload["message"] = np.array(self.message)
        payload["record"] = np.array(self.record.to_json())
        with atomic_write(target) as handle:
            np.savez_compressed(handle, **payload)
        return target

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> SimResult:
        """Read results written by :meth:`save`.

        Every channel of ``CHANNELS`` must be present with its shape and dtype
        and the same number of samples; other arrays in the file are kept too.

        Raises:
            ResultsFormatError: The file is missing, corrupted, truncated, of
                another format version, holds an object (pickled) array, or
                lacks a channel or has one of the wrong shape or dtype.
        """
        src = Path(path)
        contents = _read_npz(src)
        if "format_version" not in contents:
            raise ResultsFormatError(
                f"{src}: no format_version entry; not a hopperpin results file"
            )
        version = _scalar(src, contents, "format_version", "i")
        if version != FORMAT_VERSION:
            raise ResultsFormatError(
                f"{src}: results format version {version}, "
                f"this hopperpin reads version {FORMAT_VERSION}"
            )
        status = _scalar(src, contents, "status", "U")
        message = _scalar(src, contents, "message", "U")
        record = RunRecord.from_json(_scalar(src, contents, "record", "U"), str(src))
        if "hops" not in contents:
            raise ResultsFormatError(f"{src}: the hops entry is missing")
        hops = contents["hops"]
        if hops.dtype != HOP_DTYPE or hops.ndim != 1:
            raise ResultsFormatError(
                f"{src}: hops have shape {hops.shape} and dtype {hops.dtype}, "
                f"expected (n,) and the dtype of hopperpin.engine.hops.HOP_DTYPE"
            )
        if "events" not in contents:
            raise ResultsFormatError(f"{src}: the events entry is missing")
        events = contents["events"]
        if events.dtype != EVENT_DTYPE or events.ndim != 1:
            raise ResultsFormatError(
                f"{src}: events have shape {events.shape} and dtype {events.dtype}, "
                f"expected (n,) and {EVENT_DTYPE}"
            )
        arrays: dict[str, np.ndarray] = {}
        n = None
        for name, (shape, dtype, _, _) in CHANNELS.items():
            if name not in contents:
                raise ResultsFormatError(f"{src}: channel {name!r} is missing")
            arr = contents[name]
            n = arr.shape[0] if n is None and arr.ndim > 0 else n
            if arr.shape != (n, *shape) or arr.dtype != np.dtype(dtype):
                raise ResultsFormatError(
                    f"{src}: channel {name!r} has shape {arr.shape} and dtype {arr.dtype}, "
                    f"expected {(n, *shape)} and {np.dtype(dtype)}"
                )
            arrays[name] = arr
        for name, arr in contents.items():
            if name not in arrays and name not in _HEADER_KEYS:
                arrays[name] = arr
        if status not in STATUSES:
            raise ResultsFormatError(
                f"{src}: unknown status {status!r}; expected one of {STATUSES}"
            )
        _check_values(src, arrays, events)
        return cls(
            status=status, message=message, arrays=arrays, record=record, events=events, hops=hops
        )

    def columns(self) -> dict[str, np.ndarray]:
        """Every channel flattened to named 1-D columns (for CSV and data frames)."""
        cols: dict[str, np.ndarray] = {}
        for name, arr in self.arrays.items():
            if arr.ndim == 1:
                cols[name] = arr
                continue
            flat = arr.reshape(arr.shape[0], -1)
            for j in range(flat.shape[1]):
                cols[f"{name}_{_suffix(name, arr.shape[1:], j)}"] = flat[:, j]
        return cols

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write every channel as CSV columns (atomically). Returns the path.

        A header row of the column names of :meth:`columns`, then one row per
        sample, each line ending in a newline. Floats are written with 17 significant
        digits (``%.17g``), which read back to the same float (NaN as ``nan``,
        infinities as ``inf``, ``-inf``); integer channels as integers. Each row
        is formatted by one format string, a block of rows at a time, with no
        loop over values in Python.
        """
        cols = self.columns()
        names = list(cols)
        data = np.column_stack([cols[k].astype(float) for k in names])
        row = ",".join("%d" if cols[k].dtype.kind in "iub" else "%.17g" for k in names) + "\n"
        with atomic_write(path, "w") as handle:
            handle.write(",".join(names) + "\n")
            for start in range(0, len(data), _CSV_BLOCK):
                block = data[start : start + _CSV_BLOCK].tolist()
                handle.write("".join([row % tuple(values) for values in block]))
        return Path(path)


for _name in CHANNELS:
    setattr(SimResult, _name, _channel(_name))


#: Rows formatted at a time by :meth:`SimResult.to_csv`.
_CSV_BLOCK = 4096


EVENT_DTYPE = np.dtype([("t", "f8"), ("point", "i1"), ("kind", "i1")])

_AXIS_NAMES = {
    "q": ("x", "z", "beta", "theta1", "theta2", "theta3"),
    "v": ("x", "z", "beta", "theta1", "theta2", "theta3"),
    "a": ("x", "z", "beta", "theta1", "theta2", "theta3"),
    "tau": ("ankle", "knee", "hip"),
    "contact_mode": ("heel", "toe"),
}


def _suffix(name: str, shape: tuple[int, ...], j: int) -> str:
    if name in _AXIS_NAMES:
        return _AXIS_NAMES[name][j]
    if shape == (2, 2):
        point, comp = divmod(j, 2)
        comps = ("x", "z")
        return f"{('heel', 'toe')[point]}_{comps[comp]}"
    if shape == (2,):
        return ("x", "z")[j]
    return str(j)
