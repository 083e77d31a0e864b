"""Sweeps: many runs of a spec, batched on the engine, in this process, on this machine's
cores or on a Dask cluster, into one table; killed, a sweep resumes where it stopped.

:func:`run_sweep` takes a :class:`~hopperpin.sweeps.spec.SweepSpec` (read from TOML
by :func:`~hopperpin.sweeps.spec.load_sweep_spec`) and returns a
:class:`SweepResult`: one row per run (its outcome, hop figures and, on request,
Floquet multipliers; the columns: :mod:`hopperpin.sweeps.table`).

Where the runs execute. The work unit is a *chunk* of runs that share a model and
the simulation settings: a worker loads the model once and runs the chunk as one
:class:`~hopperpin.engine.batch.BatchSimulator` batch, on the engine's threads (which
release the GIL). The chunks go to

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

import abc
import concurrent.futures as cf
import contextlib
import json
import math
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from hopperpin.engine.batch import BatchSimulator
from hopperpin.exceptions import (
    ConfigError,
    HopperpinError,
    MissingOptionalDependency,
    ParameterError,
    counted,
)
from hopperpin.files import atomic_write, sigint_deferred
from hopperpin.robot.model import HopperModel
from hopperpin.run.scenarios import RunConfig
from hopperpin.sweeps.cluster import check_scheduler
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
    run_row,
    stability_missing,
    stability_row,
    write_table,
)

__all__ = ["StabilityFunction", "SweepError", "SweepResult", "load_table", "run_chunk", "run_sweep"]

#: The type of a stability function, (RunConfig, HopperModel) -> an object with
#: ``multipliers``, ``accuracy`` and optionally ``status``.
StabilityFunction = Callable[[RunConfig, HopperModel], Any]

#: The files a sweep writes into its folder.
TABLE_NAME = "sweep.csv"
DESCRIPTION_NAME = "sweep.json"
JOURNAL_NAME = "journal.jsonl"

#: The most runs in one chunk (a chunk's rows reach the journal together).
MAX_CHUNK = 32
#: How long to try to reach a Dask scheduler [s].
SCHEDULER_TIMEOUT = 10.0


class SweepError(HopperpinError, RuntimeError):
    """A sweep could not go on: its workers failed (the finished runs stay in the journal)."""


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


# --------------------------------------------------------------------------- the work
_MODELS: dict[str | None, HopperModel] = {}


def _model(path: str | None) -> HopperModel:
    """The model of ``path``, loaded once per process."""
    if path not in _MODELS:
        _MODELS[path] = RunConfig(model_path=path).load_model()
    return _MODELS[path]


def run_chunk(
    configs: Sequence[RunConfig],
    last_hops: int,
    speed_tolerance: float,
    stability: StabilityFunction | None = None,
    threads: int = 1,
) -> list[dict[str, Any]]:
    """Run configurations that share a model and simulation settings as one engine batch;
    one row each (:func:`hopperpin.sweeps.table.run_row`, and the multipliers' columns
    when ``stability`` is given). What every executor runs.

    The samples are not logged (only sample 0 and the final state): the hop record,
    from every physics step, and the outcome are the same whatever the logging.

    Raises:
        KeyboardInterrupt: The batch was interrupted (its runs did not finish).
    """
    first = configs[0]
    for cfg in configs[1:]:
        if cfg.sim != first.sim or cfg.model_path != first.model_path:
            raise ParameterError(
                "a chunk's runs must share sim and model.path", field="configs", value=cfg
            )
    hopper = _model(first.model_path)
    sim = replace(first.sim, log_every=max(1, first.sim.n_steps))
    batch = BatchSimulator(
        hopper,
        [cfg.build_controller(hopper) for cfg in configs],
        [cfg.ground for cfg in configs],
        sim,
        num_threads=max(1, min(threads, len(configs))),
        pushes=[cfg.pushes for cfg in configs],
    )
    results = batch.run(
        np.array([cfg.initial.q for cfg in configs]),
        np.array([cfg.initial.v for cfg in configs]),
        derived=False,
    )
    if any(r.status == "interrupted" for r in results):
        raise KeyboardInterrupt
    rows = []
    for cfg, result in zip(configs, results, strict=True):
        row = run_row(result, cfg, last_hops=last_hops, speed_tolerance=speed_tolerance)
        if stability is not None:
            row.update(_stability(stability, cfg, hopper, result.status))
        rows.append(row)
    return rows


def _stability(
    stability: StabilityFunction, cfg: RunConfig, hopper: HopperModel, status: str
) -> dict[str, Any]:
    if status != "completed":
        return stability_missing(f"skipped: the run {status}")
    try:
        outcome = stability(cfg, hopper)
    except HopperpinError as exc:
        return stability_missing("error: " + " ".join(str(exc).split()))
    return stability_row(outcome)


# --------------------------------------------------------------------------- executors
Chunk = tuple[tuple[int, ...], tuple[RunConfig, ...]]


def _chunks(spec: SweepSpec, todo: Sequence[int], parallel: int) -> list[Chunk]:
    """The runs to do in chunks that share sim and model, about 4 per parallel slot each."""
    size = max(1, min(MAX_CHUNK, math.ceil(len(todo) / (4 * max(1, parallel)))))
    groups: dict[Any, list[int]] = {}
    for i in todo:
        cfg = spec.configs[i]
        groups.setdefault((cfg.sim, cfg.model_path), []).append(i)
    out = []
    for runs in groups.values():
        for k in range(0, len(runs), size):
            part = tuple(runs[k : k + size])
            out.append((part, tuple(spec.configs[i] for i in part)))
    return out


class _Executor(abc.ABC):
    """Runs chunks; yields (runs, rows) as they finish."""

    description = ""
    parallel = 1
    threads = 1

    @abc.abstractmethod
    def results(
        self, chunks: list[Chunk], args: tuple[Any, ...]
    ) -> Iterator[tuple[tuple[int, ...], list[dict[str, Any]]]]:
        """Each chunk's runs and their table rows, in the order they finish."""

    def close(self) -> None:  # noqa: B027 - nothing to release by default (in this process)
        """Release the workers."""

    def stop(self) -> None:  # noqa: B027 - nothing under way by default (in this process)
        """Abandon the chunks under way at once and release the workers (after Ctrl-C)."""


class _InProcess(_Executor):
    def __init__(self) -> None:
        self.threads = os.cpu_count() or 1
        self.description = f"this process, {self.threads} engine threads"

    def results(self, chunks, args):  # type: ignore[no-untyped-def]
        for runs, configs in chunks:
            yield runs, run_chunk(configs, *args, threads=self.threads)


def _init_worker() -> None:
    """A worker process leaves Ctrl-C to the sweep (which stops handing out chunks), and
    ends when the process that started it ends, even killed (its chunk would go nowhere:
    the runs are redone on resuming)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if parent is not None:

        def watch() -> None:
            multiprocessing.connection.wait([parent.sentinel])
            os._exit(1)

        threading.Thread(target=watch, name="hopperpin-parent-watch", daemon=True).start()


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ctrl-C ignored in this block (when in the main thread, where signals are handled)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _Processes(_Executor):
    def __init__(self, workers: int) -> None:
        self.parallel = workers
        self.threads = max(1, (os.cpu_count() or 1) // workers)
        self.description = f"{workers} worker processes on this machine"
        self._pool = cf.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
        )
        self._stopped = False

    def results(self, chunks, args):  # type: ignore[no-untyped-def]
        # The workers are spawned by the submissions: with Ctrl-C ignored meanwhile, they
        # start with it ignored (an ignored signal stays so across exec).
        with _sigint_ignored():
            futures = {
                self._pool.submit(run_chunk, configs, *args, threads=self.threads): runs
                for runs, configs in chunks
            }
        try:
            for future in cf.as_completed(futures):
                yield futures[future], future.result()
        except cf.process.BrokenProcessPool as exc:
            raise SweepError(
                "a worker process ended abruptly; a script that runs a sweep on worker "
                "processes must run it under if __name__ == '__main__': (they are started "
                "by spawn, which imports the script), or give workers=0"
            ) from exc

    def stop(self) -> None:
        """End the worker processes now (this executor's own, by their process objects):
        the chunks under way are abandoned, to be run again on resuming."""
        if self._stopped:
            return
        self._stopped = True
        with _sigint_ignored():
            for process in list((getattr(self._pool, "_processes", None) or {}).values()):
                process.terminate()
            self._pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        if not self._stopped:
            try:
                self._pool.shutdown(wait=True, cancel_futures=True)
            except KeyboardInterrupt:
                self.stop()
                raise


class _Dask(_Executor):
    def __init__(self, address: str) -> None:
        try:
            from distributed import Client
        except ImportError as exc:
            raise MissingOptionalDependency("dask.distributed", "cluster") from exc
        # Asked first: Dask's client waits for ever on a server that never answers.
        check_scheduler(address, SCHEDULER_TIMEOUT)
        try:
            self._client = Client(address, timeout=SCHEDULER_TIMEOUT)
        except (OSError, ValueError, TypeError) as exc:
            reason = f"cannot connect to the Dask scheduler: {' '.join(str(exc).split())}"
            raise ParameterError(
                f"scheduler = {address!r}: {reason}",
                field="scheduler",
                value=address,
                reason=reason,
            ) from None
        self.parallel = max(1, sum(self._client.nthreads().values()))
        self.description = f"Dask scheduler {address} ({self.parallel} worker threads)"

    def results(self, chunks, args):  # type: ignore[no-untyped-def]
        from distributed import as_completed

        # One chunk in flight per worker thread: a new one is handed out as one finishes,
        # so the scheduler gives it to the worker that is free (submitted all at once, the
        # chunks could queue on one worker while another idles).
        todo = iter(chunks)
        futures: dict[Any, Any] = {}
        # This client's loop: the default client (another one the caller opened) would be used.
        done = as_completed(loop=self._client.loop)

        def submit() -> None:
            chunk = next(todo, None)
            if chunk is not None:
                runs, configs = chunk
                future = self._client.submit(run_chunk, configs, *args, threads=1, pure=False)
                futures[future] = runs
                done.add(future)

        try:
            for _ in range(self.parallel):
                submit()
            for future in done:
                yield futures.pop(future), future.result()
                submit()
        finally:
            self._client.cancel(list(futures))

    def close(self) -> None:
        self._client.close()


def _executor(workers: int | None, scheduler: str | None) -> _Executor:
    _check_executor(workers, scheduler)
    if scheduler is not None:
        return _Dask(scheduler)
    if workers is None:
        workers = os.cpu_count() or 1
    return _InProcess() if workers == 0 else _Processes(workers)


def _check_executor(workers: int | None, scheduler: str | None) -> None:
    """Refuse bad ``workers`` and ``scheduler`` (before anything is written)."""
    if scheduler is not None:
        if workers is not None:
            raise ParameterError(
                "give workers or scheduler, not both (a cluster's workers run the runs)",
                field="workers",
                value=workers,
            )
        if not isinstance(scheduler, str) or "://" not in scheduler:
            raise ParameterError(
                f"scheduler = {scheduler!r}: must be a Dask scheduler's address, "
                "e.g. tcp://10.0.0.5:8786",
                field="scheduler",
                value=scheduler,
            )
        return
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 0
    ):
        raise ParameterError(
            f"workers = {workers!r}: must be an integer >= 0 (0: in this process)",
            field="workers",
            value=workers,
        )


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
