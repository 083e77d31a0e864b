"""The simulator against independent references.

References: the closed-form static stance (Newton's and Euler's laws at rest,
eq. (1) at rest); a much finer step of the same simulation (convergence);
energy and linear-momentum balances computed from the logged state with
Pinocchio's energies and centroidal maps (not the simulator's Jacobian code);
scipy's DOP853 on ``pinocchio.aba`` for free flight; the ContactMode channel for
the events; and runs made to diverge or fall.

Scenarios, both on the paper's ground (K_n = 5e4, D_n = 180, K_t = 1e5, D_t = 100):

* drop-and-bounce: the joints held by the PD of eq. (21) (K_p = 600, the paper's
  K_d = 4), dropped flat from an ankle height of 0.1 m; it lands, bounces clear
  of the ground and lands again within 0.5 s (5 events);
* passive drop: held by K_p = 1000, K_d = 10, dropped from 0.07 m (2 cm above
  the ground) and left to settle.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from hopperpin import HopperModel
from hopperpin.control.passive import JointHold, ZeroTorque
from hopperpin.engine.results import SimResult
from hopperpin.engine.sim import Simulator, simulate
from hopperpin.params import GroundParams, SimParams

GROUND = GroundParams()
ANGLES = (math.pi / 6, -math.pi / 3, math.pi / 6)
Q_BOUNCE = np.array([0.0, 0.1, 0.0, *ANGLES])
Q_PASSIVE = np.array([0.0, 0.07, 0.0, *ANGLES])
BOUNCE_GAINS = {"kp": 600.0, "kd": 4.0}
PASSIVE_GAINS = {"kp": 1000.0, "kd": 10.0}
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


#: The integrators; the step's own tests (order, exact step identities) name theirs.
EULER, MIDPOINT = "semi_implicit_euler", "midpoint"


def bounce(
    hopper: HopperModel,
    dt: float,
    log_every: int = 1,
    duration: float = 0.5,
    integrator: str = EULER,
) -> SimResult:
    return simulate(
        hopper,
        JointHold(**BOUNCE_GAINS),
        Q_BOUNCE,
        sim=SimParams(dt=dt, duration=duration, log_every=log_every, integrator=integrator),
    )


def passive(
    hopper: HopperModel, dt: float, duration: float, log_every: int = 1, integrator: str = EULER
) -> SimResult:
    return simulate(
        hopper,
        JointHold(**PASSIVE_GAINS),
        Q_PASSIVE,
        sim=SimParams(dt=dt, duration=duration, log_every=log_every, integrator=integrator),
    )


@pytest.fixture(scope="module")
def bounce_runs(hopper: HopperModel) -> dict[float, SimResult]:
    """The drop-and-bounce at dt = 1e-4 and 5e-5, every step logged (semi-implicit Euler)."""
    return {dt: bounce(hopper, dt) for dt in (1.0e-4, 5.0e-5)}


@pytest.fixture(scope="module")
def passive_runs(hopper: HopperModel) -> dict[float, SimResult]:
    """The passive drop, 3 s, at dt = 1e-4 and 5e-5, every step logged (semi-implicit Euler)."""
    return {dt: passive(hopper, dt, 3.0) for dt in (1.0e-4, 5.0e-5)}


@pytest.fixture(scope="module")
def midpoint_runs(hopper: HopperModel) -> dict[str, dict[float, SimResult]]:
    """The same two runs with the midpoint scheme."""
    return {
        "bounce": {dt: bounce(hopper, dt, integrator=MIDPOINT) for dt in (1.0e-4, 5.0e-5)},
        "passive": {dt: passive(hopper, dt, 3.0, integrator=MIDPOINT) for dt in (1.0e-4, 5.0e-5)},
    }


# ---------------------------------------------------------------- static stance
#: Settling time of the passive drop. What is left after the landing is the
#: whole robot rocking on the ground springs: the slowest mode of the
#: linearised stance (benchmarks/convergence_study.py) is -0.43 +- 10.3j 1/s,
#: damping ratio 0.04, because the only dampers, D_n at the heel and the toe,
#: act on a lever of 0.1 m (2 D_n d^2 = 3.6 N m s) against ~3 kg m^2 of the
#: robot about its sole. Its envelope falls as exp(-0.43 t): over [2, 3] s the
#: sum of f_x still swings by 2.7e-2 m g and the heel/toe split by 9e-2 m g
#: (10 N); over [11, 12] s by 5.4e-4 m g and 1.8e-3 m g, and sum f_z by
#: 3.8e-5 m g. The K_d = 10 ankle damping is what makes the decay that fast
#: (K_d = 4: -0.23 /s); more is not stable at dt = 1e-4 (limit 1.6e-4 s at
#: K_d = 10).
SETTLE_TIME = 12.0
#: Tolerances, in units of m g (107 N): twice the rocking mode's envelope over
#: the last second, so they hold at any phase of it.
TOL_SUM_FZ, TOL_SUM_FX, TOL_SPLIT = 1e-4, 1e-3, 4e-3


@pytest.fixture(scope="module")
def settled(hopper: HopperModel) -> SimResult:
    return passive(hopper, 1.0e-4, SETTLE_TIME, log_every=100)


def test_passive_drop_settles_to_the_static_closed_form(
    hopper: HopperModel, settled: SimResult
) -> None:
    """At rest: sum f_z = m g, sum f_x = 0, moment balance about the CoM, z_g = -f/K_n.

    The split is the closed form of the two-support beam: the moments of the
    normal forces about the CoM's x balance,
    f_heel (x_com - x_heel) = f_toe (x_toe - x_com), with f_heel + f_toe = m g.
    (The tangential springs keep a squeeze, f_x heel = -f_x toe = 14 N, stored at
    the landing: a legitimate self-stress of two stuck points; only its sum must
    vanish. Its moment about the CoM is 14 N times the heel/toe height
    difference of 1.2e-5 m, 2e-4 N m: nothing against the 0.09 N m tolerance
    on the split.)
    """
    assert settled.status == "completed"
    mg = hopper.total_mass * hopper.gravity
    f = settled.contact_force[-1]
    pts = settled.contact_points[-1]
    x_com = settled.com[-1, 0]
    x_heel, x_toe = pts[0, 0], pts[1, 0]
    f_heel = mg * (x_toe - x_com) / (x_toe - x_heel)
    f_toe = mg * (x_com - x_heel) / (x_toe - x_heel)
    assert abs(f[:, 1].sum() - mg) <= TOL_SUM_FZ * mg
    assert abs(f[:, 0].sum()) <= TOL_SUM_FX * mg
    assert abs(f[0, 1] - f_heel) <= TOL_SPLIT * mg
    assert abs(f[1, 1] - f_toe) <= TOL_SPLIT * mg
    # Each point's penetration, eq. (1) at rest: z_g = -f_i/K_n, from the closed-form f_i.
    K_n = GROUND.normal_stiffness
    z_g = settled.ground[-1, :, 1]
    np.testing.assert_allclose(
        z_g, [-f_heel / K_n, -f_toe / K_n], rtol=0, atol=TOL_SPLIT * mg / K_n
    )
    # ... and the foot rests on the surface: z_H = z_g (to the 1e-4 s of motion between them).
    np.testing.assert_allclose(pts[:, 1], z_g, rtol=0, atol=1e-8)
    # At rest: the kinetic energy is gone (1.9 J at the landing; envelope 2e-6 J at 12 s).
    assert settled.kinetic_energy[-1] < 5e-6


def test_the_rocking_that_remains_decays(settled: SimResult) -> None:
    """The residual is the decaying rocking mode, not a bias: exp(-0.43 t) over 5 s is 0.12.

    Its envelope (max |sum f_x| over one second, 1.6 periods) falls by
    exp(-0.43 * 5) = 0.12 from [6, 7] s to [11, 12] s; allow 0.06 to 0.24.
    """
    t = settled.t
    sum_fx = settled.contact_force[:, :, 0].sum(axis=1)
    early = np.abs(sum_fx[(t > 6.0) & (t <= 7.0)]).max()
    late = np.abs(sum_fx[(t > 11.0) & (t <= 12.0)]).max()
    assert 0.06 <= late / early <= 0.24


# ---------------------------------------------------------------- convergence
DT_REF = 1.25e-5
CONVERGENCE_DTS = (4.0e-4, 2.0e-4, 1.0e-4, 5.0e-5)
#: Compared every 0.8 ms, a multiple of every step.
SAMPLE = 8.0e-4


def test_hip_trajectory_converges_at_first_order(hopper: HopperModel) -> None:
    """Max hip-position error of the drop-and-bounce against dt = 1.25e-5: order 1.

    dt = 4e-4 is past the stability limit of the stance (the linearised stance
    with K_d = 4 has a real eigenvalue near -7000 /s, the foot pitching against
    the ankle damper and the ground dampers: stable for dt < 2.6e-4, see
    docs/convergence.md): the foot chatters on the ground and the contact law
    pumps energy into the robot, which stops the run as diverged. The other three
    are in the asymptotic range. The expected raw order is about 1.1: the reference's own
    O(dt) error, of the same sign, makes the errors against it C (dt - 1.25e-5),
    a ratio 2.14 between 2e-4 and 1e-4 and 2.33 between 1e-4 and 5e-5 (orders
    1.10 and 1.22); the touchdown instant, quantised to the step, adds a
    scatter of about +-0.1 (observed: 1.10 and 1.06). Band: 0.85 to 1.4 per
    pair; fitted slope 0.9 to 1.3.
    """
    ref = bounce(hopper, DT_REF, log_every=round(SAMPLE / DT_REF))
    assert ref.status == "completed"
    unstable = bounce(hopper, CONVERGENCE_DTS[0], log_every=round(SAMPLE / CONVERGENCE_DTS[0]))
    assert unstable.status == "diverged" and "created energy" in unstable.message
    errors, n_events = [], []
    for dt in CONVERGENCE_DTS[1:]:
        run = bounce(hopper, dt, log_every=round(SAMPLE / dt))
        assert run.status == "completed"
        assert len(run) == len(ref)
        np.testing.assert_allclose(run.t, ref.t, rtol=0, atol=1e-12)
        errors.append(np.linalg.norm(run.hip - ref.hip, axis=1).max())
        n_events.append(len(run.events))
    assert n_events == [len(ref.events)] * 3
    dts, errs = np.array(CONVERGENCE_DTS[1:]), np.array(errors)
    orders = np.log(errs[:-1] / errs[1:]) / np.log(dts[:-1] / dts[1:])
    assert np.all((orders >= 0.85) & (orders <= 1.4)), orders
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert 0.9 <= slope <= 1.3, slope
    # At the default step the hip is within 0.1 mm of the converged trajectory.
    assert errs[1] < 1.0e-4
    assert SimParams().dt == 1.0e-4


# ---------------------------------------------------------------- energy
def _flow(run: SimResult) -> float:
    """Energy that flowed through the actuators and the contacts [J]: sum of |work| per step."""
    return float(np.abs(np.diff(run.actuator_work)).sum() + np.abs(np.diff(run.contact_work)).sum())


def _robot_ledger(run: SimResult) -> np.ndarray:
    """(T + V)(t) - (T + V)(0) - actuator work - contact work, per sample [J]."""
    energy = run.kinetic_energy + run.potential_energy
    return energy - energy[0] - run.actuator_work - run.contact_work


@pytest.mark.parametrize("scenario", ["bounce", "passive"])
def test_robot_energy_ledger_closes(
    scenario: str, bounce_runs: dict[float, SimResult], passive_runs: dict[float, SimResult]
) -> None:
    """Change of T + V = work of the torques + work of the contact forces.

    Energies from Pinocchio at the logged states; work from the simulator's
    mid-step velocity, exact for the kinetic-energy change at fixed M(q_k), so
    what is left is the O(dt) of M and V moving over the step. Bound: 0.1 % of
    the energy that flowed (observed 0.04 % and 0.06 %), and it halves with dt
    (ratio 1.6 to 2.5; a bookkeeping error, a step's work missed or counted
    twice, would not).
    """
    runs = bounce_runs if scenario == "bounce" else passive_runs
    res = {dt: np.abs(_robot_ledger(r)).max() / _flow(r) for dt, r in runs.items()}
    assert res[1.0e-4] <= 1.0e-3
    assert 1.6 <= res[1.0e-4] / res[5.0e-5] <= 2.5


@pytest.mark.parametrize("scenario", ["bounce", "passive"])
def test_robot_energy_ledger_closes_at_second_order_with_the_midpoint_scheme(
    scenario: str, midpoint_runs: dict[str, dict[float, SimResult]]
) -> None:
    """The same ledger with the midpoint scheme: the forces act at mid-step, where the work
    is taken (the trapezoid of the step's two velocities, at the mid-step levers), so what
    is left is O(dt^2): a ratio of about 4 when dt halves (observed 4.1 and 4.2), and a
    residual a fiftieth of semi-implicit Euler's or less (observed 8e-6 and 3e-6 of the
    flow)."""
    runs = midpoint_runs[scenario]
    res = {dt: np.abs(_robot_ledger(r)).max() / _flow(r) for dt, r in runs.items()}
    assert res[1.0e-4] <= 5.0e-5
    assert 3.2 <= res[1.0e-4] / res[5.0e-5] <= 5.0


def _law_point_velocities(hopper: HopperModel, run: SimResult) -> np.ndarray:
    """World (xdot, zdot) of heel and toe at every sample, from Pinocchio's kinematics."""
    model, data = hopper.model, hopper.create_data()
    out = np.empty((len(run), 2, 2))
    for k in range(len(run)):
        pin.forwardKinematics(model, data, run.q[k], run.v[k])
        for i, fid in enumerate(hopper.contact_frames):
            out[k, i] = pin.getFrameVelocity(model, data, fid, _LWA).linear[[0, 2]]
    return out


@pytest.mark.parametrize("scenario", ["bounce", "passive"])
def test_ground_energy_ledger_closes(
    hopper: HopperModel,
    scenario: str,
    bounce_runs: dict[float, SimResult],
    passive_runs: dict[float, SimResult],
) -> None:
    """Work of the contacts on the robot = -(change of ground energy + dissipation).

    The dissipation is computed here, independently of the simulator, from the
    logged ground state: the dampers, D (Delta x_g/dt)^2 dt normal and
    tangential, and the sliding friction, f_x (xdot_H - xdot_g) dt (negative),
    with xdot_H from Pinocchio at the step's start (the velocity the law used).
    Bound: 1 % of the energy that flowed. Observed 1e-4 % and 0.04 %; each
    touchdown contributes up to D_n zdot^2 dt (~0.02 J per point at 1 m/s):
    the damper force D_n zdot acts from the first step, while the ground it
    compresses has moved only the fraction of a step the point spent below
    z = 0. That term is O(dt) but set by where the touchdown falls within its
    step, so it does not halve smoothly.
    """
    run = (bounce_runs if scenario == "bounce" else passive_runs)[1.0e-4]
    dt = run.record.dt
    f = run.contact_force[1:]
    vel_ground = np.diff(run.ground, axis=0) / dt
    vel_point = _law_point_velocities(hopper, run)[:-1]
    damper = (
        GROUND.normal_damping * vel_ground[:, :, 1] ** 2
        + GROUND.tangential_damping * vel_ground[:, :, 0] ** 2
    ).sum() * dt
    sliding = (f[:, :, 0] * (vel_point[:, :, 0] - vel_ground[:, :, 0])).sum() * dt
    assert sliding <= 1e-12  # friction only ever takes energy out
    ground_change = run.ground_energy[-1] - run.ground_energy[0]
    residual = run.contact_work[-1] + ground_change + damper - sliding
    assert abs(residual) <= 0.01 * _flow(run)
    assert run.contact_work[-1] < 0.0  # the ground took energy from the robot


# ---------------------------------------------------------------- momentum
def _centroidal(hopper: HopperModel, run: SimResult):
    """Linear momentum, its map A(q) and the drift Adot(q, v) v, (x, z) rows, per sample."""
    model, data = hopper.model, hopper.create_data()
    n = len(run)
    p, A, drift = np.empty((n, 2)), np.empty((n, 2, 6)), np.empty((n, 2))
    zero = np.zeros(6)
    for k in range(n):
        dh = pin.computeCentroidalMomentumTimeVariation(model, data, run.q[k], run.v[k], zero)
        drift[k] = dh.linear[[0, 2]]
        p[k] = data.hg.linear[[0, 2]]
        A[k] = pin.computeCentroidalMap(model, data, run.q[k])[[0, 2]]
    return p, A, drift


def test_linear_momentum_changes_by_contact_impulse_and_gravity(
    hopper: HopperModel, bounce_runs: dict[float, SimResult]
) -> None:
    """m vcom(t) - m vcom(0) = contact impulse + (0, -m g t), to the scheme's O(dt).

    Exact step identity: with a_k = (v_k+1 - v_k)/dt, Newton for the whole
    robot, A(q_k) a_k + Adot(q_k, v_k) v_k = sum f + m g, holds at every step to
    rounding (1e-15 of 0.04 N s observed; tolerance 1e-12 N s), with the logged
    contact_force[k+1] as f: the logged force is the one applied over that step.

    Cumulative: the momentum from (q, v) is A(q) v, and its change over a step
    is (A(q_k+1) - A(q_k)) v_k+1 + A(q_k)(v_k+1 - v_k); the first part stands
    for the drift Adot v, whose increments telescope, leaving at leading order
    err(t) = dt [(Adot v)(t) - (Adot v)(0)]. Asserted: that term accounts for
    the error to 25 % of dt max|Adot v - (Adot v)(0)| (observed 0.8 % in z, 9 % in x),
    and so |err| <= 1.25 dt max|...| (~1e-3 N s against impulses of 54 N s).
    """
    run = bounce_runs[1.0e-4]
    dt = run.record.dt
    m, g = hopper.total_mass, hopper.gravity
    p, A, drift = _centroidal(hopper, run)
    np.testing.assert_allclose(p, m * run.com_velocity, rtol=0, atol=1e-12)
    gravity = np.array([0.0, -m * g])
    force = run.contact_force[1:].sum(axis=1) + gravity
    step = np.einsum("kij,kj->ki", A[:-1], np.diff(run.v, axis=0)) + dt * drift[:-1]
    np.testing.assert_allclose(step, dt * force, rtol=0, atol=1e-12)
    # The impulse channel is the running sum of the force channel.
    np.testing.assert_allclose(
        run.contact_impulse[1:], np.cumsum(run.contact_force[1:] * dt, axis=0), rtol=0, atol=1e-12
    )
    # Cumulative, from the force channel (independent of the impulse channel).
    impulse = np.concatenate([[np.zeros(2)], np.cumsum(run.contact_force[1:].sum(axis=1) * dt, 0)])
    err = p - p[0] - impulse - np.outer(run.t, gravity)
    lead = dt * (drift - drift[0])
    scale = np.abs(lead).max(axis=0)
    assert np.all(np.abs(err - lead).max(axis=0) <= 0.25 * scale)
    assert np.all(np.abs(err).max(axis=0) <= 1.25 * scale)
    assert np.abs(impulse[-1, 1]) > 10.0  # the check saw real impulses (54 N s)


def test_midpoint_step_obeys_newton_at_mid_step(
    hopper: HopperModel, midpoint_runs: dict[str, dict[float, SimResult]]
) -> None:
    """The midpoint scheme's exact step identity, and its cumulative balance.

    Each step evaluates the dynamics at the mid-step configuration q_k + dt/2 v_k and the
    extrapolated velocity v_k + dt/2 a (a: the previous step's acceleration, the logged
    a[k]); there Newton for the whole robot, A(q) (v_k+1 - v_k) + dt Adot(q, v) v =
    dt (sum f + m g), must hold to rounding, with the logged force of the step. Summed,
    the momentum from the logged (q, v) follows the impulses to O(dt^2): the error is
    4 times smaller when dt halves (observed 4.1), and 1.5e-4 N s at dt = 1e-4 against
    impulses of 54 N s (semi-implicit Euler: 3.3e-3)."""
    run = midpoint_runs["bounce"][1.0e-4]
    dt = run.record.dt
    m, g = hopper.total_mass, hopper.gravity
    model, data = hopper.model, hopper.create_data()
    gravity = np.array([0.0, -m * g])
    zero = np.zeros(6)
    for k in range(len(run) - 1):
        q_mid = run.q[k] + 0.5 * dt * run.v[k]
        v_mid = run.v[k] + 0.5 * dt * run.a[k]
        drift = pin.computeCentroidalMomentumTimeVariation(model, data, q_mid, v_mid, zero)
        A = pin.computeCentroidalMap(model, data, q_mid)[[0, 2]]
        lhs = A @ (run.v[k + 1] - run.v[k]) + dt * drift.linear[[0, 2]]
        rhs = dt * (run.contact_force[k + 1].sum(axis=0) + gravity)
        np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-12)

    def balance_error(r: SimResult) -> float:
        p = m * r.com_velocity
        impulse = r.contact_impulse.sum(axis=1)
        assert np.abs(impulse[-1, 1]) > 10.0
        return float(np.abs(p - p[0] - impulse - np.outer(r.t, gravity)).max())

    errors = [balance_error(midpoint_runs["bounce"][h]) for h in (1.0e-4, 5.0e-5)]
    assert errors[0] <= 3e-4
    assert 3.2 <= errors[0] / errors[1] <= 5.0


def test_contact_impulse_does_not_depend_on_logging(
    hopper: HopperModel, bounce_runs: dict[float, SimResult]
) -> None:
    """Logging every 10th step runs the same steps: same states and running impulse."""
    every = bounce(hopper, 1.0e-4, log_every=10)
    fine = bounce_runs[1.0e-4]
    for name in ("t", "q", "v", "contact_impulse", "actuator_work", "contact_work"):
        np.testing.assert_array_equal(getattr(every, name), getattr(fine, name)[::10], err_msg=name)
    np.testing.assert_array_equal(every.events, fine.events)


def test_saved_forces_unilateral_in_the_cone_and_consistent(
    hopper: HopperModel, bounce_runs: dict[float, SimResult], tmp_path
) -> None:
    """From results.npz: f_z >= 0, |f_x| <= mu f_z, momentum change = impulses + gravity."""
    path = bounce_runs[1.0e-4].save(tmp_path / "results.npz")
    run = SimResult.load(path)
    f = run.contact_force
    mu = run.record.ground.friction_coefficient
    assert f[..., 1].min() >= 0.0
    assert np.all(np.abs(f[..., 0]) <= mu * f[..., 1] * (1 + 1e-12))
    assert np.all(f[0] == 0.0)  # sample 0: no step taken yet
    m, g, dt = hopper.total_mass, hopper.gravity, run.record.dt
    dp = m * (run.com_velocity[-1] - run.com_velocity[0])
    expected = (f[1:].sum(axis=1) * dt).sum(axis=0) + np.array([0.0, -m * g * run.t[-1]])
    # Tolerance: the O(dt) error of the previous test, 1e-3 N s, times 5.
    np.testing.assert_allclose(dp, expected, rtol=0, atol=5e-3)
    slipped = run.contact_mode == 2
    np.testing.assert_allclose(np.abs(f[..., 0][slipped]), mu * f[..., 1][slipped], rtol=1e-12)


# ---------------------------------------------------------------- free flight
def test_free_flight_matches_dop853(hopper: HopperModel) -> None:
    """No contact, no torque, joints swinging: the simulator against DOP853 on pinocchio.aba.

    Semi-implicit Euler is first order: each step errs by dt^2/2 x'' (x = (q, v)),
    which sums to T dt/2 max|x''| over T = 0.3 s, times the growth of errors
    along the flow (here under e^(0.3 s * ~4 /s)); bound, with that factor taken
    as 2: |q error| <= dt T max|qdd| and |v error| <= dt T max|qddd| per
    coordinate (observed 0.06 to 0.55 and 0.04 to 0.18 of them), with qdd and
    qddd from the reference. Richardson's 2 x(dt/2) - x(dt) removes the
    first-order term: it must land within 1e-6 of DOP853 (observed 4e-8 m, rad;
    5e-7 rad/s), two orders below the raw error of 1e-4: the simulator
    integrates the same equations, and only its first-order error separates
    them.
    """
    model, data = hopper.model, hopper.create_data()
    q0 = np.array([0.0, 2.0, 0.2, 0.5, -0.9, 0.4])
    v0 = np.array([0.5, 1.0, 1.0, -3.0, 4.0, -2.0])
    duration = 0.3
    dt = SimParams().dt

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[6:], pin.aba(model, data, x[:6], x[6:], np.zeros(6))])

    ref = solve_ivp(
        rhs,
        (0.0, duration),
        np.concatenate([q0, v0]),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        dense_output=True,
    )
    assert ref.success
    runs = [
        simulate(
            hopper,
            ZeroTorque(),
            q0,
            v0,
            sim=SimParams(dt=h, duration=duration, log_every=round(1e-3 / h), integrator=EULER),
        )
        for h in (dt, dt / 2)
    ]
    for run in runs:
        assert run.status == "completed"
        assert len(run.events) == 0 and not run.contact_force.any()
    x = ref.sol(runs[0].t).T
    q_ref, v_ref = x[:, :6], x[:, 6:]
    a_ref = np.array([rhs(0.0, xi)[6:] for xi in x])
    jerk_ref = np.gradient(a_ref, runs[0].t, axis=0)
    q_err = np.abs(runs[0].q - q_ref).max(axis=0)
    v_err = np.abs(runs[0].v - v_ref).max(axis=0)
    assert np.all(q_err <= dt * duration * np.abs(a_ref).max(axis=0))
    assert np.all(v_err <= dt * duration * np.abs(jerk_ref).max(axis=0))
    assert q_err.max() > 1e-5  # the raw error is first-order sized, not zero
    np.testing.assert_allclose(2 * runs[1].q - runs[0].q, q_ref, rtol=0, atol=1e-6)
    np.testing.assert_allclose(2 * runs[1].v - runs[0].v, v_ref, rtol=0, atol=5e-6)


def test_free_flight_midpoint_is_second_order(hopper: HopperModel) -> None:
    """The same flight with the midpoint scheme against DOP853: second order.

    The error falls by 4 when dt halves (ratio 3.5 to 4.5; observed 4.0 in q and v), is
    far below semi-implicit Euler's (observed 1.8e-7 m, rad against 1e-4), and
    Richardson's (4 x(dt/2) - x(dt)) / 3 removes it to within 1e-9 (observed 4e-11 m, rad
    and 4e-10 rad/s): the scheme integrates the same equations, to second order.
    """
    model, data = hopper.model, hopper.create_data()
    q0 = np.array([0.0, 2.0, 0.2, 0.5, -0.9, 0.4])
    v0 = np.array([0.5, 1.0, 1.0, -3.0, 4.0, -2.0])
    duration, dt = 0.3, 1.0e-4

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[6:], pin.aba(model, data, x[:6], x[6:], np.zeros(6))])

    ref = solve_ivp(
        rhs,
        (0.0, duration),
        np.concatenate([q0, v0]),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        dense_output=True,
    )
    runs = [
        simulate(
            hopper,
            ZeroTorque(),
            q0,
            v0,
            sim=SimParams(dt=h, duration=duration, log_every=round(1e-3 / h), integrator=MIDPOINT),
        )
        for h in (dt, dt / 2)
    ]
    x = ref.sol(runs[0].t).T
    errors = [(np.abs(r.q - x[:, :6]).max(), np.abs(r.v - x[:, 6:]).max()) for r in runs]
    assert errors[0][0] < 1e-6
    for e0, e1 in zip(errors[0], errors[1], strict=True):
        assert 3.5 <= e0 / e1 <= 4.5
    np.testing.assert_allclose((4 * runs[1].q - runs[0].q) / 3, x[:, :6], rtol=0, atol=1e-9)
    np.testing.assert_allclose((4 * runs[1].v - runs[0].v) / 3, x[:, 6:], rtol=0, atol=1e-8)


# ---------------------------------------------------------------- events
@pytest.mark.parametrize("log_every", [1, 10])
def test_events_mark_the_contact_mode_changes(
    hopper: HopperModel, bounce_runs: dict[float, SimResult], log_every: int
) -> None:
    """Touchdown when a point's mode leaves FREE, liftoff when it returns: at that step's end.

    With every step logged, the event times are exactly the sample times at
    which contact_mode changes (the mode of the step that ends there). With
    log_every = 10 the same events are recorded, each within one logging
    interval before the first sample showing the new mode.
    """
    fine = bounce_runs[1.0e-4]
    run = fine if log_every == 1 else bounce(hopper, 1.0e-4, log_every=log_every)
    dt = run.record.dt
    expected = []
    touching = fine.contact_mode != 0
    for k in range(1, len(fine)):
        for i in range(2):
            if touching[k, i] != touching[k - 1, i]:
                expected.append((fine.t[k], i, 0 if touching[k, i] else 1))
    expected.sort()
    events = sorted((float(e["t"]), int(e["point"]), int(e["kind"])) for e in run.events)
    assert len(events) == len(expected) == 5
    for (t, i, kind), (t_exp, i_exp, kind_exp) in zip(events, expected, strict=True):
        assert (i, kind) == (i_exp, kind_exp)
        assert abs(t - t_exp) <= 1e-9 * dt
        k = int(np.searchsorted(run.t, t - 1e-9 * dt))  # first sample at or after the event
        assert 0.0 <= run.t[k] - t < log_every * dt
        assert (run.contact_mode[k, i] != 0) == (kind == 0)
    kinds = {(i, kind) for _, i, kind in events}
    assert kinds == {(0, 0), (1, 0), (0, 1), (1, 1)}  # both points land and lift off


def test_time_is_counted_in_steps(hopper: HopperModel, bounce_runs: dict[float, SimResult]) -> None:
    """t = k dt exactly: no drift from summing dt 5000 times."""
    run = bounce_runs[1.0e-4]
    np.testing.assert_array_equal(run.t, np.arange(len(run)) * 1.0e-4)
    assert run.t[-1] == 0.5


# ---------------------------------------------------------------- stopping early
class NaNAfter(JointHold):
    """The PD hold, until t_bad: then a NaN hip torque."""

    def __init__(self, t_bad: float, **gains: float) -> None:
        super().__init__(**gains)
        self.t_bad = t_bad

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        tau = super().compute(t, q, v)
        if t >= self.t_bad - 1e-12:
            tau[2] = np.nan
        return tau


def _all_recorded_finite(run: SimResult) -> bool:
    nan_ok = {"zmp_cop", "zmp_point_mass"}  # NaN by definition where unloaded / in flight
    return all(np.isfinite(a).all() for k, a in run.arrays.items() if k not in nan_ok)


@pytest.mark.parametrize("log_every", [1, 7, 10])
def test_nan_torque_stops_the_run_as_diverged(hopper: HopperModel, log_every: int) -> None:
    """The controller returns NaN at t = 0.0503 s (step 503): that step is not taken,
    whatever the logging; the samples up to it are kept, and the last finite state, at
    step 503, is the final sample; nothing recorded is non-finite."""
    run = simulate(
        hopper,
        NaNAfter(0.0503, **PASSIVE_GAINS),
        Q_PASSIVE,
        sim=SimParams(dt=1.0e-4, duration=0.2, log_every=log_every),
    )
    assert run.status == "diverged"
    assert not run.success
    assert "the step from t = 0.050300 s (step 503)" in run.message
    assert "controller" in run.message and "nan" in run.message
    assert run.record.steps == 503
    # Every sample up to step 503, and step 503 itself if it was not one of them.
    assert len(run) == 503 // log_every + 1 + (503 % log_every != 0)
    assert run.t[-1] == pytest.approx(0.0503, abs=1e-15)
    assert _all_recorded_finite(run)


@pytest.mark.parametrize("log_every", [1, 1000])
def test_absurd_ground_with_large_step_diverges(hopper: HopperModel, log_every: int) -> None:
    """K_n = 1e9 N/m at dt = 1e-3 s (K_n dt^2/m ~ 1e2, far past stability): 'diverged'.

    Checked after every step, whatever the logging: the contact law's net work on the
    robot passes the energy the ground holds (it creates energy), or |v| passes
    BLOWUP_SPEED, before anything becomes non-finite; the final (finite) state is kept.
    """
    run = simulate(
        hopper,
        JointHold(**PASSIVE_GAINS),
        Q_PASSIVE,
        ground=GroundParams(normal_stiffness=1e9),
        sim=SimParams(dt=1.0e-3, duration=2.0, log_every=log_every),
    )
    assert run.status == "diverged"
    assert "step" in run.message and "t = " in run.message
    assert "created energy" in run.message or "blew up" in run.message
    assert run.record.steps < 50
    assert len(run) >= 2 and _all_recorded_finite(run)


def test_a_limp_robot_falls(hopper: HopperModel) -> None:
    """No torque: the leg folds and the hip drops below 0.25 m: 'fell', samples kept.

    Logged every step, the run stops at the first sample whose hip (from its own
    q) is below the limit, and not a step later or earlier.
    """
    run = simulate(hopper, ZeroTorque(), Q_PASSIVE, sim=SimParams(duration=3.0, log_every=1))
    assert run.status == "fell"
    assert "fell at t = " in run.message and "(step " in run.message
    assert run.t[-1] < 3.0
    assert run.record.steps == round(run.t[-1] / 1.0e-4)
    assert run.hip[-1, 1] < SimParams().fall_hip_height <= run.hip[-2, 1]


def test_keyboard_interrupt_keeps_the_results(hopper: HopperModel) -> None:
    class Interrupting(JointHold):
        def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
            if t > 0.02:
                raise KeyboardInterrupt
            return super().compute(t, q, v)

    for engine in ("compiled", "reference"):
        run = simulate(
            hopper,
            Interrupting(),
            Q_PASSIVE,
            sim=SimParams(duration=1.0, log_every=10),
            engine=engine,
        )
        assert run.status == "interrupted"
        assert "stopped by the user at t = 0.020100 s (step 201)" in run.message
        # The controller raised at its first call past 0.02 s, at step 201: the state
        # then is the final sample.
        assert run.t[-1] == pytest.approx(0.0201, abs=1e-12)


class Failing(JointHold):
    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        if t > 0.01:
            raise ArithmeticError("the controller's own error")
        return super().compute(t, q, v)


@pytest.mark.parametrize("engine", ["compiled", "reference"])
def test_a_controllers_error_reaches_the_caller(hopper: HopperModel, engine: str) -> None:
    with pytest.raises(ArithmeticError, match="the controller's own error"):
        simulate(hopper, Failing(), Q_PASSIVE, sim=SimParams(duration=0.1), engine=engine)


def test_simulator_rejects_bad_initial_state(hopper: HopperModel) -> None:
    sim = Simulator(hopper, ZeroTorque())
    with pytest.raises(ValueError, match="finite"):
        sim.reset(np.array([0.0, np.nan, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="shape"):
        sim.reset(np.zeros(5))


def test_a_fall_the_step_made_is_reported_as_a_divergence() -> None:
    """A step of 1 s throws the robot 9 m up and over in one step: the fall check sees a
    tilted body, but the robot gained 1.4 kJ more than anything did on it, so the run is
    ``diverged``; a real fall (a 2 kN push) closes the energy ledger and stays ``fell``."""
    from hopperpin.engine.recording import ENERGY_SLACK
    from hopperpin.run.scenarios import get_scenario

    big_step = {"sim.dt": 1.0, "sim.control_period": 1.0, "sim.duration": 2.0}
    with pytest.warns(UserWarning, match="too large"):
        thrown = get_scenario("paper").with_overrides(big_step).run()
    assert thrown.status == "diverged", thrown.message
    assert "the step created energy" in thrown.message
    pushed = get_scenario("push").with_overrides({"pushes[0].force[0]": -2000.0}).run()
    assert pushed.status == "fell", pushed.message
    energy = pushed.kinetic_energy + pushed.potential_energy
    work = pushed.actuator_work + pushed.contact_work + pushed.push_work
    assert abs((energy[-1] - energy[0]) - (work[-1] - work[0])) < 0.5 * ENERGY_SLACK
