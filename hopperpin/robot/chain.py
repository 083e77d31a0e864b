"""The hopper's closed-form kinematics (eqs. (6)-(9)): the leg, the centre of mass and the
foot points.

:class:`Chain` evaluates, from (q, v), the world vectors of the chain (knee, hip, link
centres of mass, foot points, relative to the ankle), their velocities and the centre of
mass, with the joint offsets, contact points and link centres read from the model
(:func:`hopperpin.robot.model.load_model` checks that the mechanism is planar and unrotated,
which these formulas assume). The same code takes floats (with :mod:`math`'s cos and sin:
the controller's sensor, :class:`hopperpin.control.sensing.LegSensor`) and numpy arrays
of samples (with numpy's:
the derived channels of a run). The tests check every quantity against Pinocchio's frame
placements, velocities, Jacobians, centre of mass and energies. The compiled engine
evaluates the same expressions in the same order (``src/robot/chain.hpp``), so the two
agree bit for bit.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable
from typing import Any, NamedTuple

from hopperpin.robot.model import HopperModel


def rotate(a: Any, c: Any, cos_psi: Any, sin_psi: Any) -> tuple[Any, Any]:
    """R_y(psi) (a, c) of eq. (9), ``(a cos psi + c sin psi, -a sin psi + c cos psi)``,
    from the angle's cosine and sine (shared between the points of one link)."""
    return a * cos_psi + c * sin_psi, -a * sin_psi + c * cos_psi


class ChainState(NamedTuple):
    """The chain at one state (floats) or at many (arrays of the samples).

    Vectors are world (x, z) pairs relative to the ankle [m], velocities relative to the
    ankle's [m/s]; angular rates [rad/s]. Link order: foot, shank, thigh, body.
    """

    knee: tuple[Any, Any]
    leg: tuple[Any, Any]
    """hip - ankle, b_p2 + b_p3 of eq. (25)."""
    hip_offset: tuple[Any, Any]
    """hip - knee."""
    hip_velocity: tuple[Any, Any]
    """Absolute velocity of the hip."""
    rates: tuple[Any, Any, Any, Any]
    """World angular rates of the four links (betadot, psi1dot, psi2dot, psi3dot)."""
    centres: tuple[tuple[Any, Any], ...]
    """Each link's centre of mass, relative to the ankle."""
    centre_velocities: tuple[tuple[Any, Any], ...]
    """Each link's centre-of-mass velocity, relative to the ankle's."""
    com: tuple[Any, Any]
    """Absolute centre of mass."""
    com_velocity: tuple[Any, Any]
    """Absolute centre-of-mass velocity."""
    soles: tuple[tuple[Any, Any], ...]
    """H1 and H2, relative to the ankle."""


#: Each model's chain (:meth:`Chain.of`); a model that goes takes its chain with it.
_CHAINS: weakref.WeakKeyDictionary[HopperModel, Chain] = weakref.WeakKeyDictionary()


class Chain:
    """The closed-form kinematics of one hopper model.

    Args:
        hopper: The robot model (offsets, contact points and link centres read from it).
    """

    @classmethod
    def of(cls, hopper: HopperModel) -> Chain:
        """The model's chain, built once per model and shared by all that evaluate it (the
        engine, the controller's sensor, the hop record, the derived channels)."""
        chain = _CHAINS.get(hopper)
        if chain is None:
            chain = _CHAINS[hopper] = cls(hopper)
        return chain

    def __init__(self, hopper: HopperModel) -> None:
        self.knee_offset = hopper.knee_offset
        self.hip_offset = hopper.hip_offset
        self.points = tuple(tuple(map(float, p)) for p in hopper.contact_points_in_foot())
        self.links = hopper.link_centres()
        self.mass = hopper.total_mass

    def evaluate(
        self, q: Any, v: Any, cos: Callable[[Any], Any] = math.cos, sin: Callable = math.sin
    ) -> ChainState:
        """The chain at (q, v): q and v are 6 floats, or 6 arrays of samples each."""
        x, z, beta, th1, th2, th3 = q
        xd, zd, betad, th1d, th2d, th3d = v
        psi1 = beta + th1  # shank's world angle
        psi2 = psi1 + th2  # thigh's world angle
        psi3 = psi2 + th3  # body's world angle
        cb, sb = cos(beta), sin(beta)
        c1, s1 = cos(psi1), sin(psi1)
        c2, s2 = cos(psi2), sin(psi2)
        c3, s3 = cos(psi3), sin(psi3)
        k_x, k_z = rotate(*self.knee_offset, c1, s1)
        h_x, h_z = rotate(*self.hip_offset, c2, s2)
        leg_x, leg_z = k_x + h_x, k_z + h_z
        # d/dt R(psi) p = psidot (p_z, -p_x), p in the world.
        psi1d = betad + th1d
        psi2d = psi1d + th2d
        psi3d = psi2d + th3d
        hip_velocity = (xd + psi1d * k_z + psi2d * h_z, zd - psi1d * k_x - psi2d * h_x)
        (d1, e1), (d2, e2) = self.points
        soles = (rotate(d1, e1, cb, sb), rotate(d2, e2, cb, sb))
        # Centre of mass: each link's centre, weighted by its mass, summed in link order.
        (m0, (a0, e0)), (m1, (a1, f1)), (m2, (a2, f2)), (m3, (a3, f3)) = self.links
        r0x, r0z = rotate(a0, e0, cb, sb)
        r1x, r1z = rotate(a1, f1, c1, s1)
        g2x, g2z = rotate(a2, f2, c2, s2)
        g3x, g3z = rotate(a3, f3, c3, s3)
        r2x, r2z = k_x + g2x, k_z + g2z
        r3x, r3z = leg_x + g3x, leg_z + g3z
        px = m0 * r0x + m1 * r1x + m2 * r2x + m3 * r3x
        pz = m0 * r0z + m1 * r1z + m2 * r2z + m3 * r3z
        v0x, v0z = betad * r0z, -betad * r0x
        v1x, v1z = psi1d * r1z, -psi1d * r1x
        v2x, v2z = psi1d * k_z + psi2d * g2z, -psi1d * k_x - psi2d * g2x
        v3x = psi1d * k_z + psi2d * h_z + psi3d * g3z
        v3z = -psi1d * k_x - psi2d * h_x - psi3d * g3x
        M = self.mass
        com = (x + px / M, z + pz / M)
        com_velocity = (
            xd + (m0 * v0x + m1 * v1x + m2 * v2x + m3 * v3x) / M,
            zd + (m0 * v0z + m1 * v1z + m2 * v2z + m3 * v3z) / M,
        )
        return ChainState(
            knee=(k_x, k_z),
            leg=(leg_x, leg_z),
            hip_offset=(h_x, h_z),
            hip_velocity=hip_velocity,
            rates=(betad, psi1d, psi2d, psi3d),
            centres=((r0x, r0z), (r1x, r1z), (r2x, r2z), (r3x, r3z)),
            centre_velocities=((v0x, v0z), (v1x, v1z), (v2x, v2z), (v3x, v3z)),
            com=com,
            com_velocity=com_velocity,
            soles=soles,
        )


def hip_acceleration(state: ChainState, a: Any) -> tuple[Any, Any]:
    """The hip's (xddot, zddot) from the chain at (q, v) and the acceleration a [m/s^2].

    For the knee and hip vectors p, rotating at psidot with psiddot: the ankle's
    acceleration plus psiddot (p_z, -p_x) - psidot^2 (p_x, p_z). ``a`` is 6 floats or 6
    arrays of samples, like ``q`` and ``v`` of :meth:`Chain.evaluate`.
    """
    _, psi1d, psi2d, _ = state.rates
    psi1dd = a[2] + a[3]
    psi2dd = psi1dd + a[4]
    (k_x, k_z), (h_x, h_z) = state.knee, state.hip_offset
    return (
        a[0] + psi1dd * k_z - psi1d * psi1d * k_x + psi2dd * h_z - psi2d * psi2d * h_x,
        a[1] - psi1dd * k_x - psi1d * psi1d * k_z - psi2dd * h_x - psi2d * psi2d * h_z,
    )
