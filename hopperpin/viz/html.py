"""The offline replay: the whole run as one HTML file that plays in a browser.

:func:`export_html` records the run as a meshcat animation and writes a single
HTML file that plays offline, with meshcat's own play, pause, reset and speed
controls (the "Animations" folder of the control panel). No server is started
and no port is opened: :class:`SceneRecorder` keeps the scene in memory.
"""

from __future__ import annotations

import base64
import os
from pathlib import Path
from typing import Any

from ..files import atomic_write
from ..model import HopperModel
from ..results import SimResult
from .scene import HopperScene, require_meshcat


class SceneRecorder:
    """A meshcat window that keeps the scene in memory instead of talking to a server.

    It takes the commands a :class:`meshcat.Visualizer` sends (objects,
    transforms, properties, deletions, an animation) and builds the same
    self-contained HTML as meshcat's server does for ``static_html()``, with
    two differences: no process is started and no port is opened, and the
    commands are replayed synchronously in the order they were given, the
    animation last, so that it binds to the objects it moves.

    Use it as ``meshcat.Visualizer(window=SceneRecorder())``.
    """

    def __init__(self, title: str = "hopperpin") -> None:
        require_meshcat()
        from meshcat.servers.tree import SceneTree

        self._tree_factory = SceneTree
        self.tree = SceneTree()
        self.animation: bytes | None = None
        self.title = title
        self.zmq_url = None
        self.web_url = None
        self.server_proc = None

    def send(self, command: Any) -> None:
        """Apply one meshcat command to the stored scene."""
        import umsgpack
        from meshcat.servers.tree import find_node

        data = command.lower()
        kind = data["type"]
        packed = umsgpack.packb(data)
        path = [p for p in str(data.get("path", "")).split("/") if p]
        if kind == "set_animation":
            self.animation = packed
            return
        if kind == "delete":
            if not path:
                self.tree = self._tree_factory()
                return
            parent = find_node(self.tree, path[:-1])
            parent.pop(path[-1], None)
            return
        node = find_node(self.tree, path)
        if kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        else:
            raise ValueError(f"unsupported meshcat command {kind!r}")

    def commands(self) -> list[bytes]:
        """The stored scene as meshcat's binary commands, in replay order."""
        from meshcat.servers.tree import walk

        out: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
        if self.animation is not None:
            out.append(self.animation)
        return out

    def get_scene(self) -> str:
        """A self-contained HTML page holding meshcat's viewer and the stored scene."""
        import meshcat

        viewer_js = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(
            encoding="utf-8"
        )
        calls = "\n".join(
            f'viewer.handle_command_bytearray(_b64("{base64.b64encode(c).decode("ascii")}"));'
            for c in self.commands()
        )
        return _HTML_TEMPLATE.format(title=self.title, viewer_js=viewer_js, commands=calls)

    def connect_zmq(self) -> None:
        """No connection to make."""

    def close(self) -> None:
        """Nothing to release."""


_HTML_TEMPLATE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{viewer_js}
</script>
<script>
function _b64(s) {{
  const raw = atob(s);
  const out = new Uint8Array(raw.length);
  for (let i = 0; i < raw.length; i++) out[i] = raw.charCodeAt(i);
  return out;
}}
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{commands}
</script>
</body>
</html>
"""


def offline_visualizer(title: str = "hopperpin") -> Any:
    """A :class:`meshcat.Visualizer` on a :class:`SceneRecorder` (no server)."""
    meshcat = require_meshcat()
    return meshcat.Visualizer(window=SceneRecorder(title))


def scene_html(
    result: SimResult,
    hopper: HopperModel | None = None,
    fps: float = 30.0,
    *,
    force_scale: float = 1.0e-3,
    autoplay: bool = True,
) -> str:
    """The run as a self-contained HTML page with a meshcat animation.

    Args:
        result: The run.
        hopper: Its robot model (default: from the results' meta).
        fps: Frames per second of the recorded animation.
        force_scale: Contact-force arrow length per newton [m/N].
        autoplay: Start playing when the page opens.
    """
    vis = offline_visualizer(title=f"hopperpin: {result.meta.get('scenario', 'run')}")
    scene = HopperScene(vis, result, hopper, force_scale=force_scale)
    vis.set_animation(scene.record(fps), play=autoplay, repetitions=1)
    return vis.static_html()


def export_html(
    result: SimResult,
    path: str | os.PathLike[str],
    hopper: HopperModel | None = None,
    fps: float = 30.0,
    *,
    force_scale: float = 1.0e-3,
) -> Path:
    """Write the run as one HTML file that plays offline in a web browser.

    The file holds meshcat's viewer and the whole run as an animation; the
    control panel's "Animations" folder has play, pause, reset, a time slider
    and a speed factor (``timeScale``). Written atomically.

    Args:
        result: The run.
        path: The HTML file to write.
        hopper: Its robot model (default: from the results' meta).
        fps: Frames per second of the recorded animation.
        force_scale: Contact-force arrow length per newton [m/N].

    Returns:
        The path written.

    Raises:
        MissingOptionalDependency: meshcat is not installed.
    """
    html = scene_html(result, hopper, fps, force_scale=force_scale)
    target = Path(path)
    with atomic_write(target, "w") as handle:
        handle.write(html)
    return target


def notebook_view(
    result: SimResult, hopper: HopperModel | None = None, fps: float = 30.0, height: int = 450
) -> Any:
    """An ``IPython.display.HTML`` that shows the animated run inside a notebook cell.

    The page is embedded with an iframe's ``srcdoc``, so it needs no server
    and stays in the saved notebook.
    """
    import html as _html

    from IPython.display import HTML

    page = scene_html(result, hopper, fps)
    return HTML(
        f'<div style="width: 100%; height: {int(height)}px">'
        f'<iframe srcdoc="{_html.escape(page, quote=True)}" '
        'style="width: 100%; height: 100%; border: none"></iframe></div>'
    )
