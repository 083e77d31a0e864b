"""The offline replay: the whole run as one HTML file that plays in a browser.

:func:`export_html` records the run as a meshcat animation and writes a single
HTML file that plays offline, with meshcat's own play, pause, reset and speed
controls (the "Animations" folder of the control panel), and a legend of what
is drawn (:func:`legend_html`, which the live viewer shows too). No server is
started and no port is opened: :class:`SceneRecorder` keeps the scene in memory.
"""

from __future__ import annotations

import base64
import html
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hopperpin.engine.results import SimResult
from hopperpin.files import atomic_write
from hopperpin.robot.model import HopperModel
from hopperpin.viz.scene import HopperScene, LegendEntry, require_meshcat


class SceneRecorder:
    """A meshcat window that keeps the scene in memory instead of talking to a server.

    It takes the commands a :class:`meshcat.Visualizer` sends (objects,
    transforms, properties, deletions, an animation) and builds the same
    self-contained HTML as meshcat's server does for ``static_html()``, with
    two differences: no process is started and no port is opened, and the
    commands are replayed synchronously in the order they were given, the
    animation last, so that it binds to the objects it moves.

    Use it as ``meshcat.Visualizer(window=SceneRecorder())``.

    Args:
        title: The page's title.
        overlay: HTML drawn over the view (the legend), or empty.
    """

    def __init__(self, title: str = "hopperpin", overlay: str = "") -> None:
        require_meshcat()
        from meshcat.servers.tree import SceneTree

        self._tree_factory = SceneTree
        self.tree = SceneTree()
        self.animation: bytes | None = None
        self.title = title
        self.overlay = overlay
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
        return _HTML_TEMPLATE.format(
            title=html.escape(self.title),
            viewer_js=viewer_js,
            commands=calls,
            overlay=self.overlay,
        )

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
{overlay}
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


def offline_visualizer(title: str = "hopperpin", overlay: str = "") -> Any:
    """A :class:`meshcat.Visualizer` on a :class:`SceneRecorder` (no server).

    Args:
        title: The page's title.
        overlay: HTML drawn over the view (the legend), or empty.
    """
    meshcat = require_meshcat()
    return meshcat.Visualizer(window=SceneRecorder(title, overlay))


#: The legend's id in the page.
LEGEND_ID = "hopperpin-legend"

_LEGEND_STYLE = (
    "position: absolute; top: 10px; left: 10px; z-index: 10; pointer-events: none;"
    " background: rgba(255, 255, 255, 0.88); border-radius: 6px; padding: 8px 12px;"
    " font: 13px/1.5 system-ui, -apple-system, 'Segoe UI', Helvetica, Arial, sans-serif;"
    " color: #222; box-shadow: 0 1px 4px rgba(0, 0, 0, 0.25)"
)


def _symbol(entry: LegendEntry) -> str:
    color = html.escape(entry.color, quote=True)
    box = "display: inline-block; vertical-align: middle; margin-right: 8px;"
    if entry.symbol == "line":
        return f'<span style="{box} width: 24px; border-top: 3px solid {color}"></span>'
    if entry.symbol == "arrow":
        return (
            f'<span style="{box} width: 24px; text-align: center; color: {color};'
            f' font-weight: bold; font-size: 16px; line-height: 1">&#x2191;</span>'
        )
    return (
        f'<span style="{box} width: 24px; text-align: center"><span style="display:'
        f" inline-block; width: 11px; height: 11px; border-radius: 50%;"
        f' background: {color}"></span></span>'
    )


def legend_html(entries: Sequence[LegendEntry], title: str = "") -> str:
    """The legend as an HTML block drawn over the top left corner of the view.

    Args:
        entries: What to list (:func:`hopperpin.viz.scene.legend_entries`).
        title: A first line in bold (e.g. the scenario), or empty.
    """
    rows = [f"<div><b>{html.escape(title)}</b></div>"] if title else []
    rows += [
        f'<div data-color="{html.escape(e.color, quote=True)}">{_symbol(e)}'
        f"{html.escape(e.label)}</div>"
        for e in entries
    ]
    return f'<div id="{LEGEND_ID}" style="{_LEGEND_STYLE}">{"".join(rows)}</div>'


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
        hopper: Its robot model (default: the one its record names).
        fps: Frames per second of the recorded animation.
        force_scale: Contact-force arrow length per newton [m/N].
        autoplay: Start playing when the page opens.
    """
    name = str(result.record.scenario or "run")
    vis = offline_visualizer(title=f"hopperpin: {name}")
    scene = HopperScene(vis, result, hopper, force_scale=force_scale)
    vis.window.overlay = legend_html(scene.legend(), title=f"hopperpin: {name}")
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
        hopper: Its robot model (default: the one its record names).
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
    from IPython.display import HTML

    page = scene_html(result, hopper, fps)
    return HTML(
        f'<div style="width: 100%; height: {int(height)}px">'
        f'<iframe srcdoc="{html.escape(page, quote=True)}" '
        'style="width: 100%; height: 100%; border: none"></iframe></div>'
    )
