"""The paper's soft ground contact at the foot points H1 (heel) and H2 (toe).

Implements eqs. (1)-(5). The ground under each point is a massless surface
held by a spring and a damper, normal (K_n, D_n) and tangential (K_t, D_t).
Its displacements ``(x_g, z_g)`` are state: the ground is pushed down and
sideways by the foot and relaxes back with time constants D_n/K_n and D_t/K_t.

This module is plain Python and numpy: it knows nothing of Pinocchio. The
simulator gives it the points' world positions and velocities and maps the
forces back to generalized forces with the contact Jacobians (eq. (18)).

Discrete law, per point and per step of length dt, given the ground state at
the previous step:

1. Normal, eqs. (1)-(2). Left alone, the ground relaxes by eq. (2) with
   f = 0, exactly: ``z_free = z_g exp(-dt K_n/D_n)``. The surface is where
   it would be unless the foot holds it lower: ``z_g = min(z_free, z_H)``.
   The point touches when ``z_H <= z_free``; the force is then eq. (1),
   ``f_cz = max(0, -K_n z_g - D_n zdot_H)``, which never pulls: a foot that
   rises faster than the ground recovers feels no force, and the ground
   then relaxes on its own.
2. Tangential, eqs. (3)-(5). The surface sticks to the foot while it can:
   ``x_stick = x_g + dt xdot_H`` and ``f_stick = -K_t x_stick - D_t xdot_H``
   (eq. (4)). If ``|f_stick| <= mu f_cz`` the point sticks (eq. (3), third
   case). Otherwise it slips with ``f_cx = sign(f_stick) mu f_cz`` and the
   ground relaxes by eq. (5) with that force held over the step, solved
   exactly. In flight ``f_cz = 0`` and this is the free relaxation.

Symbols in this module's code are the paper's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from hopperpin import seam
from hopperpin.params import GroundParams


class ContactMode(IntEnum):
    """What a foot point is doing (the codes of :data:`hopperpin.seam.CONTACT_MODES`)."""

    FREE = 0
    """Above the ground surface, or touching with no force."""
    STICK = 1
    """Pressing on the ground; the tangential spring holds (eq. (3), third case)."""
    SLIP = 2
    """Pressing on the ground and sliding at the Coulomb bound (eq. (3), first two cases)."""


seam.check_codes(ContactMode, "CONTACT_MODES")


@dataclass(frozen=True)
class ContactPoint:
    """The result of the contact law at one point over one step.

    Attributes:
        force_x: Friction force f_cx on the foot [N].
        force_z: Normal force f_cz on the foot [N].
        ground_x: Tangential ground displacement x_g after the step [m].
        ground_z: Normal ground displacement z_g after the step [m].
        mode: FREE, STICK or SLIP.
    """

    force_x: float
    force_z: float
    ground_x: float
    ground_z: float
    mode: ContactMode


def _relaxation(params: GroundParams, h: float) -> tuple[float, float]:
    return (
        math.exp(-h * params.normal_stiffness / params.normal_damping),
        math.exp(-h * params.tangential_stiffness / params.tangential_damping),
    )


class GroundContact:
    """The contact law of eqs. (1)-(5), precomputed for one step size.

    Args:
        params: Ground stiffness, damping and friction.
        dt: Step [s] over which each evaluation advances the ground state.
    """

    def __init__(self, params: GroundParams, dt: float) -> None:
        self.params = params
        self.dt = float(dt)
        half = 0.5 * self.dt
        # The step's and the half step's, computed once (a split step needs others).
        self._relaxations = {h: _relaxation(params, h) for h in (self.dt, half)}

    def relaxation(self, h: float) -> tuple[float, float]:
        """Factors by which a free ground surface relaxes over h, eqs. (2) and (5) with no
        force: ``exp(-h K_n / D_n)`` (normal) and ``exp(-h K_t / D_t)`` (tangential)."""
        cached = self._relaxations.get(h)
        return _relaxation(self.params, h) if cached is None else cached

    def evaluate(
        self, z_H: float, xd_H: float, zd_H: float, x_g: float, z_g: float, h: float | None = None
    ) -> tuple[float, float, float, float, int]:
        """Apply eqs. (1)-(5) at one point for one step, from the point's state at its start.

        Args:
            z_H: Height of the point [m] (the undisturbed ground is z = 0).
            xd_H, zd_H: Velocity of the point [m/s].
            x_g, z_g: Ground displacements at the previous step [m].
            h: The step [s]; ``None`` for ``dt``.

        Returns:
            ``(f_cx, f_cz, x_g, z_g, mode)``: the forces on the foot [N], the
            ground displacements after this step [m] and the ContactMode value.
        """
        h = self.dt if h is None else h
        p = self.params
        K_n, D_n = p.normal_stiffness, p.normal_damping
        relax_z, relax_x = self.relaxation(h)
        # Normal: eqs. (1) and (2).
        z_free = z_g * relax_z
        if z_H <= z_free:
            z_g = z_H
            f_cz = -K_n * z_g - D_n * zd_H
            if f_cz < 0.0:
                f_cz = 0.0
        else:
            z_g = z_free
            f_cz = 0.0
        f_cx, x_g, mode = self._tangential(f_cz, xd_H, x_g, h, h, relax_x)
        return f_cx, f_cz, x_g, z_g, mode

    def evaluate_midpoint(
        self, z_H: float, xd_H: float, zd_H: float, x_g: float, z_g: float, h: float | None = None
    ) -> tuple[float, float, float, int]:
        """Eqs. (1)-(5) at one point for one step, from the point's state at mid-step.

        The free surface is taken where it has relaxed to at mid-step, and a sticking
        surface where the point has carried it by then; the forces so found act over the
        whole step (the midpoint rule, second order). The normal displacement at the
        step's end follows from the point's end height (:meth:`surface_after`).

        Args:
            z_H, xd_H, zd_H: Height and velocity of the point at mid-step [m, m/s].
            x_g, z_g: Ground displacements at the step's start [m].
            h: The step [s]; ``None`` for ``dt``.

        Returns:
            ``(f_cx, f_cz, x_g, mode)``: the forces [N], the tangential displacement at
            the step's end [m] and the ContactMode value.
        """
        h = self.dt if h is None else h
        p = self.params
        K_n, D_n = p.normal_stiffness, p.normal_damping
        half = 0.5 * h
        f_cz = 0.0
        if z_H <= z_g * self.relaxation(half)[0]:
            f_cz = -K_n * z_H - D_n * zd_H
            if f_cz < 0.0:
                f_cz = 0.0
        f_cx, x_g, mode = self._tangential(f_cz, xd_H, x_g, half, h, self.relaxation(h)[1])
        return f_cx, f_cz, x_g, mode

    def surface_after(self, z_g: float, z_H: float, h: float | None = None) -> float:
        """Normal ground displacement at a step's end: the free surface relaxed over h,
        unless the point, at height z_H, holds it lower (eq. (2))."""
        h = self.dt if h is None else h
        z_free = z_g * self.relaxation(h)[0]
        return z_H if z_H <= z_free else z_free

    def _tangential(
        self, f_cz: float, xd_H: float, x_g: float, h_force: float, h: float, relax_x: float
    ) -> tuple[float, float, int]:
        """Eqs. (3)-(5): the friction force, the tangential displacement after h, the mode.

        The surface sticks to the point while it can: carried by the point for h_force,
        its spring and damper give f_stick (eq. (4)); if |f_stick| <= mu f_cz the point
        sticks (eq. (3), third case) and the surface moves with it over h. Otherwise it
        slips at the Coulomb bound and the surface relaxes by eq. (5) under that force,
        solved exactly over h. In flight f_cz = 0 and this is the free relaxation.
        """
        p = self.params
        K_t, D_t = p.tangential_stiffness, p.tangential_damping
        bound = p.friction_coefficient * f_cz
        f_stick = -K_t * (x_g + h_force * xd_H) - D_t * xd_H
        if f_cz > 0.0 and -bound <= f_stick <= bound:
            return f_stick, x_g + h * xd_H, ContactMode.STICK
        f_cx = bound if f_stick > 0.0 else -bound
        x_rest = -f_cx / K_t
        mode = ContactMode.SLIP if f_cz > 0.0 else ContactMode.FREE
        return f_cx, x_rest + (x_g - x_rest) * relax_x, mode

    def point(self, z_H: float, xd_H: float, zd_H: float, x_g: float, z_g: float) -> ContactPoint:
        """:meth:`evaluate`, returned as a :class:`ContactPoint`."""
        f_cx, f_cz, x_g, z_g, mode = self.evaluate(z_H, xd_H, zd_H, x_g, z_g)
        return ContactPoint(f_cx, f_cz, x_g, z_g, ContactMode(mode))

    def stored_energy(self, ground: np.ndarray) -> float:
        """Elastic energy in the ground springs, sum of K x_g^2/2 + K z_g^2/2 [J].

        Args:
            ground: Ground displacements, shape (..., 2) with columns (x_g, z_g).
        """
        g = np.asarray(ground, dtype=float)
        return float(
            0.5 * self.params.tangential_stiffness * np.sum(g[..., 0] ** 2)
            + 0.5 * self.params.normal_stiffness * np.sum(g[..., 1] ** 2)
        )


def static_penetration(load: float, params: GroundParams) -> float:
    """Ground displacement z_g under a constant vertical load, -f/K_n [m] (eq. (2) at rest)."""
    return -load / params.normal_stiffness
