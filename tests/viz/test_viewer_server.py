"""The live viewer's server: loopback only, and it ends with the process that started it.

The server runs in a session of its own (so that Ctrl-C reaches only the
replay). Each ending of its parent is tried on a real parent process: a
normal exit, SIGTERM, SIGHUP (a closed terminal) and SIGKILL; afterwards the
server process is gone and none of its listening sockets is left.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

pytest.importorskip("meshcat")

from hopperpin import viz
from hopperpin.run.scenarios import get_scenario

pytestmark = pytest.mark.skipif(
    not Path("/proc/net/tcp").exists(), reason="reads Linux's /proc to see sockets and processes"
)

#: A parent that starts a server, reports it, then exits or waits to be killed.
_PARENT = """
import sys, time
from hopperpin.viz.server import start_viewer_server
proc, zmq_url, web_url = start_viewer_server()
print(proc.pid, zmq_url, web_url, flush=True)
if sys.argv[1] == "exit":
    sys.exit(0)
time.sleep(300)
"""


def _listening(port: int) -> dict[int, str]:
    """Listening TCP sockets on ``port``: socket inode -> local address (hex, from /proc/net)."""
    found: dict[int, str] = {}
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            rows = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            fields = row.split()
            address, hex_port = fields[1].split(":")
            if int(hex_port, 16) == port and fields[3] == "0A":  # LISTEN
                found[int(fields[9])] = address
    return found


def _listening_addresses(port: int) -> set[str]:
    return set(_listening(port).values())


def _sockets_of(pid: int) -> set[int]:
    """Inodes of the sockets process ``pid`` holds open."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    return inodes


def _running(pid: int) -> bool:
    """True if ``pid`` exists and is not a zombie (dead, waiting to be reaped)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _port(url: str) -> int:
    return int(url.rsplit(":", 1)[1].split("/")[0])


def _serving(server: int, ports: list[int]) -> set[int]:
    """The listening sockets of process ``server`` on ``ports``."""
    held = _sockets_of(server)
    return {inode for port in ports for inode in _listening(port) if inode in held}


def _assert_gone(server: int, sockets: set[int], ports: list[int], timeout: float = 15.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        left = {i for port in ports for i in _listening(port)} & sockets
        if not _running(server) and not left:
            return
        time.sleep(0.05)
    raise AssertionError(
        f"server {server} running: {_running(server)}; its listening sockets left: {left}"
    )


def _kill_if_running(pid: int) -> None:
    if _running(pid):
        os.kill(pid, signal.SIGKILL)


def test_live_server_listens_on_loopback_only() -> None:
    proc, zmq_url, web_url = viz.start_viewer_server()
    try:
        assert zmq_url.startswith("tcp://127.0.0.1:")
        assert web_url.startswith("http://127.0.0.1:")
        for url in (zmq_url, web_url):
            addresses = _listening_addresses(_port(url))
            assert addresses, f"nothing listens on {url}"
            assert addresses == {"0100007F"}, addresses  # 127.0.0.1, and no IPv6 socket
    finally:
        viz.stop_viewer_server(proc)
    assert proc.returncode == 0  # it exited on its own when its pipe closed


@pytest.mark.parametrize("ending", ["exit", "SIGTERM", "SIGHUP", "SIGKILL"])
def test_live_server_ends_with_its_parent(ending: str) -> None:
    parent = subprocess.Popen(
        [sys.executable, "-c", _PARENT, ending], stdout=subprocess.PIPE, text=True
    )
    server = 0
    try:
        assert parent.stdout is not None
        pid, zmq_url, web_url = parent.stdout.readline().split()
        server = int(pid)
        ports = [_port(zmq_url), _port(web_url)]
        sockets = _serving(server, ports)
        assert len(sockets) >= 2, "the server listens on its ZeroMQ and web ports"
        if ending != "exit":
            parent.send_signal(getattr(signal, ending))
        parent.wait(timeout=30)
        assert parent.returncode == (0 if ending == "exit" else -getattr(signal, ending))
        _assert_gone(server, sockets, ports)
    finally:
        parent.kill()
        parent.wait()
        if server:
            _kill_if_running(server)


@pytest.fixture(scope="module")
def saved_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cfg = get_scenario("drop")
    path = tmp_path_factory.mktemp("server") / "results.npz"
    replace(cfg, sim=replace(cfg.sim, duration=0.1)).run().save(path)
    return path


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGTERM], ids=["SIGHUP", "SIGTERM"])
def test_animate_leaves_no_server_behind(saved_results: Path, sig: signal.Signals) -> None:
    """``hopperpin animate`` waiting for a browser, ended as a closed terminal or a kill ends it."""
    cli = subprocess.Popen(
        [sys.executable, "-m", "hopperpin", "animate", str(saved_results)],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    servers: list[int] = []
    try:
        assert cli.stdout is not None
        line = cli.stdout.readline()
        assert line.startswith("meshcat viewer: http://127.0.0.1:"), line
        port = _port(line.split()[-1])
        servers = _children(cli.pid)
        assert len(servers) == 1
        sockets = _serving(servers[0], [port])
        assert sockets
        cli.send_signal(sig)
        cli.wait(timeout=30)
        _assert_gone(servers[0], sockets, [port])
    finally:
        cli.kill()
        cli.wait()
        for pid in servers:
            _kill_if_running(pid)
