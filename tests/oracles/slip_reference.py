r"""A spring-loaded inverted pendulum (SLIP) runner: an independent apex return map.

The spring-mass model of running (Blickhan 1989; Seyfarth, Geyer, Guenther and
Blickhan, "A movement criterion for running", J. Biomech. 35 (2002) 649-655): a
point mass :math:`m` on a massless leg, a linear spring of stiffness :math:`k`
and rest length :math:`l_0`, that lands at a fixed angle of attack
:math:`\alpha_0` (the leg's angle to the ground) and leaves the ground when the
spring is back at rest length. Energy is conserved, so at a fixed system energy
the apex height alone is the state on the apex section, and its stride-to-stride
map :math:`y_{i+1} = f(y_i)` is the 1-D map of that paper.

One stride, apex to apex:

* flight to touchdown, in closed form: the leg meets the ground when the mass is
  at :math:`y_{td} = l_0 \sin\alpha_0`, after falling :math:`y - y_{td}`, with
  :math:`\dot y_{td} = -\sqrt{2 g (y - y_{td})}` and :math:`\dot x` unchanged;
* stance, integrated by ``scipy.integrate.solve_ivp`` (DOP853) in the foot's
  frame,

  .. math::

      m \ddot{\mathbf r} = k \Bigl(\frac{l_0}{|\mathbf r|} - 1\Bigr) \mathbf r
      - m g\, \mathbf e_y,

  until the event :math:`|\mathbf r| = l_0` (lift-off, crossing upwards), located
  by the integrator's root finding on its dense output; a second event stops a
  mass that reaches the ground;
* flight to the apex, in closed form: :math:`\dot y = 0` at
  :math:`y_{apex} = y_{lo} + \dot y_{lo}^2 / (2 g)`.

A stride fails (NaN) when the apex is at or below the touchdown height, the mass
reaches the ground, it leaves the ground moving down or backwards, or the spring
has not released it within 5 s. This module is written for the tests only and
shares no code with :mod:`hopperpin`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

#: The paper's parameters: body mass [kg], leg length [m], gravity [m/s^2], and
#: the system energy of running at 5 m/s with the apex at 1 m.
MASS = 80.0
REST_LENGTH = 1.0
GRAVITY = 9.81
REFERENCE_SPEED = 5.0
REFERENCE_HEIGHT = 1.0


@dataclass(frozen=True)
class Stride:
    """One stride from apex to apex (NaN everywhere when it failed)."""

    height: float
    """Next apex height [m]."""
    speed: float
    """Forward speed at the next apex [m/s]."""
    peak_force: float
    """Largest leg force during the stance, k (l0 - min |r|) [N]."""
    stance_time: float
    """Duration of the stance [s]."""


_FAILED = Stride(math.nan, math.nan, math.nan, math.nan)


@dataclass(frozen=True)
class SpringMassRunner:
    """The spring-mass runner with a fixed angle of attack."""

    stiffness: float = 20e3
    """Leg stiffness k [N/m]."""
    angle_of_attack: float = math.radians(68.0)
    """Leg angle to the ground at touchdown, alpha_0 [rad]."""
    mass: float = MASS
    rest_length: float = REST_LENGTH
    gravity: float = GRAVITY
    rtol: float = 1e-10
    """Relative tolerance of the stance integration."""
    atol: float = 1e-12
    """Absolute tolerance of the stance integration [m, m/s]."""

    @property
    def touchdown_height(self) -> float:
        """Height of the mass at touchdown, l0 sin(alpha_0) [m]."""
        return self.rest_length * math.sin(self.angle_of_attack)

    def specific_energy(self, height: float, speed: float) -> float:
        """System energy per unit mass at an apex, g y + v^2 / 2 [J/kg]."""
        return self.gravity * height + 0.5 * speed * speed

    def apex_speed(self, height: float, energy: float) -> float:
        """Forward speed at an apex of the given height and specific energy [m/s] (NaN if none)."""
        kinetic = 2.0 * (energy - self.gravity * height)
        return math.sqrt(kinetic) if kinetic > 0.0 else math.nan

    def stride(self, height: float, speed: float) -> Stride:
        """One stride from an apex at ``height`` [m] moving forward at ``speed`` [m/s]."""
        g, l0 = self.gravity, self.rest_length
        y_td = self.touchdown_height
        if not (height > y_td and speed > 0.0):
            return _FAILED
        w = self.stiffness / self.mass

        def rhs(_t: float, s: np.ndarray) -> list[float]:
            x, y, vx, vy = s
            f = w * (l0 / math.hypot(x, y) - 1.0)
            return [vx, vy, f * x, f * y - g]

        def lift_off(_t: float, s: np.ndarray) -> float:
            return math.hypot(s[0], s[1]) - l0

        def ground(_t: float, s: np.ndarray) -> float:
            return s[1]

        lift_off.terminal = True
        lift_off.direction = 1.0
        ground.terminal = True
        ground.direction = -1.0
        start = [
            -l0 * math.cos(self.angle_of_attack),
            y_td,
            speed,
            -math.sqrt(2.0 * g * (height - y_td)),
        ]
        sol = solve_ivp(
            rhs,
            (0.0, 5.0),
            start,
            method="DOP853",
            rtol=self.rtol,
            atol=self.atol,
            events=(lift_off, ground),
            dense_output=True,
        )
        if sol.status != 1 or sol.t_events[0].size == 0:
            return _FAILED
        t_lo = float(sol.t_events[0][0])
        _, y_lo, vx_lo, vy_lo = sol.y_events[0][0]
        if vy_lo <= 0.0 or vx_lo <= 0.0:
            return _FAILED
        # Peak force: the shortest leg, from the dense output around its minimum.
        ts = np.linspace(0.0, t_lo, 401)
        states = sol.sol(ts)
        shortest = float(np.min(np.hypot(states[0], states[1])))
        return Stride(
            height=float(y_lo + vy_lo * vy_lo / (2.0 * g)),
            speed=float(vx_lo),
            peak_force=self.stiffness * (l0 - shortest),
            stance_time=t_lo,
        )

    def apex_height_map(self, energy: float):
        """The 1-D apex map at a fixed specific energy: shape (1,) -> (1,) [m]."""

        def apex_map(state: np.ndarray) -> np.ndarray:
            height = float(state[0])
            return np.array([self.stride(height, self.apex_speed(height, energy)).height])

        return apex_map

    def apex_state_map(self, state: np.ndarray) -> np.ndarray:
        """The 2-D apex map on (height [m], forward speed [m/s]): shape (2,) -> (2,)."""
        s = self.stride(float(state[0]), float(state[1]))
        return np.array([s.height, s.speed])


def reference_energy(runner: SpringMassRunner, speed: float = REFERENCE_SPEED) -> float:
    """The paper's system energy per unit mass: ``speed`` at an apex of 1 m [J/kg]."""
    return runner.specific_energy(REFERENCE_HEIGHT, speed)
