"""How a sweep stops short: Ctrl-C to its process group, a second sweep into its folder, an
address where no Dask scheduler answers. Every server here listens on 127.0.0.1 only."""

from __future__ import annotations

import http.server
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from hopperpin import cli
from hopperpin.exceptions import ParameterError
from hopperpin.sweeps.run import JOURNAL_NAME, TABLE_NAME, run_sweep
from hopperpin.sweeps.spec import load_sweep_spec
from hopperpin.sweeps.table import LOCK_NAME, FolderInUse, FolderLock

#: Short runs first (their chunks reach the journal soon), then long ones (under way when
#: the Ctrl-C comes): the runs of each duration share a chunk, never with the others.
SHORT_THEN_LONG = """\
name = "short_then_long"
[grid]
sim.duration = [0.5, 20.0]
controller.desired_speed = { start = 0.0, stop = 1.0, num = 8 }
"""


def _write(folder: Path, text: str) -> Path:
    path = folder / "spec.toml"
    path.write_text(text)
    return path


def _journal_runs(out: Path) -> list[int]:
    lines = (out / JOURNAL_NAME).read_text().splitlines()
    return [json.loads(line)["run"] for line in lines[1:]]


def _foreground() -> None:
    """In the child: Ctrl-C handled as in a terminal's foreground job, even when the tests
    run where SIGINT is ignored (a background job of a shell)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(spec: Path, out: Path, *options: str) -> subprocess.Popen[bytes]:
    """``hopperpin sweep`` in a session (process group) of its own, as a terminal runs it."""
    return subprocess.Popen(
        [sys.executable, "-m", "hopperpin", "sweep", str(spec), "--out", str(out), *options],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=_foreground,
    )


def _wait_for_runs(proc: subprocess.Popen[bytes], out: Path, runs: int) -> None:
    """Return once ``runs`` runs are in the journal (the sweep still going)."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        journal = out / JOURNAL_NAME
        if journal.exists() and journal.read_bytes().count(b"\n") >= 1 + runs:
            return
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    raise AssertionError(f"{runs} runs never reached the journal (exit {proc.poll()})")


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """The table of SHORT_THEN_LONG run at one go."""
    folder = tmp_path_factory.mktemp("uninterrupted")
    result = run_sweep(load_sweep_spec(_write(folder, SHORT_THEN_LONG)), out=folder, workers=0)
    assert result.success
    return (folder / TABLE_NAME).read_bytes()


# --------------------------------------------------------------------------- Ctrl-C
@pytest.mark.parametrize("workers", ["2", "0"], ids=["worker-processes", "this-process"])
def test_ctrl_c_to_the_process_group_stops_at_once_and_journals_each_run_once(
    tmp_path: Path, workers: str, uninterrupted: bytes
) -> None:
    """SIGINT to the sweep's process group (its worker processes included), as a terminal's
    Ctrl-C, once the short runs are journaled and the long ones are under way: no chunk
    is handed out after it, those under way are abandoned, the process ends with 130 (a
    bound of 20 s on its end catches a sweep that goes on: the long chunks take longer),
    no run is journaled twice, and the same command resumes to the uninterrupted table."""
    spec = _write(tmp_path, SHORT_THEN_LONG)
    out = tmp_path / "out"
    proc = _start(spec, out, "--workers", workers, "--quiet", "--no-figures")
    _wait_for_runs(proc, out, 2)
    os.killpg(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise AssertionError("the sweep went on after Ctrl-C") from None
    lines = err.decode().strip().splitlines()
    assert proc.returncode == cli.EXIT_INTERRUPTED, err
    assert len(lines) == 1 and "interrupted:" in lines[0] and "resume" in lines[0], lines
    kept = _journal_runs(out)
    assert len(kept) == len(set(kept)), kept  # no run journaled twice
    # Only short runs (0 to 7): the long chunks under way were abandoned, not finished.
    assert len(kept) >= 2 and max(kept) < 8, kept
    assert f"interrupted: {len(kept)} of 16 runs finished" in lines[0]

    options = ["--workers", workers, "--quiet", "--no-figures"]
    assert cli.main(["sweep", str(spec), "--out", str(out), *options]) == 0
    runs = _journal_runs(out)
    assert sorted(runs) == list(range(16)), runs  # each run once, none lost
    assert (out / TABLE_NAME).read_bytes() == uninterrupted


def test_a_sweep_that_is_interrupted_says_so_in_its_result(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """In Python: Ctrl-C (here a KeyboardInterrupt from the second chunk) makes an
    ``interrupted`` result holding the runs journaled before it, each once."""
    from hopperpin.sweeps import executors as sweep

    spec = load_sweep_spec(_write(tmp_path, SHORT_THEN_LONG))
    run_chunk = sweep.run_chunk
    calls = []

    def interrupt_the_second(*args: object, **kwargs: object) -> object:
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return run_chunk(*args, **kwargs)

    monkeypatch.setattr(sweep, "run_chunk", interrupt_the_second)
    result = run_sweep(spec, out=tmp_path / "out", workers=0)
    assert result.status == "interrupted" and not result.success
    assert result.executed == 4 and [r["run"] for r in result.rows] == [0, 1, 2, 3]
    assert result.message.startswith("interrupted: 4 of 16 runs finished, kept in ")
    assert _journal_runs(tmp_path / "out") == [0, 1, 2, 3]


# --------------------------------------------------------------------------- one folder
def test_a_second_sweep_into_a_busy_folder_is_refused(tmp_path: Path) -> None:
    """Two processes, one folder: the second exits 2 at once, naming the folder and the
    process that runs the first; the first goes on alone, and no run is journaled twice."""
    spec = _write(tmp_path, SHORT_THEN_LONG)
    out = tmp_path / "out"
    first = _start(spec, out, "--workers", "1", "--quiet", "--no-figures")
    try:
        _wait_for_runs(first, out, 1)
        second = _start(spec, out, "--workers", "1", "--quiet", "--no-figures")
        _, err = second.communicate(timeout=60)
        lines = err.decode().strip().splitlines()
        assert second.returncode == cli.EXIT_BAD_INPUT, err
        assert len(lines) == 1 and str(out) in lines[0], lines
        assert f"another sweep (process {first.pid}) is running into this folder" in lines[0]
        assert len(lines[0]) < 250, lines[0]
        assert first.poll() is None  # the first was running all along
        _, err = first.communicate(timeout=300)
        assert first.returncode == 0, err
    finally:
        if first.poll() is None:
            os.killpg(first.pid, signal.SIGKILL)
            first.communicate()
    runs = _journal_runs(out)
    assert sorted(runs) == list(range(16)), runs  # every run once
    # Its lock released with the first process, the folder takes the next sweep.
    assert cli.main(["sweep", str(spec), "--out", str(out), "--quiet", "--no-figures"]) == 0
    assert sorted(_journal_runs(out)) == list(range(16))
    assert not (out / LOCK_NAME).exists()


def test_the_folder_lock_is_released_when_its_holder_is_killed(tmp_path: Path) -> None:
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from hopperpin.sweeps.table import FolderLock; "
            "FolderLock(sys.argv[1]); print('locked', flush=True); time.sleep(300)",
            str(tmp_path),
        ],
        stdout=subprocess.PIPE,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline() == b"locked\n"
        with pytest.raises(FolderInUse) as info:
            FolderLock(tmp_path)
        assert info.value.pid == holder.pid and info.value.path == tmp_path
    finally:
        holder.kill()
        holder.wait()
    assert (tmp_path / LOCK_NAME).is_file()  # left by the killed holder, and free
    lock = FolderLock(tmp_path)
    assert (tmp_path / LOCK_NAME).read_text() == f"{os.getpid()}\n"
    with pytest.raises(FolderInUse):  # a lock is a lock in one process too
        FolderLock(tmp_path)
    lock.release()
    assert not (tmp_path / LOCK_NAME).exists()  # released, it is removed
    FolderLock(tmp_path).release()


# --------------------------------------------------------------------------- schedulers
@pytest.fixture
def http_port() -> Iterator[int]:
    """An HTTP server on 127.0.0.1 (as a Dask dashboard's port is): a port that answers,
    but not in Dask's protocol."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server.server_address[1]
    server.shutdown()
    server.server_close()


@pytest.fixture
def garbage_port() -> Iterator[int]:
    """A raw TCP server on 127.0.0.1 that greets every connection with bytes of its own (an
    HTTP status line, which Dask would read as a message of 3.07 EiB) and keeps it open."""
    listener = socket.create_server(("127.0.0.1", 0))
    stop = threading.Event()
    held: list[socket.socket] = []

    def serve() -> None:
        listener.settimeout(0.1)
        while not stop.is_set():
            try:
                conn, _ = listener.accept()
            except OSError:
                continue
            conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
            held.append(conn)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield listener.getsockname()[1]
    stop.set()
    thread.join()
    for conn in held:
        conn.close()
    listener.close()


def _closed_port() -> int:
    """A port of 127.0.0.1 nothing listens at (bound, then released)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _sweep_with_scheduler(tmp_path: Path, address: str) -> tuple[int, list[str]]:
    """``hopperpin sweep --scheduler ADDRESS`` in a subprocess, bounded: a hang fails."""
    pytest.importorskip("distributed")
    spec = _write(tmp_path, SHORT_THEN_LONG)
    command = [sys.executable, "-m", "hopperpin", "sweep", str(spec), "--out", str(tmp_path)]
    proc = subprocess.run(
        [*command, "--scheduler", address, "--quiet", "--no-figures"],
        capture_output=True,
        timeout=60,
        text=True,
    )
    return proc.returncode, proc.stderr.strip().splitlines()


def test_an_http_port_is_not_a_scheduler_and_the_sweep_ends(tmp_path: Path, http_port: int) -> None:
    """Dask's own client waits for ever there; the sweep ends with exit 2 within the
    scheduler's time limit (10 s; the 60 s bound of the subprocess catches a hang)."""
    address = f"tcp://127.0.0.1:{http_port}"
    code, lines = _sweep_with_scheduler(tmp_path, address)
    assert code == cli.EXIT_BAD_INPUT, lines
    assert len(lines) == 1 and address in lines[0], lines
    assert "does not answer as a Dask scheduler" in lines[0]
    assert not (tmp_path / JOURNAL_NAME).exists() or _journal_runs(tmp_path) == []


def test_a_server_that_speaks_first_is_not_a_scheduler(tmp_path: Path, garbage_port: int) -> None:
    address = f"tcp://127.0.0.1:{garbage_port}"
    code, lines = _sweep_with_scheduler(tmp_path, address)
    assert code == cli.EXIT_BAD_INPUT, lines
    assert len(lines) == 1 and address in lines[0], lines
    assert "does not answer as a Dask scheduler" in lines[0]
    assert "memory" not in lines[0] and "EiB" not in lines[0]


def test_a_refused_port_says_refused(tmp_path: Path) -> None:
    address = f"tcp://127.0.0.1:{_closed_port()}"
    code, lines = _sweep_with_scheduler(tmp_path, address)
    assert code == cli.EXIT_BAD_INPUT, lines
    assert len(lines) == 1 and address in lines[0], lines
    assert "connection refused" in lines[0] and "Timed out" not in lines[0]


def test_a_port_that_never_accepts_says_timed_out(monkeypatch: pytest.MonkeyPatch) -> None:
    """A listener on 127.0.0.1 whose queue of connections is full drops the next one
    unanswered (Linux): connecting times out."""
    pytest.importorskip("distributed")
    from hopperpin.sweeps.cluster import check_scheduler

    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(0)
    port = listener.getsockname()[1]
    queued = []
    for _ in range(8):  # fill the queue: these are never accepted
        conn = socket.socket()
        conn.setblocking(False)
        conn.connect_ex(("127.0.0.1", port))
        queued.append(conn)
    time.sleep(0.2)
    try:
        with socket.socket() as attempt:
            attempt.settimeout(0.5)
            try:
                attempt.connect(("127.0.0.1", port))
            except TimeoutError:
                pass
            else:
                pytest.skip("this system accepts connections beyond a full queue")
        with pytest.raises(ParameterError) as info:
            check_scheduler(f"tcp://127.0.0.1:{port}", timeout=1.0)
    finally:
        for conn in queued:
            conn.close()
        listener.close()
    message = str(info.value)
    assert info.value.field == "scheduler" and f"tcp://127.0.0.1:{port}" in message
    assert "timed out: no connection within 1 s" in message


def test_a_real_scheduler_passes_the_check() -> None:
    distributed = pytest.importorskip("distributed")
    from hopperpin.sweeps.cluster import check_scheduler

    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        protocol="tcp://",
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.ERROR,
    ) as cluster:
        check_scheduler(cluster.scheduler_address, timeout=10.0)
        worker = next(iter(cluster.scheduler.workers))
        with pytest.raises(ParameterError) as info:
            check_scheduler(worker, timeout=10.0)
    assert "a Dask worker answers there, not the scheduler: give the scheduler's address" in str(
        info.value
    )
