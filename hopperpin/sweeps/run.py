"""Sweeps: many runs of a spec, batched on the engine, in this process, on this machine's
cores or on a Dask cluster, into one table; killed, a sweep resumes where it stopped.

:func:`run_sweep` takes a :class:`~hopperpin.sweeps.spec.SweepSpec` (read from TOML
by :func:`~hopperpin.sweeps.spec.load_sweep_spec`) and returns a
:class:`SweepResult`: one row per run (its outcome, hop figures and, on request,
Floquet multipliers; the columns: :mod:`hopperpin.sweeps.table`).

Where the runs execute. The work unit is a *chunk* of runs that share a model and
the simulation settings: a worker loads the model once and runs the chunk as one
:class:`~hopperpin.engine.batch.BatchSimulator` batch, on the engine's threads (which
release the GIL). The chunks go to (:mod:`hopperpin.sweeps.executors`)

* ``workers=0``: this process, the engine on every core;
* ``workers=N`` (default: one per core): N worker processes on this machine
  (``concurrent.futures.ProcessPoolExecutor``, started by *spawn*, nothing
  to set up), one engine thread each;
* ``scheduler="tcp://HOST:PORT"``: the workers of a Dask distributed cluster
  (the ``cluster`` extra: ``pip install 'hopperpin[cluster]'``), one engine thread
  per task; every worker needs hopperpin installed.

Each run's figures are a function of its configuration alone (the engine is
equal bit for bit whatever the batch), so the table is the same, byte for
byte, whichever executor ran it and however the runs were chunked.

Resuming. With an output folder, every chunk's rows go to the journal
(:class:`~hopperpin.sweeps.table.Journal`) as the chunk finishes; a sweep run
again into the same folder takes the runs from there and runs only the
others. Ctrl-C stops handing out chunks and abandons those under way (the
worker processes are ended, the batch in this process interrupted, the Dask
tasks cancelled), so the sweep ends at once; their runs are done on resuming,
and no run is journaled twice. One sweep at a time writes into a folder
(:class:`~hopperpin.sweeps.table.FolderLock`). The table (``sweep.csv``) and its
description (``sweep.json``) are written when every run is in the journal.

Multipliers. When the spec asks for them (``multipliers = true``), each run that
completed is handed to a stability function ``stability(cfg, hopper)``, by
default ``hopperpin.analysis.gait.gait_stability``, which returns an object with
``multipliers`` (complex, shape (n,)), ``accuracy`` and, optionally, ``status``.
On worker processes and Dask it must be importable by name (a module-level
function). A :class:`~hopperpin.exceptions.HopperpinError` it raises is written
in the run's ``stability_status``; any other exception stops the sweep.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hopperpin.exceptions import ConfigError, ParameterError, counted
from hopperpin.files import atomic_write, sigint_deferred
from hopperpin.sweeps.executors import (
    StabilityFunction,
    SweepError,
    _check_executor,
    _chunks,
    _Executor,
    _executor,
)
from hopperpin.sweeps.spec import SweepSpec
from hopperpin.sweeps.table import (
    METRIC_COLUMNS,
    RUN_COLUMN,
    STABILITY_COLUMNS,
    Column,
    FolderLock,
    Journal,
    column_descriptions,
    multiplier_columns,
    multiplier_count,
    read_table,
    write_table,
)

# StabilityFunction and SweepError, with the executors, are run_sweep's too: the type of its
# ``stability`` and what it raises when its workers fail.
__all__ = ["StabilityFunction", "SweepError", "SweepResult", "load_table", "run_sweep"]

#: The files a sweep writes into its folder.
TABLE_NAME = "sweep.csv"
DESCRIPTION_NAME = "sweep.json"
JOURNAL_NAME = "journal.jsonl"


@dataclass(frozen=True)
class SweepResult:
    """The outcome of :func:`run_sweep`.

    Attributes:
        status: ``"completed"`` (every run is in the table) or ``"interrupted"``.
        message: What happened, in one line.
        spec: The sweep.
        columns: The table's columns.
        rows: One row per finished run, in run order (every run when completed).
        resumed: Runs taken from the journal, not run again.
        executed: Runs this call ran.
        wall_time: This call's wall time [s].
        executor: Where the runs executed, in words.
        out: The output folder, if any.
        files: The files written (the table and its description).
    """

    status: str
    message: str
    spec: SweepSpec
    columns: tuple[Column, ...]
    rows: tuple[dict[str, Any], ...]
    resumed: int
    executed: int
    wall_time: float
    executor: str
    out: Path | None = None
    files: tuple[Path, ...] = ()

    @property
    def success(self) -> bool:
        """True when every run finished."""
        return self.status == "completed"

    def column(self, name: str) -> np.ndarray:
        """One column over the rows (float columns with NaN for a missing cell)."""
        kind = {c.name: c.kind for c in self.columns}.get(name)
        if kind is None:
            known = ", ".join(c.name for c in self.columns)
            raise ParameterError(f"no column {name!r} (columns: {known})", field="name", value=name)
        values = [row.get(name) for row in self.rows]
        if kind == "float":
            return np.array([math.nan if v is None else v for v in values], dtype=float)
        if kind == "int":
            return np.array(values, dtype=np.int64)
        if kind == "bool":
            return np.array(values, dtype=bool)
        return np.array(values, dtype=object)

    def counts(self) -> dict[str, int]:
        """Runs by status, and how many are ``stable``."""
        return _count(self.rows)

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write the table (see :mod:`hopperpin.sweeps.table`)."""
        return write_table(path, self.columns, self.rows)


# --------------------------------------------------------------------------- the sweep
def _default_stability(spec: SweepSpec) -> StabilityFunction:
    try:
        from hopperpin.analysis.gait import gait_stability  # type: ignore[import-not-found]
    except ImportError:
        reason = (
            "the multipliers need hopperpin.analysis.gait.gait_stability, which this installation "
            "does not have"
        )
        raise ConfigError(
            f"{spec.source}: multipliers = true: {reason}",
            path=spec.source,
            field="multipliers",
            value=True,
            reason=reason,
        ) from None
    return gait_stability  # type: ignore[no-any-return]


def _name(fn: Callable[..., Any]) -> str:
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', repr(fn))}"


def _table_columns(spec: SweepSpec, rows: Sequence[dict[str, Any]], stability: bool) -> tuple:
    swept = []
    for axis in spec.axes:
        values = [v for v in axis.values if v is not None]
        if values and all(isinstance(v, bool) for v in values):
            kind = "bool"
        elif values and all(isinstance(v, int) and not isinstance(v, bool) for v in values):
            kind = "int"
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            kind = "float"
        else:
            kind = "str"
        swept.append(Column(axis.field, kind, "", "swept field (RunConfig dotted name)"))
    columns = (RUN_COLUMN, *swept, *METRIC_COLUMNS)
    if stability:
        columns += (*STABILITY_COLUMNS, *multiplier_columns(multiplier_count(rows)))
    return columns


def run_sweep(
    spec: SweepSpec,
    *,
    out: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    stability: StabilityFunction | None = None,
    restart: bool = False,
    progress: bool = False,
) -> SweepResult:
    """Run every run of ``spec`` not yet in ``out``'s journal; the table when all are done.

    Args:
        spec: The sweep.
        out: The output folder (journal, ``sweep.csv``, ``sweep.json``); ``None``: keep
            the rows in memory only (nothing to resume from).
        workers: Worker processes on this machine (default: one per core); 0: in this
            process.
        scheduler: A Dask scheduler's address (``tcp://HOST:PORT``) instead.
        stability: The stability function of the multipliers (default, when the spec
            asks for them: ``hopperpin.analysis.gait.gait_stability``); given, the multipliers
            are computed whatever the spec says.
        restart: Discard the runs of a previous sweep in ``out`` and start over.
        progress: Show a progress bar on stderr.

    Returns:
        The result; ``status`` ``"interrupted"`` after Ctrl-C (the finished runs are
        in the journal, and running the same sweep again resumes).

    Raises:
        ParameterError: Bad ``workers`` or ``scheduler``, a scheduler that cannot be
            reached, multipliers asked for without a stability function.
        JournalMismatch: ``out`` holds the journal of another sweep (and not
            ``restart``).
        FolderInUse: Another sweep is running into ``out``.
        MissingOptionalDependency: A scheduler without dask.distributed installed.
    """
    wall0 = time.perf_counter()
    _check_executor(workers, scheduler)
    if stability is None and spec.multipliers:
        stability = _default_stability(spec)
    fingerprint = spec.fingerprint(None if stability is None else _name(stability))
    folder = None if out is None else Path(out)
    # One sweep at a time in a folder, from before a restart discards its files until
    # the table is written; the system releases the lock however the process ends.
    lock = None if folder is None else FolderLock(folder)
    try:
        journal = None
        done: dict[int, dict[str, Any]] = {}
        if folder is not None:
            if restart:
                for name in (JOURNAL_NAME, TABLE_NAME, DESCRIPTION_NAME):
                    (folder / name).unlink(missing_ok=True)
            journal = Journal(folder / JOURNAL_NAME, fingerprint, len(spec))
            done = dict(journal.done)
        resumed = len(done)
        todo = [i for i in range(len(spec)) if i not in done]
        executor = None
        interrupted = False
        try:
            if todo:
                executor = _executor(workers, scheduler)
                interrupted = _execute(executor, spec, todo, stability, journal, done, progress)
        finally:
            try:
                if executor is not None:
                    executor.close()
            finally:
                if journal is not None:
                    journal.close()
        where = executor.description if executor is not None else "nothing to run"
        return _Run(spec, folder, fingerprint, stability, where, wall0, resumed).result(
            done, interrupted
        )
    finally:
        if lock is not None:
            lock.release()


def _execute(
    executor: _Executor,
    spec: SweepSpec,
    todo: Sequence[int],
    stability: StabilityFunction | None,
    journal: Journal | None,
    done: dict[int, dict[str, Any]],
    progress: bool,
) -> bool:
    """Run the runs ``todo`` on ``executor`` into ``journal`` and ``done``; True when
    interrupted (Ctrl-C: no more chunks handed out, those under way abandoned)."""
    chunks = _chunks(spec, todo, executor.parallel)
    args = (spec.last_hops, spec.speed_tolerance, stability)
    bar = _bar(len(spec), len(spec) - len(todo), spec.name, progress)
    results = executor.results(chunks, args)
    try:
        for runs, rows in results:
            finished = list(zip(runs, rows, strict=True))
            with sigint_deferred():  # a chunk's rows are in the journal and counted, or not
                if journal is not None:
                    journal.append(finished)
                done.update(finished)
            bar.update(len(runs))
        bar.refresh()  # the last count drawn, however soon after the last update
    except KeyboardInterrupt:
        executor.stop()
        return True
    finally:
        results.close()
        bar.close()
    return False


@dataclass(frozen=True)
class _Run:
    """What a sweep's result is made of, besides its rows."""

    spec: SweepSpec
    folder: Path | None
    fingerprint: str
    stability: StabilityFunction | None
    where: str
    wall0: float
    resumed: int

    def result(self, done: dict[int, dict[str, Any]], interrupted: bool) -> SweepResult:
        """The result; with every run done, the table and its description written."""
        spec, folder = self.spec, self.folder
        rows = tuple(done[i] for i in sorted(done))
        columns = _table_columns(spec, rows, self.stability is not None)
        rows = tuple({**_swept(spec, i), **done[i], "run": i} for i in sorted(done))
        wall = time.perf_counter() - self.wall0
        executed = len(done) - self.resumed
        files: tuple[Path, ...] = ()
        if interrupted:
            message = f"interrupted: {len(done)} of {counted(len(spec), 'run')} finished"
            if folder is not None:
                message += f", kept in {folder / JOURNAL_NAME}; run the same sweep again to resume"
        else:
            if folder is not None:
                table = write_table(folder / TABLE_NAME, columns, rows)
                described = _describe(
                    folder / DESCRIPTION_NAME,
                    spec,
                    columns,
                    rows,
                    self.fingerprint,
                    self.stability,
                    self.where,
                    wall,
                    self.resumed,
                    executed,
                )
                files = (table, described)
            outcome = ", ".join(f"{n} {status}" for status, n in _count(rows).items())
            ran = "all from the journal"
            if executed:
                ran = f"{counted(executed, 'run')} now in {wall:.1f} s on {self.where}"
                ran += f", {self.resumed} from the journal" if self.resumed else ""
            message = f"{counted(len(spec), 'run')} ({outcome}); {ran}"
        status = "interrupted" if interrupted else "completed"
        return SweepResult(
            status,
            message,
            spec,
            columns,
            rows,
            self.resumed,
            executed,
            wall,
            self.where,
            folder,
            files,
        )


def _swept(spec: SweepSpec, i: int) -> dict[str, Any]:
    return dict(spec.runs[i])


def _count(rows: Sequence[dict[str, Any]]) -> dict[str, int]:
    out: dict[str, int] = {}
    for row in rows:
        out[row["status"]] = out.get(row["status"], 0) + 1
    out["stable"] = sum(bool(row["stable"]) for row in rows)
    return out


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def refresh(self) -> None:
        pass

    def close(self) -> None:
        pass


def _bar(total: int, initial: int, name: str, enabled: bool) -> Any:
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(
        total=total, initial=initial, unit="run", desc=f"sweep {name}", file=sys.stderr, leave=False
    )


def _describe(
    path: Path,
    spec: SweepSpec,
    columns: Sequence[Column],
    rows: Sequence[dict[str, Any]],
    fingerprint: str,
    stability: StabilityFunction | None,
    where: str,
    wall: float,
    resumed: int,
    executed: int,
) -> Path:
    """``sweep.json``: the spec, the columns' units and meanings, the counts, how it ran."""
    from hopperpin import __version__

    document = {
        "table": TABLE_NAME,
        "fingerprint": fingerprint,
        "hopperpin_version": __version__,
        "spec": spec.to_dict(),
        "stability_function": None if stability is None else _name(stability),
        "columns": column_descriptions(columns),
        "counts": _count(rows),
        "executor": where,
        "wall_time": wall,
        "runs_resumed": resumed,
        "runs_executed": executed,
    }
    with atomic_write(path, "w") as handle:
        json.dump(_finite(document), handle, indent=1)
        handle.write("\n")
    return path


def _finite(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def load_table(out: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """The table of the finished sweep in folder ``out``, by column
    (:func:`hopperpin.sweeps.table.read_table`)."""
    return read_table(Path(out) / TABLE_NAME)
