"""What the 3-D view draws: the robot, the ground, the trails, the force arrows, the ZMP.

The robot is drawn from the URDF's visual elements (boxes, cylinders and
spheres) through Pinocchio's :class:`~pinocchio.visualize.MeshcatVisualizer`,
together with

* the ground: the run's ground profile as a solid (:mod:`hopperpin.viz.ground`; the flat
  floor as a slab), with a tick every half metre on its surface so that forward motion
  shows;
* the trails of the hip, the centre of mass and the ankle, in Fig. 6's colours
  (:data:`hopperpin.figures.paper.TRAJECTORY_COLORS`); each shows the path up to the
  sample on display, never beyond it, and is drawn over the robot;
* a marker at the heel and at the toe (the contact points H1 and H2), and an
  arrow from each for its contact force: the shaft ``force_scale`` long per
  newton, the head of one fixed size (hidden below ``MIN_FORCE``);
* a marker at the zero moment point (the centre of pressure of the contact
  forces; hidden in flight);
* for a run with pushes, an arrow for the push on the body while it acts, from the
  body's centre of mass along the logged ``push_force`` (the sum of the pushes acting),
  scaled as the contact forces are and drawn just in front of the body; hidden where
  ``push_force`` is zero.

:func:`legend_entries` lists what is drawn, with its colour, for the legend
of the HTML replay and of the live viewer.

The view frames the robot (:mod:`hopperpin.viz.framing`): the camera stays
put, looking at the scene's origin, and the whole scene is shifted and scaled
so that the ground, the robot and its recent path fill the frame. This leaves
meshcat's mouse controls (orbit, pan, zoom) centred on the robot.

:class:`HopperScene` draws into any :class:`meshcat.Visualizer`, live
(:mod:`hopperpin.viz.server`) or offline (:mod:`hopperpin.viz.html`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from hopperpin.engine.results import SimResult
from hopperpin.exceptions import MissingOptionalDependency
from hopperpin.figures.paper import PUSH_COLOR, TRAJECTORY_COLORS, TRAJECTORY_LABELS
from hopperpin.robot.model import HopperModel
from hopperpin.viz.framing import CAMERA_DISTANCE, CAMERA_ELEVATION, CAMERA_FOV, Framing
from hopperpin.viz.ground import (
    GROUND_COLOR,
    GROUND_SIDE_COLOR,
    GROUND_THICKNESS,
    GROUND_WIDTH,
    TICK_COLOR,
    solid_mesh,
    tick_placements,
)
from hopperpin.world.terrain import Terrain

#: Name of the scene's root node in meshcat; everything hopperpin draws is below it.
SCENE_ROOT = "hopperpin"
#: Where the robot's visual geometry goes (Pinocchio adds ``/visuals/<name>``).
ROBOT_NODE = f"{SCENE_ROOT}/robot"
#: The trails, in Fig. 6's order, each the name of the result channel of its (x, z) positions.
TRAILS = ("hip", "com", "ankle")
#: The push arrow's node (drawn for a run with pushes only).
PUSH_NODE = f"{SCENE_ROOT}/push"

#: Colour of the contact-force arrows (matplotlib's tab purple).
FORCE_COLOR = "#9467bd"
#: Colour of the ZMP marker (matplotlib's tab cyan).
ZMP_COLOR = "#17becf"
#: Below this contact force the arrow is hidden [N].
MIN_FORCE = 1.0
#: Length of an arrow's head [m], the same for every force.
ARROW_HEAD_LENGTH = 0.05
#: Radius of the base of an arrow's head [m], the same for every force.
ARROW_HEAD_RADIUS = 0.022
#: Radius of an arrow's shaft [m].
ARROW_SHAFT_RADIUS = 0.01
#: Radius of the ZMP marker [m].
ZMP_RADIUS = 0.028
#: Radius of the heel and toe markers [m].
CONTACT_MARKER_RADIUS = 0.019
#: At most this many points per trail (a longer run is thinned evenly).
TRAIL_POINTS = 3000
#: The property of a trail's line that a recorded animation keys, how many of its
#: points are drawn (three.js's ``BufferGeometry.drawRange.count``).
TRAIL_COUNT_PROPERTY = "geometry[drawRange].count"

_GROUND_COLOR = GROUND_COLOR
_TICK_COLOR = TICK_COLOR
_GROUND_SIDE_COLOR = GROUND_SIDE_COLOR
_HIDDEN_SCALE = (1e-4, 1e-4, 1e-4)
#: Depth (world y) at which the markers and arrows are drawn: in front of the foot.
_MARKER_Y = -0.06
#: The largest float32, which the viewer's geometry holds.
_F32_MAX = float(np.finfo(np.float32).max)
#: The push arrow is drawn this far in front of the body's visual geometry [m].
_PUSH_CLEARANCE = 0.02
#: Depth of the trails: the robot's plane (they are drawn over everything).
_TRAIL_Y = 0.0


def require_meshcat() -> Any:
    """Import meshcat, or raise MissingOptionalDependency with the install hint."""
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
    except ImportError as exc:
        raise MissingOptionalDependency("meshcat", "viz") from exc
    return meshcat


@dataclass(frozen=True)
class LegendEntry:
    """One line of the view's legend.

    Attributes:
        label: What the symbol stands for.
        color: Its colour, as ``#rrggbb``.
        symbol: ``"line"`` (a trail), ``"arrow"`` or ``"dot"`` (a marker).
    """

    label: str
    color: str
    symbol: str


def legend_entries(
    hopper: HopperModel, force_scale: float = 1.0e-3, *, pushes: bool = False
) -> list[LegendEntry]:
    """What the view draws besides the robot's links, with the colours it uses.

    Args:
        hopper: The robot model (for the colour of its heel and toe markers).
        force_scale: Length of a force arrow's shaft per newton [m/N].
        pushes: The run has pushes (:func:`has_pushes`): list their arrow too.
    """
    entries = [
        LegendEntry(f"{TRAJECTORY_LABELS[name]} path", TRAJECTORY_COLORS[name], "line")
        for name in TRAILS
    ]
    entries += [
        LegendEntry(f"contact force ({force_scale * 1e3:g} mm per N)", FORCE_COLOR, "arrow"),
        LegendEntry("ZMP (centre of pressure)", ZMP_COLOR, "dot"),
        LegendEntry("heel and toe (H1, H2)", contact_marker_color(hopper), "dot"),
    ]
    if pushes:
        label = f"push on the body ({force_scale * 1e3:g} mm per N)"
        entries.append(LegendEntry(label, PUSH_COLOR, "arrow"))
    return entries


def has_pushes(result: SimResult) -> bool:
    """True if the run logs ``push_force`` and was given pushes, or its ``push_force`` is
    anywhere non-zero. (An environment's episode logs no ``push_force``.)"""
    if "push_force" not in result.arrays:
        return False
    if result.record.pushes:
        return True
    force = np.asarray(result.push_force, dtype=float)
    return bool(np.any(np.isfinite(force) & (force != 0.0)))


def contact_marker_color(hopper: HopperModel) -> str:
    """The colour the URDF gives the heel's visual marker, as ``#rrggbb``."""
    visual = pin.buildGeomFromUrdf(hopper.model, str(hopper.urdf_path), pin.GeometryType.VISUAL)
    heel = [g for g in visual.geometryObjects if g.parentFrame == hopper.heel_frame]
    return _hex(heel[0].meshColor[:3]) if heel else "#d62728"


def _hex(rgb: Any) -> str:
    return "#" + "".join(f"{round(255 * float(c)):02x}" for c in rgb)


def _rgb(color: int) -> np.ndarray:
    """A 0xRRGGBB colour as (r, g, b) in [0, 1]."""
    return np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255]) / 255.0


def _color(hex_color: str) -> int:
    return int(hex_color.lstrip("#"), 16)


def _translation(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


class HopperScene:
    """The hopper, its ground, its trails and its markers in a meshcat viewer, for one run.

    Args:
        viewer: A :class:`meshcat.Visualizer` (live or offline).
        result: The run to show.
        hopper: Its robot model; by default the URDF recorded in the results
            (or the shipped one if that file is gone).
        force_scale: Length of a contact-force arrow's shaft per newton [m/N].
        follow: Frame the robot (shift and scale the scene with it); if False
            the scene stays where the world puts it.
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
        self.hopper = hopper or result.record.load_model()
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
        self._contact_color = contact_marker_color(self.hopper)
        self._body_joint = model.frames[self.hopper.body_frame].parentJoint
        self._push_y = self._in_front_of(self._body_joint) - _PUSH_CLEARANCE
        self._pushes = has_pushes(result)
        self._framing = Framing(result)
        self._trail_base = {name: self._thinned(name) for name in TRAILS}
        self._trail_shown: dict[str, int] = {}
        self.recorded_trails: dict[str, np.ndarray] = {}
        self._last_zmp = float(result.ankle[0, 0])
        self._draw()

    def legend(self) -> list[LegendEntry]:
        """The legend of this scene (see :func:`legend_entries`)."""
        return legend_entries(self.hopper, self.force_scale, pushes=self._pushes)

    def _in_front_of(self, joint: int) -> float:
        """The lowest world y of the visual geometry the joint carries, at rest [m]."""
        fronts = [0.0]
        for obj in self.visual_model.geometryObjects:
            if obj.parentJoint != joint:
                continue
            obj.geometry.computeLocalAABB()
            box = obj.geometry.aabb_local
            corners = np.array(np.meshgrid(*zip(box.min_, box.max_, strict=True))).reshape(3, -1)
            placed = obj.placement.rotation @ corners + obj.placement.translation[:, None]
            fronts.append(float(placed[1].min()))
        return min(fronts)

    # ------------------------------------------------------------------ static parts
    def _draw(self) -> None:
        import meshcat.geometry as mg

        vis = self.viewer
        for name in ("/Grid", "/Axes"):
            vis[name].set_property("visible", False)
        vis["/Background"].set_property("top_color", [0.97, 0.97, 1.0])
        vis["/Background"].set_property("bottom_color", [0.72, 0.76, 0.82])
        # The camera node's frame is three.js's y-up one: world (x, y, z) -> (x, z, -y).
        camera = vis["/Cameras/default/rotated/<object>"]
        camera.set_property("fov", CAMERA_FOV)
        camera.set_property(
            "position",
            [
                0.0,
                CAMERA_DISTANCE * math.sin(CAMERA_ELEVATION),
                CAMERA_DISTANCE * math.cos(CAMERA_ELEVATION),
            ],
        )

        self._draw_ground()

        # Contact-force arrows: a unit shaft along the node's y axis, stretched to the
        # force, and a head of fixed size on its tip.
        for point in ("heel", "toe"):
            self._draw_arrow(f"{SCENE_ROOT}/forces/{point}", FORCE_COLOR)
            vis[f"{SCENE_ROOT}/contacts/{point}"].set_object(
                mg.Sphere(CONTACT_MARKER_RADIUS),
                mg.MeshLambertMaterial(color=_color(self._contact_color)),
            )
        vis[f"{SCENE_ROOT}/zmp"].set_object(
            mg.Sphere(ZMP_RADIUS), mg.MeshLambertMaterial(color=_color(ZMP_COLOR))
        )
        if self._pushes:
            self._draw_arrow(PUSH_NODE, PUSH_COLOR)
        self.show(0)

    def _draw_arrow(self, base: str, color: str) -> None:
        """An arrow at node ``base``: a unit shaft along its y axis and a head."""
        import meshcat.geometry as mg

        material = mg.MeshLambertMaterial(color=_color(color))
        self.viewer[f"{base}/shaft"].set_object(mg.Cylinder(1.0, ARROW_SHAFT_RADIUS), material)
        self.viewer[f"{base}/head"].set_object(
            mg.Cylinder(ARROW_HEAD_LENGTH, radiusTop=0.0, radiusBottom=ARROW_HEAD_RADIUS),
            material,
        )

    def _ground_span(self) -> tuple[float, float]:
        """The ground's extent: the run's hip and ankle x range, 3 m more each side [m]."""
        r = self.result
        xs = np.concatenate([r.hip[:, 0], r.ankle[:, 0]])
        xs = xs[np.isfinite(xs)]
        x_lo = math.floor(float(xs.min()) if xs.size else 0.0) - 3.0
        x_hi = math.ceil(float(xs.max()) if xs.size else 0.0) + 3.0
        return x_lo, x_hi

    def _draw_ground(self) -> None:
        """The ground and its ticks under the whole run: the flat floor as a slab, any
        other profile as its solid (:func:`hopperpin.viz.ground.solid_mesh`)."""
        import meshcat.geometry as mg

        vis = self.viewer
        x_lo, x_hi = self._ground = self._ground_span()
        terrain = self._terrain = Terrain(self.result.record.ground.profile)
        ground = vis[f"{SCENE_ROOT}/ground"]
        if terrain.is_flat:
            ground.set_object(
                mg.Box([x_hi - x_lo, GROUND_WIDTH, GROUND_THICKNESS]),
                mg.MeshLambertMaterial(color=_GROUND_COLOR),
            )
            ground.set_transform(_translation(0.5 * (x_lo + x_hi), 0.0, -0.0101))
        else:
            # Lit per pixel (Phong): meshcat's Lambert shading is per vertex, and would
            # change with where the vertices fall. The top in the floor's grey.
            mesh = solid_mesh(*terrain.section(x_lo, x_hi))
            colors = np.where(mesh.walkable[:, None], _rgb(_GROUND_COLOR), _rgb(_GROUND_SIDE_COLOR))
            ground.set_object(
                mg.TriangularMeshGeometry(mesh.vertices, mesh.faces, color=colors),
                mg.MeshPhongMaterial(color=0xFFFFFF, vertexColors=True),
            )
            ground.set_transform(np.eye(4))
        tick_geometry = mg.Box([0.012, GROUND_WIDTH, 0.002])
        tick_material = mg.MeshLambertMaterial(color=_TICK_COLOR)
        for i, (x, z, angle) in enumerate(tick_placements(terrain, x_lo, x_hi)):
            node = vis[f"{SCENE_ROOT}/ticks/{i}"]
            node.set_object(tick_geometry, tick_material)
            T = _translation(x, 0.0, z)
            if angle:  # lying on the surface: its x along the slope
                c, s = math.cos(angle), math.sin(angle)
                T[:3, :3] = ((c, 0.0, -s), (0.0, 1.0, 0.0), (s, 0.0, c))
            node.set_transform(T)

    def extend(self, result: SimResult) -> None:
        """Show ``result`` from now on: the same run with more samples, or another run,
        drawn as it goes (a live view of a run in progress).

        The framing and the trails are those of the new samples; the ground is drawn
        again if the robot has gone beyond it or the run's ground is another; the push
        arrow is drawn once a run with pushes comes. The robot's model stays the scene's.
        """
        if len(result) == 0:
            raise ValueError("the results hold no samples")
        self.result = result
        self._framing = Framing(result)
        self._trail_base = {name: self._thinned(name) for name in TRAILS}
        self._trail_shown = {}
        x_lo, x_hi = self._ground_span()
        if (
            x_lo < self._ground[0]
            or x_hi > self._ground[1]
            or result.record.ground.profile != self._terrain.profile
        ):
            self.viewer[f"{SCENE_ROOT}/ticks"].delete()
            self._draw_ground()
        if not self._pushes and has_pushes(result):
            self._pushes = True
            self._draw_arrow(PUSH_NODE, PUSH_COLOR)

    # ------------------------------------------------------------------ trails
    def _thinned(self, name: str) -> np.ndarray:
        """Sample indices of the trail ``name``: its finite samples, thinned evenly."""
        points = np.asarray(getattr(self.result, name), dtype=float)
        finite = np.flatnonzero(np.all(np.isfinite(points), axis=1))
        stride = max(1, math.ceil(finite.size / TRAIL_POINTS))
        return finite[::stride]

    def trail(self, name: str, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The trail ``name`` as shown at sample k: its sample indices and points.

        Only samples up to k are in it, and k itself if it is finite, so that the
        trail ends at the robot.

        Returns:
            The sample indices, shape (n,), and the points in world
            coordinates, shape (3, n) [m].
        """
        base = self._trail_base[name]
        samples = base[: np.searchsorted(base, k, side="right")]
        point = np.asarray(getattr(self.result, name)[k], dtype=float)
        if np.all(np.isfinite(point)) and (samples.size == 0 or samples[-1] != k):
            samples = np.append(samples, k)
        return samples, self._xyz(name, samples)

    def _xyz(self, name: str, samples: np.ndarray) -> np.ndarray:
        pts = np.asarray(getattr(self.result, name), dtype=float)[samples]
        return np.vstack([pts[:, 0], np.full(len(pts), _TRAIL_Y), pts[:, 1]])

    def _set_trail(self, name: str, xyz: np.ndarray) -> None:
        import meshcat.geometry as mg

        self.viewer[f"{SCENE_ROOT}/trails/{name}"].set_object(
            mg.Line(
                # in float32's range: a point of 1e300 m is drawn at its edge
                mg.PointsGeometry(np.clip(xyz, -_F32_MAX, _F32_MAX).astype(np.float32)),
                # Drawn after the opaque robot, and over it.
                mg.LineBasicMaterial(
                    color=_color(TRAJECTORY_COLORS[name]),
                    linewidth=2,
                    transparent=True,
                    depthTest=False,
                ),
            )
        )

    # ------------------------------------------------------------------ per sample
    def poses(self, k: int) -> dict[str, tuple[np.ndarray, tuple[float, float, float] | None]]:
        """Node placements at sample k: path -> (rigid 4x4 transform, scale or None).

        A node's matrix is the transform times ``diag(scale, 1)``. A node has a
        scale at every sample or at none, so that a recorded animation keys
        the same properties in every frame.
        """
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

        if self.follow:
            hip_x = float(data.oMf[self.hopper.hip_frame].translation[0])
            cx, cz, zoom = self._framing.at(float(r.t[k]), hip_x)
        else:
            cx, cz, zoom = 0.0, 0.0, 1.0
        out[SCENE_ROOT] = (_translation(-zoom * cx, 0.0, -zoom * cz), (zoom, zoom, zoom))

        forces = r.contact_force[k]
        for i, (point, fid) in enumerate(
            (("heel", self.hopper.heel_frame), ("toe", self.hopper.toe_frame))
        ):
            p = data.oMf[fid].translation
            f = np.array([forces[i, 0], 0.0, forces[i, 1]], dtype=float)
            norm = math.hypot(*f)  # no overflow warning for a force of 1e300 N
            out[f"{SCENE_ROOT}/contacts/{point}"] = (
                _translation(float(p[0]), _MARKER_Y, float(p[2])),
                None,
            )
            self._arrow_poses(
                out,
                f"{SCENE_ROOT}/forces/{point}",
                (float(p[0]), _MARKER_Y, float(p[2])),
                f,
                bool(np.isfinite(norm) and norm >= MIN_FORCE),
            )
        if self._pushes:
            push = np.asarray(r.push_force[k], dtype=float)
            f = np.array([push[0], 0.0, push[1]])
            body = data.oMi[self._body_joint].act(model.inertias[self._body_joint].lever)
            acting = bool(np.all(np.isfinite(f)) and np.any(f != 0.0))
            self._arrow_poses(
                out, PUSH_NODE, (float(body[0]), self._push_y, float(body[2])), f, acting
            )

        zmp = float(r.zmp_cop[k])
        if np.isfinite(zmp):
            self._last_zmp = zmp
            out[f"{SCENE_ROOT}/zmp"] = (_translation(zmp, _MARKER_Y, 0.0), (1.0, 1.0, 1.0))
        else:
            out[f"{SCENE_ROOT}/zmp"] = (_translation(self._last_zmp, _MARKER_Y, 0.0), _HIDDEN_SCALE)
        return out

    def _arrow_poses(
        self,
        out: dict[str, tuple[np.ndarray, tuple[float, float, float] | None]],
        base: str,
        origin: tuple[float, float, float],
        force: np.ndarray,
        shown: bool,
    ) -> None:
        """The placements of the arrow at ``base`` for ``force`` [N] from ``origin`` [m]:
        turned along the force, its shaft ``force_scale`` long per newton, its head of
        one size on the shaft's tip; hidden if not ``shown``."""
        T = _translation(*origin)
        norm = math.hypot(*force) if shown else 0.0
        if shown:
            T[:3, :3] = pin.Quaternion.FromTwoVectors(
                np.array([0.0, 1.0, 0.0]), force / norm
            ).toRotationMatrix()
        length = norm * self.force_scale
        out[base] = (T, (1.0, 1.0, 1.0) if shown else _HIDDEN_SCALE)
        out[f"{base}/shaft"] = (
            _translation(0.0, 0.5 * length, 0.0),
            (1.0, max(length, 1e-4), 1.0),
        )
        out[f"{base}/head"] = (_translation(0.0, length + 0.5 * ARROW_HEAD_LENGTH, 0.0), None)

    def show(self, k: int) -> None:
        """Place every node at sample k in the viewer, and draw the trails up to k."""
        for path, (T, scale) in self.poses(k).items():
            M = T if scale is None else T @ np.diag([*scale, 1.0])
            self.viewer[path].set_transform(M)
        for name in TRAILS:
            samples, xyz = self.trail(name, k)
            if self._trail_shown.get(name) != samples.size:
                self._set_trail(name, xyz)
                self._trail_shown[name] = samples.size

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
        """The whole run as a :class:`meshcat.animation.Animation` at ``fps`` frames per second.

        Each trail is drawn once, whole, and the animation keys how much of it
        is shown (three.js's ``geometry.drawRange.count``): at each frame, the
        samples up to that frame's.

        Returns:
            The animation, to hand to ``viewer.set_animation``. The sample index
            of each point of each trail's line is left in ``recorded_trails``
            (trail name -> indices, shape (n,)).
        """
        from meshcat.animation import Animation

        fps_int = max(1, round(fps))
        frames = self.sample_indices(fps_int)
        anim = Animation(default_framerate=fps_int)
        self._last_zmp = float(self.result.ankle[0, 0])
        trails = self.recorded_trails = {}
        for name in TRAILS:
            base = self._trail_base[name]
            points = np.asarray(getattr(self.result, name), dtype=float)[frames]
            finite = frames[np.all(np.isfinite(points), axis=1)]
            samples = np.union1d(base, finite)
            self._set_trail(name, self._xyz(name, samples))
            self._trail_shown[name] = samples.size
            trails[name] = samples
        for frame_index, k in enumerate(frames):
            frame = anim.at_frame(self.viewer, frame_index)
            for path, (T, scale) in self.poses(int(k)).items():
                node = frame[path]
                node.set_transform(T)
                if scale is not None:
                    node.set_property("scale", "vector3", [float(s) for s in scale])
            for name, samples in trails.items():
                count = int(np.searchsorted(samples, k, side="right"))
                frame[f"{SCENE_ROOT}/trails/{name}/<object>"].set_property(
                    TRAIL_COUNT_PROPERTY, "number", count
                )
        return anim
