"""Controllers without a gait: the joints held by the PD of eq. (21), no torque, or a torque
set from outside and held (for a policy that acts between calls, e.g. a learning agent)."""

from __future__ import annotations

import numpy as np


class JointHold:
    """Holds the three joints at fixed angles with the PD law of eq. (21).

    .. math:: \\tau_i = K_p (\\theta_{di} - \\theta_i) - K_d \\dot\\theta_i

    Args:
        angles: Held joint angles (theta1, theta2, theta3) [rad]; ``None`` holds those
            at reset.
        kp: Stiffness K_p [N m/rad].
        kd: Damping K_d [N m s/rad].
    """

    def __init__(self, angles: np.ndarray | None = None, kp: float = 100.0, kd: float = 4.0):
        self.fixed_angles = None if angles is None else np.asarray(angles, dtype=float).copy()
        self.angles = np.zeros(3) if self.fixed_angles is None else self.fixed_angles.copy()
        self.kp = float(kp)
        self.kd = float(kd)
        self.torque_velocity_jacobian = np.zeros((3, 6))
        self.torque_velocity_jacobian[:, 3:] = -self.kd * np.eye(3)

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Hold the angles given at construction, or those of ``q``."""
        self.angles = q[3:6].copy() if self.fixed_angles is None else self.fixed_angles.copy()

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Implements eq. (21) with a constant reference."""
        return self.kp * (self.angles - q[3:6]) - self.kd * v[3:6]


class HeldTorque:
    """Applies the torques last given to :meth:`set`, held until the next (zero at first).

    Args:
        torque: Initial (ankle, knee, hip) torques [N m].
    """

    def __init__(self, torque: np.ndarray | None = None) -> None:
        self.torque = np.zeros(3) if torque is None else np.asarray(torque, float).copy()

    def set(self, torque: np.ndarray) -> None:
        """Hold these (ankle, knee, hip) torques [N m] from now on."""
        self.torque = np.asarray(torque, dtype=float).copy()

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Keeps the held torques."""

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The held torques."""
        return self.torque.copy()


class ZeroTorque:
    """All joint torques zero: a limp robot."""

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Nothing to reset."""

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Zero torques."""
        return np.zeros(3)
