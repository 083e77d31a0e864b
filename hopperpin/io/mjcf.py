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
* a small sphere at the heel and at the toe, its lowest point on the contact
  point, in an explicit contact pair with a ground plane at z = 0;
* motors with unit gear on the ankle, knee and hip (``data.ctrl`` is the torque).

Its mass matrix and bias forces equal Pinocchio's to rounding
(``tests/test_mjcf.py``).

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
(:func:`foot_inverse_weight`). The friction rows have no stiffness in MuJoCo:
``solreffriction`` is chosen the same way to give a viscous creep damping
inside the Coulomb cone.

Agreement to expect: static penetration and settling height within about 1 %
(the ``d a_0`` term and the foot's small sphere radius), touchdown transients
close, but no exact trajectory match (no ground memory, creep instead of a
stick spring); ``benchmarks/mujoco_peer.py`` runs it and
``tests/test_mujoco_peer.py`` checks these.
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
from hopperpin.exceptions import ModelError, ParameterError
from hopperpin.params import GroundParams, validate_fields
from hopperpin.robot.model import ACTUATED_JOINTS, BASE_JOINTS, HopperModel

__all__ = ["MujocoContact", "foot_inverse_weight", "to_mjcf", "write_mjcf"]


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


def foot_inverse_weight(hopper: HopperModel) -> float:
    """MuJoCo's inverse weight A_d of the foot body (``body_invweight0``) [1/kg].

    MuJoCo sets it at ``qpos0`` (every coordinate 0) to a third of the trace of
    J M^-1 J^T, J the translational Jacobian of the body's centre of mass and
    M the mass matrix; computed here from the Pinocchio model, whose
    coordinates are the MJCF's one to one.
    """
    model = hopper.model
    data = model.createData()
    q0 = np.zeros(model.nq)
    M = pin.crba(model, data, q0)
    M = np.triu(M) + np.triu(M, 1).T
    pin.computeJointJacobians(model, data, q0)
    joint = hopper.foot_joint
    J = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    lever = data.oMi[joint].rotation @ model.inertias[joint].lever
    Jc = J[:3] - pin.skew(lever) @ J[3:]  # v_c = v_o + omega x r
    return float(np.trace(Jc @ np.linalg.solve(M, Jc.T)) / 3.0)


_HINGE_AXIS = {"JointModelRY": "0 1 0", "JointModelRX": "1 0 0", "JointModelRZ": "0 0 1"}
_SLIDE_AXIS = {"JointModelPX": "1 0 0", "JointModelPY": "0 1 0", "JointModelPZ": "0 0 1"}


def _fmt(values: Any) -> str:
    return " ".join(repr(float(x)) for x in np.ravel(values))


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


def to_mjcf(
    hopper: HopperModel,
    ground: GroundParams | None = None,
    *,
    dt: float = 1.0e-4,
    contact: MujocoContact | None = None,
) -> str:
    """MJCF text of the hopper on a ground plane, every value read from the Pinocchio model.

    Needs no MuJoCo: the foot's inverse weight A_d that maps the ground onto
    MuJoCo's contact is computed here as MuJoCo computes it
    (:func:`foot_inverse_weight`).

    Args:
        hopper: The robot model.
        ground: The paper's ground constants (K_n, D_n, mu) to map onto MuJoCo
            (default: the paper's, :class:`~hopperpin.params.GroundParams`).
        dt: MuJoCo time step [s].
        contact: The mapping's settings (default: :class:`MujocoContact`).

    Returns:
        The MJCF document.

    Raises:
        ParameterError: ``dt`` is not a positive finite number.
        ModelError: The base joints carry a rotation in their placements, so
            they cannot be folded into one body.
    """
    ground = ground or GroundParams()
    contact = contact or MujocoContact()
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not 0 < dt < math.inf:
        raise ParameterError(f"dt = {dt!r}: must be a positive number [s]", field="dt", value=dt)
    inverse_weight = foot_inverse_weight(hopper)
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
    d = contact.impedance
    scale = (1.0 - d) * inverse_weight
    stiffness = ground.normal_stiffness * scale
    damping = ground.normal_damping * scale
    # Friction rows: a_ref = -v / tau_t, with B = -solreffriction[1] / d_w.
    friction_damping = d / contact.friction_time
    mu = ground.friction_coefficient
    gravity = np.asarray(model.gravity.linear)

    lines = [
        '<mujoco model="hopper">',
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>',
        f'  <option timestep="{float(dt)!r}" gravity="{_fmt(gravity)}" integrator="Euler" '
        f'cone="{contact.cone}" impratio="{contact.impratio!r}" solver="Newton" '
        'jacobian="dense"/>',
        "  <worldbody>",
        '    <geom name="ground" type="plane" size="0 0 1" contype="0" conaffinity="0"/>',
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
            f'pos="{_fmt(centre)}" contype="0" conaffinity="0" mass="0"/>'
        )
        lines.append(f'      <site name="{name}" pos="{_fmt(placement.translation)}"/>')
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
    for _ in ACTUATED_JOINTS:
        indent = indent[:-2]
        lines.append(indent + "</body>")
    lines += ["    </body>", "  </worldbody>", "  <contact>"]
    solimp = f"{d!r} {d!r} 0.001 0.5 2"
    for name in ("heel", "toe"):
        lines.append(
            f'    <pair geom1="{name}" geom2="ground" condim="3" '
            f'friction="{mu!r} {mu!r} 0.005 0.0001 0.0001" '
            f'solref="{-stiffness!r} {-damping!r}" solreffriction="0 {-friction_damping!r}" '
            f'solimp="{solimp}"/>'
        )
    lines += ["  </contact>", "  <actuator>"]
    for name in ACTUATED_JOINTS:
        lines.append(f'    <motor name="{name}" joint="{name}" gear="1" ctrllimited="false"/>')
    lines += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(lines)


def write_mjcf(
    hopper: HopperModel,
    path: str | os.PathLike[str],
    ground: GroundParams | None = None,
    *,
    dt: float = 1.0e-4,
    contact: MujocoContact | None = None,
) -> Path:
    """Write :func:`to_mjcf`'s model to ``path`` (atomically); returns the path.

    Load it with ``mujoco.MjModel.from_xml_path(path)``.
    """
    text = to_mjcf(hopper, ground, dt=dt, contact=contact)
    with atomic_write(path, "w") as handle:
        handle.write(text)
    return Path(path)
