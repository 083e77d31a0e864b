"""What the 3-D view draws: the robot, the ground, the trails and the markers.

The robot is drawn from the URDF's visual elements (boxes, cylinders and
spheres) through Pinocchio's :class:`~pinocchio.visualize.MeshcatVisualizer`,
together with

* the ground, with a tick every half metre so that forward motion shows;
* an arrow for the contact force at the heel and at the toe;
* a marker at the zero moment point (the centre of pressure of the contact
  forces; hidden in flight);
* the trails of the centre of mass and of the hip.

The view follows the robot: the whole scene is shifted so that the hip stays
in front of the camera, which leaves meshcat's mouse controls (orbit, pan,
zoom) centred on the robot.

:class:`HopperScene` draws into any :class:`meshcat.Visualizer`, live
(:mod:`hopperpin.viz.server`) or offline (:mod:`hopperpin.viz.html`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import MissingOptionalDependency
from ..model import HopperModel, load_model
from ..results import SimResult

SCENE_ROOT = "hopperpin"
#: Where the robot's visual geometry goes (Pinocchio adds ``/visuals/<name>``).
ROBOT_NODE = f"{SCENE_ROOT}/robot"

_FORCE_COLOR = 0x2CA02C
_ZMP_COLOR = 0xD62728
_COM_TRAIL_COLOR = 0x1F77B4
_HIP_TRAIL_COLOR = 0xFF7F0E
_GROUND_COLOR = 0xBDBDBD
_TICK_COLOR = 0x606060
_HIDDEN_SCALE = (1e-4, 1e-4, 1e-4)
#: Depth (world y) at which markers are drawn: in front of the robot, seen from the camera.
_MARKER_Y = -0.06
#: Height of the view's centre above the ground [m].
_VIEW_HEIGHT = 0.35


def require_meshcat() -> Any:
    """Import meshcat, or raise MissingOptionalDependency with the install hint."""
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
    except ImportError as exc:
        raise MissingOptionalDependency("meshcat", "viz") from exc
    return meshcat


def _hopper_for(result: SimResult) -> HopperModel:
    """The model a result was computed with, if its URDF is still there, else the shipped one."""
    urdf = result.meta.get("urdf")
    if urdf and Path(urdf).is_file():
        return load_model(urdf)
    return load_model()


class HopperScene:
    """The hopper, its ground and its markers in a meshcat viewer, for one run.

    Args:
        viewer: A :class:`meshcat.Visualizer` (live or offline).
        result: The run to show.
        hopper: Its robot model; by default the URDF recorded in the results
            (or the shipped one if that file is gone).
        force_scale: Length of a contact-force arrow per newton [m/N].
        follow: Keep the hip in view by shifting the scene with it.
    """

    def __init__(
        self,
        viewer: Any,
        result: SimResult,
        hopper: HopperModel | None = None,
        *,
        force_scale: float = 1.0e-3,
        follow: bool = True,
    ) -> None:
        require_meshcat()
        from pinocchio.visualize import MeshcatVisualizer

        if len(result) == 0:
            raise ValueError("the results hold no samples")
        self.viewer = viewer
        self.result = result
        self.hopper = hopper or _hopper_for(result)
        self.force_scale = float(force_scale)
        self.follow = follow
        model = self.hopper.model
        self.visual_model = pin.buildGeomFromUrdf(
            model, str(self.hopper.urdf_path), pin.GeometryType.VISUAL
        )
        self._pin_viz = MeshcatVisualizer(model, None, self.visual_model)
        self._pin_viz.initViewer(viewer=viewer)
        self._data = model.createData()
        self._visual_data = pin.GeometryData(self.visual_model)
        viewer[SCENE_ROOT].delete()
        self._pin_viz.loadViewerModel(rootNodeName=ROBOT_NODE)
        self._visual_paths = [
            self._pin_viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)
            for obj in self.visual_model.geometryObjects
        ]
        self._last_zmp = float(result.ankle[0, 0])
        self._draw()

    # ------------------------------------------------------------------ static parts
    def _draw(self) -> None:
        import meshcat.geometry as mg

        vis = self.viewer
        r = self.result
        for name in ("/Grid", "/Axes"):
            vis[name].set_property("visible", False)
        vis["/Background"].set_property("top_color", [0.97, 0.97, 1.0])
        vis["/Background"].set_property("bottom_color", [0.72, 0.76, 0.82])
        # Camera: in front of the robot (negative world y), slightly above; the
        # camera node's frame is three.js's y-up one: world (x, y, z) -> (x, z, -y).
        vis["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 0.45, 1.7])

        # Ground and ticks.
        xs = np.concatenate([r.hip[:, 0], r.ankle[:, 0]])
        xs = xs[np.isfinite(xs)]
        x_lo = math.floor(float(xs.min()) if xs.size else 0.0) - 2.0
        x_hi = math.ceil(float(xs.max()) if xs.size else 0.0) + 2.0
        ground = vis[f"{SCENE_ROOT}/ground"]
        ground.set_object(
            mg.Box([x_hi - x_lo, 0.8, 0.02]), mg.MeshLambertMaterial(color=_GROUND_COLOR)
        )
        ground.set_transform(_translation(0.5 * (x_lo + x_hi), 0.0, -0.0101))
        ticks = np.arange(x_lo, x_hi + 1e-9, 0.5)[:400]
        tick_geometry = mg.Box([0.012, 0.8, 0.002])
        tick_material = mg.MeshLambertMaterial(color=_TICK_COLOR)
        for i, x in enumerate(ticks):
            node = vis[f"{SCENE_ROOT}/ticks/{i}"]
            node.set_object(tick_geometry, tick_material)
            node.set_transform(_translation(float(x), 0.0, 0.0))

        # Trails.
        for name, points, color in (
            ("com", r.com, _COM_TRAIL_COLOR),
            ("hip", r.hip, _HIP_TRAIL_COLOR),
        ):
            pts = points[np.all(np.isfinite(points), axis=1)]
            if len(pts) < 2:
                continue
            stride = max(1, len(pts) // 4000)
            pts = pts[::stride]
            xyz = np.vstack([pts[:, 0], np.full(len(pts), _MARKER_Y * 2), pts[:, 1]])
            vis[f"{SCENE_ROOT}/trails/{name}"].set_object(
                mg.Line(
                    mg.PointsGeometry(xyz.astype(np.float32)),
                    mg.LineBasicMaterial(color=color, linewidth=2),
                )
            )

        # Contact-force arrows: a unit shaft along the node's y axis, scaled by |f|.
        for point in ("heel", "toe"):
            shaft = vis[f"{SCENE_ROOT}/forces/{point}/shaft"]
            shaft.set_object(mg.Cylinder(1.0, 0.008), mg.MeshLambertMaterial(color=_FORCE_COLOR))
            shaft.set_transform(_translation(0.0, 0.5, 0.0))
            head = vis[f"{SCENE_ROOT}/forces/{point}/head"]
            head.set_object(
                mg.Cylinder(0.04, radiusTop=0.0, radiusBottom=0.02),
                mg.MeshLambertMaterial(color=_FORCE_COLOR),
            )
            head.set_transform(_translation(0.0, 1.0, 0.0))
        vis[f"{SCENE_ROOT}/zmp"].set_object(
            mg.Sphere(0.018), mg.MeshLambertMaterial(color=_ZMP_COLOR)
        )
        self.show(0)

    # ------------------------------------------------------------------ per sample
    def poses(self, k: int) -> dict[str, tuple[np.ndarray, tuple[float, float, float] | None]]:
        """Node placements at sample k: path -> (rigid 4x4 transform, scale or None)."""
        r = self.result
        model, data = self.hopper.model, self._data
        q = np.asarray(r.q[k], dtype=float)
        out: dict[str, tuple[np.ndarray, tuple[float, float, float] | None]] = {}
        if not np.all(np.isfinite(q)):
            return out
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        pin.updateGeometryPlacements(model, data, self.visual_model, self._visual_data)
        for i, path in enumerate(self._visual_paths):
            out[path] = (self._visual_data.oMg[i].homogeneous, None)

        hip_x = float(data.oMf[self.hopper.hip_frame].translation[0])
        shift_x = -hip_x if self.follow else 0.0
        out[SCENE_ROOT] = (_translation(shift_x, 0.0, -_VIEW_HEIGHT), None)

        forces = r.contact_force[k]
        for i, (point, fid) in enumerate(
            (("heel", self.hopper.heel_frame), ("toe", self.hopper.toe_frame))
        ):
            p = data.oMf[fid].translation
            f = np.array([forces[i, 0], 0.0, forces[i, 1]], dtype=float)
            norm = float(np.linalg.norm(f))
            T = _translation(float(p[0]), _MARKER_Y, float(p[2]))
            if norm > 1e-6 and np.isfinite(norm):
                T[:3, :3] = pin.Quaternion.FromTwoVectors(
                    np.array([0.0, 1.0, 0.0]), f / norm
                ).toRotationMatrix()
                scale = (1.0, norm * self.force_scale, 1.0)
            else:
                scale = _HIDDEN_SCALE
            out[f"{SCENE_ROOT}/forces/{point}"] = (T, scale)

        zmp = float(r.zmp_cop[k])
        if np.isfinite(zmp):
            self._last_zmp = zmp
            out[f"{SCENE_ROOT}/zmp"] = (_translation(zmp, _MARKER_Y, 0.0), (1.0, 1.0, 1.0))
        else:
            out[f"{SCENE_ROOT}/zmp"] = (_translation(self._last_zmp, _MARKER_Y, 0.0), _HIDDEN_SCALE)
        return out

    def show(self, k: int) -> None:
        """Place every node at sample k in the viewer."""
        for path, (T, scale) in self.poses(k).items():
            M = T if scale is None else T @ np.diag([*scale, 1.0])
            self.viewer[path].set_transform(M)

    def sample_indices(self, fps: float, speed: float = 1.0) -> np.ndarray:
        """Sample index shown at each frame of a playback at ``fps`` frames per second.

        Args:
            fps: Frames per second of the playback.
            speed: Simulated seconds per second of playback.
        """
        t = np.asarray(self.result.t, dtype=float)
        n_frames = math.floor((t[-1] - t[0]) * fps / speed + 1e-9) + 1
        times = t[0] + np.arange(n_frames) * speed / fps
        idx = np.searchsorted(t, times)
        idx = np.clip(idx, 0, len(t) - 1)
        prev = np.clip(idx - 1, 0, len(t) - 1)
        closer = np.abs(t[prev] - times) < np.abs(t[idx] - times)
        return np.where(closer, prev, idx)

    def record(self, fps: float = 30.0) -> Any:
        """The whole run as a :class:`meshcat.animation.Animation` at ``fps`` frames per second."""
        from meshcat.animation import Animation

        fps_int = max(1, round(fps))
        anim = Animation(default_framerate=fps_int)
        self._last_zmp = float(self.result.ankle[0, 0])
        for frame_index, k in enumerate(self.sample_indices(fps_int)):
            frame = anim.at_frame(self.viewer, frame_index)
            for path, (T, scale) in self.poses(int(k)).items():
                node = frame[path]
                node.set_transform(T)
                if scale is not None:
                    node.set_property("scale", "vector3", [float(s) for s in scale])
        return anim


def _translation(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T
