"""The MuJoCo peer model of ``benchmarks.mujoco_peer`` against Pinocchio's and the paper's numbers.

The peer is built from the Pinocchio model, so its masses, centres of mass,
inertias, mass matrix, bias forces and kinematics must equal Pinocchio's to
rounding. Its contact is MuJoCo's soft contact, not the paper's law, so only
the static penetration under the robot's weight and the settled height of a
drop are compared, with tolerances stated at each test. Skipped when MuJoCo
is not installed.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from hopperpin import HopperModel
from hopperpin.engine.sim import Simulator
from hopperpin.params import GroundParams, SimParams
from hopperpin.run.scenarios import get_scenario

mujoco = pytest.importorskip("mujoco")

from benchmarks.mujoco_peer import (  # noqa: E402  (after the importorskip)
    JointPD,
    MujocoPeer,
    static_penetration_per_point,
)

#: Two evaluations of the same rigid-body quantities in double precision.
RTOL_RIGID = 1e-10
#: Bodies of the peer, each carrying the Pinocchio joint of the same index order.
PEER_BODIES = (
    ("foot", "base_pitch"),
    ("ankle_link", "ankle"),
    ("knee_link", "knee"),
    ("hip_link", "hip"),
)


@pytest.fixture(scope="module")
def peer(hopper: HopperModel) -> MujocoPeer:
    """The MuJoCo peer of the shipped model at dt = 1e-4."""
    return MujocoPeer(hopper)


def _drop_state() -> np.ndarray:
    return np.array(get_scenario("drop").initial.q)


def _settle(peer: MujocoPeer, duration: float = 1.5) -> None:
    c = get_scenario("drop").controller
    peer.run(JointPD(c.flight_kp, c.flight_kd), _drop_state(), duration=duration, log_every=1000)


def test_masses_centres_and_inertias_equal_pinocchio(hopper: HopperModel, peer: MujocoPeer):
    model = peer.model
    for body, joint in PEER_BODIES:
        b = model.body(body)
        inertia = hopper.model.inertias[hopper.model.getJointId(joint)]
        assert b.mass[0] == pytest.approx(inertia.mass, rel=1e-12)
        np.testing.assert_allclose(b.ipos, inertia.lever, atol=1e-15)
        # MuJoCo stores principal moments and the principal axes' orientation.
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, b.iquat)
        R = R.reshape(3, 3)
        full = R @ np.diag(b.inertia) @ R.T
        np.testing.assert_allclose(full, inertia.inertia, rtol=0, atol=1e-12 * inertia.mass)
    assert float(np.sum(model.body_mass)) == pytest.approx(hopper.total_mass, rel=1e-12)
    np.testing.assert_array_equal(model.opt.gravity, hopper.model.gravity.linear)


def test_mass_matrix_bias_and_kinematics_equal_pinocchio(hopper: HopperModel, peer: MujocoPeer):
    rng = np.random.default_rng(20240611)
    data = hopper.create_data()
    m, d = peer.model, peer.data
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 6)
        v = rng.uniform(-3.0, 3.0, 6)
        d.qpos[:] = q
        d.qvel[:] = v
        mujoco.mj_forward(m, d)
        M = np.zeros((6, 6))
        mujoco.mj_fullM(m, d, M)
        M_pin = pin.crba(hopper.model, data, q)
        assert np.linalg.norm(M - M_pin) <= RTOL_RIGID * np.linalg.norm(M_pin)
        nle = pin.nonLinearEffects(hopper.model, data, q, v)
        assert np.linalg.norm(d.qfrc_bias - nle) <= RTOL_RIGID * np.linalg.norm(nle)
        pin.framesForwardKinematics(hopper.model, data, q)
        for name, fid in (
            ("heel", hopper.heel_frame),
            ("toe", hopper.toe_frame),
            ("hip", hopper.hip_frame),
            ("knee", hopper.knee_frame),
        ):
            np.testing.assert_allclose(
                d.site_xpos[m.site(name).id], data.oMf[fid].translation, atol=1e-13
            )


def test_loads_and_steps_one_second_deterministically(hopper: HopperModel):
    runs = []
    for _ in range(2):
        peer = MujocoPeer(hopper)
        c = get_scenario("drop").controller
        out = peer.run(
            JointPD(c.flight_kp, c.flight_kd), _drop_state(), duration=1.0, log_every=100
        )
        assert np.all(np.isfinite(out["q"])) and np.all(np.isfinite(out["v"]))
        assert all(w.number == 0 for w in peer.data.warning)
        runs.append(out["q"])
    np.testing.assert_array_equal(runs[0], runs[1])


def test_static_penetration_matches_the_closed_form(hopper: HopperModel):
    """At rest the two points carry the weight: penetrations sum to m g / K_n.

    The peer's force is K_n r + D_n rdot to about the solver impedance d = 1e-3
    (see ``benchmarks.mujoco_peer``), so the total is held to 1 %. The split
    between heel and toe depends on where the CoM sits over the foot (about
    4 mm ahead of the ankle in the drop posture, and the held joints sag), so
    each point is only held to 30 % of m g / (2 K_n).
    """
    ground = GroundParams()
    peer = MujocoPeer(hopper, ground)
    _settle(peer)
    contacts = peer.contact_summary()
    assert set(contacts) == {"heel", "toe"}
    closed = static_penetration_per_point(hopper, ground)
    pens = [contacts[n][0] for n in ("heel", "toe")]
    forces = [contacts[n][1] for n in ("heel", "toe")]
    assert sum(forces) == pytest.approx(hopper.total_mass * hopper.gravity, rel=1e-2)
    assert sum(pens) == pytest.approx(2.0 * closed, rel=1e-2)
    for r, f in zip(pens, forces, strict=True):
        assert r == pytest.approx(closed, rel=0.3)
        # Per point, the force over the penetration is the paper's K_n.
        assert f / r == pytest.approx(ground.normal_stiffness, rel=1e-2)


def test_settled_height_matches_hopperpin(hopper: HopperModel):
    """After the same drop, both simulators put the ankle at the same height to 10 um.

    Both settle to the same static equilibrium (same weight, same K_n); the
    0.1 % force error of the peer moves it by about 1 um.
    """
    cfg = get_scenario("drop")
    c = cfg.controller
    sim = Simulator(
        hopper, JointPD(c.flight_kp, c.flight_kd), cfg.ground, SimParams(dt=1e-4, duration=1.5)
    )
    sim.reset(_drop_state())
    for _ in range(15000):
        sim.step()
    peer = MujocoPeer(hopper, cfg.ground)
    _settle(peer)
    assert math.isclose(peer.data.qpos[1], sim.q[1], abs_tol=1e-5)
    assert math.isclose(peer.data.qpos[2], sim.q[2], abs_tol=1e-3)
