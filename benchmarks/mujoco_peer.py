"""The hopper in MuJoCo, built from the Pinocchio model: a peer for timing and cross-checks.

The model is :func:`hopperpin.io.mjcf.to_mjcf`'s (the supported MJCF export, without
the links' shapes: the robot touches the ground at its heel and toe only, as in
hopperpin; its module docstring derives the mapping of the paper's ground onto MuJoCo's soft
contact and says what agreement to expect). :class:`MujocoPeer` steps it from
Python with a hopperpin-style controller; :class:`JointPD` is a controller
both simulators can run. For MuJoCo's whole loop in C, :func:`servo_model` turns
the motors into position servos (the PD of eq. (21) inside MuJoCo), and
:func:`gait_states` records the states of the peer hopping under the paper's
controller, to start such loops from.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from hopperpin.exceptions import MissingOptionalDependency
from hopperpin.io.mjcf import MujocoContact, to_mjcf
from hopperpin.params import GroundParams
from hopperpin.robot.model import ACTUATED_JOINTS, HopperModel


def import_mujoco() -> Any:
    """Import MuJoCo, or raise :class:`MissingOptionalDependency` with an install hint."""
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingOptionalDependency("mujoco", "mujoco") from exc
    return mujoco


class MujocoPeer:
    """The hopper in MuJoCo, stepped from Python with a hopperpin-style controller.

    Args:
        hopper: The robot model the MJCF is built from.
        ground: The paper's ground constants.
        dt: MuJoCo time step [s].
        contact: The contact mapping's settings.
    """

    def __init__(
        self,
        hopper: HopperModel,
        ground: GroundParams | None = None,
        dt: float = 1.0e-4,
        contact: MujocoContact | None = None,
    ) -> None:
        self.mujoco = import_mujoco()
        self.hopper = hopper
        self.ground = ground or GroundParams()
        self.contact = contact or MujocoContact()
        self.dt = float(dt)
        # Heel and toe only: the contact hopperpin computes, so both do the same work.
        self.xml = to_mjcf(hopper, self.ground, dt=dt, contact=self.contact, link_shapes=False)
        self.model = self.mujoco.MjModel.from_xml_string(self.xml)
        self.data = self.mujoco.MjData(self.model)
        self.site_ids = {
            name: self.model.site(name).id for name in ("heel", "toe", *ACTUATED_JOINTS)
        }

    @property
    def inverse_weight(self) -> float:
        """MuJoCo's approximate inverse effective mass of the foot, A_d [1/kg]."""
        return float(self.model.body_invweight0[self.model.body("foot").id, 0])

    def reset(self, q0: np.ndarray, v0: np.ndarray | None = None) -> None:
        """Set the state (hopperpin's coordinates) at t = 0 and compute the kinematics."""
        mj = self.mujoco
        mj.mj_resetData(self.model, self.data)
        self.data.qpos[:] = np.asarray(q0, dtype=float)
        self.data.qvel[:] = 0.0 if v0 is None else np.asarray(v0, dtype=float)
        mj.mj_forward(self.model, self.data)

    def site_xz(self, name: str) -> np.ndarray:
        """World (x, z) of a site (``heel``, ``toe``, ``ankle``, ``knee``, ``hip``) [m]."""
        return self.data.site_xpos[self.site_ids[name]][[0, 2]].copy()

    def contact_summary(self) -> dict[str, tuple[float, float]]:
        """Per active contact pair: (penetration [m] >= 0, normal force [N])."""
        mj = self.mujoco
        out: dict[str, tuple[float, float]] = {}
        force = np.zeros(6)
        plane = self.model.geom("ground").id
        for i in range(self.data.ncon):
            con = self.data.contact[i]
            name = self.model.geom(con.geom2 if con.geom1 == plane else con.geom1).name
            mj.mj_contactForce(self.model, self.data, i, force)
            out[name] = (max(0.0, -float(con.dist)), float(force[0]))
        return out

    def run(
        self,
        controller: Any,
        q0: np.ndarray,
        v0: np.ndarray | None = None,
        *,
        duration: float,
        log_every: int = 10,
        control_decimation: int = 1,
        on_sample: Callable[[MujocoPeer], None] | None = None,
    ) -> dict[str, np.ndarray]:
        """Step ``duration`` seconds from Python, the controller called every step.

        The controller has hopperpin's interface (``reset(t, q, v)``,
        ``compute(t, q, v) -> tau``); its torques go to ``data.ctrl`` and are
        held for ``control_decimation`` steps, as in :class:`hopperpin.engine.sim.Simulator`.
        States are logged into preallocated arrays every ``log_every`` steps.

        Returns:
            ``t`` (n,), ``q`` (n, 6), ``v`` (n, 6), ``hip`` (n, 2) and ``wall``
            (the stepping loop's wall time [s], a 0-d array).
        """
        import time

        mj, m, d = self.mujoco, self.model, self.data
        self.reset(q0, v0)
        n_steps = round(duration / self.dt)
        n_log = n_steps // log_every + 1
        t_log = np.zeros(n_log)
        q_log = np.zeros((n_log, 6))
        v_log = np.zeros((n_log, 6))
        hip_log = np.zeros((n_log, 2))
        hip = self.site_ids["hip"]
        qpos, qvel, ctrl, site_xpos = d.qpos, d.qvel, d.ctrl, d.site_xpos
        step = mj.mj_step
        dt = self.dt
        controller.reset(0.0, qpos.copy(), qvel.copy())
        q_log[0], v_log[0] = qpos, qvel
        hip_log[0] = site_xpos[hip][[0, 2]]
        k = 0
        wall0 = time.perf_counter()
        for i in range(n_steps):
            if i % control_decimation == 0:
                ctrl[:] = controller.compute(i * dt, qpos, qvel)
            step(m, d)
            if (i + 1) % log_every == 0:
                k += 1
                t_log[k] = (i + 1) * dt
                q_log[k] = qpos
                v_log[k] = qvel
                hip_log[k, 0] = site_xpos[hip][0]
                hip_log[k, 1] = site_xpos[hip][2]
                if on_sample is not None:
                    on_sample(self)
        wall = time.perf_counter() - wall0
        # site_xpos is that of the step's start; refresh the last sample's hip.
        mj.mj_kinematics(m, d)
        hip_log[k] = site_xpos[hip][[0, 2]]
        return {
            "t": t_log[: k + 1],
            "q": q_log[: k + 1],
            "v": v_log[: k + 1],
            "hip": hip_log[: k + 1],
            "wall": np.array(wall),
        }


class JointPD:
    """The simplest honest controller: the PD of eq. (21) holding fixed joint angles, in floats.

    Has hopperpin's controller interface, so it drives both simulators.

    Args:
        kp: Stiffness K_p [N m/rad].
        kd: Damping K_d [N m s/rad].
    """

    def __init__(self, kp: float = 100.0, kd: float = 4.0) -> None:
        from hopperpin.control.base import Phase

        self.kp = float(kp)
        self.kd = float(kd)
        self.ref = (0.0, 0.0, 0.0)
        self.phase = Phase.FLIGHT
        self.spring_force = np.zeros(2)
        self.spring_stiffness = 0.0
        self._tau = np.zeros(3)

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Hold the joint angles of ``q``."""
        self.ref = (float(q[3]), float(q[4]), float(q[5]))

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """tau_i = K_p (theta_ref_i - theta_i) - K_d thetadot_i [N m]."""
        kp, kd, r, tau = self.kp, self.kd, self.ref, self._tau
        tau[0] = kp * (r[0] - q[3]) - kd * v[3]
        tau[1] = kp * (r[1] - q[4]) - kd * v[4]
        tau[2] = kp * (r[2] - q[5]) - kd * v[5]
        return tau


def servo_model(peer: MujocoPeer, kp: float, kd: float) -> Any:
    """A copy of the peer's model whose motors are position servos, ``ctrl`` the joint targets.

    Each actuator's force is ``kp ctrl - kp theta - kd thetadot`` (MuJoCo's affine bias:
    ``gainprm[0] = kp``, ``biasprm[:3] = (0, -kp, -kd)``, unit gear), the PD of eq. (21)
    holding ``ctrl``, so that ``mujoco.mj_step(model, data, nstep)`` runs the whole
    closed loop in C.
    """
    mj = peer.mujoco
    model = mj.MjModel.from_xml_string(peer.xml)
    model.actuator_gainprm[:, 0] = kp
    model.actuator_biastype[:] = mj.mjtBias.mjBIAS_AFFINE
    model.actuator_biasprm[:, :3] = (0.0, -kp, -kd)
    return model


def gait_states(
    peer: MujocoPeer, controller: Any, q0: np.ndarray, *, duration: float, every: int
) -> tuple[np.ndarray, np.ndarray]:
    """The peer's full physics states every ``every`` steps of a run under ``controller``.

    Returns:
        The states (``mjSTATE_FULLPHYSICS``, one row per sample) and, per sample,
        whether any contact was active.
    """
    mj = peer.mujoco
    spec = mj.mjtState.mjSTATE_FULLPHYSICS
    size = mj.mj_stateSize(peer.model, spec)
    states: list[np.ndarray] = []
    touching: list[bool] = []

    def grab(p: MujocoPeer) -> None:
        state = np.empty(size)
        mj.mj_getState(p.model, p.data, state, spec)
        states.append(state)
        touching.append(p.data.ncon > 0)

    peer.run(controller, q0, duration=duration, log_every=every, on_sample=grab)
    return np.array(states), np.array(touching)


def static_penetration_per_point(hopper: HopperModel, ground: GroundParams) -> float:
    """Closed form m g / (2 K_n): each of the two points carries half the weight [m]."""
    return hopper.total_mass * hopper.gravity / (2.0 * ground.normal_stiffness)


def settle(peer: MujocoPeer, q0: np.ndarray, controller: Any, duration: float) -> None:
    """Run the peer for ``duration`` seconds under ``controller`` (state left in ``peer.data``)."""
    peer.run(controller, q0, duration=duration, log_every=max(1, math.ceil(duration / peer.dt)))
