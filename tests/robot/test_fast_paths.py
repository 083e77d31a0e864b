"""The float fast paths of the hot loop against Pinocchio.

The simulator's contact kinematics and the controller's leg sensor use the
closed forms of eqs. (6)-(9) and (18) in plain floats; here they are checked
against Pinocchio's frame placements, velocities and Jacobians at random
states, and the Pinocchio bindings' return conventions the dynamics wrappers
rely on are pinned.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hopperpin.control.passive import JointHold
from hopperpin.control.sensing import LegSensor
from hopperpin.engine.sim import Simulator
from hopperpin.params import GroundParams, SimParams
from hopperpin.robot import dynamics
from hopperpin.world.contact import GroundContact

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Same quantities by two exact routes: agreement to rounding.
TOL = 1e-12


def _random_states(n: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = rng.uniform(-1.0, 1.0, 6)
        q[1] = rng.uniform(-0.01, 0.005)  # the sole points near or in the ground
        v = rng.uniform(-2.0, 2.0, 6)
        yield q, v


def test_leg_sensor_matches_pinocchio(hopper, data):
    sensor = LegSensor(hopper)
    for q, v in _random_states(100):
        sensor.update(q, v)
        np.testing.assert_allclose(sensor.leg, dynamics.leg_vector(hopper, data, q), atol=TOL)
        np.testing.assert_allclose(
            sensor.jacobian, dynamics.leg_jacobian(hopper, data, q), atol=TOL
        )
        pin.forwardKinematics(hopper.model, data, q, v)
        hip_v = pin.getFrameVelocity(hopper.model, data, hopper.hip_frame, LWA).linear[[0, 2]]
        np.testing.assert_allclose(sensor.hip_velocity, hip_v, atol=TOL)
        soles = dynamics.contact_point_positions(hopper, data, q)[:, 1]
        np.testing.assert_allclose(sensor.sole_heights, soles, atol=TOL)
        assert sensor.com_velocity_x == pytest.approx(
            dynamics.com_velocity(hopper, data, q, v)[0], abs=TOL
        )


@pytest.mark.parametrize("engine", ["compiled", "reference"])
def test_simulator_step_uses_pinocchio_contact_kinematics(hopper, data, engine):
    """One semi-implicit step's contact forces equal the ground law evaluated at the points'
    heights and velocities J_i v from Pinocchio's frame Jacobians, and its acceleration is
    the ABA with Q = sum J_i^T f_i from those Jacobians."""
    ground = GroundParams()
    contact = GroundContact(ground, 1e-4)
    sim = Simulator(
        hopper,
        JointHold(kp=0.0, kd=0.0),
        ground,
        SimParams(dt=1e-4, integrator="semi_implicit_euler"),
        engine=engine,
    )
    for q, v in _random_states(60, seed=11):
        sim.reset(q, v)
        sim.step()
        J = dynamics.contact_jacobians(hopper, data, q)
        heights = dynamics.contact_point_positions(hopper, data, q)[:, 1]
        expected_forces = []
        for i in range(2):
            vel = J[i] @ v
            f_x, f_z, *_ = contact.evaluate(heights[i], vel[0], vel[1], 0.0, 0.0)
            expected_forces.append((f_x, f_z))
        forces = np.reshape(sim.forces, (2, 2))
        np.testing.assert_allclose(forces, expected_forces, rtol=1e-12, atol=1e-9)
        Q = dynamics.generalized_contact_force(hopper, data, q, forces)
        a = pin.aba(hopper.model, data, q, v, Q)
        np.testing.assert_allclose(sim.a, a, rtol=1e-10, atol=1e-8)


def test_pinocchio_returns_owned_arrays(hopper, data):
    """dynamics.py returns these without copying; guard the binding convention."""
    q, v = next(_random_states(1))
    M = dynamics.mass_matrix(hopper, data, q)
    assert M.flags["OWNDATA"] and not np.shares_memory(M, data.M)
    np.testing.assert_array_equal(M, M.T)
    for out, buf in (
        (dynamics.nonlinear_effects(hopper, data, q, v), data.nle),
        (dynamics.gravity_vector(hopper, data, q), data.g),
        (dynamics.forward_dynamics(hopper, data, q, v, np.zeros(6)), data.ddq),
    ):
        assert out.flags["OWNDATA"] and not np.shares_memory(out, buf)
