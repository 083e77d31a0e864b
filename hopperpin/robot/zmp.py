"""Zero Moment Point: from the contact forces and from the point-mass model.

Two independent estimates, both as world x on the ground plane z = 0 and NaN
where the foot bears no load:

* the centre of pressure of the contact forces at H1 and H2: the point of the
  sole (the segment from H1 to H2, unit vector e, upward normal n) about which
  their moment vanishes. With w_i = f_i . n the load each point puts on the sole,

  .. math:: c = H_1 + \\frac{w_2}{w_1 + w_2} (H_2 - H_1),

  which lies between the points whenever both press on the sole (always, for
  ``|beta|`` small and forces inside the friction cone); its world x is returned;

* the ZMP of the point-mass model with all the mass at the hip, eq. (22),

  .. math:: p_{ZMP} = x_c - \\frac{\\ddot x_c z_c}{\\ddot z_c + g}.
"""

from __future__ import annotations

import math

import numpy as np

from hopperpin import seam

#: The total load on the sole [N] below which the foot counts as unloaded, with no centre
#: of pressure (declared in :mod:`hopperpin.seam`).
MIN_NORMAL_FORCE = seam.MIN_NORMAL_FORCE


def center_of_pressure(
    points: np.ndarray, forces: np.ndarray, min_normal_force: float = MIN_NORMAL_FORCE
) -> np.ndarray:
    """Centre of pressure of the foot-point forces on the sole.

    Args:
        points: World (x, z) of [heel, toe], shape (N, 2, 2) [m].
        forces: World (f_x, f_z) on the foot at [heel, toe], shape (N, 2, 2) [N].
        min_normal_force: Below this total load on the sole the foot is unloaded [N].

    Returns:
        World x of the centre of pressure, NaN where unloaded, shape (N,) [m].
    """
    points = np.asarray(points, dtype=float)
    forces = np.asarray(forces, dtype=float)
    sole = points[..., 1, :] - points[..., 0, :]
    length = np.linalg.norm(sole, axis=-1)
    e = sole / length[..., None]
    n = np.stack([-e[..., 1], e[..., 0]], axis=-1)
    w = np.einsum("...ij,...j->...i", forces, n)
    total = w.sum(axis=-1)
    out = np.full(total.shape, np.nan)
    loaded = total > min_normal_force
    share = w[loaded][..., 1] / total[loaded]
    heel_x = points[loaded][..., 0, 0]
    toe_x = points[loaded][..., 1, 0]
    # Interpolated from the nearer end, so that a foot bearing on one point alone has its
    # centre of pressure exactly at that point (heel + 1 * (toe - heel) can miss the toe
    # by a rounding error, and put it outside the sole).
    out[loaded] = np.where(
        share <= 0.5, heel_x + share * (toe_x - heel_x), toe_x - (1.0 - share) * (toe_x - heel_x)
    )
    return out


def point_mass_zmp(
    position: np.ndarray, acceleration: np.ndarray, gravity: float, mask: np.ndarray | None = None
) -> np.ndarray:
    """ZMP of a point mass, eq. (22).

    Args:
        position: World (x_c, z_c) of the point mass, shape (N, 2) [m].
        acceleration: Its acceleration, shape (N, 2) [m/s^2].
        gravity: g [m/s^2].
        mask: Samples where the ZMP is defined (stance); NaN elsewhere.

    Returns:
        World x of the ZMP on z = 0, shape (N,) [m].
    """
    x_c, z_c = np.asarray(position, dtype=float).T
    xdd_c, zdd_c = np.asarray(acceleration, dtype=float).T
    with np.errstate(divide="ignore", invalid="ignore"):
        p = x_c - xdd_c * z_c / (zdd_c + gravity)
    if mask is not None:
        p = np.where(mask, p, np.nan)
    return p


def point_mass_carries(
    hip_acceleration: np.ndarray, load_fraction: float = 0.1, gravity: float = 9.81
) -> np.ndarray:
    """Samples where the point mass of eq. (22) carries at least ``load_fraction`` of its
    weight: zddot_c + g >= load_fraction g. Eq. (22) divides by zddot_c + g, so it is
    ill-conditioned (0/0 in free fall) below that.

    Args:
        hip_acceleration: (xddot, zddot) of the point mass, shape (N, 2) [m/s^2].

    Returns:
        Shape (N,) of bool.
    """
    return np.asarray(hip_acceleration)[:, 1] + gravity >= load_fraction * gravity


def center_of_pressure_at(
    heel: tuple[float, float], toe: tuple[float, float], forces: list[float]
) -> float:
    """:func:`center_of_pressure` at one instant, in plain floats (as the compiled engine).

    Args:
        heel, toe: World (x, z) of H1 and H2 [m].
        forces: ``[f_x heel, f_z heel, f_x toe, f_z toe]`` on the foot [N].

    Returns:
        World x of the centre of pressure [m], NaN if the sole is unloaded.
    """
    sx, sz = toe[0] - heel[0], toe[1] - heel[1]
    length = math.sqrt(sx * sx + sz * sz)
    ex, ez = sx / length, sz / length
    w1 = forces[0] * -ez + forces[1] * ex
    w2 = forces[2] * -ez + forces[3] * ex
    total = w1 + w2
    if not total > MIN_NORMAL_FORCE:
        return math.nan
    share = w2 / total
    if share <= 0.5:
        return heel[0] + share * (toe[0] - heel[0])
    return toe[0] - (1.0 - share) * (toe[0] - heel[0])


def point_mass_zmp_at(x_c: float, z_c: float, xdd_c: float, zdd_c: float, gravity: float) -> float:
    """Eq. (22) at one instant, in plain floats: ``x_c - xdd_c z_c / (zdd_c + g)``
    (NaN, not an error, where zdd_c + g = 0)."""
    denominator = zdd_c + gravity
    if denominator == 0.0:
        return math.nan
    return x_c - xdd_c * z_c / denominator
