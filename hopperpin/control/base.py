"""What a controller is, for the simulator.

A controller is called at the control period with the measured state and
returns the three joint torques (ankle, knee, hip). It may keep its own state
(phase, timers); :meth:`Controller.reset` starts it afresh. The simulator
reads :attr:`Controller.phase`, :attr:`Controller.spring_force` and
:attr:`Controller.spring_stiffness` after each call to log them, and, with the
linearly implicit integrator, :attr:`Controller.torque_velocity_jacobian`.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Protocol, runtime_checkable

import numpy as np


class Phase(IntEnum):
    """Phase of the hopping cycle (Section III)."""

    FLIGHT = 0
    COMPRESSION = 1
    """Stance while the point mass descends, with stiffness K_s1."""
    DECOMPRESSION = 2
    """Stance once the point mass rises, with stiffness K_s2."""

    @property
    def is_stance(self) -> bool:
        """True in both stance sub-phases."""
        return self is not Phase.FLIGHT


@runtime_checkable
class Controller(Protocol):
    """The interface the simulator drives."""

    phase: Phase
    """The phase of the hopping cycle at the last call."""
    spring_force: np.ndarray
    """The virtual leg spring's force (x, z) on the hip at the last call [N], shape (2,)."""
    spring_stiffness: float
    """The virtual spring's stiffness in use at the last call [N/m] (0 in flight)."""
    torque_velocity_jacobian: np.ndarray
    """The derivative d tau / d v of the last torques, shape (3, 6), the controller's velocity
    feedback, which the linearly implicit integrator treats implicitly (zeros if none)."""

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Start afresh at time t [s] from state (q, v)."""

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Joint torques (ankle, knee, hip) [N m], shape (3,)."""
