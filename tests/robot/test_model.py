"""The URDF and its loader against the paper's table (Section IV) and conventions.

References: the parameter table of Section IV (``lagrangian_reference.PAPER_TABLE``),
R_y of eq. (9), the inertia formulas given in urdf/README.md, and an
independent URDF parser (yourdfpy) for the forward kinematics.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import hopperpin
import tests.oracles.lagrangian_reference as lr
from hopperpin import COORDINATE_NAMES, HopperModel, default_urdf_path, load_model
from hopperpin.robot import dynamics as dyn

T = lr.PAPER_TABLE
SEED = 1729

#: The URDF writes the table's decimals literally, so they parse to the same
#: doubles as the table; 1e-15 only absorbs the last bit of derived values
#: (0.05 / 2, sums of masses).
ATOL_TABLE = 1e-15


def R_y(alpha: float) -> np.ndarray:
    """Eq. (9)."""
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def random_configurations(n: int, seed: int = SEED) -> list[np.ndarray]:
    """n configurations: x, z in [-1, 1] m, angles in [-pi, pi]."""
    rng = np.random.default_rng(seed)
    return [
        np.concatenate([rng.uniform(-1.0, 1.0, 2), rng.uniform(-np.pi, np.pi, 4)]) for _ in range(n)
    ]


def write_modified_urdf(tmp_path: Path, edit: Callable[[ET.Element], None]) -> Path:
    """Copy the shipped URDF through ``edit(root)`` into tmp_path/hopper.urdf."""
    tree = ET.parse(default_urdf_path())
    edit(tree.getroot())
    path = tmp_path / "hopper.urdf"
    tree.write(path)
    return path


# --------------------------------------------------------------------------
# Parameters against the paper's table
# --------------------------------------------------------------------------


def test_masses_match_table(hopper: HopperModel) -> None:
    expected = {"foot": T["m0"], "shank": T["m1"], "thigh": T["m2"], "body": T["m3"]}
    masses = hopper.link_masses
    assert masses.keys() == expected.keys()
    for name, value in expected.items():
        assert masses[name] == pytest.approx(value, rel=0, abs=ATOL_TABLE), name
    assert hopper.total_mass == pytest.approx(10.9, rel=0, abs=ATOL_TABLE * 10)
    # The massless base carriers must stay massless: the paper has four links.
    for joint in ("base_x", "base_z"):
        assert hopper.model.inertias[hopper.model.getJointId(joint)].mass == 0.0


def test_gravity_matches_table(hopper: HopperModel) -> None:
    assert hopper.gravity == T["g"]
    np.testing.assert_array_equal(hopper.model.gravity.linear, [0.0, 0.0, -T["g"]])


def test_lengths_match_table(hopper: HopperModel) -> None:
    assert hopper.shank_length == pytest.approx(T["l1"], rel=0, abs=ATOL_TABLE)
    assert hopper.thigh_length == pytest.approx(T["l2"], rel=0, abs=ATOL_TABLE)
    assert hopper.sole_depth == pytest.approx(T["l0"], rel=0, abs=ATOL_TABLE)
    # Eq. (6): 0p1 = 0, 1p2 = [0, 0, l1], 2p3 = [0, 0, l2], all frames unrotated.
    placements = hopper.model.jointPlacements
    for joint, offset in (("ankle", 0.0), ("knee", T["l1"]), ("hip", T["l2"])):
        placement = placements[hopper.model.getJointId(joint)]
        np.testing.assert_allclose(placement.translation, [0.0, 0.0, offset], atol=ATOL_TABLE)
        np.testing.assert_array_equal(placement.rotation, np.eye(3))


def test_com_offsets_match_table(hopper: HopperModel) -> None:
    # Link i hangs on joint: foot on base_pitch, shank on ankle, thigh on knee, body on hip.
    for i, joint in enumerate(("base_pitch", "ankle", "knee", "hip")):
        lever = hopper.model.inertias[hopper.model.getJointId(joint)].lever
        expected = [T[f"a{i}"], 0.0, T[f"c{i}"]]
        np.testing.assert_allclose(lever, expected, rtol=0, atol=ATOL_TABLE, err_msg=joint)


def test_contact_points_match_table(hopper: HopperModel) -> None:
    expected = np.array([[T["d1"], T["s1"]], [T["d2"], T["s2"]]])
    np.testing.assert_allclose(hopper.contact_points_in_foot(), expected, rtol=0, atol=ATOL_TABLE)
    for fid in hopper.contact_frames:
        frame = hopper.model.frames[fid]
        assert frame.parentJoint == hopper.foot_joint
        assert frame.placement.translation[1] == 0.0
    assert hopper.model.frames[hopper.heel_frame].name == "heel"
    assert hopper.model.frames[hopper.toe_frame].name == "toe"


def test_inertias_follow_readme_shapes(hopper: HopperModel) -> None:
    """Central inertias equal the solid shapes urdf/README.md names.

    The URDF prints 5 significant digits, so rtol 5e-5 (half a unit of the
    fifth digit for a leading 1) is the rounding of the file, not slack.
    """

    def box(m: float, a: float, b: float, c: float) -> list[float]:
        return [m * (b**2 + c**2) / 12, m * (a**2 + c**2) / 12, m * (a**2 + b**2) / 12]

    def rod(m: float, r: float, length: float) -> list[float]:
        side = m * (3 * r**2 + length**2) / 12
        return [side, side, m * r**2 / 2]

    expected = {
        "base_pitch": box(0.3, 0.2, 0.06, 0.05),
        "ankle": rod(0.3, 0.02, 0.3),
        "knee": rod(0.3, 0.02, 0.3),
        "hip": box(10.0, 0.75, 0.2, 0.2),
    }
    for joint, diagonal in expected.items():
        inertia = hopper.model.inertias[hopper.model.getJointId(joint)].inertia
        np.testing.assert_allclose(np.diag(inertia), diagonal, rtol=5e-5, err_msg=joint)
        np.testing.assert_array_equal(inertia - np.diag(np.diag(inertia)), np.zeros((3, 3)))


# --------------------------------------------------------------------------
# Coordinates and sign conventions
# --------------------------------------------------------------------------


def test_coordinate_order(hopper: HopperModel) -> None:
    assert COORDINATE_NAMES == ("x", "z", "beta", "theta1", "theta2", "theta3")
    model = hopper.model
    assert (hopper.nq, hopper.nv) == (6, 6)
    assert list(model.names)[1:] == ["base_x", "base_z", "base_pitch", "ankle", "knee", "hip"]
    assert [model.joints[j].idx_q for j in range(1, 7)] == list(range(6))
    assert [model.joints[j].shortname() for j in range(1, 7)] == [
        "JointModelPX",
        "JointModelPZ",
        "JointModelRY",
        "JointModelRY",
        "JointModelRY",
        "JointModelRY",
    ]


def test_x_z_are_ankle_position(hopper: HopperModel, data: pin.Data) -> None:
    q = np.array([0.7, -0.4, 0.3, 0.2, -0.5, 0.1])
    ankle, foot = dyn.frame_positions(hopper, data, q, (hopper.ankle_frame, hopper.foot_frame))
    np.testing.assert_array_equal(ankle, [0.7, -0.4])
    np.testing.assert_array_equal(foot, [0.7, -0.4])


def test_theta1_leans_shank_toward_plus_x(hopper: HopperModel, data: pin.Data) -> None:
    q = np.array([0.0, 0.0, 0.0, np.pi / 6, 0.0, 0.0])
    ankle, knee = dyn.frame_positions(hopper, data, q, (hopper.ankle_frame, hopper.knee_frame))
    assert knee[0] > ankle[0]
    # R_y(pi/6) [0, 0, l1] = [l1 sin(pi/6), 0, l1 cos(pi/6)], eq. (9).
    expected = ankle + T["l1"] * np.array([np.sin(np.pi / 6), np.cos(np.pi / 6)])
    np.testing.assert_allclose(knee, expected, rtol=0, atol=1e-15)


def test_positive_beta_moves_toe_down(hopper: HopperModel, data: pin.Data) -> None:
    level = dyn.contact_point_positions(hopper, data, np.zeros(6))
    tilted = dyn.contact_point_positions(hopper, data, np.array([0.0, 0.0, 0.2, 0, 0, 0]))
    heel, toe = 0, 1
    assert tilted[toe, 1] < level[toe, 1]
    assert tilted[heel, 1] > level[heel, 1]
    assert tilted[toe, 1] < tilted[heel, 1]


def test_link_orientations_are_chained_R_y(hopper: HopperModel, data: pin.Data) -> None:
    """Eq. (8): bR_i = R_y(beta) R_y(theta1) ... R_y(theta_i), with R_y of eq. (9)."""
    links = ("foot", "shank", "thigh", "body")
    for q in random_configurations(20):
        pin.framesForwardKinematics(hopper.model, data, q)
        for i, link in enumerate(links):
            expected = R_y(float(np.sum(q[2 : 3 + i])))
            actual = data.oMf[hopper.model.getFrameId(link)].rotation
            np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-15, err_msg=link)


def test_paper_initial_condition_puts_hip_above_ankle(hopper: HopperModel, data: pin.Data) -> None:
    """Section IV: theta = (pi/6, -pi/3, pi/6) stands the hip above the ankle,
    at the spring's natural length L0 = 0.5196 m (printed to 4 decimals)."""
    q = np.array([0.0, 0.5, 0.0, np.pi / 6, -np.pi / 3, np.pi / 6])
    leg = dyn.leg_vector(hopper, data, q)
    assert leg[0] == pytest.approx(0.0, abs=1e-15)
    assert np.linalg.norm(leg) == pytest.approx(T["L0"], rel=0, abs=5e-5)
    # The body's pitch beta + theta1 + theta2 + theta3 = 0: upright, as eq. (24) asks.
    pin.framesForwardKinematics(hopper.model, data, q)
    np.testing.assert_allclose(data.oMf[hopper.body_frame].rotation, np.eye(3), atol=1e-15)


def test_required_frames_exist(hopper: HopperModel) -> None:
    ids = {
        "heel": hopper.heel_frame,
        "toe": hopper.toe_frame,
        "ankle": hopper.ankle_frame,
        "knee": hopper.knee_frame,
        "hip": hopper.hip_frame,
        "foot": hopper.foot_frame,
        "body": hopper.body_frame,
    }
    for name, fid in ids.items():
        assert hopper.model.existFrame(name), name
        assert hopper.model.frames[fid].name == name
    # The joint frames sit on the joints of the same name.
    for name in ("ankle", "knee", "hip"):
        frame = hopper.model.frames[ids[name]]
        assert frame.parentJoint == hopper.model.getJointId(name)
        assert frame.placement.isIdentity()


def test_default_path_is_the_repository_urdf(hopper: HopperModel) -> None:
    assert hopper.urdf_path == default_urdf_path()
    assert hopper.urdf_path.name == "hopper.urdf"
    assert hopper.urdf_path.is_file()


# --------------------------------------------------------------------------
# Loader errors
# --------------------------------------------------------------------------


def test_missing_file_raises_model_error(tmp_path: Path) -> None:
    path = tmp_path / "nowhere" / "hopper.urdf"
    with pytest.raises(hopperpin.ModelError) as info:
        load_model(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    "text",
    ['<robot name="hopper"><link name="foot"', "this is not XML", ""],
    ids=["truncated", "not-xml", "empty"],
)
def test_malformed_xml_raises_model_error(tmp_path: Path, text: str) -> None:
    path = tmp_path / "broken.urdf"
    path.write_text(text)
    with pytest.raises(hopperpin.ModelError) as info:
        load_model(path)
    assert str(path) in str(info.value)


def test_missing_toe_raises_frame_not_found(tmp_path: Path) -> None:
    def drop_toe(root: ET.Element) -> None:
        for tag, name in (("link", "toe"), ("joint", "toe_fixed")):
            element = root.find(f"{tag}[@name='{name}']")
            assert element is not None
            root.remove(element)

    path = write_modified_urdf(tmp_path, drop_toe)
    with pytest.raises(hopperpin.FrameNotFound) as info:
        load_model(path)
    assert info.value.frame == "toe"
    assert "'toe'" in str(info.value)
    assert isinstance(info.value, hopperpin.ModelError)


@pytest.mark.parametrize(
    ("joint", "new_type"),
    [("base_x", "revolute"), ("base_pitch", "prismatic"), ("ankle", "prismatic")],
)
def test_wrong_joint_type_raises_model_error(tmp_path: Path, joint: str, new_type: str) -> None:
    def retype(root: ET.Element) -> None:
        element = root.find(f"joint[@name='{joint}']")
        assert element is not None
        element.set("type", new_type)

    path = write_modified_urdf(tmp_path, retype)
    with pytest.raises(hopperpin.ModelError) as info:
        load_model(path)
    assert not isinstance(info.value, hopperpin.FrameNotFound)
    assert str(path) in str(info.value)


def test_unmodified_copy_loads(tmp_path: Path) -> None:
    """Control for the error tests: the rewrite itself does not break the URDF."""
    path = write_modified_urdf(tmp_path, lambda root: None)
    loaded = load_model(path)
    assert loaded.urdf_path == path
    assert loaded.total_mass == pytest.approx(10.9, rel=0, abs=1e-14)


# --------------------------------------------------------------------------
# An independent parser: yourdfpy
# --------------------------------------------------------------------------


def test_yourdfpy_forward_kinematics_match_pinocchio(hopper: HopperModel, data: pin.Data) -> None:
    import yourdfpy  # the "urdf" extra, part of "dev"; a hard failure if missing

    urdf = yourdfpy.URDF.load(str(hopper.urdf_path))
    joint_names = ("base_x", "base_z", "base_pitch", "ankle", "knee", "hip")
    assert tuple(urdf.actuated_joint_names) == joint_names
    links = list(urdf.link_map)
    assert len(links) == 9
    for q in random_configurations(20):
        # yourdfpy needs numpy scalars (it calls .item() on each value).
        urdf.update_cfg(
            {name: np.float64(value) for name, value in zip(joint_names, q, strict=True)}
        )
        pin.framesForwardKinematics(hopper.model, data, q)
        for link in links:
            expected = urdf.get_transform(link, "world")
            actual = data.oMf[hopper.model.getFrameId(link, pin.FrameType.BODY)].homogeneous
            # Both compose the same few 4x4 products in double precision: ~1e-16.
            np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-12, err_msg=link)
