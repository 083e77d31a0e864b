"""The live viewer: a meshcat server on the loopback interface, and a real-time replay.

:func:`replay` plays saved results at real time in a live viewer served on
127.0.0.1 only, by a server process that :func:`start_viewer_server` starts.
The server's page is meshcat's, with the scene's legend drawn over it.

The server ends with the process that started it, however that ends (a normal
exit, an exception, SIGTERM, SIGHUP from a closed terminal, SIGKILL): it reads
a pipe whose only writer is that process and exits at end-of-file, which the
kernel delivers once that writer is gone. It runs in a session of its own, so
Ctrl-C in the terminal reaches only the replay, which then stops it.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hopperpin.engine.results import SimResult
from hopperpin.exceptions import ParameterError
from hopperpin.robot.model import HopperModel
from hopperpin.viz.html import legend_html
from hopperpin.viz.scene import HopperScene, has_pushes, legend_entries, require_meshcat


def start_viewer_server(
    timeout: float = 30.0, overlay: str = ""
) -> tuple[subprocess.Popen[bytes], str, str]:
    """Start a meshcat server that listens on 127.0.0.1 only.

    meshcat 0.3.2's server binds its ZeroMQ socket to 127.0.0.1 but its web
    server (HTTP and websocket) to every interface; this one binds both to the
    loopback interface. It ends when this process does, or at
    :func:`stop_viewer_server`.

    Args:
        timeout: How long to wait for the server to report its addresses [s].
        overlay: HTML drawn over the viewer's page (the legend), or empty.

    Returns:
        The server process, its ZeroMQ URL and its web URL.

    Raises:
        RuntimeError: The server did not start.
    """
    require_meshcat()
    env = dict(os.environ)
    pkg_parent = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (pkg_parent, env.get("PYTHONPATH")) if p)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-u",
            "-c",
            "from hopperpin.viz.server import _serve; _serve()",
            overlay,
        ],
        # The server's lifeline: this process holds the only write end and never writes.
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        env=env,
        start_new_session=True,
    )
    assert proc.stdout is not None
    zmq_url = web_url = None
    deadline = time.monotonic() + timeout
    while (zmq_url is None or web_url is None) and time.monotonic() < deadline:
        line = proc.stdout.readline().decode("utf-8", "replace").strip()
        if not line and proc.poll() is not None:
            break
        if line.startswith("zmq_url="):
            zmq_url = line.split("=", 1)[1]
        elif line.startswith("web_url="):
            web_url = line.split("=", 1)[1]
    if zmq_url is None or web_url is None:
        proc.kill()
        stop_viewer_server(proc)
        raise RuntimeError("the meshcat server did not start")
    return proc, zmq_url, web_url


def stop_viewer_server(proc: subprocess.Popen[bytes], timeout: float = 5.0) -> None:
    """Stop a server started by :func:`start_viewer_server` and wait for it to end.

    Closing its lifeline pipe asks it to exit; if it has not within ``timeout``
    seconds it is killed.
    """
    for stream in (proc.stdin, proc.stdout):
        if stream is not None:
            stream.close()
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _exit_with_parent() -> None:
    """End this process once the parent's end of its stdin pipe is closed.

    The parent holds the pipe's only write end and never writes: a read returns
    end-of-file once the parent has closed it or has ended, whatever ended it.
    """
    import threading

    stdin = sys.stdin.buffer if sys.stdin is not None else None
    if stdin is None:
        return

    def watch() -> None:
        try:
            while stdin.read(4096):
                pass
        finally:
            os._exit(0)

    threading.Thread(target=watch, name="hopperpin-lifeline", daemon=True).start()


def _serve() -> None:
    """Entry point of the server process started by :func:`start_viewer_server`.

    Its one argument is the HTML drawn over meshcat's page.
    """
    import tornado.web
    from meshcat.servers import zmqserver

    _exit_with_parent()
    overlay = sys.argv[1] if len(sys.argv) > 1 else ""
    listen = tornado.web.Application.listen

    def listen_on_loopback(self: Any, port: int, address: str | None = None, **kwargs: Any) -> Any:
        return listen(self, port, address or "127.0.0.1", **kwargs)

    tornado.web.Application.listen = listen_on_loopback  # type: ignore[method-assign]
    index = Path(zmqserver.VIEWER_ROOT) / zmqserver.VIEWER_HTML
    page = index.read_text(encoding="utf-8").replace("</body>", overlay + "\n</body>", 1)

    class Page(tornado.web.RequestHandler):
        def get(self) -> None:
            self.set_header("Content-Type", "text/html; charset=utf-8")
            self.set_header("Cache-Control", "no-store")
            self.write(page)

    make_app = zmqserver.ZMQWebSocketBridge.make_app

    def make_app_with_page(self: Any) -> Any:
        app = make_app(self)
        rules = app.wildcard_router.rules
        app.wildcard_router.add_rules([(r"/static/(?:index\.html)?", Page)])
        rules.insert(0, rules.pop())  # before meshcat's own static files
        return app

    zmqserver.ZMQWebSocketBridge.make_app = make_app_with_page  # type: ignore[method-assign]
    sys.argv = [sys.argv[0]]
    zmqserver.main()


def replay(
    result: SimResult,
    hopper: HopperModel | None = None,
    *,
    speed: float = 1.0,
    fps: float = 30.0,
    viewer: Any = None,
    open_browser: bool = False,
    wait_for_browser: bool = True,
    keep_open: bool = False,
    announce: Callable[[str], None] = print,
) -> None:
    """Play saved results in a live meshcat viewer at ``speed`` times real time.

    Args:
        result: The run.
        hopper: Its robot model (default: the one its record names).
        speed: Simulated seconds per wall-clock second.
        fps: Frame rate of the replay.
        viewer: A meshcat Visualizer to draw in; by default a new server is
            started on 127.0.0.1 and stopped at the end.
        open_browser: Open the viewer's page in the default web browser.
        wait_for_browser: Wait until a browser has connected before playing.
        keep_open: After the replay, keep the viewer (and its server) open
            until Ctrl-C, which then ends the call normally.
        announce: Where to tell the user the viewer's address.
    """
    if not speed > 0 or not math.isfinite(speed):
        raise ParameterError(
            f"speed must be a positive number, got {speed!r}", field="speed", value=speed
        )
    meshcat = require_meshcat()
    hopper = hopper or result.record.load_model()
    proc = None
    if viewer is None:
        name = str(result.record.scenario or "run")
        entries = legend_entries(hopper, pushes=has_pushes(result))
        legend = legend_html(entries, title=f"hopperpin: {name}")
        proc, zmq_url, web_url = start_viewer_server(overlay=legend)
        announce(f"meshcat viewer: {web_url}")
        import contextlib
        import io

        with contextlib.redirect_stdout(io.StringIO()):
            viewer = meshcat.Visualizer(zmq_url=zmq_url)
    try:
        if open_browser:
            viewer.open()
        if wait_for_browser and proc is not None:
            announce("waiting for a browser to open the viewer (Ctrl-C to stop) ...")
            viewer.wait()
        scene = HopperScene(viewer, result, hopper)
        frames = scene.sample_indices(fps, speed)
        start = time.perf_counter()
        for i, k in enumerate(frames):
            delay = start + i / fps - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            scene.show(int(k))
        if keep_open:
            announce("replay finished; the viewer stays open until Ctrl-C")
            try:
                while True:
                    time.sleep(0.5)
            except KeyboardInterrupt:
                pass
    finally:
        if proc is not None:
            stop_viewer_server(proc)
