"""3-D views of a run in meshcat: a live replay and a self-contained HTML file.

* :mod:`hopperpin.viz.scene`: what is drawn (robot, ground, trails, force
  and push arrows, markers), as :class:`~hopperpin.viz.scene.HopperScene`, and its legend;
* :mod:`hopperpin.viz.ground`: the ground profile's solid and its ticks, as meshes;
* :mod:`hopperpin.viz.framing`: where the camera looks, so that the robot, its
  ground and its path fill the frame;
* :mod:`hopperpin.viz.html`: the offline replay,
  :func:`~hopperpin.viz.html.export_html`, one HTML file that plays in any
  browser without a server;
* :mod:`hopperpin.viz.server`: the live viewer,
  :func:`~hopperpin.viz.server.replay`, served on the loopback interface only.

meshcat is an optional dependency (``pip install 'hopperpin[viz]'``); it is
imported only when a function of this package needs it.
"""

from __future__ import annotations

from hopperpin.viz.html import (
    SceneRecorder,
    export_html,
    notebook_view,
    offline_visualizer,
    scene_html,
)
from hopperpin.viz.scene import ROBOT_NODE, SCENE_ROOT, HopperScene, require_meshcat
from hopperpin.viz.server import replay, start_viewer_server, stop_viewer_server

__all__ = [
    "ROBOT_NODE",
    "SCENE_ROOT",
    "HopperScene",
    "SceneRecorder",
    "export_html",
    "notebook_view",
    "offline_visualizer",
    "replay",
    "require_meshcat",
    "scene_html",
    "start_viewer_server",
    "stop_viewer_server",
]
