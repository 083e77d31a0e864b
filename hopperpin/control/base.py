"""What a controller is, for the simulator.

A controller is called at the control period with the measured state and returns the
three joint torques (ankle, knee, hip). It may keep its own state (phase, timers);
:meth:`Controller.reset` starts it afresh. That is all a controller must do.

It may also report, as attributes the simulator reads after each call to log them:

* ``phase``: its :class:`Phase` (logged as the ``phase`` channel; flight if absent);
* ``spring_force``, ``spring_stiffness``: the virtual leg spring's force (x, z) [N] and
  stiffness [N/m] (zero if absent);
* ``torque_velocity_jacobian``: d tau / d v of its last torques, shape (3, 6), its
  velocity feedback, which the linearly implicit integrator treats implicitly (none if
  absent: the feedback is then explicit).

The shipped controllers (:class:`~hopperpin.control.hopping.HoppingController`,
:class:`~hopperpin.control.passive.JointHold`, :class:`~hopperpin.control.passive.ZeroTorque`
and :class:`~hopperpin.control.passive.HeldTorque`) run inside the compiled engine; any
other controller is called from it, in Python, at the control period (its cost is in
``docs/benchmarks.md``).
"""

from __future__ import annotations

from enum import IntEnum
from typing import Protocol, runtime_checkable

import numpy as np

from hopperpin import seam
from hopperpin.exceptions import ParameterError


class Phase(IntEnum):
    """Phase of the hopping cycle (Section III; the codes of :data:`hopperpin.seam.PHASES`)."""

    FLIGHT = 0
    COMPRESSION = 1
    """Stance while the point mass descends, with stiffness K_s1."""
    DECOMPRESSION = 2
    """Stance once the point mass rises, with stiffness K_s2."""


seam.check_codes(Phase, "PHASES")


@runtime_checkable
class Controller(Protocol):
    """The interface the simulator drives."""

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Start afresh at time t [s] from state (q, v)."""

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Joint torques (ankle, knee, hip) [N m], shape (3,)."""


_NO_SPRING = np.zeros(2)


def checked_torques(controller: Controller, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``controller.compute(t, q, v)`` as a float array of shape (3,).

    Raises:
        ParameterError: The controller returned something else (naming its class).
    """
    tau = np.asarray(controller.compute(t, q, v), dtype=float)
    if tau.shape != (3,):
        raise ParameterError(
            f"{type(controller).__name__}.compute returned shape {tau.shape}, expected (3,): "
            "the ankle, knee and hip torques",
            field="controller",
            value=tau,
        )
    return tau


def telemetry(controller: Controller) -> tuple[int, np.ndarray, float, np.ndarray | None]:
    """What a controller reports after a call: (phase, spring_force, spring_stiffness,
    torque_velocity_jacobian or None), with the defaults of the module docstring."""
    phase = int(getattr(controller, "phase", Phase.FLIGHT))
    spring_force = np.array(getattr(controller, "spring_force", _NO_SPRING), dtype=float)
    spring_stiffness = float(getattr(controller, "spring_stiffness", 0.0))
    G = getattr(controller, "torque_velocity_jacobian", None)
    return phase, spring_force, spring_stiffness, None if G is None else np.asarray(G, float)
