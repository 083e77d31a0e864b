"""The time-stepping schemes, readable: one physics step of the hopper on the soft ground.

Both schemes advance the state (q_k, v_k) at t_k over one step of length dt, with the
joint torques tau held over the step (the controller's zero-order hold):

1. contact kinematics of H1 and H2: their heights and velocities J_i v_k, with J_i
   (2 x 6) their frame Jacobians. The points are fixed on the foot, which only the
   base joints move, so J_i has the closed form behind eq. (18) (columns x, z, beta):
   with r = H_i - ankle in the world, ``xdot_H = xdot + betadot r_z`` and
   ``zdot_H = zdot - betadot r_x``;
2. the ground law of eqs. (1)-(5) (:class:`hopperpin.contact.GroundContact`) gives the
   forces f_i and the new ground state;
3. the acceleration, by one of:

   * ``semi_implicit_euler``: the forward dynamics of eq. (20) by Pinocchio's ABA with
     Q = tau + sum_i J_i^T f_i (eq. (18)), then ``v_k+1 = v_k + dt a_k`` and
     ``q_k+1 = q_k + dt v_k+1``;
   * ``linearly_implicit_euler``: a backward-Euler step linearised in the stiff terms,
     the contact springs and dampers of the pressing points and the controller's
     velocity feedback (``torque_velocity_jacobian``), so that the forces and torques
     applied are those at the end of the step, to first order (see
     :func:`linearly_implicit_update`); it stays stable at steps where semi-implicit
     Euler does not (``docs/convergence.md``);

4. bookkeeping: the contact impulse grows by ``dt f_i``; the work of the torques and of
   the contact forces over the step is taken at the mid-step velocity
   ``(v_k + v_k+1)/2`` with the step's Jacobians J_i(q_k).

This module is the reference: the compiled engine (``src/integrators.hpp``) performs the
same floating-point operations in the same order, and the tests check that the two agree
bit for bit. Products with matrices are therefore written out as sums in a fixed order
(numpy's matrix products may sum in another), and the implicit step's linear system is
solved by the Gaussian elimination written here, not by LAPACK.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .contact import ContactMode, GroundContact
from .control.kinematics import rotate

_WORLD = pin.Convention.WORLD


@dataclass
class StepState:
    """What one hopper carries from step to step (one home for the step's bookkeeping).

    Attributes:
        q, v: Configuration and velocity, shape (6,) [m, rad, m/s, rad/s].
        a: Acceleration over the last step, shape (6,).
        tau: Torques applied over the last step (ankle, knee, hip) [N m].
        forces: ``[f_x heel, f_z heel, f_x toe, f_z toe]`` over the last step [N].
        ground: ``[x_g heel, z_g heel, x_g toe, z_g toe]`` after the last step [m].
        modes: ContactMode values of [heel, toe] over the last step.
        impulse: Time integral of ``forces`` [N s].
        work_actuator, work_contact: Work of the torques and of the contact forces on
            the robot [J].
    """

    q: np.ndarray = field(default_factory=lambda: np.zeros(6))
    v: np.ndarray = field(default_factory=lambda: np.zeros(6))
    a: np.ndarray = field(default_factory=lambda: np.zeros(6))
    tau: np.ndarray = field(default_factory=lambda: np.zeros(3))
    forces: list[float] = field(default_factory=lambda: [0.0] * 4)
    ground: list[float] = field(default_factory=lambda: [0.0] * 4)
    modes: list[int] = field(default_factory=lambda: [0, 0])
    impulse: list[float] = field(default_factory=lambda: [0.0] * 4)
    work_actuator: float = 0.0
    work_contact: float = 0.0


def contact_levers(points: list[tuple[float, float]], beta: float) -> list[tuple[float, float]]:
    """World vectors r_i = H_i - ankle of the foot points, from their foot-frame (d_i, s_i)."""
    c, s = math.cos(beta), math.sin(beta)
    return [rotate(d_i, s_i, c, s) for d_i, s_i in points]


def apply_ground_law(
    contact: GroundContact, state: StepState, levers: list[tuple[float, float]], h: float
) -> None:
    """Steps 1-2: the ground law at both points from the state at the step's start."""
    q, v = state.q, state.v
    z = float(q[1])
    xd, zd, betad = float(v[0]), float(v[1]), float(v[2])
    f, g, modes = state.forces, state.ground, state.modes
    for i, (r_x, r_z) in enumerate(levers):
        f[2 * i], f[2 * i + 1], g[2 * i], g[2 * i + 1], modes[i] = contact.evaluate(
            z + r_z, xd + betad * r_z, zd - betad * r_x, g[2 * i], g[2 * i + 1], h
        )


def generalized_force(
    forces: list[float], levers: list[tuple[float, float]], tau: np.ndarray
) -> np.ndarray:
    """Q = tau + sum_i J_i^T f_i of eq. (18), with the closed-form J_i."""
    f = forces
    (r_x1, r_z1), (r_x2, r_z2) = levers
    Q = np.empty(6)
    Q[0] = f[0] + f[2]
    Q[1] = f[1] + f[3]
    Q[2] = (f[0] * r_z1 - f[1] * r_x1) + (f[2] * r_z2 - f[3] * r_x2)
    Q[3:] = tau
    return Q


def advance(state: StepState, dt: float, levers: list[tuple[float, float]]) -> None:
    """Step 3's update of (q, v) from ``state.a`` (Euler), and the bookkeeping of step 4.

    ``v`` and ``q`` are replaced, not changed in place, so that a caller holding the
    previous arrays keeps them.
    """
    v0 = state.v
    v = v0 + dt * state.a
    state.q = state.q + dt * v
    state.v = v
    bookkeep(state, v0, dt, levers)


def bookkeep(
    state: StepState, v0: np.ndarray, dt: float, levers: list[tuple[float, float]]
) -> None:
    """Step 4: the impulse and the work of the step from v0 to ``state.v``."""
    xd, zd, betad, th1d, th2d, th3d = v0.tolist()
    xd1, zd1, betad1, th1d1, th2d1, th3d1 = state.v.tolist()
    t1, t2, t3 = state.tau.tolist()
    P_act = t1 * th1d + t2 * th2d + t3 * th3d
    P_act += t1 * th1d1 + t2 * th2d1 + t3 * th3d1
    state.work_actuator += 0.5 * dt * P_act
    f, impulse = state.forces, state.impulse
    P_contact = 0.0
    for i in range(2):
        f_x, f_z = f[2 * i], f[2 * i + 1]
        impulse[2 * i] += dt * f_x
        impulse[2 * i + 1] += dt * f_z
        r_x, r_z = levers[i]
        P_contact += f_x * (xd + betad * r_z) + f_z * (zd - betad * r_x)
    for i in range(2):
        f_x, f_z = f[2 * i], f[2 * i + 1]
        if f_x != 0.0 or f_z != 0.0:
            r_x, r_z = levers[i]
            P_contact += f_x * (xd1 + betad1 * r_z) + f_z * (zd1 - betad1 * r_x)
    state.work_contact += 0.5 * dt * P_contact


def semi_implicit_acceleration(
    model: pin.Model,
    data: pin.Data,
    state: StepState,
    levers: list[tuple[float, float]],
    tau: np.ndarray,
) -> None:
    """Sets ``state.a`` by the ABA of eq. (20) with the explicit forces, and ``state.tau``.

    The WORLD convention: it is the one the compiled engine calls (Pinocchio's
    precompiled ABA), and slightly the faster of the two.
    """
    Q = generalized_force(state.forces, levers, tau)
    state.a = pin.aba(model, data, state.q, state.v, Q, _WORLD)
    state.tau = tau


def solve_linear(A: list[list[float]], b: list[float]) -> list[float]:
    """x with A x = b, by Gaussian elimination with partial pivoting (A is modified).

    The row of the largest |pivot| is taken (the first of equals); the compiled engine
    performs the same operations. Raises ZeroDivisionError if A is singular.
    """
    n = len(b)
    x = list(b)
    for col in range(n):
        pivot = col
        for row in range(col + 1, n):
            if abs(A[row][col]) > abs(A[pivot][col]):
                pivot = row
        if pivot != col:
            A[col], A[pivot] = A[pivot], A[col]
            x[col], x[pivot] = x[pivot], x[col]
        inv = A[col][col]
        for row in range(col + 1, n):
            factor = A[row][col] / inv
            if factor != 0.0:
                for k in range(col, n):
                    A[row][k] -= factor * A[col][k]
                x[row] -= factor * x[col]
    for col in range(n - 1, -1, -1):
        s = x[col]
        for k in range(col + 1, n):
            s -= A[col][k] * x[k]
        x[col] = s / A[col][col]
    return x


def linearly_implicit_update(
    model: pin.Model,
    data: pin.Data,
    contact: GroundContact,
    state: StepState,
    levers: list[tuple[float, float]],
    tau: np.ndarray,
    torque_velocity_jacobian: np.ndarray | None,
    dt: float,
) -> None:
    """Linearised backward Euler in the stiff terms; sets ``state.a`` and the torques applied.

    With A_v = dQ/dv and A_q = dQ/dq of the pressing contact points (normal
    spring-damper K_n, D_n; a sticking point's tangential spring-damper, K_t dt + D_t on
    its velocity; a slipping point's friction, mu times its normal force) and A_v of the
    controller's velocity feedback G = d tau / d v, the step solves

    .. math:: (M - dt A_v - dt^2 A_q) \\Delta v = dt (Q_k - h_k + dt A_q v_k),

    i.e. the forces are those at the end of the step, to first order. The contact forces
    and torques so applied replace the explicit ones in ``state.forces`` and
    ``state.tau``. Points whose normal force would pull, or a sticking point beyond the
    friction bound, change mode and the step is solved again (at most four times).
    """
    q, v = state.q, state.v
    p = contact.params
    K_n, D_n = p.normal_stiffness, p.normal_damping
    c_t = p.tangential_stiffness * dt + p.tangential_damping
    mu = p.friction_coefficient
    f, modes = state.forces, state.modes
    M = pin.crba(model, data, q).tolist()
    h = pin.nonLinearEffects(model, data, q, v).tolist()
    G = None if torque_velocity_jacobian is None else torque_velocity_jacobian.tolist()
    vs = v.tolist()
    f0 = list(f)
    active = [f0[2 * i + 1] > 0.0 for i in range(2)]
    slip = [modes[i] == ContactMode.SLIP for i in range(2)]
    rows = [
        ([1.0, 0.0, r_z, 0.0, 0.0, 0.0], [0.0, 1.0, -r_x, 0.0, 0.0, 0.0]) for r_x, r_z in levers
    ]
    Jv = [(vs[0] + r_z * vs[2], vs[1] - r_x * vs[2]) for r_x, r_z in levers]
    dv = [0.0] * 6
    for _ in range(4):
        A = [[0.0] * 6 for _ in range(6)]
        b = [0.0, 0.0, 0.0, float(tau[0]), float(tau[1]), float(tau[2])]
        if G is not None:
            for r in range(3):
                for c in range(6):
                    A[3 + r][c] += G[r][c]
        for i in range(2):
            if not active[i]:
                continue
            Jx, Jz = rows[i]
            fx0, fz0 = f0[2 * i], f0[2 * i + 1]
            # Normal: f_z(q_k+1, v_k+1) = f_z - K_n dt Jz v_k - (K_n dt + D_n) Jz dv.
            k_z = -(K_n * dt + D_n)
            cz = -K_n * dt * Jv[i][1]
            for r in range(6):
                b[r] += (fz0 + cz) * Jz[r]
                for c in range(6):
                    A[r][c] += Jz[r] * (k_z * Jz[c])
            if slip[i]:
                sign = 1.0 if fx0 > 0.0 else -1.0
                for r in range(6):
                    b[r] += sign * mu * (fz0 + cz) * Jx[r]
                    for c in range(6):
                        A[r][c] += sign * mu * (Jx[r] * (k_z * Jz[c]))
            else:
                for r in range(6):
                    b[r] += fx0 * Jx[r]
                    for c in range(6):
                        A[r][c] -= c_t * (Jx[r] * Jx[c])
        # (M - dt A) dv = dt (b - h), A = dQ/d(dv): the velocity and, through
        # q_k+1 = q_k + dt v_k+1, the position dependence of Q.
        system = [[M[r][c] - dt * A[r][c] for c in range(6)] for r in range(6)]
        dv = solve_linear(system, [dt * (b[r] - h[r]) for r in range(6)])
        changed = False
        for i in range(2):
            if not active[i]:
                f[2 * i] = f[2 * i + 1] = 0.0
                continue
            Jx, Jz = rows[i]
            jz_dv = dv[1] - levers[i][0] * dv[2]
            fz = f0[2 * i + 1] - K_n * dt * Jv[i][1] - (K_n * dt + D_n) * jz_dv
            if fz < 0.0:
                active[i] = False
                changed = True
                continue
            if slip[i]:
                fx = (1.0 if f0[2 * i] > 0.0 else -1.0) * mu * fz
            else:
                fx = f0[2 * i] - c_t * (dv[0] + levers[i][1] * dv[2])
                if abs(fx) > mu * fz:
                    slip[i] = True
                    f0[2 * i] = fx
                    changed = True
                    continue
            f[2 * i], f[2 * i + 1] = fx, fz
        if not changed:
            break
    g = state.ground
    for i in range(2):
        modes[i] = 0 if not active[i] else (2 if slip[i] else 1)
        if active[i]:
            # The ground follows the pressing point to its end-of-step height, and a
            # sticking point's ground surface moves with it.
            r_x, r_z = levers[i]
            g[2 * i + 1] += dt * ((vs[1] + dv[1]) - r_x * (vs[2] + dv[2]))
            if not slip[i]:
                g[2 * i] += dt * (dv[0] + r_z * dv[2])
    state.a = np.array([x / dt for x in dv])
    applied = list(map(float, tau))
    if G is not None:
        for r in range(3):
            s = applied[r]
            for c in range(6):
                s += G[r][c] * dv[c]
            applied[r] = s
    state.tau = np.array(applied)


def midpoint_update(
    model: pin.Model,
    data: pin.Data,
    contact: GroundContact,
    state: StepState,
    points: list[tuple[float, float]],
    tau: np.ndarray,
    h: float,
) -> list[tuple[float, float]]:
    """The midpoint step over h: forces and acceleration at mid-step; returns the levers.

    With a the acceleration of the previous step,

    .. math::
        q_{1/2} = q_k + \\tfrac{h}{2} v_k, \\quad
        v^*_{1/2} = v_k + \\tfrac{h}{2} a, \\quad
        a_k = \\mathrm{ABA}(q_{1/2}, v^*_{1/2}, \\tau + \\textstyle\\sum_i J_i^T f_i), \\quad
        v_{k+1} = v_k + h a_k, \\quad q_{k+1} = q_{1/2} + \\tfrac{h}{2} v_{k+1},

    with the contact forces f_i from the ground law at mid-step
    (:meth:`~hopperpin.contact.GroundContact.evaluate_midpoint`). The mid-step velocity
    v* is extrapolated with the previous step's acceleration, so that one ABA per step
    suffices: the scheme is second order for a smooth motion (drift-kick-drift
    leapfrog, with the velocity-dependent forces at a second-order estimate of the
    mid-step velocity). Events inside the step are located by the run loop
    (:mod:`hopperpin.reference`).
    """
    q0, v0 = state.q, state.v
    half = 0.5 * h
    q_mid = q0 + half * v0
    v_mid = v0 + half * state.a
    levers = contact_levers(points, float(q_mid[2]))
    z = float(q_mid[1])
    xd, zd, betad = float(v_mid[0]), float(v_mid[1]), float(v_mid[2])
    f, g, modes = state.forces, state.ground, state.modes
    z_g = (g[1], g[3])
    for i, (r_x, r_z) in enumerate(levers):
        f[2 * i], f[2 * i + 1], g[2 * i], modes[i] = contact.evaluate_midpoint(
            z + r_z, xd + betad * r_z, zd - betad * r_x, g[2 * i], g[2 * i + 1], h
        )
    Q = generalized_force(f, levers, tau)
    state.a = pin.aba(model, data, q_mid, v_mid, Q, _WORLD)
    state.tau = tau
    v1 = v0 + h * state.a
    q1 = q_mid + half * v1
    state.q, state.v = q1, v1
    z1 = float(q1[1])
    for i, (_, r_z) in enumerate(contact_levers(points, float(q1[2]))):
        g[2 * i + 1] = contact.surface_after(z_g[i], z1 + r_z, h)
    bookkeep(state, v0, h, levers)
    return levers


def step(
    integrator: str,
    model: pin.Model,
    data: pin.Data,
    contact: GroundContact,
    state: StepState,
    points: list[tuple[float, float]],
    tau: np.ndarray,
    torque_velocity_jacobian: np.ndarray | None,
    h: float,
) -> None:
    """One step of length h of the named scheme (one of ``hopperpin.params.INTEGRATORS``),
    in place on ``state``, with the torques tau held."""
    if integrator == "midpoint":
        midpoint_update(model, data, contact, state, points, tau, h)
        return
    levers = contact_levers(points, float(state.q[2]))
    apply_ground_law(contact, state, levers, h)
    if integrator == "linearly_implicit_euler":
        linearly_implicit_update(
            model, data, contact, state, levers, tau, torque_velocity_jacobian, h
        )
    else:
        semi_implicit_acceleration(model, data, state, levers, tau)
    advance(state, h, levers)
