"""Pushes: external force pulses on the body, timed by the clock or by the gait.

:class:`PushSchedule` keeps a run's :class:`~hopperpin.params.Push` list: it learns the
start of the gait-timed ones from the controller's phase as the run goes
(:meth:`PushSchedule.observe_phase`), gives the force acting at a time
(:meth:`PushSchedule.force`), and maps it to generalized forces on the robot
(:func:`generalized_push`, eq. (18) for a point of the body). The compiled engine
(``src/world/pushes.hpp``) does the same, operation for operation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from hopperpin.params import PUSH_PHASES, Push
from hopperpin.robot.chain import ChainState

#: The controller phases by name (hopperpin.control.base.Phase's values).
_PHASE_CODE = {name: code for code, name in enumerate(PUSH_PHASES)}


class PushSchedule:
    """The pushes of one run.

    Args:
        pushes: The pushes, in the order they are summed.
    """

    def __init__(self, pushes: Sequence[Push]) -> None:
        self.pushes = tuple(pushes)
        self.starts = [math.nan if p.start is None else float(p.start) for p in self.pushes]
        self._entries = [0] * len(PUSH_PHASES)
        self._phase: int | None = None

    def __bool__(self) -> bool:
        return bool(self.pushes)

    def observe_phase(self, t: float, phase: int) -> None:
        """The controller's phase after a call at t: an entry into a phase starts the pushes
        timed by that entry (hop k's flight is the k-th flight after the drop's)."""
        previous, self._phase = self._phase, phase
        if previous is None or phase == previous or not 0 <= phase < len(PUSH_PHASES):
            return
        self._entries[phase] += 1
        for i, p in enumerate(self.pushes):
            if (
                p.phase is not None
                and _PHASE_CODE[p.phase] == phase
                and p.hop == self._entries[phase]
                and math.isnan(self.starts[i])
            ):
                self.starts[i] = t + p.delay

    def force(self, t: float) -> tuple[float, float]:
        """The world force (f_x, f_z) on the body at time t [N]: the sum of the pushes whose
        window [start, start + duration) holds t."""
        fx = fz = 0.0
        for p, start in zip(self.pushes, self.starts, strict=True):
            if start <= t < start + p.duration:
                fx += p.force[0]
                fz += p.force[1]
        return fx, fz

    def state(self) -> dict[str, Any]:
        """The schedule's memory (the learned starts, the phase entries), to restore."""
        return {"starts": list(self.starts), "entries": list(self._entries), "phase": self._phase}


def generalized_push(chain: ChainState, fx: float, fz: float) -> list[float]:
    """Q = J^T f of a force f = (fx, fz) at the body's centre of mass, eq. (18).

    For each joint, the moment of f about its axis, f_x d_z - f_z d_x with d the lever
    from the joint to the point: the ankle (which both beta and theta1 turn about), the
    knee and the hip; then the base's x and z.
    """
    r_x, r_z = chain.centres[3]  # the body's centre, from the ankle
    k_x, k_z = chain.knee
    l_x, l_z = chain.leg
    ankle = fx * r_z - fz * r_x
    knee = fx * (r_z - k_z) - fz * (r_x - k_x)
    hip = fx * (r_z - l_z) - fz * (r_x - l_x)
    return [fx, fz, ankle, ankle, knee, hip]
