"""The two ZMP estimates of ``hopperpin.robot.zmp``, against closed forms and the moment balance."""

from __future__ import annotations

import numpy as np
import pytest

from hopperpin.robot.zmp import center_of_pressure, point_mass_zmp

G = 9.81


def _foot(rng: np.random.Generator, n: int, max_tilt: float = 0.3) -> np.ndarray:
    """n random soles: heel and toe (x, z) world points, 0.2 m apart, tilted by up to max_tilt."""
    centre = rng.uniform(-1.0, 1.0, size=(n, 2))
    beta = rng.uniform(-max_tilt, max_tilt, size=n)
    half = 0.1 * np.stack([np.cos(beta), -np.sin(beta)], axis=-1)
    return np.stack([centre - half, centre + half], axis=1)


def test_cop_of_vertical_forces_on_a_flat_foot_is_their_weighted_mean() -> None:
    points = np.array([[[-0.1, 0.0], [0.1, 0.0]]] * 3)
    forces = np.array(
        [
            [[0.0, 30.0], [0.0, 10.0]],
            [[2.0, 5.0], [-1.0, 15.0]],
            [[0.0, 0.0], [0.0, 7.0]],
        ]
    )
    fz = forces[..., 1]
    expected = (fz[:, 0] * -0.1 + fz[:, 1] * 0.1) / fz.sum(axis=1)
    np.testing.assert_allclose(center_of_pressure(points, forces), expected, rtol=0, atol=1e-15)


def test_cop_balances_the_moment_of_the_forces_about_it() -> None:
    """About the centre of pressure C on the sole, the forces at H1 and H2 have no moment:
    sum_i (H_i - C) x f_i = 0, the defining property, checked for tilted soles and forces
    inside a friction cone of 0.8."""
    rng = np.random.default_rng(7)
    points = _foot(rng, 500)
    fz = rng.uniform(0.0, 100.0, size=(500, 2))
    fx = rng.uniform(-0.8, 0.8, size=(500, 2)) * fz
    forces = np.stack([fx, fz], axis=-1)
    cop_x = center_of_pressure(points, forces)
    sole = points[:, 1] - points[:, 0]
    s = (cop_x - points[:, 0, 0]) / sole[:, 0]
    C = points[:, 0] + s[:, None] * sole
    arm = points - C[:, None, :]
    moment = arm[..., 0] * forces[..., 1] - arm[..., 1] * forces[..., 0]
    np.testing.assert_allclose(moment.sum(axis=1), 0.0, atol=1e-11)
    assert np.all((s >= 0.0) & (s <= 1.0))


@pytest.mark.parametrize("bearing", [0, 1])
def test_cop_of_a_foot_on_one_point_is_exactly_that_point(bearing: int) -> None:
    """Only the heel (or the toe) bears: the centre of pressure is that point to the last bit,
    so that it is never outside the sole by a rounding error."""
    rng = np.random.default_rng(11 + bearing)
    points = _foot(rng, 2000, max_tilt=0.01)
    forces = np.zeros((2000, 2, 2))
    forces[:, bearing, 1] = rng.uniform(1.0, 200.0, size=2000)
    forces[:, bearing, 0] = rng.uniform(-0.5, 0.5, size=2000) * forces[:, bearing, 1]
    cop = center_of_pressure(points, forces)
    np.testing.assert_array_equal(cop, points[:, bearing, 0])


def test_cop_is_nan_where_the_foot_is_unloaded() -> None:
    points = np.array([[[-0.1, 0.0], [0.1, 0.0]]] * 2)
    forces = np.zeros((2, 2, 2))
    forces[1, :, 1] = 1e-12
    assert np.all(np.isnan(center_of_pressure(points, forces)))


def test_point_mass_zmp_inverts_the_inverted_pendulum() -> None:
    """Eq. (22) against the point mass it describes: a mass at height z_c pushed from a ground
    point p accelerates along the line from p, xddot = (zddot + g) (x_c - p) / z_c. Eq. (22)
    must give p back, whatever the vertical acceleration."""
    rng = np.random.default_rng(3)
    p = rng.uniform(-0.1, 0.1, 200)
    x_c = rng.uniform(-0.3, 0.3, 200)
    z_c = rng.uniform(0.3, 0.7, 200)
    zdd = rng.uniform(-0.9 * G, 3.0 * G, 200)
    xdd = (zdd + G) * (x_c - p) / z_c
    out = point_mass_zmp(np.stack([x_c, z_c], 1), np.stack([xdd, zdd], 1), G)
    np.testing.assert_allclose(out, p, rtol=0, atol=1e-12)


def test_point_mass_zmp_of_a_mass_at_rest_is_below_it_and_nan_where_masked() -> None:
    position = np.array([[0.25, 0.5], [-0.1, 0.6]])
    out = point_mass_zmp(position, np.zeros((2, 2)), G, mask=np.array([True, False]))
    assert out[0] == 0.25
    assert np.isnan(out[1])
