"""The paper's result (Section IV) and the controller's claims, from full runs.

Each claim is checked on the same 20 s run of the ``paper`` scenario (and a
run hopping in place), from the logged results alone.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hopperpin.analysis.metrics import hop_metrics
from hopperpin.control.sensing import leg_inverse_kinematics
from hopperpin.engine.sim import Simulator
from hopperpin.params import ControllerParams, SimParams
from hopperpin.run.scenarios import get_scenario

#: Foot parallel to the ground at touchdown: |beta| below this [rad] (0.3 degree).
BETA_TOUCHDOWN_BOUND = 0.005


@pytest.fixture(scope="module")
def paper_run():
    # Every step logged, as the check runs it (--log-every 1): a ZMP excursion of a
    # single 0.1 ms step must not fall between samples.
    cfg = get_scenario("paper")
    cfg = cfg.with_changes(sim=dataclasses.replace(cfg.sim, log_every=1))
    result = cfg.run()
    return result, hop_metrics(result)


@pytest.fixture(scope="module")
def in_place_run():
    cfg = get_scenario("in_place")
    result = cfg.run()
    return result, hop_metrics(result)


#: Gravity [m/s^2], as hop_metrics takes it.
G = 9.81


def _time_since_touchdown(result, hops):
    """Time since the hop's touchdown at each sample of the given hops' cycles, NaN elsewhere."""
    since = np.full(result.t.shape, np.nan)
    for h in hops:
        k = (result.t >= h.touchdown_time) & (result.t < h.next_touchdown_time)
        since[k] = result.t[k] - h.touchdown_time
    return since


def test_paper_run_completes_without_a_fall(paper_run):
    result, metrics = paper_run
    assert result.status == "completed", result.message
    assert result.t[-1] == pytest.approx(20.0)
    assert len(metrics.hops) >= 36


def test_speed_within_0p1_of_1_from_hop_6_for_30_hops(paper_run):
    _, metrics = paper_run
    speeds = metrics.mean_speeds
    assert len(speeds) >= 6 + 30
    assert np.all(np.abs(speeds[5:] - 1.0) <= 0.1), speeds
    # "1 m/s after about 5 hops": reached from hop 5 or earlier.
    assert metrics.hops_to_reach(1.0, 0.1) <= 6


def test_cop_inside_the_foot_during_every_loaded_stance(paper_run):
    _result, metrics = paper_run
    heel, toe = metrics.support
    assert heel == pytest.approx(-0.1) and toe == pytest.approx(0.1)
    for hop in metrics.hops:
        assert heel <= hop.zmp_cop_min <= hop.zmp_cop_max <= toe, hop


def test_paper_ankle_law_gives_no_heel_to_toe_travel():
    """With the paper's literal stance law (``zmp_control=False``), tau_1 = (J^T f_s)_1 is
    zero for a spring along the leg, and the CoP stays within millimetres of the point under
    the ankle, following -l0 f_x / f_z: no heel-to-toe travel (docs/control.md)."""
    cfg = get_scenario("paper").with_changes(
        controller=ControllerParams(zmp_control=False, spring_preload=0.0),
        sim=SimParams(duration=8.0),
    )
    result = cfg.run()
    metrics = hop_metrics(result)
    assert result.status == "completed", result.message
    travel = np.array([h.zmp_travel for h in metrics.hops[3:]])
    assert np.all(np.abs(travel) < 0.01), travel
    stance = result.phase != 0
    assert np.abs(result.tau[stance, 0]).max() < 1e-9


def test_zmp_travels_heel_to_toe(paper_run):
    """Fig. 10: the ZMP travels from heel to toe in every stance, hop 1 included.

    The roll-over target moves from heel to toe in step with the stance's vertical impulse:
    W T_cycle for a periodic hop, and for hop 1, the landing from the drop before a cycle is
    known, the impulse expected at touchdown. Hops 2 and 3 right the body after the first,
    highest flight; there the centre of pressure takes more or less of the sweep.
    """
    _, metrics = paper_run
    point_mass = np.array([h.point_mass_travel for h in metrics.hops])
    cop = np.array([h.zmp_travel for h in metrics.hops])
    # Eq. (22) follows the roll-over target (0.08 m) plus its share of the hip torque.
    assert np.all(point_mass > 0.06), point_mass
    assert np.all(point_mass[3:] > 0.08), point_mass
    # The centre of pressure carries the other share, which opposes the sweep: it still
    # moves toeward in every stance, by less.
    assert np.all(cop > 0.0), cop
    assert np.median(cop) > 0.03, cop


def test_point_mass_zmp_inside_the_foot_at_every_stance_sample(paper_run):
    """Eq. (22) with the point mass at the hip, x_c - xddot_c z_c / (zddot_c + g), computed
    here from the logged hip kinematics, at every logged step of every stance (the
    controller's phase), hop 1 included: inside [heel, toe] of the foot's logged contact
    points, with room to spare. No load gate is needed: the preloaded spring
    (``spring_preload``) has the point mass carry at least a third of its weight from the
    first step of each stance to the last, so eq. (22) never divides by nearly zero."""
    result, metrics = paper_run
    stance = result.phase != 0
    x_c, z_c = result.hip[stance].T
    xdd_c, zdd_c = result.hip_acceleration[stance].T
    assert np.all(zdd_c + G > 0.33 * G), (zdd_c + G).min() / G
    p = x_c - xdd_c * z_c / (zdd_c + G)
    np.testing.assert_allclose(result.zmp_point_mass[stance], p, rtol=0.0, atol=1e-12)
    heel = result.contact_points[stance, 0, 0]
    toe = result.contact_points[stance, 1, 0]
    margin = np.minimum(p - heel, toe - p)
    assert margin.min() > 0.005, margin.min()
    # From 20 ms after touchdown on, past the landing, with 2 cm to spare.
    late = _time_since_touchdown(result, metrics.hops)[stance] >= 0.02
    assert late.sum() > 10000
    assert margin[late].min() > 0.02, margin[late].min()
    # The samples checked are those of every stance of the run.
    touchdowns = np.count_nonzero(stance[1:] & ~stance[:-1])
    assert touchdowns >= len(metrics.hops) >= 36


def test_cop_inside_the_foot_at_every_stance_sample(paper_run):
    """The centre of pressure of the logged contact forces is defined (the foot bears load)
    at every step of every stance, and lies on the sole, between the logged heel and toe."""
    result, _ = paper_run
    stance = result.phase != 0
    cop = result.zmp_cop[stance]
    assert np.all(np.isfinite(cop))
    heel = result.contact_points[stance, 0, 0]
    toe = result.contact_points[stance, 1, 0]
    assert np.all((heel <= cop) & (cop <= toe))


def test_spring_force_is_the_preloaded_eq_26(paper_run):
    """The logged spring force's vertical part is eq. (26) with the preload, recomputed from
    the logged hip and ankle: f_z = (F_p + K_s max(0, L_0 - L)) (z_hip - z_ankle) / L, with
    K_s the logged stiffness, K_s1 until the hip stops descending."""
    result, _ = paper_run
    ctl = result.record.controller_params
    # Sample k logs the force held over the step that ends at t_k, set from the state at
    # t_(k-1) (every step is logged here), except where the phase changed inside the step:
    # there the controller acted again at the event, from the state then (not logged).
    phase = result.phase
    k = np.flatnonzero((phase != 0) & (np.r_[0, phase[:-1]] == phase))
    assert k.size > 0.9 * np.count_nonzero(phase != 0)
    leg = result.hip[k - 1] - result.ankle[k - 1]
    L = np.hypot(leg[:, 0], leg[:, 1])
    K = result.spring_stiffness[k]
    f = ctl.spring_preload + K * np.maximum(0.0, ctl.leg_rest_length - L)
    np.testing.assert_allclose(result.spring_force[k, 1], f * leg[:, 1] / L, rtol=1e-9, atol=1e-9)
    assert np.all(np.hypot(*result.spring_force[k].T) >= ctl.spring_preload * 0.95)
    compression = result.phase == 1
    assert np.all(result.spring_stiffness[compression] == ctl.compression_stiffness)


def test_height_control_counts_the_preloads_work(paper_run):
    """The decompression stiffness is chosen so that the spring's energy over the
    compression Delta, F_p Delta + K Delta^2 / 2, lifts the point mass to ``apex_height``.
    The preload's share, F_p Delta, is about 4 J (3.7 cm of apex for 10.9 kg): left out,
    every apex would be that much too high. From hop 2 each apex is within 2 cm of the
    target (the hip's height counts the legs' swing, which the energy balance leaves out)."""
    result, metrics = paper_run
    target = result.record.controller_params.apex_height
    apex = np.array([h.apex_height for h in metrics.hops[1:]])
    assert np.all(np.abs(apex - target) < 0.02), apex


def test_foot_lands_at_a_fraction_of_the_hips_velocity(paper_run):
    """The landing's ground-speed match: at the last sample before the first contact force
    of each hop, the foot (whose velocity is (xdot, zdot) of q) moves at (1 - landing_match)
    of the hip's velocity, to within the ballistic prediction's error."""
    result, _ = paper_run
    r = result.record.flight_plan.landing_match
    loaded = result.contact_force[:, :, 1].sum(axis=1) > 0.0
    first = np.flatnonzero(loaded[1:] & ~loaded[:-1])  # the sample before each contact
    assert first.size >= 40
    foot = np.hypot(result.v[first, 0], result.v[first, 1])
    hip = np.hypot(result.hip_velocity[first, 0], result.hip_velocity[first, 1])
    ratio = foot[1:] / hip[1:]  # from hop 2: hop 1 lands from the drop at rest
    assert np.all(np.abs(ratio - (1.0 - r)) < 0.05), ratio


def test_hip_acceleration_follows_the_commanded_force(paper_run):
    """The stance law aims the force on the hip by eq. (22) read backwards; with light legs
    the hip's measured acceleration points the same way, so eq. (22) evaluated on the
    kinematics meets the ground where the commanded force's line does, to within the legs'
    own inertia (0.9 of 10.9 kg). Checked once the landing's transient is over (20 ms) and
    the spring carries at least 30 % of the weight, from hop 2."""
    result, metrics = paper_run
    weight = result.record.total_mass * G
    since = _time_since_touchdown(result, metrics.hops[1:])
    sel = (since >= 0.02) & (result.spring_force[:, 1] >= 0.3 * weight)
    hip, F = result.hip[sel], result.spring_force[sel]
    commanded = hip[:, 0] - F[:, 0] * hip[:, 1] / F[:, 1]
    gap = np.abs(result.zmp_point_mass[sel] - commanded)
    assert sel.sum() > 1000
    assert np.median(gap) < 0.015 and gap.max() < 0.05, (np.median(gap), gap.max())


def test_contact_forces_unilateral_and_inside_friction_cone(paper_run):
    result, _ = paper_run
    f = result.contact_force
    mu = result.record.ground.friction_coefficient
    assert np.all(f[..., 1] >= 0.0)
    assert np.all(np.abs(f[..., 0]) <= mu * f[..., 1] + 1e-9)


def test_foot_parallel_to_ground_at_every_touchdown(paper_run):
    _, metrics = paper_run
    for hop in metrics.hops:
        assert abs(hop.beta_at_touchdown) < BETA_TOUCHDOWN_BOUND, hop


def test_knee_torque_is_the_largest(paper_run):
    result, _ = paper_run
    peak = np.abs(result.tau).max(axis=0)
    assert peak[1] > peak[0] and peak[1] > peak[2], peak


def test_com_stays_close_to_the_hip(paper_run):
    result, _ = paper_run
    # Fig. 6: the legs weigh 0.9 of 10.9 kg, so the CoM is within a few cm of the hip.
    gap = np.linalg.norm(result.com - result.hip, axis=1)
    assert gap.max() < 0.06, gap.max()


def test_hopping_in_place_drift_below_0p05(in_place_run):
    result, metrics = in_place_run
    assert result.status == "completed", result.message
    speeds = metrics.mean_speeds
    # After the transient of the drop (10 hops), every hop's mean speed is below 0.05 m/s.
    assert np.all(np.abs(speeds[10:]) < 0.05), speeds


@pytest.mark.parametrize("speed", [0.25, 0.5, 1.5])
def test_other_desired_speeds_are_reached(speed):
    cfg = get_scenario("paper")
    cfg = cfg.with_changes(
        controller=ControllerParams(desired_speed=speed), sim=SimParams(duration=12.0)
    )
    result = cfg.run()
    metrics = hop_metrics(result)
    assert result.status == "completed", result.message
    assert np.all(np.abs(metrics.mean_speeds[-10:] - speed) <= 0.1), metrics.mean_speeds


def test_leg_inverse_kinematics_reaches_the_target():
    rng = np.random.default_rng(3)
    for _ in range(50):
        L = rng.uniform(0.2, 0.58)
        a = rng.uniform(-0.6, 0.6)
        dx, dz = L * math.sin(a), L * math.cos(a)
        psi1, psi2 = leg_inverse_kinematics(dx, dz, 0.3, 0.3)
        x = 0.3 * math.sin(psi1) + 0.3 * math.sin(psi2)
        z = 0.3 * math.cos(psi1) + 0.3 * math.cos(psi2)
        assert (x, z) == pytest.approx((dx, dz), abs=1e-12)
        assert psi1 > psi2  # the knee bends forward


def test_literal_paper_stiffness_switch_adds_energy():
    """With height control off (the paper's literal K_s2), the stance returns more energy
    than it took: the first hop, from a drop at rest, rises above the height it fell from
    (with the ground's damping, no passive bounce can), and the robot does not keep hopping."""
    cfg = get_scenario("paper").with_changes(
        controller=ControllerParams(height_control=False, desired_speed=0.0),
        sim=SimParams(duration=3.0),
    )
    result = cfg.run()
    metrics = hop_metrics(result)
    start_height = result.hip[0, 1]
    assert metrics.hops[0].apex_height > start_height + 0.1, (metrics.hops[0], start_height)
    assert result.status == "fell", result.message
    # With height control (the default) the same hop is held near apex_height.
    regulated = hop_metrics(get_scenario("paper").with_changes(sim=SimParams(duration=1.0)).run())
    assert regulated.hops[0].apex_height < start_height


def test_one_run_builds_the_leg_chain_once(monkeypatch) -> None:
    """The engine, the controller's sensor, the hop record and the derived channels share
    the model's one chain (they built three of their own)."""
    from hopperpin import load_model
    from hopperpin.robot import chain as chain_module

    built = []
    original = chain_module.Chain.__init__

    def counting(self, hopper):
        built.append(hopper)
        original(self, hopper)

    monkeypatch.setattr(chain_module.Chain, "__init__", counting)
    cfg = get_scenario("paper").with_overrides({"sim.duration": 0.2})
    hopper = load_model()  # a fresh model: no chain yet
    result = cfg.run(hopper)
    reference = Simulator(
        hopper, cfg.build_controller(hopper), cfg.ground, cfg.sim, engine="reference"
    ).run(np.array(cfg.initial.q))
    assert result.status == reference.status == "completed"
    assert built == [hopper]
