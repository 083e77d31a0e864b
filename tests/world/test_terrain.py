"""Ground profiles and pushes against independent references.

References: brute-force distances to the profile's polyline (numpy, every segment);
the flat run, which the flat profile in every spelling must equal bit for bit; the
readable reference engine, which the compiled one must equal bit for bit on slopes,
steps, rough ground and pushes; Newton's law for the whole robot from Pinocchio's
centroidal maps (the logged contact forces and pushes account for the momentum, step
by step); the energy ledger; Coulomb's law for a rigid block on an incline; the
ballistic flight of the centre of mass under a known push; and the translation
invariance of a controller that measures heights from its footholds.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from hopperpin import ConfigError, HopperModel, ParameterError
from hopperpin.control.passive import JointHold, ZeroTorque
from hopperpin.engine.results import SimResult
from hopperpin.engine.sim import Simulator, simulate
from hopperpin.params import GroundParams, GroundProfile, Push, SimParams
from hopperpin.robot.chain import Chain
from hopperpin.run.config import dump_config, load_config
from hopperpin.run.scenarios import RunConfig, get_scenario
from hopperpin.world.terrain import Terrain, polyline
from tests.oracles.twins import assert_identical

SLOPE = {"ground.profile.kind": "slope", "ground.profile.angle": 0.03, "ground.profile.start": 0.5}
STEPS = {"ground.profile.kind": "steps", "ground.profile.steps": [[0.9, 0.03], [2.0, -0.01]]}
ROUGH = {
    "ground.profile.kind": "rough",
    "ground.profile.amplitude": 0.015,
    "ground.profile.wavelength": 0.15,
    "ground.profile.start": 0.4,
}
PUSHES = {
    "pushes": [
        {"force": [40.0, 15.0], "duration": 0.08, "phase": "compression", "hop": 2},
        {"force": [-30.0, 0.0], "duration": 0.1, "phase": "flight", "hop": 2, "delay": 0.02},
        {"force": [0.0, -25.0], "duration": 0.05, "start": 0.6},
    ]
}


def run(cfg: RunConfig, hopper: HopperModel, engine: str = "compiled") -> SimResult:
    s = Simulator(
        hopper, cfg.build_controller(hopper), cfg.ground, cfg.sim, pushes=cfg.pushes, engine=engine
    )
    return s.run(np.array(cfg.initial.q), np.array(cfg.initial.v))


def paper(**overrides) -> RunConfig:
    return get_scenario("paper").with_overrides({"sim.log_every": 1, **overrides})


# --------------------------------------------------------------------------- geometry
def _brute_force(xs, zs, x, z):
    """Unsigned distance from (x, z) to the polyline, and the nearest point, over every
    segment (the end segments extended 10 m)."""
    xs, zs = np.array(xs, float), np.array(zs, float)
    ax, az, bx, bz = xs[:-1], zs[:-1], xs[1:], zs[1:]
    # Extend the end segments as the profile does.
    d0 = np.array([bx[0] - ax[0], bz[0] - az[0]])
    ax[0], az[0] = ax[0] - 10 * d0[0], az[0] - 10 * d0[1]
    d1 = np.array([bx[-1] - ax[-1], bz[-1] - az[-1]])
    bx[-1], bz[-1] = bx[-1] + 10 * d1[0], bz[-1] + 10 * d1[1]
    ux, uz = bx - ax, bz - az
    s = np.clip(((x - ax) * ux + (z - az) * uz) / (ux * ux + uz * uz), 0.0, 1.0)
    cx, cz = ax + s * ux, az + s * uz
    d = np.hypot(x - cx, z - cz)
    k = int(np.argmin(d))
    return float(d[k]), float(cx[k]), float(cz[k])


@pytest.mark.parametrize(
    "profile",
    [
        GroundProfile(kind="slope", angle=0.3, start=0.2),
        GroundProfile(kind="steps", steps=((0.1, 0.05), (0.3, -0.04), (0.32, 0.0))),
        GroundProfile(kind="rough", amplitude=0.03, wavelength=0.05, start=-0.2, length=1.0),
    ],
)
def test_distance_above_the_ground_is_the_nearest_point_of_the_polyline(profile) -> None:
    """Above the surface, locate gives the Euclidean distance to the polyline (segment or
    vertex) and its nearest point, and a unit normal with point = nearest + distance n."""
    terrain = Terrain(profile)
    xs, zs = polyline(profile)
    rng = np.random.default_rng(1)
    checked = 0
    for x, dz in zip(rng.uniform(-0.3, 0.8, 4000), rng.uniform(0.0, 0.04, 4000), strict=True):
        z = terrain.height(x) + dz
        c = terrain.locate(x, z)
        d, cx, cz = _brute_force(xs, zs, x, z)
        if d > 0.04:  # beyond locate's search margin: nearer features do not exist
            continue
        assert c.distance == pytest.approx(d, abs=1e-12)
        assert math.hypot(c.n_x, c.n_z) == pytest.approx(1.0, abs=1e-12)
        assert (c.c_x, c.c_z) == pytest.approx((cx, cz), abs=1e-9)
        assert (c.c_x + c.distance * c.n_x, c.c_z + c.distance * c.n_z) == pytest.approx(
            (x, z), abs=1e-12
        )
        checked += 1
    assert checked > 3000


@pytest.mark.parametrize(
    "profile",
    [
        GroundProfile(kind="slope", angle=-0.2, start=0.5),
        GroundProfile(kind="steps", steps=((1.0, 0.05), (2.0, -0.04))),
        GroundProfile(kind="rough", amplitude=0.03, wavelength=0.05, start=-0.2, length=1.0),
    ],
)
def test_a_section_is_the_surface_over_its_span(profile) -> None:
    """The section over [a, b] starts at a and ends at b; between its vertices it is the
    profile's height at every x (sampled, a face seen from either side), and it keeps
    both vertices of a face at either end of the span."""
    terrain = Terrain(profile)
    for a, b in ((-3.0, 4.0), (1.0, 3.0), (0.3, 0.31), (-10.0, -9.0), (5.0, 9.0)):
        xs, zs = terrain.section(a, b)
        assert xs[0] == a and xs[-1] == b and np.all(np.diff(xs) >= 0)
        for x in np.linspace(a, b, 1001):
            i = min(max(int(np.searchsorted(xs, x, side="right")) - 1, 0), len(xs) - 2)
            while xs[i + 1] == xs[i]:  # a face: the segment after it
                i += 1
            z = zs[i] + (zs[i + 1] - zs[i]) * (x - xs[i]) / (xs[i + 1] - xs[i])
            near = terrain.height(x), terrain.height(x - 1e-12), terrain.height(x + 1e-12)
            assert min(abs(z - h) for h in near) < 1e-9, (a, b, x)
    if profile.kind == "steps":
        xs, zs = terrain.section(1.0, 3.0)  # a face at the span's start, and one inside
        assert (xs[:2].tolist(), zs[:2].tolist()) == ([1.0, 1.0], [0.0, 0.05])
        assert (xs[2:4].tolist(), zs[2:4].tolist()) == ([2.0, 2.0], [0.05, -0.04])
    with pytest.raises(ValueError, match="span"):
        terrain.section(1.0, 1.0)
    assert not terrain.is_flat and Terrain(GroundProfile(kind="slope", angle=0.0)).is_flat


def test_penetration_is_along_the_face_the_point_is_least_deep_behind() -> None:
    """Inside the ground, the distance is minus the depth behind the nearest face, along
    that face's normal: on a slope its perpendicular depth; at the foot of a step, the
    shallower of the floor and the face."""
    th = 0.3
    slope = Terrain(GroundProfile(kind="slope", angle=th, start=0.0))
    c = slope.locate(0.5, math.tan(th) * 0.5 - 0.01)
    assert c.distance == pytest.approx(-0.01 * math.cos(th), abs=1e-15)
    assert (c.n_x, c.n_z) == pytest.approx((-math.sin(th), math.cos(th)), abs=1e-15)
    step = Terrain(GroundProfile(kind="steps", steps=((1.0, 0.05),)))
    floor = step.locate(0.99, -0.002)  # 2 mm below the floor, 10 mm from the face
    assert (floor.distance, floor.n_x, floor.n_z) == pytest.approx((-0.002, 0.0, 1.0))
    face = step.locate(1.001, 0.01)  # 1 mm into the face, 40 mm below the step's top
    assert (face.distance, face.n_x, face.n_z) == pytest.approx((-0.001, -1.0, 0.0))
    top = step.locate(1.2, 0.049)
    assert (top.distance, top.n_x, top.n_z) == pytest.approx((-0.001, 0.0, 1.0))


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"kind": "slope", "angle": math.pi / 2}, "angle"),
        ({"kind": "slope", "angle": -2.0}, "angle"),
        ({"kind": "slope", "angle": math.nan}, "angle"),
        ({"kind": "steps", "steps": ((1.0, math.inf),)}, "steps"),
        ({"kind": "steps", "steps": ((1.0, 0.1), (0.5, 0.0))}, "steps"),
        ({"kind": "steps", "steps": ((1.0, 0.1), (1.0, 0.0))}, "steps"),
        ({"kind": "steps", "steps": ((1.0,),)}, "steps"),
        ({"kind": "rough", "amplitude": -0.01}, "amplitude"),
        ({"kind": "rough", "wavelength": 0.0}, "wavelength"),
        ({"kind": "hills"}, "kind"),
    ],
)
def test_bad_profiles_are_refused_with_the_field_named(changes, field) -> None:
    with pytest.raises(ParameterError) as info:
        GroundProfile(**changes)
    assert info.value.field == field
    assert f"GroundProfile.{field} = " in str(info.value)
    overrides = {f"ground.profile.{k}": v for k, v in changes.items()}
    with pytest.raises(ParameterError) as info:
        get_scenario("paper").with_overrides(overrides)
    assert info.value.field == f"ground.profile.{field}"


@pytest.mark.parametrize(
    ("push", "field"),
    [
        ({"force": [1.0, math.nan], "start": 0.0}, "pushes[0].force"),
        ({"force": [1.0, 2.0, 3.0], "start": 0.0}, "pushes[0].force"),
        ({"force": [1.0, 0.0]}, "pushes[0].start"),
        ({"force": [1.0, 0.0], "start": 1.0, "phase": "flight"}, "pushes[0].start"),
        ({"force": [1.0, 0.0], "phase": "landing"}, "pushes[0].phase"),
        ({"force": [1.0, 0.0], "phase": "flight", "hop": 0}, "pushes[0].hop"),
        ({"force": [1.0, 0.0], "start": 0.0, "duration": 0.0}, "pushes[0].duration"),
        ({"force": [1.0, 0.0], "start": 0.0, "magnitude": 3.0}, "pushes[0].magnitude"),
    ],
)
def test_bad_pushes_are_refused_with_the_field_named(push, field, tmp_path) -> None:
    with pytest.raises(ParameterError) as info:
        get_scenario("paper").with_overrides({"pushes": [push]})
    assert info.value.field == field
    assert str(info.value).startswith(f"{field} = ")
    # The same from a file: the error names the file too.
    lines = ["[[pushes]]"] + [
        f"{k} = {v!r}".replace("'", '"').replace("nan", "nan") for k, v in push.items()
    ]
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.field == field and str(path) in str(info.value)


def test_profiles_and_pushes_survive_a_file_and_a_results_file(tmp_path, hopper) -> None:
    cfg = paper(**STEPS, **PUSHES).with_overrides({"sim.duration": 0.7, "name": "x"})
    path = tmp_path / "x.toml"
    path.write_text(dump_config(cfg))
    assert load_config(path) == cfg
    result = cfg.run(hopper)
    result.save(tmp_path / "run")
    back = SimResult.load(tmp_path / "run")
    assert back.record.ground == cfg.ground
    assert back.record.pushes == cfg.pushes


# --------------------------------------------------------------------------- flat
def test_flat_profile_in_every_spelling_equals_the_flat_run(hopper) -> None:
    """No steps, a level slope and rough ground of zero amplitude are the flat floor:
    every channel equal bit for bit (the flat profile itself is the paper's ground)."""
    flat = run(paper(**{"sim.duration": 2.0}), hopper)
    assert flat.status == "completed" and len(flat.hops) >= 3
    for spelling in (
        {"ground.profile.kind": "steps"},
        {"ground.profile.kind": "slope", "ground.profile.angle": 0.0, "ground.profile.start": 0.3},
        {"ground.profile.kind": "rough", "ground.profile.amplitude": 0.0},
    ):
        other = run(paper(**{"sim.duration": 2.0}, **spelling), hopper)
        for name in flat.arrays:
            assert np.array_equal(flat.arrays[name], other.arrays[name], equal_nan=True), (
                spelling,
                name,
            )
    np.testing.assert_array_equal(flat.contact_normal[1:, :, 1], 1.0)
    np.testing.assert_array_equal(flat.push_force, 0.0)


# --------------------------------------------------------------------------- engines
@pytest.mark.parametrize(
    ("overrides", "duration"),
    [
        ({**SLOPE, "controller.heights_from_foothold": True}, 1.6),
        (STEPS, 1.6),
        (ROUGH, 1.4),
        (PUSHES, 1.3),
        ({**SLOPE, **PUSHES, "sim.integrator": "semi_implicit_euler"}, 1.0),
        ({**STEPS, "sim.integrator": "linearly_implicit_euler", "sim.dt": 5e-4}, 1.0),
    ],
    ids=["slope", "steps", "rough", "pushes", "euler", "implicit"],
)
def test_compiled_engine_equals_the_reference_on_the_world(hopper, overrides, duration) -> None:
    overrides = {"sim.control_period": overrides.get("sim.dt", 1e-4), **overrides}
    cfg = paper(**overrides, **{"sim.duration": duration})
    compiled, reference = run(cfg, hopper), run(cfg, hopper, "reference")
    assert compiled.status == "completed"
    assert_identical(compiled, reference)
    np.testing.assert_array_equal(compiled.hops, reference.hops)


# --------------------------------------------------------------------------- balances
def _centroidal(hopper: HopperModel, result: SimResult):
    model, data = hopper.model, hopper.create_data()
    n = len(result)
    p, A, drift = np.empty((n, 2)), np.empty((n, 2, 6)), np.empty((n, 2))
    zero = np.zeros(6)
    for k in range(n):
        dh = pin.computeCentroidalMomentumTimeVariation(model, data, result.q[k], result.v[k], zero)
        drift[k] = dh.linear[[0, 2]]
        p[k] = data.hg.linear[[0, 2]]
        A[k] = pin.computeCentroidalMap(model, data, result.q[k])[[0, 2]]
    return p, A, drift


@pytest.mark.parametrize(
    "world", [SLOPE, STEPS, {**ROUGH, **PUSHES}], ids=["slope", "steps", "rough+pushes"]
)
def test_logged_forces_and_pushes_are_newtons_law_step_by_step(hopper, world) -> None:
    """With semi-implicit Euler, a_k = (v_k+1 - v_k)/dt, and Newton's law for the whole
    robot, A(q_k) a_k + Adot v_k = sum f + f_push + m g, holds at every step to rounding
    with the logged world-frame contact forces and push of that step: the forces the
    law computed along the local normals are the ones that acted. The impulse channels
    grow by force times dt.

    Except in the steps where the controller switches phase: those are split at the
    located event into two sub-steps, each with its own forces; the log holds the
    second's forces and the impulses both sub-steps' (the midpoint test below checks
    the impulses over whole runs)."""
    cfg = paper(**world, **{"sim.duration": 1.3, "sim.integrator": "semi_implicit_euler"})
    result = run(cfg, hopper)
    assert result.status == "completed"
    assert np.any(result.contact_normal[:, :, 0] != 0.0) or "pushes" in world
    dt, m, g = cfg.sim.dt, hopper.total_mass, hopper.gravity
    p, A, drift = _centroidal(hopper, result)
    np.testing.assert_allclose(p, m * result.com_velocity, rtol=0, atol=1e-12)
    whole = result.phase[1:] == result.phase[:-1]  # steps not split by an event
    assert 0 < np.count_nonzero(~whole) <= 3 * len(result.hops) + 3
    force = result.contact_force[1:].sum(axis=1) + result.push_force[1:] + [0.0, -m * g]
    step = np.einsum("kij,kj->ki", A[:-1], np.diff(result.v, axis=0)) + dt * drift[:-1]
    np.testing.assert_allclose(step[whole], dt * force[whole], rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        np.diff(result.contact_impulse, axis=0)[whole],
        result.contact_force[1:][whole] * dt,
        rtol=0,
        atol=1e-12,
    )
    np.testing.assert_allclose(
        np.diff(result.push_impulse, axis=0)[whole],
        result.push_force[1:][whole] * dt,
        rtol=0,
        atol=1e-12,
    )


@pytest.mark.parametrize("world", [SLOPE, STEPS, PUSHES], ids=["slope", "steps", "pushes"])
def test_momentum_and_energy_ledgers_close_with_the_midpoint_scheme(hopper, world) -> None:
    """The default scheme, over a few hops: the momentum from Pinocchio's centroidal map
    changes by the logged impulses and gravity, and T + V by the work of the torques, the
    contacts and the pushes, both to the scheme's O(dt^2): a residual that falls by about
    4 when dt halves (3 to 5.5), below 1e-4 of the largest impulse and of the energy that
    flowed (observed at dt = 1e-4: momentum 2e-5 to 3e-5, energy 1e-5 to 2e-5)."""
    m, g = hopper.total_mass, hopper.gravity
    momentum, energy = {}, {}
    for dt in (1e-4, 5e-5):
        cfg = paper(**world, **{"sim.duration": 1.3, "sim.dt": dt})
        r = run(cfg, hopper)
        assert r.status == "completed"
        p, _, _ = _centroidal(hopper, r)
        impulse = r.contact_impulse.sum(axis=1) + r.push_impulse
        err = p - p[0] - impulse - np.outer(r.t, [0.0, -m * g])
        momentum[dt] = np.abs(err).max() / np.abs(impulse).max()
        e = r.kinetic_energy + r.potential_energy
        ledger = e - e[0] - r.actuator_work - r.contact_work - r.push_work
        flow = sum(np.abs(np.diff(w)).sum() for w in (r.actuator_work, r.contact_work, r.push_work))
        energy[dt] = np.abs(ledger).max() / flow
    assert momentum[1e-4] < 1e-4 and energy[1e-4] < 1e-4, (momentum, energy)
    assert 3.0 <= momentum[1e-4] / momentum[5e-5] <= 5.5, momentum
    assert 3.0 <= energy[1e-4] / energy[5e-5] <= 5.5, energy


# --------------------------------------------------------------------------- physics
def _block_on_incline(hopper: HopperModel, angle: float, mu: float, duration: float):
    """The robot held stiff (joints at their angles, the leg upright), its foot flat on an
    incline of ``angle``, let go at rest."""
    ground = GroundParams(
        friction_coefficient=mu, profile=GroundProfile(kind="slope", angle=angle, start=-5.0)
    )
    q = [0.0, 0.0, -angle, math.pi / 6 + angle, -math.pi / 3, math.pi / 6]
    heel = Chain(hopper).evaluate(q, [0.0] * 6).soles[0]
    q[1] = math.tan(angle) * (heel[0] + 5.0) - heel[1]  # the heel on the surface
    hold = JointHold(kp=1000.0, kd=10.0)
    sim = SimParams(duration=duration, log_every=10)
    return simulate(hopper, hold, np.array(q), ground=ground, sim=sim)


@pytest.mark.parametrize("degrees", [8.0, 15.0])
def test_a_block_below_the_friction_angle_stays_put(hopper, degrees) -> None:
    """tan(angle) < mu = 0.3 (friction angle 16.7 deg): after the first settling the
    soles move along the incline by less than the deflection of one tangential ground
    spring carrying the whole weight's slope component, m g sin(angle) / K_t. Well below
    the friction angle both stick throughout; near it the held robot's slow rocking
    makes the lighter-loaded sole slip now and then, by micrometres."""
    th, mu = math.radians(degrees), 0.3
    r = _block_on_incline(hopper, th, mu, 2.0)
    assert r.status == "completed"
    along = r.contact_points[:, :, 0] * math.cos(th) + r.contact_points[:, :, 1] * math.sin(th)
    after = along[r.t >= 0.5]
    bound = hopper.total_mass * hopper.gravity * math.sin(th) / GroundParams().tangential_stiffness
    assert np.all(after.max(axis=0) - after.min(axis=0) < bound)
    if degrees < 10.0:
        np.testing.assert_array_equal(r.contact_mode[r.t >= 0.5], 1)  # stick


@pytest.mark.parametrize("degrees", [20.0, 25.0])
def test_a_block_above_the_friction_angle_slides_at_coulombs_acceleration(hopper, degrees):
    """tan(angle) > mu: both soles slip, and the centre of mass accelerates down the
    incline at g (sin(angle) - mu cos(angle)), the rigid block's (the held joints flex
    a little: within 0.3 %)."""
    th, mu = math.radians(degrees), 0.3
    r = _block_on_incline(hopper, th, mu, 1.5)
    assert r.status == "completed"
    sliding = r.t >= 0.5
    np.testing.assert_array_equal(r.contact_mode[sliding], 2)  # slip
    along = r.com_velocity[:, 0] * math.cos(th) + r.com_velocity[:, 1] * math.sin(th)
    rate = np.polyfit(r.t[sliding], along[sliding], 1)[0]
    expected = -hopper.gravity * (math.sin(th) - mu * math.cos(th))
    assert rate == pytest.approx(expected, rel=3e-3)


def test_a_push_in_flight_changes_the_momentum_by_its_impulse(hopper) -> None:
    """In the air the push and gravity are the only external forces: the centre of mass
    follows v(t) = (F/m) T_push(t) - g t, closed form. The limp legs swing under the
    push, so the scheme's momentum is exact only to its O(dt^2) (the centroidal map moves
    within a step): the error falls by 4 when dt halves. The push's impulse is exact, and
    its work is the change of T + V to the same order."""
    push = Push(force=(35.0, 20.0), start=0.05, duration=0.1)
    q0 = np.array([0.0, 2.0, 0.0, math.pi / 6, -math.pi / 3, math.pi / 6])
    m, g = hopper.total_mass, hopper.gravity
    errors, ledgers = [], []
    for dt in (1e-4, 5e-5):
        sim = SimParams(dt=dt, duration=0.3, log_every=1)
        r = simulate(hopper, ZeroTorque(), q0, sim=sim, pushes=[push])
        assert r.status == "completed" and not np.any(r.contact_mode)
        acting = np.clip(r.t - 0.05, 0.0, 0.1)
        expected = np.column_stack([35.0 * acting / m, 20.0 * acting / m - g * r.t])
        errors.append(np.abs(r.com_velocity - expected).max())
        assert r.push_impulse[-1] == pytest.approx((3.5, 2.0), abs=1e-12)
        e = r.kinetic_energy + r.potential_energy
        ledgers.append(abs(r.push_work[-1] - (e[-1] - e[0])) / r.push_work[-1])
    assert errors[0] < 1e-6 and 3.0 <= errors[0] / errors[1] <= 5.5, errors
    assert ledgers[0] < 1e-6 and 3.0 <= ledgers[0] / ledgers[1] <= 5.5, ledgers


def test_a_phase_timed_push_starts_when_its_hop_enters_that_phase(hopper) -> None:
    """Hop 2's compression push starts at the event that begins it, located inside its
    step: that step logs the push's mean over the step, a fraction of it; hop 2's flight
    push starts 20 ms after its lift-off. Each delivers force times duration, to a step."""
    cfg = paper(**PUSHES, **{"sim.duration": 1.3})
    r = run(cfg, hopper)
    dt = cfg.sim.dt
    fx, fz = r.push_force[:, 0], r.push_force[:, 1]
    entries = {
        phase: r.t[1:][(r.phase[1:] == phase) & (r.phase[:-1] != phase)] for phase in (0, 1, 2)
    }
    forward = np.flatnonzero(fx > 0.0)
    assert r.t[forward[0]] == entries[1][1]  # the second entry into compression
    assert 0.0 < fx[forward[0]] < 40.0  # the part of its step after the event
    np.testing.assert_array_equal(fx[forward[1:]], 40.0)
    assert fx[forward].sum() * dt == pytest.approx(40.0 * 0.08, abs=40.0 * dt)
    backward = np.flatnonzero(fx < 0.0)
    assert 0.0 <= r.t[backward[0]] - (entries[0][1] + 0.02) <= dt  # hop 2's flight, + 20 ms
    assert len(backward) == pytest.approx(1000, abs=1)
    np.testing.assert_array_equal(fx[backward], -30.0)
    down = np.flatnonzero(fz < 0.0)
    # The sample after a step logs it: the first step whose middle is past 0.6 s ends at 0.6 + dt.
    assert r.t[down[0]] == pytest.approx(0.6 + dt, abs=1e-12)
    assert len(down) == pytest.approx(500, abs=1)
    # The impulse channel is what they delivered.
    assert r.push_impulse[-1, 0] == pytest.approx(40.0 * 0.08 - 30.0 * 0.1, abs=50.0 * dt)


# --------------------------------------------------------------------------- controller
def test_a_step_is_felt_where_it_is(hopper) -> None:
    """Dropped onto a 6 cm platform, the soles touch where it is: the first contact comes
    at the fall time to the platform's height, sqrt(2 (h0 - 0.06) / g), not to z = 0."""
    ground = GroundParams(profile=GroundProfile(kind="steps", steps=((-1.0, 0.06),)))
    q0 = np.array([0.0, 0.25, 0.0, math.pi / 6, -math.pi / 3, math.pi / 6])
    r = simulate(
        hopper, JointHold(kp=1000.0, kd=10.0), q0, ground=ground, sim=SimParams(duration=0.3)
    )
    sole = 0.25 - 0.05  # the soles are 5 cm below the ankle
    expected = math.sqrt(2.0 * (sole - 0.06) / hopper.gravity)
    assert r.events["t"][0] == pytest.approx(expected, abs=2e-4)


def test_heights_from_footholds_make_the_gait_translation_invariant(hopper) -> None:
    """On ground raised everywhere by 5 cm, the foothold-referenced controller hops as on
    the floor, 5 cm higher; the paper's, which aims at apex heights above z = 0, does not."""
    raised = {"ground.profile.kind": "steps", "ground.profile.steps": [[-50.0, 0.05]]}
    lift = [0.0, 0.05, 0.0, 0.0, 0.0, 0.0]
    for foothold in (True, False):
        base = paper(**{"sim.duration": 3.0, "controller.heights_from_foothold": foothold})
        up = base.with_overrides(
            {**raised, "initial.q": (np.array(base.initial.q) + lift).tolist()}
        )
        a, b = run(base, hopper), run(up, hopper)
        assert a.status == "completed"
        if foothold:
            assert b.status == "completed"
            assert np.abs(b.hip - a.hip - [0.0, 0.05]).max() < 1e-6
        else:  # it aims 5 cm lower above its ground, and falls
            assert b.status == "fell"
    assert replace(base.controller, heights_from_foothold=False) == get_scenario("paper").controller


@pytest.mark.parametrize("height", [-0.4, 0.4])
def test_a_fall_is_judged_above_the_ground_beneath_the_hip(hopper, height) -> None:
    """The fall threshold is the hip's height above the ground under it: held upright on
    ground 0.4 m below z = 0 the robot stands (its hip below 0.25 m in the world); limp on
    ground 0.4 m above, it falls (its hip never below 0.4 m in the world)."""
    ground = GroundParams(profile=GroundProfile(kind="steps", steps=((-50.0, height),)))
    q0 = np.array([0.0, height + 0.051, 0.0, math.pi / 6, -math.pi / 3, math.pi / 6])
    controller = JointHold(kp=1000.0, kd=10.0) if height < 0 else ZeroTorque()
    r = simulate(hopper, controller, q0, ground=ground, sim=SimParams(duration=1.5))
    if height < 0:
        assert r.status == "completed" and r.hip[:, 1].max() < 0.25
    else:
        assert r.status == "fell" and r.hip[:, 1].min() > 0.4
        assert "hip height" in r.message


def test_a_profile_kind_without_a_builder_is_an_error_not_rough_ground() -> None:
    """Every declared kind has its builder, and a kind without one is refused (it was
    once built as rough ground)."""
    from hopperpin.params import PROFILE_KINDS
    from hopperpin.world.terrain import PROFILE_BUILDERS, polyline

    assert set(PROFILE_BUILDERS) == set(PROFILE_KINDS)
    profile = GroundProfile()
    object.__setattr__(profile, "kind", "lava")  # past the dataclass's own check
    with pytest.raises(ParameterError, match=r"GroundProfile.kind = 'lava': no polyline"):
        polyline(profile)
