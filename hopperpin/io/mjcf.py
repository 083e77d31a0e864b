"""The hopper as a MuJoCo model (MJCF), built from the Pinocchio model.

MuJoCo refuses ``urdf/hopper.urdf`` as it is (the planar base's two links are
massless, which MuJoCo forbids). :func:`to_mjcf` writes an MJCF model whose
every mechanical value (masses, centres of mass, inertias, joint placements,
contact points, gravity) is read from the
:class:`~hopperpin.robot.model.HopperModel`, never retyped; :func:`write_mjcf` writes
it to a file, as ``hopperpin export --mjcf FILE`` does:

* one body for the foot carrying the planar base as three joints, ``slide x``,
  ``slide z`` and ``hinge y`` (MuJoCo applies a body's joints in order, so this
  is Pinocchio's PX-PZ-RY chain with the two massless base links folded away;
  ``qpos`` is in hopperpin's order ``(x, z, beta, theta1, theta2, theta3)``);
* the shank, thigh and body nested under it, each with its hinge about +y;
* on each body, the URDF's visual shapes (boxes, cylinders, spheres), with their
  placements, sizes and colours: what the meshcat view draws (geom group 2);
* collision geometry (group 3, hidden by default): a small sphere at the heel
  and at the toe, its lowest point on the contact point, and on the shank, thigh
  and body their visual shapes, a cylinder as the capsule of its radius and
  length, so that the leg and the body rest on the ground rather than pass
  through it when they fall; the foot touches the ground at the heel and toe only,
  as in hopperpin;
* the ground of the run (:func:`ground_geoms`), each of its pieces in an explicit
  contact pair with each collision geom;
* motors with unit gear on the ankle, knee and hip (``data.ctrl`` is the torque);
* two keyframes: ``initial``, the run's initial state (``qpos``, ``qvel``), and
  ``standing``, the same posture at rest, lowered until the lower of heel and toe
  is on the ground. ``qpos = 0`` (MuJoCo's default state) stands the leg
  straight up with the ankle on the ground and the sole inside it: start from a
  key (``mujoco.mj_resetDataKeyframe(model, data, 0)``, or the viewer's "Load
  key").

Its mass matrix and bias forces equal Pinocchio's to rounding
(``tests/io/test_mjcf.py``).

Ground. A flat profile is MuJoCo's plane at z = 0. Any other profile
(:func:`hopperpin.world.terrain.polyline`) becomes the solid under its polyline, as
boxes across :data:`~hopperpin.viz.ground.GROUND_WIDTH` of world y: under each
segment a box from the profile's lowest point down to the segment's lower end,
topped, for a sloped segment, by a tilted box whose upper face is the segment,
so that a step's face is a box's side and no box reaches above the polyline;
rough ground's knots are a height field (``hfield``) of one cell per
wavelength. The polyline's end segments, which hopperpin continues for ever,
are continued :data:`GROUND_MARGIN` beyond its ends. Pushes have no MJCF form
(MuJoCo has no timed external force), so ``hopperpin export`` refuses a run with
pushes unless told to leave them out.

Contact stiffness. MuJoCo's soft contact is not the paper's law (eqs. (1)-(5)):
it has no ground state, and its friction has no spring. Its normal force comes
from the constraint solver. In the "direct" ``solref = (-S, -B)`` format MuJoCo
sets (``mj_makeImpedance``, ``mj_referenceConstraint``) ``K = S / d_w^2``,
``B' = B / d_w`` and the reference acceleration ``a_ref = -B' v - K d r``, with
``d`` the impedance and ``r`` the penetration (negative). The solver then
returns, for one contact row,

.. math:: f = \\frac{a_{ref} - a_0}{A + R}, \\qquad R = \\frac{1 - d}{d} A_d,

with ``a_0`` the unconstrained acceleration of the row, ``A`` its inverse
effective mass and ``A_d`` MuJoCo's approximation of it, the body's
``body_invweight0``. With a constant impedance ``d = d_w`` this is

.. math:: f = \\frac{-S r - B v - d a_0}{d A + (1 - d) A_d}.

So ``S`` and ``B`` are stiffness and damping per unit *effective mass*, not N/m:
``solref = (-K_n, -D_n)`` taken literally would make the ground about
``1 / A_d`` times too stiff. With a small impedance (``d = 1e-3`` here) the
force is ``f = -(S r + B v) / ((1 - d) A_d)`` to 0.1 %, so choosing
``S = K_n (1 - d) A_d`` and ``B = D_n (1 - d) A_d`` gives the paper's normal
spring-damper, ``f = -K_n r - D_n v``, clipped at zero by the solver (eq. (1)
has the same ``max(0, .)``). ``A_d`` is computed as MuJoCo computes it
(:func:`body_inverse_weight`), for each pair its robot body's: every contact
point of every link meets the same ground, ``K_n`` and ``D_n`` per point (a
capsule or box lying on the ground touches at two or four). The friction rows
have no stiffness in MuJoCo: ``solreffriction`` is chosen the same way to give a
viscous creep damping inside the Coulomb cone.

Agreement to expect: static penetration and settling height within about 1 %
(the ``d a_0`` term and the foot's small sphere radius), touchdown transients
close, but no exact trajectory match (no ground memory, creep instead of a
stick spring); ``benchmarks/mujoco_peer.py`` runs it and
``tests/io/test_mujoco_peer.py`` checks these.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from hopperpin.engine.results import atomic_write
from hopperpin.exceptions import ModelError, ParameterError, type_name
from hopperpin.params import GroundParams, GroundProfile, validate_fields
from hopperpin.robot.model import ACTUATED_JOINTS, BASE_JOINTS, HopperModel
from hopperpin.run.fields import InitialState
from hopperpin.viz.ground import (
    GROUND_COLOR,
    GROUND_THICKNESS,
    GROUND_WIDTH,
    TICK_COLOR,
    TICK_SPACING,
)
from hopperpin.world.terrain import Terrain

__all__ = [
    "GROUND_MARGIN",
    "MujocoContact",
    "body_inverse_weight",
    "foot_inverse_weight",
    "ground_geoms",
    "to_mjcf",
    "write_mjcf",
]

#: How far beyond the ends of a profile's polyline its end segments are continued as
#: boxes [m]: hopperpin continues them for ever, MuJoCo's boxes end.
GROUND_MARGIN = 100.0
#: Geom groups: the ground, the links' visual shapes, their collision shapes (MuJoCo's
#: viewer shows groups 0-2 and hides 3 by default).
GROUND_GROUP, VISUAL_GROUP, COLLISION_GROUP = 0, 2, 3
#: Pixels across one tile of the ground's texture, one tick spacing, its edge the tick.
_TEXTURE_PIXELS = 64


def _setting(default: float, unit: str, maximum: float | None = None) -> Any:
    return field(
        default=default,
        metadata={"unit": unit, "minimum": 0.0, "strict": True, "maximum": maximum},
    )


@dataclass(frozen=True)
class MujocoContact:
    """How the paper's contact constants are mapped onto MuJoCo's soft contact.

    Attributes:
        radius: Radius of the heel and toe spheres [m]; their lowest points are
            on the contact points H1 and H2 when the foot is level.
        impedance: Constant solver impedance d (``solimp = (d, d, ...)``) [1];
            small, so that the force is the spring-damper law to about d.
        impratio: Ratio of the normal to the frictional regularisation
            (MuJoCo's ``impratio``) [1]; large, so that the friction rows are
            nearly hard although the normal row is soft.
        friction_time: Time constant tau_t with which a sliding foot is brought
            to rest inside the friction cone [s] (``solreffriction``).
        cone: MuJoCo friction cone, ``"elliptic"`` (needed for solreffriction).
    """

    radius: float = _setting(1.0e-3, "m")
    impedance: float = _setting(1.0e-3, "1", maximum=0.9999)
    impratio: float = _setting(1.0e4, "1")
    friction_time: float = _setting(1.0e-3, "s")
    cone: str = field(default="elliptic", metadata={"choices": ("elliptic", "pyramidal")})

    def __post_init__(self) -> None:
        validate_fields(self)


def body_inverse_weight(hopper: HopperModel, joint: int) -> float:
    """MuJoCo's inverse weight A_d of the body a joint carries (``body_invweight0``) [1/kg].

    MuJoCo sets it at ``qpos0`` (every coordinate 0) to a third of the trace of
    J M^-1 J^T, J the translational Jacobian of the body's centre of mass and
    M the mass matrix; computed here from the Pinocchio model, whose
    coordinates are the MJCF's one to one.

    Args:
        hopper: The robot model.
        joint: Pinocchio id of the joint that carries the body (``hopper.foot_joint``
            for the foot, the ankle's for the shank, ...).
    """
    model = hopper.model
    data = model.createData()
    q0 = np.zeros(model.nq)
    M = pin.crba(model, data, q0)
    M = np.triu(M) + np.triu(M, 1).T
    pin.computeJointJacobians(model, data, q0)
    J = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    lever = data.oMi[joint].rotation @ model.inertias[joint].lever
    Jc = J[:3] - pin.skew(lever) @ J[3:]  # v_c = v_o + omega x r
    return float(np.trace(Jc @ np.linalg.solve(M, Jc.T)) / 3.0)


def foot_inverse_weight(hopper: HopperModel) -> float:
    """MuJoCo's inverse weight A_d of the foot body [1/kg] (:func:`body_inverse_weight`)."""
    return body_inverse_weight(hopper, hopper.foot_joint)


_HINGE_AXIS = {"JointModelRY": "0 1 0", "JointModelRX": "1 0 0", "JointModelRZ": "0 0 1"}
_SLIDE_AXIS = {"JointModelPX": "1 0 0", "JointModelPY": "0 1 0", "JointModelPZ": "0 0 1"}


def _fmt(values: Any) -> str:
    return " ".join(repr(float(x)) for x in np.ravel(values))


def _rgba(color: Any) -> str:
    """An RGBA colour (numbers in [0, 1], single precision in Pinocchio) as MJCF text."""
    return " ".join(f"{float(c):.6g}" for c in color)


def _rgb_hex(color: int) -> str:
    """A 0xRRGGBB colour as MJCF's "r g b"."""
    return " ".join(f"{((color >> shift) & 255) / 255.0:.6g}" for shift in (16, 8, 0))


def _quat_wxyz(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    quat = pin.Quaternion(np.asarray(rotation, dtype=float))
    return np.array([quat.w, quat.x, quat.y, quat.z])


def _inertial(inertia: Any) -> str:
    """MJCF ``<inertial>`` of a Pinocchio inertia (mass, lever, rotational inertia at the CoM)."""
    rot = np.asarray(inertia.inertia)
    full = [rot[0, 0], rot[1, 1], rot[2, 2], rot[0, 1], rot[0, 2], rot[1, 2]]
    return (
        f'<inertial pos="{_fmt(inertia.lever)}" mass="{float(inertia.mass)!r}" '
        f'fullinertia="{_fmt(full)}"/>'
    )


def _joint_xml(name: str, kind: str) -> str:
    if kind in _HINGE_AXIS:
        return f'<joint name="{name}" type="hinge" axis="{_HINGE_AXIS[kind]}" limited="false"/>'
    if kind in _SLIDE_AXIS:
        return f'<joint name="{name}" type="slide" axis="{_SLIDE_AXIS[kind]}" limited="false"/>'
    raise ModelError(f"joint {name!r} of type {kind} has no MJCF counterpart here")


def _shape(obj: Any, collision: bool) -> tuple[str, np.ndarray]:
    """MJCF type and size of a URDF visual shape; a cylinder collides as a capsule."""
    geometry = obj.geometry
    kind = type(geometry).__name__
    if kind == "Box":
        return "box", np.asarray(geometry.halfSide, dtype=float)
    if kind == "Cylinder":
        size = np.array([geometry.radius, geometry.halfLength], dtype=float)
        return ("capsule" if collision else "cylinder"), size
    if kind == "Sphere":
        return "sphere", np.array([geometry.radius], dtype=float)
    raise ModelError(
        f"visual {obj.name!r} is a {kind}: the MJCF export writes boxes, cylinders and spheres"
    )


def _visual_model(hopper: HopperModel) -> Any:
    """The URDF's visual shapes, as the 3-D view loads them (``pin.GeometryModel``)."""
    return pin.buildGeomFromUrdf(hopper.model, str(hopper.urdf_path), pin.GeometryType.VISUAL)


def _link_geoms(
    hopper: HopperModel, visual: Any
) -> tuple[dict[int, list[str]], list[tuple[str, int]]]:
    """The URDF's visual shapes as MJCF geoms, per joint id, and the collision geoms.

    Every visual shape is drawn (group 2); every shape of a link other than the foot
    also collides (group 3), a cylinder as a capsule. Returns the geom elements per
    joint id and (collision geom name, joint id) of each collision geom.
    """
    lines: dict[int, list[str]] = {}
    colliding: list[tuple[str, int]] = []
    for obj in visual.geometryObjects:
        joint = int(obj.parentJoint)
        placement = obj.placement
        where = f'pos="{_fmt(placement.translation)}"'
        if not np.allclose(placement.rotation, np.eye(3), rtol=0.0, atol=1e-15):
            where += f' quat="{_fmt(_quat_wxyz(placement.rotation))}"'
        rgba = np.asarray(obj.meshColor, dtype=float)
        kind, size = _shape(obj, collision=False)
        lines.setdefault(joint, []).append(
            f'<geom name="{obj.name}_visual" type="{kind}" size="{_fmt(size)}" {where} '
            f'rgba="{_rgba(rgba)}" group="{VISUAL_GROUP}" contype="0" conaffinity="0" mass="0"/>'
        )
        if joint == hopper.foot_joint:
            continue  # the foot touches the ground at its heel and toe only
        kind, size = _shape(obj, collision=True)
        name = f"{obj.name}_collision"
        lines[joint].append(
            f'<geom name="{name}" type="{kind}" size="{_fmt(size)}" {where} '
            f'rgba="{_rgba([*rgba[:3], 0.5])}" group="{COLLISION_GROUP}" '
            'contype="0" conaffinity="0" mass="0"/>'
        )
        colliding.append((name, joint))
    return lines, colliding


def _box(name: str, centre: tuple[float, float], half: tuple[float, float], axes: str = "") -> str:
    """A ground box across the view's width, centred at (x, z) with half sizes (x, z)."""
    extra = f' xyaxes="{axes}"' if axes else ""
    return (
        f'<geom name="{name}" type="box" pos="{_fmt([centre[0], 0.0, centre[1]])}" '
        f'size="{_fmt([half[0], 0.5 * GROUND_WIDTH, half[1]])}"{extra} material="ground" '
        f'group="{GROUND_GROUP}" contype="0" conaffinity="0"/>'
    )


def ground_geoms(profile: GroundProfile) -> tuple[list[str], list[str], list[str]]:
    """The ground of a profile in MJCF: its asset elements, its geoms and their names.

    A flat profile is the plane ``ground``. Any other is the solid under its polyline
    (see the module docstring): a box ``ground_<i>`` under segment i, from the lowest
    point down to the segment's lower end, and for a sloped segment a tilted box
    ``ground_<i>_slope`` whose upper face is the segment (its thickness covers the
    triangle between the segment and the box below); rough ground's knots are the height
    field ``ground_rough``. The end segments are continued :data:`GROUND_MARGIN` beyond
    the polyline. Every piece is in group 0, with the material ``ground``: the 3-D view's
    grey, a line every tick spacing.

    Returns:
        The ``<asset>`` children, the ``<worldbody>`` geoms and the geoms' names.
    """
    assets = [
        f'<texture name="ground" type="2d" builtin="flat" rgb1="{_rgb_hex(GROUND_COLOR)}" '
        f'mark="edge" markrgb="{_rgb_hex(TICK_COLOR)}" width="{_TEXTURE_PIXELS}" '
        f'height="{_TEXTURE_PIXELS}"/>',
        f'<material name="ground" texture="ground" texuniform="true" '
        f'texrepeat="{_fmt([1.0 / TICK_SPACING, 1.0 / TICK_SPACING])}"/>',
    ]
    terrain = Terrain(profile)
    if terrain.is_flat:
        plane = (
            '<geom name="ground" type="plane" size="0 0 1" material="ground" '
            f'group="{GROUND_GROUP}" contype="0" conaffinity="0"/>'
        )
        return assets, [plane], ["ground"]
    xs, zs = list(terrain.xs), list(terrain.zs)
    # The end segments (never vertical: polyline() starts and ends with a run of 1 m)
    # continued by the margin.
    for end, inner in ((0, 1), (-1, -2)):
        rise = (zs[end] - zs[inner]) / (xs[end] - xs[inner])
        step = math.copysign(GROUND_MARGIN, xs[end] - xs[inner])
        xs[end] += step
        zs[end] += step * rise
    bottom = min(zs) - GROUND_THICKNESS
    geoms: list[str] = []
    names: list[str] = []
    rough = profile.kind == "rough"
    segments = [0, len(xs) - 2] if rough else range(len(xs) - 1)
    for i in segments:
        (x0, x1), (z0, z1) = xs[i : i + 2], zs[i : i + 2]
        if x1 == x0:
            continue  # a step's face: the side of the box after it
        low = min(z0, z1)
        geoms.append(
            _box(
                f"ground_{i}",
                (0.5 * (x0 + x1), 0.5 * (low + bottom)),
                (0.5 * (x1 - x0), 0.5 * (low - bottom)),
            )
        )
        names.append(f"ground_{i}")
        if z1 == z0:
            continue
        length = math.hypot(x1 - x0, z1 - z0)
        tx, tz = (x1 - x0) / length, (z1 - z0) / length
        thickness = abs(z1 - z0) + GROUND_THICKNESS
        centre = (0.5 * (x0 + x1) + 0.5 * thickness * tz, 0.5 * (z0 + z1) - 0.5 * thickness * tx)
        axes = _fmt([tx, 0.0, tz, 0.0, 1.0, 0.0])
        geoms.append(_box(f"ground_{i}_slope", centre, (0.5 * length, 0.5 * thickness), axes))
        names.append(f"ground_{i}_slope")
    if rough:
        knots_x, knots_z = np.array(xs[1:-1]), np.array(zs[1:-1])
        lo, hi = float(knots_z.min()), float(knots_z.max())
        row = _fmt((knots_z - lo) / (hi - lo))  # MuJoCo scales the field to [0, 1]
        half_x = 0.5 * float(knots_x[-1] - knots_x[0])
        assets.append(
            f'<hfield name="ground_rough" nrow="2" ncol="{knots_x.size}" '
            f'size="{_fmt([half_x, 0.5 * GROUND_WIDTH, hi - lo, lo - bottom])}" '
            f'elevation="{row} {row}"/>'
        )
        geoms.append(
            f'<geom name="ground_rough" type="hfield" hfield="ground_rough" '
            f'pos="{_fmt([knots_x[0] + half_x, 0.0, lo])}" material="ground" '
            f'group="{GROUND_GROUP}" contype="0" conaffinity="0"/>'
        )
        names.append("ground_rough")
    return assets, geoms, names


def _keyframes(hopper: HopperModel, initial: InitialState, terrain: Terrain) -> list[str]:
    """The keys ``initial`` (the run's initial state) and ``standing`` (its posture at
    rest, lowered until the lower of heel and toe is on the ground)."""
    model = hopper.model
    data = model.createData()
    q = np.array(initial.q, dtype=float)
    pin.framesForwardKinematics(model, data, q)
    gaps = []
    for frame in (hopper.heel_frame, hopper.toe_frame):
        x, _, z = data.oMf[frame].translation
        gaps.append(float(z) - terrain.height(float(x)))
    standing = q.copy()
    standing[1] -= min(gaps)
    return [
        "  <keyframe>",
        f'    <key name="initial" time="0" qpos="{_fmt(q)}" qvel="{_fmt(initial.v)}"/>',
        f'    <key name="standing" time="0" qpos="{_fmt(standing)}"/>',
        "  </keyframe>",
    ]


def _statistic(hopper: HopperModel, visual: Any, q: tuple[float, ...]) -> str:
    """Where MuJoCo's free camera looks: the robot's visual shapes in posture q."""
    model = hopper.model
    data, geometry_data = model.createData(), pin.GeometryData(visual)
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    pin.updateGeometryPlacements(model, data, visual, geometry_data)
    corners = []
    for obj, placed in zip(visual.geometryObjects, geometry_data.oMg, strict=True):
        obj.geometry.computeLocalAABB()
        box = obj.geometry.aabb_local
        for corner in (box.min_, box.max_):
            corners.append(placed.act(np.asarray(corner, dtype=float)))
    lo, hi = np.min(corners, axis=0), np.max(corners, axis=0)
    return (
        f'  <statistic center="{_fmt(0.5 * (lo + hi))}" '
        f'extent="{float(0.5 * np.linalg.norm(hi - lo))!r}"/>'
    )


def to_mjcf(
    hopper: HopperModel,
    ground: GroundParams | None = None,
    *,
    dt: float = 1.0e-4,
    contact: MujocoContact | None = None,
    initial: InitialState | None = None,
    link_shapes: bool = True,
) -> str:
    """MJCF text of the hopper on its ground, every value read from the Pinocchio model.

    Needs no MuJoCo: the bodies' inverse weights A_d that map the ground onto
    MuJoCo's contact are computed here as MuJoCo computes them
    (:func:`body_inverse_weight`).

    Args:
        hopper: The robot model.
        ground: The paper's ground constants (K_n, D_n, mu) to map onto MuJoCo, and the
            ground's profile (default: the paper's, :class:`~hopperpin.params.GroundParams`).
        dt: MuJoCo time step [s].
        contact: The mapping's settings (default: :class:`MujocoContact`).
        initial: The state of the keyframes (default: the paper's initial state).
        link_shapes: Write the links' visual and collision shapes. Without them the
            robot touches the ground at its heel and toe only, as hopperpin's own
            dynamics do: the benchmarks' MuJoCo peer, which must do the same work.

    Returns:
        The MJCF document.

    Raises:
        ParameterError: ``dt`` is not a positive finite number, or ``initial`` not an
            :class:`~hopperpin.run.fields.InitialState`.
        ModelError: The base joints carry a rotation in their placements, so
            they cannot be folded into one body, or a visual shape of the URDF is
            not a box, cylinder or sphere.
    """
    ground = ground or GroundParams()
    contact = contact or MujocoContact()
    initial = InitialState() if initial is None else initial
    if not isinstance(initial, InitialState):
        reason = f"must be an InitialState, not {type_name(initial)}"
        raise ParameterError(f"initial: {reason}", field="initial", value=initial, reason=reason)
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not 0 < dt < math.inf:
        raise ParameterError(f"dt = {dt!r}: must be a positive number [s]", field="dt", value=dt)
    model = hopper.model
    # The base joints (x, z, pitch) become three joints of the foot body.
    base_ids = [int(model.getJointId(name)) for name in BASE_JOINTS]
    offset = np.zeros(3)
    for jid in base_ids:
        placement = model.jointPlacements[jid]
        if not np.allclose(placement.rotation, np.eye(3)):
            raise ModelError(f"base joint {model.names[jid]!r} has a rotated placement")
        offset += placement.translation
    foot_joint = base_ids[-1]
    visual = _visual_model(hopper)
    link_geoms, colliding = _link_geoms(hopper, visual) if link_shapes else ({}, [])
    assets, ground_lines, ground_names = ground_geoms(ground.profile)
    gravity = np.asarray(model.gravity.linear)

    lines = [
        '<mujoco model="hopper">',
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>',
        f'  <option timestep="{float(dt)!r}" gravity="{_fmt(gravity)}" integrator="Euler" '
        f'cone="{contact.cone}" impratio="{contact.impratio!r}" solver="Newton" '
        'jacobian="dense"/>',
        _statistic(hopper, visual, initial.q),
        "  <asset>",
        *("    " + line for line in assets),
        "  </asset>",
        "  <worldbody>",
        '    <light name="sun" pos="0 0 3" dir="0 0 -1" directional="true"/>',
        *("    " + line for line in ground_lines),
        f'    <body name="foot" pos="{_fmt(offset)}">',
    ]
    for jid in base_ids:
        lines.append("      " + _joint_xml(str(model.names[jid]), model.joints[jid].shortname()))
    lines.append("      " + _inertial(model.inertias[foot_joint]))
    for name, fid in (("heel", hopper.heel_frame), ("toe", hopper.toe_frame)):
        placement = model.frames[fid].placement
        centre = placement.translation + placement.rotation @ np.array([0.0, 0.0, contact.radius])
        lines.append(
            f'      <geom name="{name}" type="sphere" size="{contact.radius!r}" '
            f'pos="{_fmt(centre)}" group="{COLLISION_GROUP}" contype="0" conaffinity="0" '
            'mass="0"/>'
        )
        lines.append(f'      <site name="{name}" pos="{_fmt(placement.translation)}"/>')
    lines += ["      " + line for line in link_geoms.get(foot_joint, [])]
    indent = "      "
    for name in ACTUATED_JOINTS:
        jid = int(model.getJointId(name))
        placement = model.jointPlacements[jid]
        quat = _quat_wxyz(placement.rotation)
        lines.append(
            f'{indent}<body name="{name}_link" pos="{_fmt(placement.translation)}" '
            f'quat="{_fmt(quat)}">'
        )
        indent += "  "
        lines.append(indent + _joint_xml(name, model.joints[jid].shortname()))
        lines.append(indent + _inertial(model.inertias[jid]))
        lines.append(f'{indent}<site name="{name}" pos="0 0 0"/>')
        lines += [indent + line for line in link_geoms.get(jid, [])]
    for _ in ACTUATED_JOINTS:
        indent = indent[:-2]
        lines.append(indent + "</body>")
    lines += ["    </body>", "  </worldbody>", "  <contact>"]
    lines += _contact_pairs(hopper, ground, contact, colliding, ground_names)
    lines += ["  </contact>", "  <actuator>"]
    for name in ACTUATED_JOINTS:
        lines.append(f'    <motor name="{name}" joint="{name}" gear="1" ctrllimited="false"/>')
    lines += ["  </actuator>", *_keyframes(hopper, initial, Terrain(ground.profile))]
    lines += ["</mujoco>", ""]
    return "\n".join(lines)


def _contact_pairs(
    hopper: HopperModel,
    ground: GroundParams,
    contact: MujocoContact,
    colliding: list[tuple[str, int]],
    pieces: list[str],
) -> list[str]:
    """A ``<pair>`` of each collision geom with each ground piece, the ground's constants
    mapped through the geom's body's inverse weight (module docstring)."""
    d = contact.impedance
    # Friction rows: a_ref = -v / tau_t, with B = -solreffriction[1] / d_w.
    friction_damping = d / contact.friction_time
    mu = ground.friction_coefficient
    solimp = f"{d!r} {d!r} 0.001 0.5 2"
    weights: dict[int, float] = {}
    lines = []
    geoms = [("heel", hopper.foot_joint), ("toe", hopper.foot_joint), *colliding]
    for name, joint in geoms:
        if joint not in weights:
            weights[joint] = body_inverse_weight(hopper, joint)
        scale = (1.0 - d) * weights[joint]
        stiffness = ground.normal_stiffness * scale
        damping = ground.normal_damping * scale
        for piece in pieces:
            lines.append(
                f'    <pair geom1="{name}" geom2="{piece}" condim="3" '
                f'friction="{mu!r} {mu!r} 0.005 0.0001 0.0001" '
                f'solref="{-stiffness!r} {-damping!r}" solreffriction="0 {-friction_damping!r}" '
                f'solimp="{solimp}"/>'
            )
    return lines


def write_mjcf(
    hopper: HopperModel,
    path: str | os.PathLike[str],
    ground: GroundParams | None = None,
    *,
    dt: float = 1.0e-4,
    contact: MujocoContact | None = None,
    initial: InitialState | None = None,
) -> Path:
    """Write :func:`to_mjcf`'s model to ``path`` (atomically); returns the path.

    Load it with ``mujoco.MjModel.from_xml_path(path)``.
    """
    text = to_mjcf(hopper, ground, dt=dt, contact=contact, initial=initial)
    with atomic_write(path, "w") as handle:
        handle.write(text)
    return Path(path)
