"""The pieces of the linearly implicit step.

The scheme is :func:`hopperpin.engine.integrators.linearly_implicit_update`; here are the
pressing points it carries through its iterations (their frames, Jacobian rows and
branches), the ground law's linearisation assembled into the step's linear system, the
end-of-step forces and the branch each point ends on, and the Gaussian elimination that
solves the system. The compiled twin is ``src/engine/implicit.hpp``: the same operations
in the same order, so the products are written out as sums (numpy's matrix products may
sum in another order) and the system is solved here, not by LAPACK.
"""

from __future__ import annotations

from dataclasses import dataclass

from hopperpin.world.contact import ContactMode, ForceLinearisation


@dataclass
class ImplicitPoint:
    """A foot point in the linearly implicit step.

    Attributes:
        frame: (t_x, t_z, n_x, n_z), the ground's tangent and normal the law acted along.
        J_t, J_n: The rows of the point's Jacobian along them (eq. (18)).
        v_n: The point's normal velocity at the step's start.
        f_t, f_n: The law's explicit forces along the frame; f_t becomes the trial force of
            a point that leaves the friction cone.
        active: Pressing; False once its end-of-step normal force would pull.
        slip: On the Coulomb bound.
        solved: (f_t, f_n) at the step's end, as last solved.
    """

    frame: tuple[float, float, float, float]
    J_t: list[float]
    J_n: list[float]
    v_n: float
    f_t: float
    f_n: float
    active: bool
    slip: bool
    solved: tuple[float, float] = (0.0, 0.0)

    @property
    def mode(self) -> int:
        """The point's ContactMode value."""
        if not self.active:
            return int(ContactMode.FREE)
        return int(ContactMode.SLIP if self.slip else ContactMode.STICK)


def implicit_points(
    forces: list[float],
    normals: list[float],
    modes: list[int],
    v: list[float],
    levers: list[tuple[float, float]],
) -> list[ImplicitPoint]:
    """Each point's frame, Jacobian rows, velocity and explicit forces in its frame: the
    world ``forces`` (``[f_x, f_z]`` per point) rotated back to t = (n_z, -n_x) and n."""
    points = []
    for i, (r_x, r_z) in enumerate(levers):
        n_x, n_z = normals[2 * i], normals[2 * i + 1]
        t_x, t_z = n_z, -n_x
        Jx = [1.0, 0.0, r_z, 0.0, 0.0, 0.0]
        Jz = [0.0, 1.0, -r_x, 0.0, 0.0, 0.0]
        px, pz = v[0] + r_z * v[2], v[1] - r_x * v[2]
        fx, fz = forces[2 * i], forces[2 * i + 1]
        f_n = fx * n_x + fz * n_z
        points.append(
            ImplicitPoint(
                frame=(t_x, t_z, n_x, n_z),
                J_t=[t_x * a + t_z * b for a, b in zip(Jx, Jz, strict=True)],
                J_n=[n_x * a + n_z * b for a, b in zip(Jx, Jz, strict=True)],
                v_n=n_x * px + n_z * pz,
                f_t=fx * t_x + fz * t_z,
                f_n=f_n,
                active=f_n > 0.0,
                slip=modes[i] == ContactMode.SLIP,
            )
        )
    return points


def add_contact_terms(
    A: list[list[float]],
    b: list[float],
    point: ImplicitPoint,
    lin: ForceLinearisation,
    dt: float,
) -> None:
    """A pressing point's forces at the step's end, to first order in dv, into the system
    (A = dQ/d(dv), b = Q at dv = 0), by the law's linearisation on the point's branch:
    ``f_n = f_n,k + df_n/dz_H dt v_n,k + (df_n/dz_H dt + df_n/dzd_H) J_n dv``, and either
    ``f_t = f_t,k + df_t/dxd_H J_t dv`` (stick) or ``f_t = df_t/df_n f_n`` (slip)."""
    J_t, J_n = point.J_t, point.J_n
    k_n = lin.normal_position * dt + lin.normal_velocity
    f_n = point.f_n + lin.normal_position * dt * point.v_n
    for r in range(6):
        b[r] += f_n * J_n[r]
        for c in range(6):
            A[r][c] += J_n[r] * (k_n * J_n[c])
    if point.slip:
        ratio = lin.tangential_per_normal
        for r in range(6):
            b[r] += ratio * f_n * J_t[r]
            for c in range(6):
                A[r][c] += ratio * (J_t[r] * (k_n * J_n[c]))
    else:
        k_t = lin.tangential_velocity
        for r in range(6):
            b[r] += point.f_t * J_t[r]
            for c in range(6):
                A[r][c] += k_t * (J_t[r] * J_t[c])


def end_forces(
    point: ImplicitPoint,
    lin: ForceLinearisation,
    lever: tuple[float, float],
    dv: list[float],
    dt: float,
    mu: float,
) -> bool:
    """The point's end-of-step forces from the solved dv (``point.solved``); True, and
    the point's branch changed, if they leave it: a normal force that would pull lifts the
    point, a sticking force beyond the friction bound mu f_n makes it slip."""
    r_x, r_z = lever
    t_x, t_z, n_x, n_z = point.frame
    px, pz = dv[0] + r_z * dv[2], dv[1] - r_x * dv[2]
    k_n = lin.normal_position * dt + lin.normal_velocity
    f_n = (point.f_n + lin.normal_position * dt * point.v_n) + k_n * (n_x * px + n_z * pz)
    if f_n < 0.0:
        point.active = False
        return True
    if point.slip:
        f_t = lin.tangential_per_normal * f_n
    else:
        f_t = point.f_t + lin.tangential_velocity * (t_x * px + t_z * pz)
        if abs(f_t) > mu * f_n:
            point.slip = True
            point.f_t = f_t
            return True
    point.solved = (f_t, f_n)
    return False


def implicit_end_state(
    points: list[ImplicitPoint],
    levers: list[tuple[float, float]],
    v: list[float],
    dv: list[float],
    dt: float,
    forces: list[float],
    ground: list[float],
    modes: list[int],
) -> None:
    """The solved step's forces (world) and modes into ``forces`` and ``modes``, and the
    ground into ``ground``: it follows a pressing point to its end-of-step position along
    the normal, and a sticking point's surface moves with it."""
    for i, point in enumerate(points):
        t_x, t_z, n_x, n_z = point.frame
        f_t, f_n = point.solved if point.active else (0.0, 0.0)
        forces[2 * i] = f_t * t_x + f_n * n_x
        forces[2 * i + 1] = f_t * t_z + f_n * n_z
        modes[i] = point.mode
        if point.active:
            r_x, r_z = levers[i]
            ex = (v[0] + dv[0]) + r_z * (v[2] + dv[2])
            ez = (v[1] + dv[1]) - r_x * (v[2] + dv[2])
            ground[2 * i + 1] += dt * (n_x * ex + n_z * ez)
            if not point.slip:
                px, pz = dv[0] + r_z * dv[2], dv[1] - r_x * dv[2]
                ground[2 * i] += dt * (t_x * px + t_z * pz)


def solve_linear(A: list[list[float]], b: list[float]) -> list[float]:
    """x with A x = b, by Gaussian elimination with partial pivoting (A is modified).

    The row of the largest ``|pivot|`` is taken (the first of equals); the compiled engine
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
