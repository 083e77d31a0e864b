"""The hopping controller of Section III: flight servo, stance virtual spring, phase logic.

* Flight (Section III.A): the joint PD of eq. (21) tracks a designed
  trajectory that swings the leg to Raibert's foot placement, keeps the foot
  parallel to the ground and brings the leg to its touchdown length L_0,
  landing the foot at a fraction of the hip's velocity; by default
  (``ControllerParams.flight_feedforward``) the floating robot's inverse
  dynamics feed the reference's accelerations forward.
* Stance (Sections III.B-C): the virtual spring of eqs. (25)-(26) between
  ankle and hip, mapped to the ankle and knee by J^T (eqs. (23), (27)); the
  hip holds the body upright with a PD to the reference of eq. (24). By
  default (``ControllerParams.zmp_control``) the spring's force is aimed by
  eq. (22) read backwards, the hip torque's reaction is taken off the leg,
  and the hip torque is bounded so that both ZMPs stay on the foot. The
  spring is K_s1 while the point mass (the hip) descends and K_s2 once it
  rises, which puts back the energy the ground and the impacts take.
* Phases: touchdown and lift-off are sensed from the foot's kinematics (a foot
  switch at ``touchdown_height``), never from the ground model.

Where the paper is silent (the flight trajectory, the foot-placement law and
its gain), the choices are documented at :class:`~hopperpin.params.FlightPlan` and in
``docs/control.md``.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import numpy as np

from hopperpin import seam
from hopperpin.control.base import Phase, checked_memory, phase_code
from hopperpin.control.sensing import LegSensor, leg_inverse_kinematics
from hopperpin.params import ControllerParams, FlightPlan, GroundProfile
from hopperpin.robot.dynamics import flight_joint_torques
from hopperpin.robot.model import HopperModel
from hopperpin.world.terrain import Terrain

#: Time step of the finite differences that give the flight reference's rates [s]
#: (:data:`hopperpin.seam.REFERENCE_STEP`).
_REFERENCE_STEP = seam.REFERENCE_STEP


#: What the controller remembers between calls, by name, in the compiled engine's order
#: (:data:`hopperpin.seam.COMPILED_CONTROLLERS`, ``hopping``): :meth:`HoppingController.memory`
#: and ``set_memory``.
MEMORY_FIELDS: tuple[str, ...] = seam.memory_fields("hopping")
#: The memory's times [s] and world x positions [m], which shift with a state shifted in
#: time or along the ground (the rest is invariant).
MEMORY_TIMES: tuple[str, ...] = ("touchdown_time", "last_time", "flight_start", "touchdown_eta")
MEMORY_POSITIONS: tuple[str, ...] = ("touchdown_x", "com0_x", "touchdown_hip_x")


def _length(x: float, z: float) -> float:
    """|(x, z)|, as sqrt(x^2 + z^2) (not math.hypot, whose rounding differs from C's)."""
    return math.sqrt(x * x + z * z)


def _min_jerk(s: float) -> tuple[float, float]:
    """Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 and its derivative, s clipped to [0, 1]."""
    if s <= 0.0:
        return 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0
    s2 = s * s
    return s2 * s * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (1.0 - 2.0 * s + s2)


class HoppingController:
    """Raibert-style three-part hopping controller on the paper's phase structure.

    Args:
        hopper: The robot model (lengths read from it).
        params: Gains, spring stiffnesses, desired speed and foot placement.
        plan: Shape of the flight trajectory.
        profile: The ground its foot switch senses (:class:`~hopperpin.params.GroundProfile`;
            ``None``: flat). It senses contact only: the controller is blind to the ground
            ahead. The compiled engine gives it the ground of the hopper it runs.
    """

    def __init__(
        self,
        hopper: HopperModel,
        params: ControllerParams | None = None,
        plan: FlightPlan | None = None,
        profile: GroundProfile | None = None,
    ) -> None:
        self.hopper = hopper
        self.params = params or ControllerParams()
        self.plan = plan or FlightPlan()
        self.profile = profile
        self.sensor = LegSensor(hopper, None if profile is None else Terrain(profile))
        self.l1 = hopper.shank_length
        self.l2 = hopper.thigh_length
        self.sole = hopper.sole_depth
        heel, toe = hopper.contact_points_in_foot()[:, 0]
        self._heel, self._toe = float(heel), float(toe)
        self.g = hopper.gravity
        self._weight = hopper.total_mass * hopper.gravity
        self.phase = Phase.FLIGHT
        self.spring_force = np.zeros(2)
        self.spring_stiffness = 0.0
        self.torque_velocity_jacobian = np.zeros((3, 6))
        self._tau = np.zeros(3)
        self._joint_acceleration = np.zeros(3)
        self._dynamics_data = hopper.create_data()
        self.reset(0.0, np.zeros(6), np.zeros(6))

    # ------------------------------------------------------------------ state
    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Start in flight at time t, the swing planned from the current leg."""
        self.phase = Phase.FLIGHT
        self.stance_duration = self.params.stance_duration_guess
        self.touchdown_time = math.nan
        self.hops = 0
        self._armed = False
        self._decompression_stiffness = self.params.decompression_stiffness
        self._placement_offset = 0.0
        self._stance_impulse = 0.0
        self._impulse_target = math.inf
        self._last_time = t
        self._touchdown_x = 0.0
        self.last_mean_speed = math.nan
        self._foothold_z = 0.0
        if self.params.heights_from_foothold:
            # Until the first touchdown: the ground below the lower sole at the start.
            s = self.sensor
            s.update(q, v)
            lower = 0 if s.sole_heights[0] <= s.sole_heights[1] else 1
            self._foothold_z = s.sole_z[lower] - s.sole_heights[lower]
        self._start_flight(t, q, v)

    def set_params(self, params: ControllerParams, plan: FlightPlan | None = None) -> None:
        """New parameters (and flight plan) from now on, the memory kept: what a
        hop-by-hop policy adjusts (the compiled engine's ``set_params``)."""
        self.params = params
        self.plan = self.plan if plan is None else plan

    def compiled_spec(self) -> tuple[str, dict[str, Any]] | None:
        """The compiled engine's ``hopping`` controller with these parameters; None for a
        subclass, which the engine calls back in Python (it may override ``compute``)."""
        if type(self) is not HoppingController:
            return None
        return "hopping", {"params": asdict(self.params), "plan": asdict(self.plan)}

    def memory(self) -> dict[str, float]:
        """What the controller remembers between calls (:data:`MEMORY_FIELDS`)."""
        return {
            "phase": float(self.phase),
            "hops": float(self.hops),
            "armed": float(self._armed),
            "stance_duration": self.stance_duration,
            "touchdown_time": self.touchdown_time,
            "touchdown_x": float(self._touchdown_x),
            "last_mean_speed": self.last_mean_speed,
            "decompression_stiffness": self._decompression_stiffness,
            "placement_offset": self._placement_offset,
            "stance_impulse": self._stance_impulse,
            "impulse_target": self._impulse_target,
            "last_time": self._last_time,
            "flight_start": self._flight_start,
            "angle0": self._angle0,
            "length0": self._length0,
            "com0_x": self._com0[0],
            "com0_z": self._com0[1],
            "com_velocity0_x": self._com_velocity0[0],
            "com_velocity0_z": self._com_velocity0[1],
            "hip_offset_x": float(self._hip_offset[0]),
            "hip_offset_z": float(self._hip_offset[1]),
            "touchdown_eta": self._touchdown_eta,
            "touchdown_hip_x": self._touchdown_hip[0],
            "touchdown_hip_z": self._touchdown_hip[1],
            "swing_time": self._swing_time,
            "foothold_z": self._foothold_z,
        }

    def set_memory(self, memory: dict[str, float]) -> None:
        """Restore what :meth:`memory` returned (every field of :data:`MEMORY_FIELDS`).

        Raises:
            ParameterError: A field missing or unknown, naming them.
        """
        m = checked_memory(self, memory, MEMORY_FIELDS)
        self.phase = Phase(phase_code(m["phase"], "HoppingController memory"))
        self.hops = int(m["hops"])
        self._armed = bool(m["armed"])
        self.stance_duration = m["stance_duration"]
        self.touchdown_time = m["touchdown_time"]
        self._touchdown_x = m["touchdown_x"]
        self.last_mean_speed = m["last_mean_speed"]
        self._decompression_stiffness = m["decompression_stiffness"]
        self._placement_offset = m["placement_offset"]
        self._stance_impulse = m["stance_impulse"]
        self._impulse_target = m["impulse_target"]
        self._last_time = m["last_time"]
        self._flight_start = m["flight_start"]
        self._angle0 = m["angle0"]
        self._length0 = m["length0"]
        self._com0 = (m["com0_x"], m["com0_z"])
        self._com_velocity0 = (m["com_velocity0_x"], m["com_velocity0_z"])
        self._hip_offset = (m["hip_offset_x"], m["hip_offset_z"])
        self._touchdown_eta = m["touchdown_eta"]
        self._touchdown_hip = (m["touchdown_hip_x"], m["touchdown_hip_z"])
        self._swing_time = m["swing_time"]
        self._foothold_z = m["foothold_z"]

    def _on_touchdown(self, t: float, q: np.ndarray) -> None:
        """Count the hop, update the learned neutral-point offset and set the
        vertical impulse over which the roll-over target sweeps the foot.

        The speed that matters is the mean over the whole hop cycle: the hip's
        advance from the previous touchdown to this one, over the time taken.
        A periodic hop's stance delivers W T_cycle; before a cycle is known, the
        stance's impulse is the one expected from the momentum it must turn
        round, m (v_lo - v_td) + W T_s, with v_lo the lift-off speed that reaches
        ``apex_height`` from the hip's height now.
        """
        p, s = self.params, self.sensor
        x_hip = q[0] + s.leg[0]
        self._stance_impulse = 0.0
        if p.heights_from_foothold:
            touching = 0 if s.sole_heights[0] <= s.sole_heights[1] else 1
            self._foothold_z = s.sole_z[touching]
        if self.hops == 0:
            z_hip = q[1] + s.leg[1] - self._foothold_z
            v_td = self.sensor.com_velocity[1]
            v_lo = math.sqrt(2.0 * self.g * max(0.0, p.apex_height - z_hip))
            self._impulse_target = (
                self.hopper.total_mass * (v_lo - v_td) + self._weight * p.stance_duration_guess
            )
        else:
            cycle_time = t - self.touchdown_time
            self._impulse_target = self._weight * cycle_time
            mean_speed = (x_hip - self._touchdown_x) / cycle_time
            self.last_mean_speed = mean_speed
            self._placement_offset += p.foot_placement_integral_gain * (
                mean_speed - p.desired_speed
            )
        self.touchdown_time = t
        self._touchdown_x = x_hip
        self.hops += 1

    def _start_flight(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        s = self.sensor
        s.update(q, v)
        self._flight_start = t
        self._angle0 = math.atan2(s.leg[0], s.leg[1])
        self._length0 = _length(s.leg[0], s.leg[1])
        # The centre of mass is ballistic in flight; the hip is predicted as the
        # centre of mass plus its offset at lift-off (the leg's swing moves the
        # hip against the centre of mass by about a centimetre).
        self._com0 = s.com
        self._com_velocity0 = s.com_velocity
        self._hip_offset = (q[0] + s.leg[0] - self._com0[0], q[1] + s.leg[1] - self._com0[1])
        # Predicted time until the hip is back at its touchdown height, that of a
        # leg of length L0 at the foot-placement offset.
        L0 = self.params.leg_rest_length
        x_f = self._clipped_placement(self._com_velocity0[0])
        z_td = self.sole + math.sqrt(L0 * L0 - x_f * x_f) - self._hip_offset[1]
        z_td += self._foothold_z
        zc, zd = self._com0[1], self._com_velocity0[1]
        disc = zd * zd + 2.0 * self.g * (zc - z_td)
        t_flight = (zd + math.sqrt(disc)) / self.g if disc > 0.0 else 0.0
        self._touchdown_eta = t + t_flight
        self._touchdown_hip = self._predicted_hip(self._touchdown_eta)
        self._swing_time = max(self.plan.min_swing_time, self.plan.swing_fraction * t_flight)

    def _predicted_hip(self, t: float) -> tuple[float, float]:
        """The hip's ballistic path in this flight (see ``_start_flight``)."""
        dt = t - self._flight_start
        return (
            self._com0[0] + self._hip_offset[0] + self._com_velocity0[0] * dt,
            self._com0[1] + self._hip_offset[1] + (self._com_velocity0[1] - 0.5 * self.g * dt) * dt,
        )

    # ------------------------------------------------------------------ policy
    def foot_placement(self, xd: float) -> float:
        """Forward offset of the ankle from the hip at touchdown [m].

        Raibert's law, x_f = xdot T_s / 2 + k (xdot - xdot_d): the neutral point
        (half the distance travelled in the last stance) plus a correction
        proportional to the speed error (clipped to ``max_speed_error``), plus
        the learned offset of the true neutral point (see ``_on_touchdown``).
        """
        p = self.params
        error = min(p.max_speed_error, max(-p.max_speed_error, xd - p.desired_speed))
        return (
            xd * self.stance_duration / 2.0 + p.foot_placement_gain * error + self._placement_offset
        )

    def _clipped_placement(self, xd: float) -> float:
        L0 = self.params.leg_rest_length
        return max(-0.8 * L0, min(0.8 * L0, self.foot_placement(xd)))

    def leg_reference(self, t: float, xd: float) -> tuple[float, float]:
        """The ankle-to-hip vector wanted at time t of the flight, in the world [m].

        The swing (see :class:`~hopperpin.params.FlightPlan`) moves the leg, in polar form, from its
        lift-off angle and length to the foot-placement angle at length L0:
        l_s(t). The landing then takes off the share r = ``landing_match`` of
        the hip's remaining path to the predicted touchdown time T,

        .. math:: l(t) = l_s(t) - r\\,w(t)\\,(H(T) - H(t)),

        with H the hip's ballistic path and w a minimum-jerk blend from 0 to 1
        over the last ``landing_time``. At T the leg is at L0 at the placement
        angle, and the foot, at H - l, moves at (1 - r) dH/dt.
        """
        return self._leg_reference(t, self._touchdown_angle(xd))

    def _touchdown_angle(self, xd: float) -> float:
        """The leg's world angle at touchdown, from the foot placement [rad]."""
        L0 = self.params.leg_rest_length
        x_f = self._clipped_placement(xd)
        return math.atan2(-x_f, math.sqrt(L0 * L0 - x_f * x_f))

    def _leg_reference(self, t: float, angle_td: float) -> tuple[float, float]:
        p, plan = self.params, self.plan
        L0 = p.leg_rest_length
        s = (t - self._flight_start) / self._swing_time
        b, _ = _min_jerk(s)
        angle = self._angle0 + (angle_td - self._angle0) * b
        # From the lift-off length to L0, dipping by `retraction` mid-swing (sin^2:
        # no step in the rate at either end).
        dip = 0.0
        if 0.0 < s < 1.0:
            bump = math.sin(math.pi * s)
            dip = plan.retraction * (bump * bump)
        length = self._length0 + (L0 - self._length0) * b - dip
        dx, dz = length * math.sin(angle), length * math.cos(angle)
        if plan.landing_match > 0.0 and plan.landing_time > 0.0:
            T = self._touchdown_eta
            w, _ = _min_jerk((t - (T - plan.landing_time)) / plan.landing_time)
            if w > 0.0:
                hx, hz = self._predicted_hip(t)
                Hx, Hz = self._touchdown_hip
                k = plan.landing_match * w
                dx -= k * (Hx - hx)
                dz -= k * (Hz - hz)
        return dx, dz

    def _flight_torque(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Implements eq. (21), with the reference's own acceleration fed forward.

        .. math::
            \\tau_i = K_p (\\theta_{di} - \\theta_i) + K_d (\\dot\\theta_{di} - \\dot\\theta_i)
            + \\tau_{ff,i}

        The shank's and thigh's world angles come from :meth:`leg_reference` by
        inverse kinematics, their rates and accelerations from second-order
        forward differences (the reference starts afresh at lift-off, so no
        difference reaches back before it). tau_ff (``flight_feedforward``) is
        the floating robot's inverse dynamics for those accelerations.
        """
        p = self.params
        xd = self.sensor.com_velocity_x
        h = _REFERENCE_STEP
        l1, l2 = self.l1, self.l2
        angle_td = self._touchdown_angle(xd)
        psi1, psi2 = leg_inverse_kinematics(*self._leg_reference(t, angle_td), l1, l2)
        psi1b, psi2b = leg_inverse_kinematics(*self._leg_reference(t + h, angle_td), l1, l2)
        psi1c, psi2c = leg_inverse_kinematics(*self._leg_reference(t + 2 * h, angle_td), l1, l2)
        dpsi1 = (4.0 * psi1b - 3.0 * psi1 - psi1c) / (2.0 * h)
        dpsi2 = (4.0 * psi2b - 3.0 * psi2 - psi2c) / (2.0 * h)
        pitch = q[2] + q[3] + q[4] + q[5]
        pitch_rate = v[2] + v[3] + v[4] + v[5]
        # Foot parallel to the ground (beta_d = 0), segments at psi1, psi2 in the
        # world; the hip reference uses the measured body pitch.
        # The ankle's reference is the shank's measured world angle, so that its
        # error is the foot angle beta itself.
        th_d = (q[2] + q[3], psi2 - psi1, pitch - psi2)
        thd_d = (v[2] + v[3], dpsi2 - dpsi1, pitch_rate - dpsi2)
        kp, kd = p.flight_kp, p.flight_kd
        tau = self._tau
        for i in range(3):
            tau[i] = kp * (th_d[i] - q[3 + i]) + kd * (thd_d[i] - v[3 + i])
        if p.flight_feedforward:
            # The reference's joint accelerations, with the foot and the body held
            # at constant angles (beta_dd = 0, pitch_dd = 0).
            ddpsi1 = (psi1 - 2.0 * psi1b + psi1c) / (h * h)
            ddpsi2 = (psi2 - 2.0 * psi2b + psi2c) / (h * h)
            a_j = self._joint_acceleration
            a_j[0], a_j[1], a_j[2] = ddpsi1, ddpsi2 - ddpsi1, -ddpsi2
            tau += flight_joint_torques(self.hopper, self._dynamics_data, q, v, a_j)
        # d tau / d v of this law: the references use the measured rates (the
        # feedforward's Coriolis terms are left out).
        G = self.torque_velocity_jacobian
        G[:] = 0.0
        G[0, 2] = kd  # ankle: kd (betadot + th1dot - th1dot)
        G[1, 4] = -kd  # knee
        G[2, 2:5] = kd  # hip: kd (pitch rate - th3dot)
        self.spring_force[:] = 0.0
        self.spring_stiffness = 0.0

    def _thrust_stiffness(self, q: np.ndarray) -> float:
        """Decompression stiffness, chosen at the bottom of the stance.

        With ``height_control`` the energy the spring will return over the
        compression Delta, F_p Delta + K Delta^2 / 2, is set to lift the point mass
        from its height now to ``apex_height``:
        K = 2 (m g (h_apex - z) - F_p Delta) / Delta^2, kept within
        [minimum_decompression_stiffness, K_s2].
        """
        p, s = self.params, self.sensor
        if not p.height_control:
            return p.decompression_stiffness
        delta = p.leg_rest_length - _length(s.leg[0], s.leg[1])
        if delta <= 1e-6:
            return p.decompression_stiffness
        z_hip = q[1] + s.leg[1] - self._foothold_z
        lift = self.hopper.total_mass * self.g * (p.apex_height - z_hip) - p.spring_preload * delta
        K = 2.0 * lift / (delta * delta)
        return min(max(K, p.minimum_decompression_stiffness), p.decompression_stiffness)

    def _stance_torque(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Implements eqs. (24)-(27), and with ``zmp_control`` eq. (22) inverted.

        The virtual spring of eqs. (25)-(26) gives the force's size. With
        ``zmp_control`` off, [tau1, tau2] = J^T f_s (eq. (27)) and the hip
        servo of eq. (24) act as the paper writes them. With it on (the
        default), three things change, all from the statics of a light leg
        (virtual work: [tau1, tau2] = J^T F + tau3 [1, 1] when the leg puts
        force F on the hip and the hip torque tau3 on the body):

        * the hip torque's reaction on the leg is added to tau1 and tau2, so
          that the force on the hip is the one asked for, whatever tau3 is;
        * that force keeps the spring's vertical component f_z but is turned
          so that its line through the hip meets the ground at p, i.e. eq. (22)
          read backwards: F_x = f_z (x_hip - p) / z_hip;
        * the centre of pressure is then c = p - tau3 / f_z: the body's
          rotation needs that moment from the ground. The two ZMPs share it
          about the roll-over target x_t (heel to toe over the stance):
          p = x_t + w tau3 / f_z, c = x_t - (1 - w) tau3 / f_z with
          w = ``zmp_split``, and tau3 is bounded so that both stay
          ``support_margin`` inside [heel, toe].
        """
        p, s = self.params, self.sensor
        K_s = (
            p.compression_stiffness
            if self.phase is Phase.COMPRESSION
            else self._decompression_stiffness
        )
        L = _length(s.leg[0], s.leg[1])
        # eq. (25): unit vector along the spring; eq. (26) with the preload F_p:
        # the spring pushes and never pulls.
        e_x, e_z = s.leg[0] / L, s.leg[1] / L
        f = p.spring_preload + K_s * max(0.0, p.leg_rest_length - L)
        f_x, f_z = f * e_x, f * e_z
        J = s.jacobian
        # Vertical impulse of the stance so far; a periodic hop's whole stance
        # carries the weight over the whole cycle, W T_cycle.
        self._stance_impulse += f_z * (t - self._last_time)
        # eq. (24): the hip keeps the body upright.
        th3_d = -q[2] - q[3] - q[4]
        th3d_d = -v[2] - v[3] - v[4]
        tau3 = p.stance_kp * (th3_d - q[5]) + p.stance_kd * (th3d_d - v[5])
        G = self.torque_velocity_jacobian
        G[:] = 0.0
        if not p.zmp_control:
            # eq. (27): [tau1, tau2] = J^T f_s (eq. (23) at any foot angle).
            self._tau[0] = J[0, 0] * f_x + J[1, 0] * f_z
            self._tau[1] = J[0, 1] * f_x + J[1, 1] * f_z
            self._tau[2] = tau3
            G[2, 2:6] = -p.stance_kd
        else:
            # Roll-over target, from the ankle: heel to toe in step with the
            # vertical impulse delivered (of the target set at touchdown), so that
            # its angular impulse about the ankle is zero.
            share = min(1.0, self._stance_impulse / self._impulse_target)
            x_t = p.zmp_heel_target + (p.zmp_toe_target - p.zmp_heel_target) * share
            # The hip torque that keeps p - x_t = w tau3 / f_z and
            # c - x_t = -(1 - w) tau3 / f_z both in [lo, hi].
            w = p.zmp_split
            lo = self._heel + p.support_margin - x_t
            hi = self._toe - p.support_margin - x_t
            upper, lower = math.inf, -math.inf
            if w > 0.0:
                upper, lower = min(upper, hi * f_z / w), max(lower, lo * f_z / w)
            if w < 1.0:
                upper = min(upper, -lo * f_z / (1.0 - w))
                lower = max(lower, -hi * f_z / (1.0 - w))
            upper, lower = max(upper, 0.0), min(lower, 0.0)
            bounded = not lower <= tau3 <= upper
            tau3 = min(max(tau3, lower), upper)
            z_hip = q[1] + s.leg[1] - self._foothold_z
            # eq. (22) backwards: the force on the hip points from the ground
            # point p (world x = ankle x + offset) to the hip.
            offset = x_t + (w * tau3 / f_z if f_z > 0.0 else 0.0)
            F_x = f_z * (s.leg[0] - offset) / z_hip
            self._tau[0] = J[0, 0] * F_x + J[1, 0] * f_z + tau3
            self._tau[1] = J[0, 1] * F_x + J[1, 1] * f_z + tau3
            self._tau[2] = tau3
            f_x = F_x
            if not bounded:
                # d tau / d v through the hip servo's damping: tau3 enters
                # tau1, tau2 directly and through F_x (dF_x/dtau3 = -w / z_hip).
                k = -p.stance_kd
                w0 = 1.0 - w * J[0, 0] / z_hip
                w1 = 1.0 - w * J[0, 1] / z_hip
                for col in range(2, 6):
                    G[0, col] = w0 * k
                    G[1, col] = w1 * k
                    G[2, col] = k
        self.spring_force[0] = f_x
        self.spring_force[1] = f_z
        self.spring_stiffness = K_s

    def event_value(self, q: np.ndarray, v: np.ndarray) -> float:
        """The switching function of the phase's end at state (q, v): positive while the
        phase holds, <= 0 once the next transition is due.

        * flight (once re-armed): the lowest sole's height above ``touchdown_height``
          (the foot switch); +inf before re-arming;
        * compression: -zdot of the point mass (the hip), which turns at the bottom;
        * decompression: min(L_0 - L, touchdown_height - lowest sole): the leg back at
          its rest length, or the foot off the ground.

        :meth:`compute` switches exactly when this is <= 0, so that a simulator that
        locates its zero inside a step and calls :meth:`compute` there switches there.
        """
        self.sensor.update(q, v)
        return self._event_value()

    def _event_value(self) -> float:
        p, s = self.params, self.sensor
        lowest = min(s.sole_heights)
        if self.phase is Phase.FLIGHT:
            return lowest - p.touchdown_height if self._armed else math.inf
        if self.phase is Phase.COMPRESSION:
            return -s.hip_velocity[1]
        return min(p.leg_rest_length - _length(s.leg[0], s.leg[1]), p.touchdown_height - lowest)

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Joint torques (ankle, knee, hip) [N m] at time t for state (q, v)."""
        s = self.sensor
        s.update(q, v)
        if self.phase is Phase.FLIGHT:
            if not self._armed and min(s.sole_heights) > self.plan.rearm_height:
                self._armed = True
            if self._event_value() <= 0.0:
                self.phase = Phase.COMPRESSION
                self._on_touchdown(t, q)
        elif self.phase is Phase.COMPRESSION:
            if self._event_value() <= 0.0:
                self.phase = Phase.DECOMPRESSION
                self._decompression_stiffness = self._thrust_stiffness(q)
        elif self._event_value() <= 0.0:
            self.phase = Phase.FLIGHT
            self.stance_duration = t - self.touchdown_time
            self._armed = False
            self._start_flight(t, q, v)
        if self.phase is Phase.FLIGHT:
            self._flight_torque(t, q, v)
        else:
            self._stance_torque(t, q, v)
        self._last_time = t
        return self._tau.copy()
