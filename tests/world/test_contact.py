"""The ground contact law of eqs. (1)-(5) against closed forms.

References, none of them the implementation: the static balance f = -K_n z_g
of eq. (1) at rest; the relaxation of eqs. (2) and (5) with no foot force,
z_g(t) = z_g(0) exp(-t K_n/D_n) and x_g(t) = x_g(0) exp(-t K_t/D_t), whose time
constants D_n/K_n = 3.6 ms and D_t/K_t = 1 ms are the paper's numbers; the
Coulomb bound mu f_n of eq. (3) and the stick force of eq. (4); and the
closed-form damped oscillator of a point mass landing on the spring-damper of
eq. (1), whose contact ends where -K_n z - D_n zdot reaches 0.

The paper's ground (Section IV): K_n = 5e4 N/m, D_n = 180 N s/m,
K_t = 1e5 N/m, D_t = 100 N s/m; mu = 0.8 (params.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from hopperpin.exceptions import ParameterError
from hopperpin.params import GroundParams
from hopperpin.world.contact import ContactMode, ContactPoint, GroundContact, static_penetration

GROUND = GroundParams()
K_n, D_n = GROUND.normal_stiffness, GROUND.normal_damping
K_t, D_t = GROUND.tangential_stiffness, GROUND.tangential_damping
MU = GROUND.friction_coefficient
DT = 1.0e-4

#: Closed forms evaluated in double precision against the same arithmetic done
#: in another order: a few ulp of O(1..1e3) numbers.
RTOL_EXACT = 1e-12

FREE, STICK, SLIP = int(ContactMode.FREE), int(ContactMode.STICK), int(ContactMode.SLIP)


@pytest.fixture
def law() -> GroundContact:
    return GroundContact(GROUND, DT)


def test_paper_parameters() -> None:
    assert (K_n, D_n, K_t, D_t) == (5.0e4, 180.0, 1.0e5, 100.0)
    assert MU == 0.8


# ---------------------------------------------------------------- normal, eqs. (1)-(2)
def test_free_point_feels_nothing_and_leaves_flat_ground_flat(law: GroundContact) -> None:
    f_x, f_z, x_g, z_g, mode = law.evaluate(0.01, 0.3, -1.0, 0.0, 0.0)
    assert (f_x, f_z, x_g, z_g, mode) == (0.0, 0.0, 0.0, 0.0, FREE)


@pytest.mark.parametrize("load", [1.0, 53.5, 106.929, 1000.0])
def test_static_penetration_under_known_load(law: GroundContact, load: float) -> None:
    """At rest under load W the ground sits at z_g = -W/K_n (eq. (1) with zdot = 0)."""
    z = static_penetration(load, GROUND)
    assert z == pytest.approx(-load / K_n, rel=RTOL_EXACT)
    # A point resting there, with the ground already there, feels exactly W.
    f_x, f_z, x_g, z_g, mode = law.evaluate(z, 0.0, 0.0, 0.0, z)
    assert f_z == pytest.approx(load, rel=RTOL_EXACT)
    assert z_g == z
    assert (f_x, x_g, mode) == (0.0, 0.0, STICK)


def _drop_point_mass(mass: float, v0: float, duration: float, dt: float):
    """A point mass under gravity on the law (semi-implicit Euler, like the simulator)."""
    gc = GroundContact(GROUND, dt)
    g = 9.81
    z, zd, z_g = 0.0, -v0, 0.0
    n = round(duration / dt)
    zs, fs, zds, zgs = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        _, f_z, _, z_g, _ = gc.evaluate(z, 0.0, zd, 0.0, z_g)
        zd += dt * (f_z / mass - g)
        z += dt * zd
        zs[k], fs[k], zds[k], zgs[k] = z, f_z, zd, z_g
    return zs, fs, zds, zgs


def test_point_mass_settles_at_static_penetration() -> None:
    """10 kg set down on the ground settles at z = -m g/K_n with f_z = m g.

    The contact is a damped oscillator with decay rate D_n/(2 m) = 9 /s, so
    after 2 s the 2 mm initial offset has shrunk by e^-18 to 3e-11 m: the
    tolerance 1e-9 m (and 1e-9 relative on the force, 5e-5 N) is that
    residual with a margin, far below the 2 mm being checked.
    """
    m = 10.0
    zs, fs, _, zgs = _drop_point_mass(m, 0.0, 2.0, DT)
    assert zs[-1] == pytest.approx(-m * 9.81 / K_n, abs=1e-9)
    assert zgs[-1] == pytest.approx(-m * 9.81 / K_n, abs=1e-9)
    assert fs[-1] == pytest.approx(m * 9.81, rel=1e-6)
    assert fs.min() >= 0.0


def test_landing_matches_the_damped_oscillator() -> None:
    """A point mass landing at 1 m/s: the closed-form spring-damper, until f reaches 0.

    In contact, m zdd = -K_n z - D_n zd - m g with z(0) = 0, zd(0) = -v0 is an
    underdamped oscillator about -m g/K_n, solved in closed form here. The
    law ends the contact (f clamped to 0, eq. (1)'s max) where
    -K_n z - D_n zd = 0. Semi-implicit Euler is first order: at dt = 1e-5 the
    contact time (46 ms) must agree within 3 dt, and the peak compression and
    the rebound speed within 0.2 % (both errors are O(dt): 0.01 % and 0.02 %
    observed at dt = 1e-5, ten times that at 1e-4; a 1 % error in K_n moves
    the peak by 0.5 %, one in D_n the rebound by 0.4 %).
    """
    m, v0, g, dt = 10.0, 1.0, 9.81, 1.0e-5
    sigma = D_n / (2 * m)
    omega_d = math.sqrt(K_n / m - sigma**2)
    x0 = m * g / K_n  # offset of z = 0 from the equilibrium

    def z_exact(t: float) -> float:
        return -x0 + math.exp(-sigma * t) * (
            x0 * math.cos(omega_d * t) + (-v0 + sigma * x0) / omega_d * math.sin(omega_d * t)
        )

    def zd_exact(t: float, h: float = 1e-7) -> float:
        return (z_exact(t + h) - z_exact(t - h)) / (2 * h)

    def force(t: float) -> float:
        return -K_n * z_exact(t) - D_n * zd_exact(t)

    t_lo = brentq(force, 0.5 * math.pi / omega_d, 1.5 * math.pi / omega_d)
    zs, fs, zds, _ = _drop_point_mass(m, v0, 0.1, dt)
    k_lo = int(np.argmax((np.arange(zs.size) > 10) & (fs == 0.0)))  # first step with no force
    assert abs(k_lo * dt - t_lo) <= 3 * dt
    assert zs.min() == pytest.approx(min(z_exact(t) for t in np.linspace(0, t_lo, 5001)), rel=2e-3)
    assert zds[k_lo] == pytest.approx(zd_exact(t_lo), rel=2e-3)


def test_lifting_foot_feels_no_pull_and_ground_relaxes(law: GroundContact) -> None:
    """A foot pressed 1 mm in, then lifted at 1 m/s: eq. (1) gives max(0, 50 - 180) = 0.

    Then the foot is gone and eq. (2) with f = 0 relaxes the ground as
    exp(-t K_n/D_n): after D_n/K_n = 3.6 ms it is at 1/e of its depth,
    whatever the step.
    """
    z0 = -1.0e-3
    _, f_z, _, z_g, mode = law.evaluate(z0, 0.0, 1.0, 0.0, z0)
    assert f_z == 0.0  # not the -130 N of the unclamped law
    assert mode == FREE
    tau_n = D_n / K_n
    assert tau_n == pytest.approx(3.6e-3, rel=RTOL_EXACT)
    for dt in (1.0e-4, 1.2e-5, 3.6e-4):
        gc = GroundContact(GROUND, dt)
        z_g, z_H = z0, z0
        n = round(tau_n / dt)
        assert n * dt == pytest.approx(tau_n, rel=1e-9)
        for _ in range(n):
            z_H += dt * 1.0  # the foot keeps rising at 1 m/s, clear of the ground
            f_x, f_z, _, z_g, mode = gc.evaluate(z_H, 0.0, 1.0, 0.0, z_g)
            assert (f_x, f_z, mode) == (0.0, 0.0, FREE)
        assert z_g == pytest.approx(z0 / math.e, rel=1e-9)


def test_ground_moves_with_a_pressing_foot_as_eq2_says(law: GroundContact) -> None:
    """In contact z_g = z_H, and eq. (2) with eq. (1)'s force gives zdot_g = zdot_H."""
    z_prev, zd = -1.0e-3, -0.2
    z_H = z_prev + DT * zd
    _, f_z, _, z_g, mode = law.evaluate(z_H, 0.0, zd, 0.0, z_prev)
    assert z_g == z_H
    assert f_z == pytest.approx(-K_n * z_H - D_n * zd, rel=RTOL_EXACT)
    assert -(K_n * z_g + f_z) / D_n == pytest.approx(zd, rel=RTOL_EXACT)
    assert mode == STICK


@settings(max_examples=400, deadline=None)
@given(
    z_H=st.floats(-0.01, 0.01),
    xd_H=st.floats(-5.0, 5.0),
    zd_H=st.floats(-5.0, 5.0),
    x_g=st.floats(-0.005, 0.005),
    z_g=st.floats(-0.01, 0.0),
)
def test_forces_unilateral_and_inside_the_friction_cone(
    z_H: float, xd_H: float, zd_H: float, x_g: float, z_g: float
) -> None:
    """Whatever the state: f_z >= 0, |f_x| <= mu f_z, and the ground never above z = 0."""
    f_x, f_z, x_new, z_new, mode = GroundContact(GROUND, DT).evaluate(z_H, xd_H, zd_H, x_g, z_g)
    assert f_z >= 0.0
    assert abs(f_x) <= MU * f_z * (1 + 1e-15)
    assert z_new <= 0.0
    assert (mode == FREE) == (f_z == 0.0)
    assert math.isfinite(x_new)


# ---------------------------------------------------------------- tangential, eqs. (3)-(5)
#: A point 2 mm deep at rest: f_z = K_n 2e-3 = 100 N, friction bound mu f_z = 80 N.
Z_PRESSED = -2.0e-3
F_N = 100.0


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_stick_to_slip_threshold_at_mu_fn(law: GroundContact, sign: float) -> None:
    bound = MU * F_N
    # Ground already sheared so that f_stick = -K_t x_g is 1 % inside / outside the bound.
    inside = law.point(Z_PRESSED, 0.0, 0.0, -sign * 0.99 * bound / K_t, Z_PRESSED)
    outside = law.point(Z_PRESSED, 0.0, 0.0, -sign * 1.01 * bound / K_t, Z_PRESSED)
    assert inside.force_z == pytest.approx(F_N, rel=RTOL_EXACT)
    assert inside.mode is ContactMode.STICK
    assert inside.force_x == pytest.approx(sign * 0.99 * bound, rel=RTOL_EXACT)
    assert outside.mode is ContactMode.SLIP
    assert outside.force_x == pytest.approx(sign * bound, rel=RTOL_EXACT)


@pytest.mark.parametrize("speed", [1.0, -1.0, 3.0, -3.0])
def test_slip_force_is_mu_fn_against_the_sliding(speed: float) -> None:
    """A foot sliding at constant speed on pressed ground: f_x = -sign(speed) mu f_n.

    At |speed| >= 1 m/s the ground's damper alone, D_t |speed| >= 100 N, exceeds
    the 80 N bound, so the point slips from the first step. The sheared ground
    (eq. (5) with the friction force held) settles at x_g = -f_x/K_t with time
    constant D_t/K_t = 1 ms: after 1 ms it has covered 1 - 1/e of the way.
    """
    dt = 1.0e-5
    gc = GroundContact(GROUND, dt)
    x_g = 0.0
    tau_t = D_t / K_t
    assert tau_t == pytest.approx(1.0e-3, rel=RTOL_EXACT)
    f_expected = -math.copysign(MU * F_N, speed)
    x_rest = -f_expected / K_t
    for k in range(1, round(5 * tau_t / dt) + 1):
        p = gc.point(Z_PRESSED, speed, 0.0, x_g, Z_PRESSED)
        x_g = p.ground_x
        assert p.mode is ContactMode.SLIP
        assert p.force_x == pytest.approx(f_expected, rel=RTOL_EXACT)
        if k == round(tau_t / dt):
            assert x_g == pytest.approx(x_rest * (1 - 1 / math.e), rel=1e-9)
    assert x_g == pytest.approx(x_rest * (1 - math.exp(-5)), rel=1e-9)


@pytest.mark.parametrize("speed", [0.5, -0.5])
def test_slow_slide_sticks_until_the_shear_reaches_mu_fn(speed: float) -> None:
    """At 0.5 m/s the ground first shears with the foot (stick), then slips.

    Sticking, x_g = speed t and f_stick = -K_t speed t - D_t speed (eq. (4));
    the slip starts when |f_stick| passes mu f_n = 80 N, at
    t = (mu f_n - D_t |speed|)/(K_t |speed|) = 0.6 ms: within a step of it at
    dt = 1e-6.
    """
    dt = 1.0e-6
    gc = GroundContact(GROUND, dt)
    x_g, t_slip = 0.0, None
    for k in range(1, 2000):
        p = gc.point(Z_PRESSED, speed, 0.0, x_g, Z_PRESSED)
        x_g = p.ground_x
        if p.mode is ContactMode.SLIP:
            t_slip = k * dt
            assert p.force_x == pytest.approx(-math.copysign(MU * F_N, speed), rel=RTOL_EXACT)
            break
        assert p.mode is ContactMode.STICK
        assert abs(p.force_x) <= MU * F_N
    expected = (MU * F_N - D_t * abs(speed)) / (K_t * abs(speed))
    assert expected == pytest.approx(6.0e-4, rel=RTOL_EXACT)
    assert t_slip is not None
    assert abs(t_slip - expected) <= dt


def test_tangential_ground_relaxes_with_time_constant_dt_over_kt() -> None:
    """Sheared ground left alone (foot gone): x_g(t) = x_g(0) exp(-t K_t/D_t), any dt."""
    x0 = 4.0e-4
    for dt in (1.0e-4, 1.0e-5, 2.5e-4):
        gc = GroundContact(GROUND, dt)
        x_g = x0
        for _ in range(round(1.0e-3 / dt)):
            f_x, f_z, x_g, _, mode = gc.evaluate(0.01, 0.7, 0.0, x_g, 0.0)
            assert (f_x, f_z, mode) == (0.0, 0.0, FREE)
        assert x_g == pytest.approx(x0 / math.e, rel=1e-9)


@pytest.mark.parametrize("xd_H", [0.0, 0.01, -0.02])
def test_stick_force_is_eq4_and_ground_follows_the_foot(law: GroundContact, xd_H: float) -> None:
    """In stick f_x = -K_t x_g - D_t xdot (eq. (4)), x_g moves with the foot, and eq. (5) holds."""
    x_prev = 1.0e-4
    p = law.point(Z_PRESSED, xd_H, 0.0, x_prev, Z_PRESSED)
    assert p.mode is ContactMode.STICK
    assert p.ground_x == pytest.approx(x_prev + DT * xd_H, rel=RTOL_EXACT, abs=1e-18)
    assert p.force_x == pytest.approx(-K_t * p.ground_x - D_t * xd_H, rel=RTOL_EXACT)
    # Eq. (5): xdot_g = -(K_t x_g + f_cx)/D_t equals the foot's xdot in stick.
    assert -(K_t * p.ground_x + p.force_x) / D_t == pytest.approx(xd_H, abs=1e-12)


def test_contact_point_and_stored_energy(law: GroundContact) -> None:
    p = law.point(Z_PRESSED, 0.0, 0.0, 1.0e-4, Z_PRESSED)
    assert isinstance(p, ContactPoint)
    assert p.mode is ContactMode.STICK
    ground = np.array([[1.0e-4, -2.0e-3], [0.0, -1.0e-3]])
    expected = 0.5 * K_t * 1.0e-8 + 0.5 * K_n * (4.0e-6 + 1.0e-6)
    assert law.stored_energy(ground) == pytest.approx(expected, rel=RTOL_EXACT)


def test_a_ground_without_tangential_stiffness_is_refused() -> None:
    """K_t = 0 once reached the slip branch's division (a ZeroDivisionError in the
    reference, an overflow in the compiled engine); it is refused with the field named."""
    with pytest.raises(ParameterError, match=r"tangential_stiffness = 0.0: must be > 0"):
        GroundParams(tangential_stiffness=0.0)
