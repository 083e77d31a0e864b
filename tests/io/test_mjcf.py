"""The MJCF export: MuJoCo compiles it, and its rigid-body dynamics are Pinocchio's.

The model's mass matrix, bias forces and kinematics are computed by MuJoCo
from the exported file and compared with Pinocchio's on the URDF at random
configurations. The MuJoCo tests skip only when MuJoCo is not importable
(``pip install 'hopperpin[mujoco]'``; ``make`` and CI install it).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from hopperpin import HopperModel, ParameterError, cli, get_scenario
from hopperpin.io.mjcf import (
    GROUND_MARGIN,
    MujocoContact,
    body_inverse_weight,
    foot_inverse_weight,
    to_mjcf,
    write_mjcf,
)
from hopperpin.params import GroundParams, GroundProfile
from hopperpin.world.terrain import Terrain

#: Two evaluations of the same rigid-body quantities in double precision.
RTOL_RIGID = 1e-10


@pytest.fixture(scope="module")
def mujoco():
    return pytest.importorskip(
        "mujoco", reason="MuJoCo is not installed (pip install 'hopperpin[mujoco]')"
    )


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The file ``hopperpin export --mjcf`` writes."""
    path = tmp_path_factory.mktemp("mjcf") / "hopper.xml"
    assert cli.main(["export", "--mjcf", str(path)]) == 0
    return path


def test_mujoco_compiles_the_export_and_its_mass_matrix_is_pinocchios(
    mujoco, hopper: HopperModel, exported: Path
) -> None:
    m = mujoco.MjModel.from_xml_path(str(exported))
    d = mujoco.MjData(m)
    assert (m.nq, m.nv, m.nu) == (6, 6, 3)
    assert float(np.sum(m.body_mass)) == pytest.approx(hopper.total_mass, rel=1e-12)
    np.testing.assert_array_equal(m.opt.gravity, hopper.model.gravity.linear)
    data = hopper.create_data()
    rng = np.random.default_rng(16)
    configurations = [np.zeros(6), np.array([0, 0.5, 0, np.pi / 6, -np.pi / 3, np.pi / 6])]
    configurations += [rng.uniform(-2.0, 2.0, 6) for _ in range(10)]
    for q in configurations:
        v = rng.uniform(-3.0, 3.0, 6)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        M = np.zeros((6, 6))
        mujoco.mj_fullM(m, d, M)
        M_pin = pin.crba(hopper.model, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        assert np.linalg.norm(M - M_pin) <= RTOL_RIGID * np.linalg.norm(M_pin), q
        nle = pin.nonLinearEffects(hopper.model, data, q, v)
        assert np.linalg.norm(d.qfrc_bias - nle) <= RTOL_RIGID * np.linalg.norm(nle), q
        pin.framesForwardKinematics(hopper.model, data, q)
        for name, fid in (("heel", hopper.heel_frame), ("toe", hopper.toe_frame)):
            np.testing.assert_allclose(
                d.site_xpos[m.site(name).id], data.oMf[fid].translation, atol=1e-13
            )


#: MJCF body -> the Pinocchio joint that carries it.
BODY_JOINTS = {"foot": "base_pitch", "ankle_link": "ankle", "knee_link": "knee", "hip_link": "hip"}


def test_inverse_weights_are_mujocos(mujoco, hopper: HopperModel, exported: Path) -> None:
    """A_d, computed from Pinocchio without MuJoCo, is the compiled model's body_invweight0."""
    m = mujoco.MjModel.from_xml_path(str(exported))
    compiled = float(m.body_invweight0[m.body("foot").id, 0])
    assert foot_inverse_weight(hopper) == pytest.approx(compiled, rel=1e-10)
    for body, joint in BODY_JOINTS.items():
        compiled = float(m.body_invweight0[m.body(body).id, 0])
        weight = body_inverse_weight(hopper, hopper.model.getJointId(joint))
        assert weight == pytest.approx(compiled, rel=1e-10), body


def test_ground_constants_are_mapped_into_the_contact(
    mujoco, hopper: HopperModel, tmp_path: Path
) -> None:
    """solref = -(1 - d) A_d (K_n, D_n), A_d that of the pair's body: doubling K_n doubles
    the solver stiffness."""
    soft = mujoco.MjModel.from_xml_string(to_mjcf(hopper, GroundParams(normal_stiffness=2e4)))
    hard = mujoco.MjModel.from_xml_string(to_mjcf(hopper, GroundParams(normal_stiffness=4e4)))
    d = MujocoContact().impedance
    robot_geoms = []
    for i in range(soft.npair):
        geom = max(soft.pair_geom1[i], soft.pair_geom2[i], key=lambda g: soft.geom_bodyid[g])
        robot_geoms.append(soft.geom(int(geom)).name)
        body = soft.body(soft.geom_bodyid[geom]).name
        a_d = body_inverse_weight(hopper, hopper.model.getJointId(BODY_JOINTS[body]))
        assert soft.pair_solref[i, 0] == pytest.approx(-2e4 * (1 - d) * a_d, rel=1e-12)
    assert robot_geoms[:2] == ["heel", "toe"] and len(set(robot_geoms)) == soft.npair
    np.testing.assert_allclose(hard.pair_solref[:, 0], 2 * soft.pair_solref[:, 0], rtol=1e-12)
    np.testing.assert_allclose(soft.pair_friction[:, 0], GroundParams().friction_coefficient)


def test_export_needs_no_mujoco(hopper: HopperModel, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now fails
    path = write_mjcf(hopper, tmp_path / "h.xml", dt=2e-4)
    text = path.read_text(encoding="utf-8")
    assert text.startswith('<mujoco model="hopper">') and 'timestep="0.0002"' in text
    assert list(tmp_path.iterdir()) == [path]  # written atomically: no temporary file left


def test_export_takes_the_runs_ground_and_step(tmp_path: Path) -> None:
    path = tmp_path / "h.xml"
    settings = ["--set", "sim.dt=5e-5", "--set", "ground.friction_coefficient=0.5"]
    code = cli.main(["export", "--mjcf", str(path), "--scenario", "drop", *settings])
    assert code == 0
    text = path.read_text(encoding="utf-8")
    assert 'timestep="5e-05"' in text and 'friction="0.5 0.5' in text


def test_bad_export_input(hopper: HopperModel, tmp_path: Path, capsys) -> None:
    with pytest.raises(ParameterError, match="dt"):
        to_mjcf(hopper, dt=0.0)
    with pytest.raises(ParameterError, match="impedance"):
        MujocoContact(impedance=1.0)
    with pytest.raises(ParameterError, match="initial: must be an InitialState, not an array"):
        to_mjcf(hopper, initial=(0.0, 0.07, 0.0, 0.5, -1.0, 0.5))
    assert cli.main(["export"]) == 2  # --mjcf is required
    assert "--mjcf" in capsys.readouterr().err


# --------------------------------------------------------------------------- the robot's shapes
def _export(tmp_path: Path, *args: str) -> Path:
    path = tmp_path / f"{'_'.join(a.strip('-') for a in args) or 'paper'}.xml"
    assert cli.main(["export", "--mjcf", str(path), *args]) == 0
    return path


def test_every_body_carries_the_meshcat_views_shapes(
    mujoco, hopper: HopperModel, exported: Path
) -> None:
    """The visual geoms are the URDF's visual shapes the 3-D view draws: same kind, size,
    colour and world placement, on every body; none is a dot.

    "Not a dot": each body's largest visual geom reaches further than a tenth of the
    shank's length (30 mm) from its centre; the contact spheres are 1 mm.
    """
    m = mujoco.MjModel.from_xml_path(str(exported))
    d = mujoco.MjData(m)
    visual = pin.buildGeomFromUrdf(hopper.model, str(hopper.urdf_path), pin.GeometryType.VISUAL)
    q = np.array([0.3, 0.4, 0.2, 0.5, -1.1, 0.7])
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    pin_data, pin_geometry = hopper.create_data(), pin.GeometryData(visual)
    pin.forwardKinematics(hopper.model, pin_data, q)
    pin.updateGeometryPlacements(hopper.model, pin_data, visual, pin_geometry)
    kinds = {"Box": "BOX", "Cylinder": "CYLINDER", "Sphere": "SPHERE"}
    for obj, placed in zip(visual.geometryObjects, pin_geometry.oMg, strict=True):
        g = m.geom(f"{obj.name}_visual")
        assert g.group[0] == 2 and g.contype[0] == 0 and g.conaffinity[0] == 0
        assert mujoco.mjtGeom(g.type[0]).name == "mjGEOM_" + kinds[type(obj.geometry).__name__]
        np.testing.assert_array_equal(g.rgba, np.asarray(obj.meshColor, dtype=np.float32))
        np.testing.assert_allclose(d.geom_xpos[g.id], placed.translation, atol=1e-12)
        np.testing.assert_allclose(d.geom_xmat[g.id].reshape(3, 3), placed.rotation, atol=1e-12)
    reach = 0.1 * hopper.shank_length
    for body in range(1, m.nbody):
        visuals = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body and m.geom_group[g] == 2]
        assert visuals, f"body {m.body(body).name} has no visual geom"
        assert max(m.geom_rbound[g] for g in visuals) > reach, m.body(body).name


def test_every_link_collides_with_the_ground(mujoco, hopper: HopperModel, exported: Path) -> None:
    """Limp from the standing key, the leg folds and the robot lies on the ground, on it.

    Every body other than the foot has collision geoms in a pair with the ground. After
    3 s at zero torque the robot lies still, and its whole weight m g is carried by the
    ground's contacts: their penetrations sum to m g / K_n (2.2 mm; held to 1 %, the
    mapping's force error being d = 0.1 %), and every link's origin is above the ground.
    With heel and toe the only contacts, the body ends 0.63 m under the floor.
    """
    m = mujoco.MjModel.from_xml_path(str(exported))
    d = mujoco.MjData(m)
    paired = {m.geom(int(g)).name for g in m.pair_geom1} | {
        m.geom(int(g)).name for g in m.pair_geom2
    }
    for body in ("shank", "thigh", "body"):
        assert any(name.startswith(body) and "collision" in name for name in paired), body
    mujoco.mj_resetDataKeyframe(m, d, m.key("standing").id)
    mujoco.mj_step(m, d, round(3.0 / m.opt.timestep))
    mujoco.mj_forward(m, d)
    # At rest, but for the body, which turns freely about the hip, its centre of mass.
    assert np.max(np.abs(d.qvel[:5])) < 1e-3
    penetrations = [-d.contact[i].dist for i in range(d.ncon)]
    ground = GroundParams()
    weight = hopper.total_mass * hopper.gravity
    assert sum(penetrations) == pytest.approx(weight / ground.normal_stiffness, rel=1e-2)
    assert np.all(d.xpos[1:, 2] > 0.0), d.xpos[1:, 2]


# --------------------------------------------------------------------------- the keyframes
@pytest.mark.parametrize("scenario", ["paper", "drop", "slope", "step_up", "rough"])
def test_keyframes_start_the_run_and_stand_the_sole_on_the_ground(
    mujoco, tmp_path: Path, scenario: str
) -> None:
    """Key ``initial`` is the scenario's initial state, its sole above the ground (2 cm
    for ``drop``); key ``standing`` is that posture at rest with the lower of heel and
    toe on the ground (the sites to 1e-12 m, rounding of the 0.5 m the posture is
    lowered by), neither inside it."""
    cfg = get_scenario(scenario)
    m = mujoco.MjModel.from_xml_path(str(_export(tmp_path, "--scenario", scenario)))
    d = mujoco.MjData(m)
    terrain = Terrain(cfg.ground.profile)
    assert [m.key(i).name for i in range(m.nkey)] == ["initial", "standing"]

    def sole_heights() -> list[float]:
        mujoco.mj_kinematics(m, d)
        return [
            d.site_xpos[m.site(n).id][2] - terrain.height(d.site_xpos[m.site(n).id][0])
            for n in ("heel", "toe")
        ]

    mujoco.mj_resetDataKeyframe(m, d, m.key("initial").id)
    np.testing.assert_array_equal(d.qpos, cfg.initial.q)
    np.testing.assert_array_equal(d.qvel, cfg.initial.v)
    assert min(sole_heights()) >= 0.0
    if scenario == "drop":
        assert sole_heights() == pytest.approx([0.02, 0.02], abs=1e-12)
    mujoco.mj_resetDataKeyframe(m, d, m.key("standing").id)
    np.testing.assert_array_equal(d.qpos[[0, 2, 3, 4, 5]], np.array(cfg.initial.q)[[0, 2, 3, 4, 5]])
    np.testing.assert_array_equal(d.qvel, 0.0)
    heights = sole_heights()
    assert min(heights) == pytest.approx(0.0, abs=1e-12) and min(heights) >= -1e-12


def test_the_standing_key_does_not_throw_the_robot(mujoco, exported: Path) -> None:
    """From ``standing``, the joints held by the drop's PD, the hip only sinks.

    ``qpos = 0`` puts the sole 5 cm inside the ground, and MuJoCo throws the robot up;
    from the key the sole starts on the ground, the ground's springs take the weight and
    the hip never rises above its start over 0.5 s (measured: it sinks by up to 4.4 mm,
    the 1.1 mm of the ground under each point and the held joints' sag).
    """
    c = get_scenario("drop").controller
    m = mujoco.MjModel.from_xml_path(str(exported))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("standing").id)
    mujoco.mj_kinematics(m, d)
    hip = m.site("hip").id
    start, highest = d.site_xpos[hip][2], -np.inf
    held = d.qpos[3:].copy()
    for _ in range(round(0.5 / m.opt.timestep)):
        d.ctrl[:] = c.flight_kp * (held - d.qpos[3:]) - c.flight_kd * d.qvel[3:]
        mujoco.mj_step(m, d)
        highest = max(highest, d.site_xpos[hip][2])
    assert highest <= start


# ------------------------------------------------------------------ MuJoCo against hopperpin
def _mujoco_drop(mujoco, path: Path, duration: float) -> tuple[float, float]:
    """The export of ``drop`` stepped in MuJoCo from its ``initial`` key, the joints held by
    the drop's PD at every step as hopperpin's JointHold holds them: the start of the first
    step with a normal contact force [s], and the hip's height at ``duration`` [m]."""
    c = get_scenario("drop").controller
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("initial").id)
    held = d.qpos[3:].copy()
    force = np.zeros(6)
    touchdown = math.nan
    for _ in range(round(duration / m.opt.timestep)):
        start = d.time
        d.ctrl[:] = c.flight_kp * (held - d.qpos[3:]) - c.flight_kd * d.qvel[3:]
        mujoco.mj_step(m, d)  # its contacts and forces are those of the step's start
        if math.isnan(touchdown):
            for i in range(d.ncon):
                mujoco.mj_contactForce(m, d, i, force)
                if force[0] > 0.0:
                    touchdown = start
    mujoco.mj_kinematics(m, d)
    return touchdown, float(d.site_xpos[m.site("hip").id][2])


def test_the_drop_in_mujoco_lands_and_settles_as_in_hopperpin(mujoco, tmp_path: Path) -> None:
    """``export --scenario drop`` stepped in MuJoCo against hopperpin's own run of drop.

    Measured (dt = 1e-4 s): first touchdown at 0.0639 s in both; the hip at 0.5 s at
    0.5665756 m in MuJoCo and 0.5665933 m in hopperpin, 17.7 um apart.

    Touchdown, to one step (1e-4 s). The 2 cm fall is the same in both, but hopperpin
    integrates it exactly (midpoint) and MuJoCo by semi-implicit Euler, whose foot is
    ahead by g t dt / 2 = 31 um at t = 0.064 s; the foot covers that at its 0.63 m/s
    in 50 us, half a step, so the first step in contact differs by at most one.

    Hip height at 0.5 s, to 50 um. The robot stands by then, on the ground's springs,
    which sink m g / K_n = 2.2 mm under its weight, 1.1 mm under each point. While the
    foot presses, both contact laws are that spring-damper; MuJoCo's to the mapping's
    error d = 0.1 %, 2 um of the sink. They differ in what the impact leaves: the ground's
    memory (hopperpin's surface recovers with D_n / K_n = 3.6 ms) and above all the
    tangential law (a K_t = 1e5 N/m stick spring against MuJoCo's creep), which shift the
    foot sideways by different amounts: the hips are 0.52 mm apart in x at 0.5 s (4.40
    and 4.92 mm). The impact sets the robot rocking on heel and toe, and along that
    rocking the hip's height follows its x, z = z_0 + 0.067 x + 2.4 x^2 (a fit over
    0.3-1 s of hopperpin's run): 0.09 mm per mm near x = 4.7 mm, so 0.52 mm apart in x is
    at most 46 um apart in height; with the 2 um, 50 um. The bound tells a wrong mapping:
    solref = (-K_n, -D_n) taken literally, a ground 1 / A_d = 1.11 times too stiff for
    the foot, puts the hip 109 um higher at 0.5 s (measured).
    """
    cfg = get_scenario("drop")
    path = _export(tmp_path, "--scenario", "drop")
    mj_touchdown, mj_hip = _mujoco_drop(mujoco, path, 0.5)
    result = cfg.with_overrides({"sim.log_every": 1, "sim.duration": 0.5}).run()
    # Sample k's contact force is over the step that ends at t[k].
    touching = np.flatnonzero(np.any(result.contact_force[:, :, 1] > 0.0, axis=1))
    hp_touchdown = float(result.t[touching[0] - 1])
    assert result.t[-1] == pytest.approx(0.5, abs=1e-12)
    hp_hip = float(result.hip[-1, 1])
    assert abs(mj_touchdown - hp_touchdown) <= cfg.sim.dt + 1e-12
    assert abs(mj_hip - hp_hip) <= 50e-6, (mj_hip, hp_hip)


# --------------------------------------------------------------------------- the ground
#: Agreement of MuJoCo's ground with the terrain's polyline [m]. Planes and boxes are
#: exact to the rounding of their up-to-100 m sizes (1e-14 m); the height field keeps its
#: heights in single precision, normalised to [0, 1] over their range (4 cm for
#: ``rough``): 2^-24 of it, 2.4e-9 m.
GROUND_ATOL = 1e-8

#: Grounds other than the scenarios': downhill (a convex corner), several steps up and
#: down, and rough ground steeper than the shipped one.
OTHER_PROFILES = {
    "downhill": GroundProfile(kind="slope", angle=-0.3, start=0.5),
    "stairs": GroundProfile(kind="steps", steps=((0.5, 0.03), (1.0, -0.02), (1.3, 0.05))),
    "steep_rough": GroundProfile(
        kind="rough", start=-0.4, amplitude=0.05, wavelength=0.05, length=2.0, seed=3
    ),
}


def _ray(mujoco, m, d, start, direction) -> tuple[float, int]:
    """Distance along a ray to the first ground geom (group 0) it meets, and that geom."""
    geom = np.array([-1], dtype=np.int32)
    groups = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
    start, direction = np.asarray(start, dtype=float), np.asarray(direction, dtype=float)
    return mujoco.mj_ray(m, d, start, direction, groups, 1, -1, geom), int(geom[0])


def _check_ground(mujoco, m, terrain: Terrain) -> None:
    """Cast rays down at many x (and three y across the ground) and along x at each step's
    face: MuJoCo's ground is the terrain's polyline, also continued beyond its ends."""
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    xs, zs = np.array(terrain.xs), np.array(terrain.zs)
    top = float(zs.max()) + 10.0
    samples = np.concatenate(
        [
            np.linspace(xs[0], xs[-1], 1201),
            np.linspace(xs[0] - 0.9 * GROUND_MARGIN, xs[-1] + 0.9 * GROUND_MARGIN, 201),
        ]
    )
    faces = xs[1:][np.diff(xs) == 0.0]
    samples = samples[np.all(np.abs(samples[:, None] - faces[None, :]) > 1e-9, axis=1)]
    for x in samples:
        for y in (-0.3, 0.0, 0.3):
            distance, geom = _ray(mujoco, m, d, [x, y, top], [0.0, 0.0, -1.0])
            assert geom >= 0, f"no ground under x = {x}"
            assert top - distance == pytest.approx(terrain.height(x), abs=GROUND_ATOL), (x, y)
    for i in np.flatnonzero(np.diff(xs) == 0.0):  # a step's face: hit it from its open side
        x, low, high = xs[i], min(zs[i], zs[i + 1]), max(zs[i], zs[i + 1])
        side = 1.0 if zs[i + 1] > zs[i] else -1.0  # a step up faces -x
        start = [x - 0.01 * side, 0.0, 0.5 * (low + high)]
        assert _ray(mujoco, m, d, start, [side, 0, 0])[0] == pytest.approx(0.01, abs=GROUND_ATOL)
    if not terrain.is_flat:  # finite: nothing beyond the margin
        beyond = xs[-1] + 1.1 * GROUND_MARGIN
        assert _ray(mujoco, m, d, [beyond, 0.0, 1e3], [0.0, 0.0, -1.0])[1] == -1


@pytest.mark.parametrize("scenario", ["paper", "slope", "step_up", "step_down", "rough"])
def test_the_scenarios_ground_is_exported(mujoco, tmp_path: Path, scenario: str) -> None:
    """``export --scenario NAME`` writes that scenario's ground, not the flat plane."""
    m = mujoco.MjModel.from_xml_path(str(_export(tmp_path, "--scenario", scenario)))
    profile = get_scenario(scenario).ground.profile
    kinds = {mujoco.mjtGeom(m.geom_type[g]).name for g in range(m.ngeom) if m.geom_group[g] == 0}
    expected = {
        "flat": {"mjGEOM_PLANE"},
        "slope": {"mjGEOM_BOX"},
        "steps": {"mjGEOM_BOX"},
        "rough": {"mjGEOM_BOX", "mjGEOM_HFIELD"},
    }
    assert kinds == expected[profile.kind]
    _check_ground(mujoco, m, Terrain(profile))


@pytest.mark.parametrize("name", list(OTHER_PROFILES))
def test_other_grounds_are_exported(mujoco, hopper: HopperModel, name: str) -> None:
    profile = OTHER_PROFILES[name]
    m = mujoco.MjModel.from_xml_string(to_mjcf(hopper, GroundParams(profile=profile)))
    _check_ground(mujoco, m, Terrain(profile))


def test_every_collision_geom_meets_every_ground_piece(mujoco, tmp_path: Path) -> None:
    m = mujoco.MjModel.from_xml_path(str(_export(tmp_path, "--scenario", "rough")))
    ground = {g for g in range(m.ngeom) if m.geom_group[g] == 0}
    robot = {g for g in range(m.ngeom) if m.geom_group[g] == 3}
    pairs = {frozenset((int(a), int(b))) for a, b in zip(m.pair_geom1, m.pair_geom2, strict=True)}
    assert pairs == {frozenset((g, r)) for g in ground for r in robot}
    assert len(ground) == 3 and len(robot) == 7  # two end boxes, the field; 2 + 5 shapes


def test_export_refuses_pushes_unless_told(tmp_path: Path, capsys) -> None:
    """MJCF has no timed force: a run with pushes is refused (exit 2, nothing written),
    or exported without them with a warning when asked."""
    path = tmp_path / "push.xml"
    assert cli.main(["export", "--mjcf", str(path), "--scenario", "push"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and len(err) < 200
    assert "--scenario push: its 3 pushes are not exportable" in err and "--without-pushes" in err
    assert not path.exists()
    config = Path(__file__).parents[2] / "configs" / "push.toml"
    assert cli.main(["export", "--mjcf", str(path), "--config", str(config)]) == 2
    assert f"--config {config}: its 3 pushes" in capsys.readouterr().err
    assert not path.exists()
    code = cli.main(["export", "--mjcf", str(path), "--scenario", "push", "--without-pushes"])
    assert code == 0 and path.exists()
    err = capsys.readouterr().err
    assert err.startswith("hopperpin: warning: --scenario push: its 3 pushes are left out of")
    plain = tmp_path / "paper.xml"
    assert cli.main(["export", "--mjcf", str(plain), "--scenario", "paper"]) == 0
    # Without its pushes, push is the paper's run, from the paper's state.
    assert path.read_text(encoding="utf-8") == plain.read_text(encoding="utf-8")


def test_without_link_shapes_only_heel_and_toe_touch(mujoco, hopper: HopperModel) -> None:
    """The benchmarks' peer: the contact hopperpin computes, nothing more to step."""
    m = mujoco.MjModel.from_xml_string(to_mjcf(hopper, link_shapes=False))
    assert [m.geom(g).name for g in range(m.ngeom)] == ["ground", "heel", "toe"]
    assert m.npair == 2 and [m.key(i).name for i in range(m.nkey)] == ["initial", "standing"]
