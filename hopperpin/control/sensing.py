"""What a controller senses of the robot, and the leg's inverse kinematics.

A controller senses the robot through :class:`LegSensor` alone, as its encoders, IMU and
foot switch would: it never reads the simulator's ground state. The sensor evaluates the
leg chain (:class:`hopperpin.robot.chain.Chain`, eqs. (6)-(9)); the compiled engine has
the same sensor in ``src/control/sensing.hpp``, equal bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from hopperpin.robot.chain import Chain
from hopperpin.robot.model import HopperModel
from hopperpin.world.terrain import Terrain


class LegSensor:
    """Measures the leg from (q, v), as the robot's encoders and IMU would.

    After :meth:`update`:

    * ``leg``: hip - ankle in the world, b_p2 + b_p3 of eq. (25) [m];
    * ``hip_velocity``: (x, z) of the hip [m/s];
    * ``jacobian``: the 2 x 2 map d(hip - ankle)/d(theta1, theta2), whose transpose is
      eq. (23), valid at any foot angle [m/rad];
    * ``sole_heights``: heights of H1 and H2 [m];
    * ``com``, ``com_velocity``: the centre of mass's (x, z) and its velocity [m, m/s];
      ``com_velocity_x`` is its forward speed.

    Args:
        hopper: The robot model.
        terrain: The ground the foot switch senses: the sole heights are the soles' signed
            distances to it (:meth:`hopperpin.world.terrain.Terrain.locate`); ``None``: flat,
            z = 0. A foot switch senses contact, not the ground ahead: the controller stays
            blind to the terrain it has not touched.
    """

    def __init__(self, hopper: HopperModel, terrain: Terrain | None = None) -> None:
        self.chain = Chain.of(hopper)
        self.terrain = terrain
        self.leg = np.zeros(2)
        self.hip_velocity = np.zeros(2)
        self.jacobian = np.zeros((2, 2))
        self.sole_heights = (0.0, 0.0)
        self.com = (0.0, 0.0)
        self.com_velocity = (0.0, 0.0)
        self.com_velocity_x = 0.0

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """Recompute the leg quantities at state (q, v)."""
        s = self.chain.evaluate(q.tolist(), v.tolist())
        (leg_x, leg_z), (h_x, h_z) = s.leg, s.hip_offset
        self.leg[0], self.leg[1] = leg_x, leg_z
        self.hip_velocity[0], self.hip_velocity[1] = s.hip_velocity
        J = self.jacobian
        J[0, 0], J[1, 0] = leg_z, -leg_x
        J[0, 1], J[1, 1] = h_z, -h_x
        x, z = float(q[0]), float(q[1])
        self.sole_z = (z + s.soles[0][1], z + s.soles[1][1])
        if self.terrain is None:
            self.sole_heights = (z + s.soles[0][1], z + s.soles[1][1])
        else:
            locate = self.terrain.locate
            self.sole_heights = tuple(locate(x + px, z + pz).distance for px, pz in s.soles)
        self.com = s.com
        self.com_velocity = s.com_velocity
        self.com_velocity_x = s.com_velocity[0]


def leg_inverse_kinematics(dx: float, dz: float, l1: float, l2: float) -> tuple[float, float]:
    """Absolute shank and thigh angles that put the hip at (dx, dz) from the ankle.

    Angles are measured from the world vertical about +y, as R_y of eq. (9): a segment
    of angle psi points along (sin psi, cos psi). The knee bends forward (toward +x of
    the shank), as in the paper's initial posture. Beyond reach the leg is stretched (or
    folded) to within 1e-9 m of its limit.

    Returns:
        (psi1, psi2): shank and thigh angles [rad].
    """
    L = math.sqrt(dx * dx + dz * dz)
    L = min(max(L, abs(l1 - l2) + 1e-9), l1 + l2 - 1e-9)
    alpha = math.atan2(dx, dz)
    # Interior angles from the law of cosines.
    gamma1 = math.acos((l1 * l1 + L * L - l2 * l2) / (2.0 * l1 * L))
    gamma2 = math.acos((l2 * l2 + L * L - l1 * l1) / (2.0 * l2 * L))
    return alpha + gamma1, alpha - gamma2
