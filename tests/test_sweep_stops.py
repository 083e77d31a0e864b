"""How a sweep stops short when its Dask scheduler's address is not one: a server that
never answers, one that speaks first, a refused port, a port that never accepts. Every
server here listens on 127.0.0.1 only."""

from __future__ import annotations

import http.server
import json
import logging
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
from hopperpin.sweep import JOURNAL_NAME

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
    from hopperpin.sweep_cluster import check_scheduler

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
    from hopperpin.sweep_cluster import check_scheduler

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
